"""Command-line value parsers shared by the ``mtepp`` subcommands (argparse ``type=``).

Each returns the parsed value or raises :class:`argparse.ArgumentTypeError`, which argparse
prints as ``argument --runs: expected a whole number >= 1, got 0`` with exit status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = [
    "MAX_DURATION",
    "MAX_SEED",
    "duration",
    "fault_spec",
    "finite_number",
    "fraction",
    "positive_number",
    "seed",
    "whole_number",
]

MAX_SEED = 2**63 - 1
"""Largest ``--seed``: seeds are stored as signed 64-bit integers (suite records, MCAP logs)."""

MAX_DURATION = 3600.0
"""Longest ``--duration`` in simulated seconds: a run keeps its whole trajectory in memory (one
sample per control period), and a paper run is 80 s."""


def whole_number(minimum: int) -> Callable[[str], int]:
    """A parser of integers ``>= minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, got {text}")
        return value

    return parse


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text}")
    return value


def positive_number(text: str) -> float:
    """A finite number ``> 0`` (durations, speeds)."""
    value = _number(text, "a number")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def finite_number(text: str) -> float:
    """Any finite number (margins in metres may be negative)."""
    return _number(text, "a number")


def fraction(text: str) -> float:
    """A number in ``[0, 1]`` (rates)."""
    value = _number(text, "a fraction like 0.01")
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1], got {text}")
    return value


def seed(text: str) -> int:
    """A seed: a whole number in ``[0, 2**63 - 1]`` (:data:`MAX_SEED`)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number >= 0 as seed, got {text!r}"
        ) from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(
            f"expected a seed in [0, 2**63 - 1], got {text} (e.g. --seed 0)"
        )
    return value


def duration(text: str) -> float:
    """Simulated seconds: finite, ``> 0`` and at most :data:`MAX_DURATION`."""
    value = _number(text, "a number of seconds")
    if not 0 < value <= MAX_DURATION:
        raise argparse.ArgumentTypeError(
            f"expected a duration in (0, {MAX_DURATION:g}] seconds, got {text} (the whole "
            "trajectory is kept in memory; a paper run is 80 s)"
        )
    return value


def fault_spec(text: str) -> str:
    """A fault spec (:func:`harness.faults.parse_fault`), returned as given; the robot's index
    is checked against the scenario when the run starts.
    """
    from harness.faults import FaultError, parse_fault

    try:
        parse_fault(text)
    except FaultError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text
