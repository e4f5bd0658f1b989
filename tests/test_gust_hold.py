"""bench/gust_hold.py: goal holding with the wind known, against closed forms, and its refusals."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.gust_hold import braking_law, gust_series, hold, park_law  # noqa: E402


def _ramp(rate: float, duration: float, step: float) -> np.ndarray:
    t = np.arange(int(round(duration / step)) + 1) * step
    return np.stack([1.0 + rate * t, np.full_like(t, 2.0)], axis=1)


def test_a_steady_wind_leaves_a_holding_robot_on_its_goal():
    winds = _ramp(0.0, 50.0, 0.01)[None]
    for law in (park_law(1.0), braking_law):
        worst = hold(winds, np.array([0]), law, step=0.01, period=0.05)
        assert worst[0] == 0.0


def test_a_wind_ramp_settles_at_the_parking_pd_s_closed_form_offset():
    # dW/dt = a: at rest U = -a, so U_M tanh(omega^2 e / U_M) = a and e = U_M atanh(a/U_M)/omega^2
    rate, omega = 0.5, 1.0
    winds = _ramp(rate, 60.0, 0.001)[None]
    worst = hold(winds, np.array([0]), park_law(omega), step=0.001, period=0.001)
    assert abs(worst[0] - math.atanh(rate) / omega**2) < 5e-3


def test_a_robot_holds_from_its_own_start_step():
    # the wind ramps for 10 s, then stays: a robot that starts holding after the ramp never moves
    winds = _ramp(0.2, 20.0, 0.01)
    winds[1000:] = winds[1000]
    winds = np.stack([winds, winds])
    worst = hold(winds, np.array([0, 1000]), park_law(1.0), step=0.01, period=0.05)
    assert worst[1] == 0.0
    assert 0.15 < worst[0] < math.atanh(0.2) + 1e-3


def test_the_gust_series_is_the_harness_s_process():
    from harness.wind.fields import GustWind

    gust = {"sigma": 1.0, "tau": 5.0, "wx": 1.0, "wy": -1.0, "seed": 7}
    series = gust_series(gust, 1.0, 0.01)
    wind = GustWind(**gust)
    for _ in range(100):
        wind.advance(wind.time, 0.01)
    assert series.shape == (101, 2)
    np.testing.assert_array_equal(series[-1], wind.velocity(1.0, np.zeros((1, 2)))[0])


def _bench(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "bench" / "gust_hold.py"), *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


def test_a_suite_that_is_not_a_gust_suite_is_refused_in_one_line(tmp_path):
    record = {"status": "ok", "disturbance": {"kind": "constant"}, "duration": 10.0}
    (tmp_path / "results.jsonl").write_text(json.dumps(record) + "\n")
    done = _bench("--suite", str(tmp_path))
    assert done.returncode == 2
    assert "not 'gust'" in done.stderr and "--disturbance gust:" in done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    done = _bench("--suite", str(tmp_path / "missing"))
    assert done.returncode == 2 and "no results.jsonl" in done.stderr


def test_a_gust_suite_gets_the_learner_and_both_laws(tmp_path):
    gust = {"kind": "gust", "sigma": 0.5, "tau": 5.0, "wx": 1.0, "wy": 1.0, "seed": 3}
    record = {
        "status": "ok",
        "disturbance": gust,
        "duration": 20.0,
        "reached_times": [5.0, None],
        "goal_drift": [0.25, None],
    }
    (tmp_path / "results.jsonl").write_text(json.dumps(record) + "\n")
    done = _bench("--suite", str(tmp_path))
    assert done.returncode == 0, done.stderr
    row = done.stdout.splitlines()[-1]
    assert row.startswith(f"| {tmp_path.name} | 1 | 0% / 0.25 / 0.25 |")
    assert row.count("|") == 6  # suite, runs, learner, the parking PD, the braking law
