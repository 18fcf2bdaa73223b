"""Dynamics core of the emulator (numpy and numba, no ROS): frames, environment, thrusters, pulses, world.

``world.World`` is what the node drives; its per-period work (pulse integrals, eq. (30) faults, RK4) runs in
compiled kernels (:mod:`msr_common.jit`), ``environment`` is the readable reference they are tested against,
``bench_world`` times it (the test oracles are in tests/dynamics/oracles.py).
"""
