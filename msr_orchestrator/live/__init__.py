"""Live views of a running graph: ``msr-dashboard`` and ``msr-foxglove``."""
