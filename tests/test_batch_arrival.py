"""The arrival rules of a batch's runs at once: each run's state and answers as alone, exactly."""

import numpy as np

from mtepp.irl.arrival import Arrival
from mtepp.irl.config import IRLConfig


def _states(rng: np.random.Generator, runs: int, n: int) -> np.ndarray:
    # positions wander in and out of the radii, velocities in and out of the speed
    z = rng.normal(scale=0.9, size=(runs * n, 4))
    z[rng.random(runs * n) < 0.05] = np.nan  # a state that is not finite is never inside
    return z


def test_park_and_home_together_are_each_runs_own() -> None:
    rng = np.random.default_rng(3)
    runs, n = 5, 3
    config = IRLConfig(park_hold=0.3, home_hold=0.2, home_speed=2.0, home_radius=2.0)
    alone = [Arrival(n, config) for _ in range(runs)]
    together = [Arrival(n, config) for _ in range(runs)]
    clocks = np.linspace(0.0, 0.2, runs)  # each run at its own time
    parked_ever = homed_ever = mixed = False
    for k in range(200):
        times = clocks + 0.05 * k
        z = _states(rng, runs, n) * (0.3 if k > 100 else 1.0)  # later: mostly inside
        expected = [
            a.park(float(t), z[b * n : (b + 1) * n]) for b, (a, t) in enumerate(zip(alone, times))
        ]
        got = Arrival.park_together(together, times, z)
        assert got.tolist() == expected
        mixed |= len(set(expected)) > 1  # some runs all parked, some not
        homes = [
            a.home(float(t), z[b * n : (b + 1) * n]) for b, (a, t) in enumerate(zip(alone, times))
        ]
        assert Arrival.home_together(together, times, z).tolist() == homes
        for a, b in zip(alone, together):
            assert np.array_equal(a.parked, b.parked)
            assert a.parked_at == b.parked_at
            assert np.array_equal(a._near_since, b._near_since, equal_nan=True)
            assert a.home_since == b.home_since
        parked_ever |= any(a.parked.any() for a in alone)
        homed_ever |= any(homes)
    assert parked_ever and homed_ever  # both rules acted
    assert mixed


def test_the_batch_keeps_the_parked_array_the_input_law_reads() -> None:
    # the controller's law holds arrival.parked itself: the batch updates it in place
    config = IRLConfig(park_hold=0.0)
    arrivals = [Arrival(2, config) for _ in range(2)]
    held = [a.parked for a in arrivals]
    z = np.zeros((4, 4))
    z[1, 0] = 5.0  # run 0's robot 1 is away
    assert Arrival.park_together(arrivals, np.array([1.0, 2.0]), z).tolist() == [False, True]
    assert [a.parked is h for a, h in zip(arrivals, held)] == [True, True]
    assert held[0].tolist() == [True, False] and held[1].tolist() == [True, True]
    assert arrivals[1].parked_at == [2.0, 2.0]
