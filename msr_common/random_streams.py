"""Independent, reproducible random streams, one per model, from the run's seed.

Each model draws from its own generator so that adding draws to one model never changes
another's numbers, and a node process and the in-process runner see the same streams.
"""

from __future__ import annotations

import zlib

import numpy as np


def stream(seed: int, name: str) -> np.random.Generator:
    """Generator for the model ``name`` (e.g. ``"nav.lidar"``) of the run with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(name.encode())]))
