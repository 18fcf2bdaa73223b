"""Studies on the in-process fast path: campaigns, Table 1, and the speed bench."""
