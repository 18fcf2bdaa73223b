"""Dynamics core of the emulator (pure numpy, no ROS): frames, environment, thrusters, pulses, world.

``world.World`` is what the node drives; ``bench_world`` times it (the test oracles are in
tests/dynamics/oracles.py).
"""
