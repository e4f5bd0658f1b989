"""The learner's sensed arrival rules, as arrays over robots: parking and the team's home test.

* parked (per robot): within ``park_radius`` of its goal for ``park_hold`` seconds; its learning
  and probing stop for the rest of the run and it holds its goal (:class:`Arrival.park`);
* home (the team, online mode): every robot within ``home_radius`` of its goal and slower than
  ``home_speed`` over ground for ``home_hold`` seconds; at rest the data carry no information, so
  learning stops (:class:`Arrival.home`).

Both read only the learner's ground-frame state ``z = (L - L_f, V + w_hat)``.
"""

from __future__ import annotations

import numpy as np

from mtepp.irl.config import IRLConfig

__all__ = ["Arrival"]


class Arrival:
    """Parking and home state of a team of ``n_robots``.

    Parameters
    ----------
    n_robots : int
    config : IRLConfig
        ``park_radius``, ``park_hold``, ``home_radius``, ``home_speed``, ``home_hold``.
    """

    def __init__(self, n_robots: int, config: IRLConfig) -> None:
        self.config = config
        self.parked = np.zeros(n_robots, dtype=bool)
        self.parked_at: list[float | None] = [None] * n_robots
        self._near_since = np.full(n_robots, np.nan)
        self.home_since: float | None = None

    def park(self, t: float, z: np.ndarray) -> bool:
        """Update the parked robots at time ``t`` from ``z`` ``(n_robots, 4)``; return whether
        every robot is parked.
        """
        cfg = self.config
        inside = np.linalg.norm(z[:, :2], axis=1) < cfg.park_radius
        since = self._near_since
        since[~inside] = np.nan
        since[inside & np.isnan(since)] = t
        new = ~self.parked & inside & (t - since >= cfg.park_hold - 1e-9)
        if np.any(new):
            self.parked |= new
            for i in np.flatnonzero(new):
                self.parked_at[i] = float(t)
        return bool(np.all(self.parked))

    def home(self, t: float, z: np.ndarray) -> bool:
        """Update the home test at ``t``; return whether the team has been home for
        ``home_hold`` seconds.
        """
        cfg = self.config
        home = (np.linalg.norm(z[:, :2], axis=1) < cfg.home_radius) & (
            np.linalg.norm(z[:, 2:], axis=1) < cfg.home_speed
        )
        if np.all(home):
            self.home_since = self.home_since if self.home_since is not None else t
        else:
            self.home_since = None
        return self.home_since is not None and t - self.home_since >= cfg.home_hold
