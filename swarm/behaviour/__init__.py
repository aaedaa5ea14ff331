"""Behaviours: what a bot decides to do, as pure state machines.

Every behaviour is a sans-I/O core (:class:`swarm.behaviour.io.Behaviour`): no asyncio, no
clock, no randomness but a seeded generator passed in, no I/O. Each is a ``transitions``
machine built from a table (:mod:`swarm.machines`), and the behaviour actor
(:mod:`swarm.actors.behaviour`) runs it.

- :mod:`swarm.behaviour.io`: the inputs a behaviour is given and the actions it returns.
- :mod:`swarm.behaviour.machine`: the frame of a behaviour machine (a table machine that is a
  behaviour).
- :mod:`swarm.behaviour.compose`: behaviours as parts of another, with scoped tags.
- :mod:`swarm.behaviour.measure`: one reading at one place (max of a window per sender).
- :mod:`swarm.behaviour.paper`: the seed paper's gradient ascent and descent
  (:mod:`swarm.behaviour.paper_config`: their parameters).
- :mod:`swarm.behaviour.ours`: our ascent, by the walker's antenna pattern
  (:mod:`swarm.behaviour.spin_fit`: the axis of one spin; :mod:`swarm.behaviour.bearing_filter`:
  the particle filter of the target; :mod:`swarm.behaviour.ours_plan`: the next leg;
  :mod:`swarm.behaviour.ours_config`: the parameters).
- :mod:`swarm.behaviour.approach`: beacons on, navigate, arrival, beacons off.
- :mod:`swarm.behaviour.navigators`: the ascent of each algorithm, picked by the enum.

docs/behaviour.md describes them.
"""
