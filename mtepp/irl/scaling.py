"""Settings written for a reference safety distance, in metres for a problem's ``r_s``.

The learner's lengths (the pair term's margins, the wall barrier's margin, the bottleneck's
lengths, the stop barrier's margin) are tuned at ``reference_safety_distance`` (30 m, the
paper's ``r_s``) and scale with ``r_s / reference_safety_distance`` (``docs/learner.md``,
"Lengths scale with ``r_s``"); ``reference_safety_distance=None`` means they are absolute.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TypeVar

import numpy as np

__all__ = ["at_safety_distance", "check_reference"]

Settings = TypeVar("Settings")


def check_reference(owner: str, reference: float | None, error: type[Exception]) -> None:
    """Raise ``error`` unless ``reference`` (``owner.reference_safety_distance``) is a positive
    number of metres or ``None``.
    """
    if reference is not None and not (np.isfinite(reference) and reference > 0):
        raise error(
            f"{owner}.reference_safety_distance must be a positive number of metres or None "
            f"(absolute lengths); got {reference}"
        )


def at_safety_distance(
    settings: Settings,
    safety_distance: float,
    names: Sequence[str],
    error: type[Exception],
) -> Settings:
    """``settings`` (a frozen dataclass with ``reference_safety_distance``) with each field of
    ``names`` multiplied by ``safety_distance / reference_safety_distance`` and
    ``reference_safety_distance=None``; as is when that is ``None`` already. Raises ``error``
    for a ``safety_distance`` that is not a positive number.
    """
    reference = settings.reference_safety_distance  # type: ignore[attr-defined]
    if reference is None:
        return settings
    if not (np.isfinite(safety_distance) and safety_distance > 0):
        raise error(f"safety_distance must be a positive number of metres; got {safety_distance}")
    factor = float(safety_distance) / float(reference)
    lengths = {name: getattr(settings, name) * factor for name in names}
    return replace(settings, reference_safety_distance=None, **lengths)  # type: ignore[type-var]
