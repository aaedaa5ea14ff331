"""Experiments: seeded trials of the bots in the simulated world, judged by ground truth.

- :mod:`swarm.experiments.trials`: running seeded trials, on a pool of processes.
- :mod:`swarm.experiments.ascent_results`: the ``ascent`` experiment's results and summary.
"""
