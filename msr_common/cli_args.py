"""Command-line argument types shared by the project's commands (``argparse`` ``type=`` validators).

Each validator returns the parsed value or raises ``argparse.ArgumentTypeError`` with a message that
names what was wrong; :class:`Parser` prints it as one line, ``PROG: error: argument --X: MESSAGE``,
and exits 2, so a bad argument never reaches the code that starts processes.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from msr_common.scenario import N_THRUSTERS, ScenarioError, parse_override

MAX_SEED = 2**32 - 1
"""Largest scenario seed (``Scenario.seed``)."""
MAX_WORKERS = 64
"""Largest process pool a command starts (chosen: 32 times this project's 2-core machine)."""


class Parser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line on stderr (no usage block), exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def parse_speed(text: str) -> float:
    """``max`` (0.0: as fast as possible) or a finite sim-to-wall factor > 0."""
    if text == "max":
        return 0.0
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not 'max' or a positive number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} is not 'max' or a positive number")
    return value


def _int(text: str) -> int:
    try:
        return int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None


def seed(text: str) -> int:
    """A scenario seed, 0..2^32-1."""
    value = _int(text)
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text!r} is not a seed in 0..{MAX_SEED}")
    return value


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """A whole number in [lo, hi]."""

    def parse(text: str) -> int:
        value = _int(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text!r} is not in {lo}..{hi}")
        return value

    return parse


domain_id = int_in(0, 232)
"""A ROS_DOMAIN_ID, 0..232 (the largest Fast DDS can map to ports on Linux)."""
port = int_in(0, 65535)
"""A TCP port, 0 (any free one) ..65535."""
workers = int_in(1, MAX_WORKERS)
"""A number of worker processes, 1..MAX_WORKERS."""


def float_in(lo: float, hi: float = math.inf, lo_open: bool = False) -> Callable[[str], float]:
    """A finite number in [lo, hi] (or (lo, hi] with ``lo_open``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        above = value > lo if lo_open else value >= lo
        if not (math.isfinite(value) and above and value <= hi):
            where = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number in {where}")
        return value

    return parse


positive_seconds = float_in(0.0, 86_400.0, lo_open=True)
"""A finite duration in (0, 86400] s."""


def _short(text: str) -> str:
    return text if len(text) <= 100 else f"{text[:60]}...({len(text)} characters)"


def _kind(text: str) -> str:
    """'file', 'dir', 'other' or 'missing' for a path; an unusable path raises ArgumentTypeError."""
    p = Path(text)
    try:
        if not p.exists():
            return "missing"
        return "dir" if p.is_dir() else "file" if p.is_file() else "other"
    except (OSError, ValueError) as err:  # a name too long, a NUL byte
        raise argparse.ArgumentTypeError(f"{_short(text)}: {getattr(err, 'strerror', None) or err}") from None


def existing_file(text: str) -> Path:
    """A path to an existing regular file."""
    kind = _kind(text)
    if kind == "missing":
        raise argparse.ArgumentTypeError(f"{_short(text)}: no such file")
    if kind == "dir":
        raise argparse.ArgumentTypeError(f"{_short(text)}: is a directory, not a file")
    if kind == "other":
        raise argparse.ArgumentTypeError(f"{_short(text)}: not a regular file")
    return Path(text)


def output_dir(text: str) -> Path:
    """A folder to write into: an existing directory, or a path whose nearest existing parent is one."""
    kind = _kind(text)
    if kind not in ("dir", "missing"):
        raise argparse.ArgumentTypeError(f"{_short(text)}: exists and is not a directory")
    parent = Path(text).absolute().parent
    while _kind(str(parent)) == "missing":
        parent = parent.parent
    if _kind(str(parent)) != "dir":
        raise argparse.ArgumentTypeError(f"{_short(text)}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{_short(text)}: {parent} is not writable")
    return Path(text)


def override(text: str) -> str:
    """A ``KEY=VALUE`` override with a dotted key and a YAML value (its field is checked with the scenario)."""
    try:
        parse_override(text)
    except ScenarioError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def choices_list(allowed: tuple[str, ...]) -> Callable[[str], list[str]]:
    """A comma-separated, non-empty list of distinct names from ``allowed``."""

    def parse(text: str) -> list[str]:
        items = [x.strip() for x in text.split(",") if x.strip()]
        bad = [x for x in items if x not in allowed]
        if not items or bad or len(set(items)) != len(items):
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected distinct names from {', '.join(allowed)}, comma-separated"
            )
        return items

    return parse


def thruster_list(text: str) -> list[int]:
    """A comma-separated, non-empty list of distinct thruster indices 1..N_THRUSTERS."""
    try:
        items = [int(x, 10) for x in text.split(",")]
    except ValueError:
        items = []
    if not items or any(not 1 <= t <= N_THRUSTERS for t in items) or len(set(items)) != len(items):
        raise argparse.ArgumentTypeError(f"{text!r}: expected distinct thrusters 1..{N_THRUSTERS}, comma-separated")
    return items
