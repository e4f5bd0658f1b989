"""The learner's one error class, below every other module of :mod:`mtepp`, and the check
every settings dataclass makes of its on/off fields.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["ProblemError", "check_flags"]


class ProblemError(ValueError):
    """A problem parameter is out of range or of the wrong shape."""


def check_flags(settings: object, error: type[Exception]) -> None:
    """Raise ``error`` naming the first field of the dataclass ``settings`` declared ``bool``
    whose value is not ``True`` or ``False`` (a string ``"false"`` from a configuration file is
    truthy and would silently switch the setting on).
    """
    for field in dataclasses.fields(settings):
        if field.type not in ("bool", bool):
            continue
        value = getattr(settings, field.name)
        if not isinstance(value, (bool, np.bool_)):
            raise error(
                f"{type(settings).__name__}.{field.name} must be true or false; got {value!r} "
                f"({type(value).__name__})"
            )
