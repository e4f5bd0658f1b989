"""Estimates from what the robots sense: the medium's velocity and the disturbance observer.

:class:`~mtepp.estimation.wind.WindEstimator` differences sensed positions (the paper's form);
:class:`~mtepp.estimation.kalman.KalmanWindEstimator` filters eq. 1 with the applied inputs and
estimates the sensors' noise (:class:`~mtepp.estimation.kalman.KalmanWindBank`: the filters
of several runs as one array filter); :class:`~mtepp.estimation.observer.DisturbanceObserver`
estimates accelerations the model does not have.
"""

from mtepp.estimation.kalman import (
    KalmanWindBank,
    KalmanWindConfig,
    KalmanWindError,
    KalmanWindEstimator,
)
from mtepp.estimation.observer import (
    DisturbanceObserver,
    DisturbanceObserverConfig,
    DisturbanceObserverError,
)
from mtepp.estimation.wind import WindEstimate, WindEstimator, wind_track

__all__ = [
    "DisturbanceObserver",
    "DisturbanceObserverConfig",
    "DisturbanceObserverError",
    "KalmanWindBank",
    "KalmanWindConfig",
    "KalmanWindError",
    "KalmanWindEstimator",
    "WindEstimate",
    "WindEstimator",
    "wind_track",
]
