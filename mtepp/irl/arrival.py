"""The learner's sensed arrival rules, as arrays over robots: parking and the team's home test.

* parked (per robot): within ``park_radius`` of its goal for ``park_hold`` seconds; its learning
  and probing stop for the rest of the run and it holds its goal (:class:`Arrival.park`);
* home (the team, online mode): every robot within ``home_radius`` of its goal and slower than
  ``home_speed`` over ground for ``home_hold`` seconds; at rest the data carry no information, so
  learning stops (:class:`Arrival.home`).

Both read only the learner's ground-frame state ``z = (L - L_f, V + w_hat)``.
:meth:`Arrival.park_together` and :meth:`Arrival.home_together` apply the rules of several
runs' teams (a lockstep batch, :mod:`mtepp.irl.batched`) as arrays over all their robots, each
run's state and answer the same, to the bit, as its own :meth:`Arrival.park` and
:meth:`Arrival.home` give.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mtepp.geometry import row_norms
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
        inside = row_norms(z[:, :2]) < cfg.park_radius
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
        home = (row_norms(z[:, :2]) < cfg.home_radius) & (row_norms(z[:, 2:]) < cfg.home_speed)
        if np.all(home):
            self.home_since = self.home_since if self.home_since is not None else t
        else:
            self.home_since = None
        return self.home_since is not None and t - self.home_since >= cfg.home_hold

    @staticmethod
    def park_together(arrivals: Sequence[Arrival], times: np.ndarray, z: np.ndarray) -> np.ndarray:
        """:meth:`park` of several teams of one size and config at once.

        Parameters
        ----------
        arrivals : sequence of Arrival
            ``B`` teams of ``n`` robots, each updated in place as by its own :meth:`park`.
        times : (B,) array
            Each team's time.
        z : (B n, 4) array
            The teams' states side by side (team ``b``'s robot ``i`` at row ``b n + i``).

        Returns
        -------
        (B,) bool array
            Whether each team has every robot parked.
        """
        cfg = arrivals[0].config
        runs, n = len(arrivals), len(arrivals[0].parked)
        t = np.repeat(np.asarray(times, dtype=float), n)
        inside = row_norms(z[:, :2]) < cfg.park_radius  # row by row, as in park
        since = np.concatenate([a._near_since for a in arrivals])
        parked = np.concatenate([a.parked for a in arrivals])
        since[~inside] = np.nan
        fresh = inside & np.isnan(since)
        since[fresh] = t[fresh]
        new = ~parked & inside & (t - since >= cfg.park_hold - 1e-9)
        since = since.reshape(runs, n)
        for b, a in enumerate(arrivals):
            a._near_since[:] = since[b]
        if np.any(new):
            for row in np.flatnonzero(new):
                b, i = divmod(int(row), n)
                arrivals[b].parked[i] = True
                arrivals[b].parked_at[i] = float(t[row])
            parked |= new
        return parked.reshape(runs, n).all(axis=1)

    @staticmethod
    def home_together(arrivals: Sequence[Arrival], times: np.ndarray, z: np.ndarray) -> np.ndarray:
        """:meth:`home` of several teams at once (arguments as :meth:`park_together`); whether
        each team has been home for ``home_hold`` seconds, ``(B,)``.
        """
        cfg = arrivals[0].config
        runs = len(arrivals)
        home = (row_norms(z[:, :2]) < cfg.home_radius) & (row_norms(z[:, 2:]) < cfg.home_speed)
        every = home.reshape(runs, -1).all(axis=1).tolist()
        out = np.zeros(runs, dtype=bool)
        for b, (a, t) in enumerate(zip(arrivals, np.asarray(times, dtype=float).tolist())):
            if every[b]:
                a.home_since = a.home_since if a.home_since is not None else t
            else:
                a.home_since = None
            out[b] = a.home_since is not None and t - a.home_since >= cfg.home_hold
        return out
