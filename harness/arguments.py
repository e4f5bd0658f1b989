"""Command-line value parsers shared by the ``mtepp`` subcommands (argparse ``type=``).

Each returns the parsed value or raises :class:`argparse.ArgumentTypeError`, which argparse
prints as ``argument --runs: expected a whole number >= 1, got 0`` with exit status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["finite_number", "fraction", "positive_number", "whole_number"]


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
