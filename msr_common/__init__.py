"""Shared pieces of the MSR rendezvous FDI emulator: scenario schema, frames, samples.

Nothing here imports ROS; the nodes, the in-process runner and the campaigns all use it.
"""
