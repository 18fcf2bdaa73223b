"""Dynamics core of the emulator (pure numpy, no ROS): frames, environment, thrusters, pulses, world.

``world.World`` is what the node drives; ``reference_model`` and ``bench_world`` are for
validation and timing.
"""
