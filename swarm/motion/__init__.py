"""How a bot moves: motion commands, motor calibration and dead reckoning.

- :mod:`swarm.motion.commands`: the motions a behaviour asks for and how each ended.
- :mod:`swarm.motion.calibration`: a robot's motor model, motions to PWM duties, and the
  fits that the calibration procedure (:mod:`swarm.calibrate`) makes.
- :mod:`swarm.motion.calibration_file`: the TOML calibration file, one section per bot.
- :mod:`swarm.motion.odometry`: dead reckoning from motion reports.

Pure: no asyncio, clock, randomness, threads or sockets (a test checks it); only
:mod:`~swarm.motion.calibration_file` touches the file system.
"""
