"""LCM message types: the Zumy's own (``fearing``), generated from swarm/lcmtypes/schema/.

``swarm.lcmtypes.fearing.base_cmd``, ``carrier_state``, ``header`` and ``xbee`` are the
robot's types (docs/hardware.md §2), with the robot's fingerprints, so a program that
publishes them drives a real Zumy and reads its logs. The Python modules are written by
``lcm-gen`` (``scripts/lcm_gen.py``); do not edit them by hand. They import nothing beyond
the standard library.
"""
