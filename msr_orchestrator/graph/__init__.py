"""Running the node graph: ``msr-run``, ``msr-replay``, the launcher, domain leases, shared memory, recorder, player."""
