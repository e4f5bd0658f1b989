"""Environmental disturbances: the wind ``W`` of eq. 1, which the learner never sees.

:mod:`harness.wind.spec` parses a spec (``constant:2,2``, ``gust:sigma=0.5,tau=5``, ...) and
checks its ranges; ``spec.draw(rng)`` gives a field of :mod:`harness.wind.fields`.
"""

from harness.wind.fields import (
    ConstantWind,
    DisturbanceError,
    GustWind,
    ShearWind,
    VortexWind,
    Wind,
)
from harness.wind.spec import (
    DISTURBANCE_HELP,
    MAX_POSITION,
    MAX_SHEAR_RATE,
    MAX_WIND_SPEED,
    MIN_VORTEX_CORE,
    DisturbanceSpec,
    parse_disturbance,
)

__all__ = [
    "DISTURBANCE_HELP",
    "MAX_POSITION",
    "MAX_SHEAR_RATE",
    "MAX_WIND_SPEED",
    "MIN_VORTEX_CORE",
    "ConstantWind",
    "DisturbanceError",
    "DisturbanceSpec",
    "GustWind",
    "ShearWind",
    "VortexWind",
    "Wind",
    "parse_disturbance",
]
