"""JSON-ready plain data, shared by every file the harness writes (suite records, MCAP logs)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["jsonable"]


def jsonable(value: object) -> object:
    """Numpy to Python, non-finite floats to ``None``, anything else unknown to ``str``, so that
    ``json.dumps(jsonable(x), allow_nan=False)`` is standard JSON.
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)
