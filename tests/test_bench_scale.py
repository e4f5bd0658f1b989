"""``bench/scale.py``: its scenarios are valid at every size it runs, a slow run is reported as a
timeout instead of hanging the table, a run's row holds what the harness measured, and the fitted
exponent is the slope of a power law."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

from harness.scenario import check_scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def scale():
    spec = importlib.util.spec_from_file_location("bench_scale", ROOT / "bench" / "scale.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("n_robots", [3, 8, 16, 32, 64, 128])
def test_every_size_is_a_valid_swap(scale, tmp_path, n_robots):
    path = tmp_path / "s.xml"
    path.write_text(scale.scenario_text(n_robots))
    assert check_scenario(str(path)) == []
    problem = load_scenario(str(path)).problem
    assert problem.n_robots == n_robots
    assert problem.safety_distance == scale.safety_distance(n_robots)


def test_the_64_robot_size_is_the_shipped_circle(scale):
    assert scale.scenario_text(64) == (ROOT / "models" / "circle_64_swap.xml").read_text()
    assert scale.safety_distance(8) == 30  # the eight-robot swap's geometry


def test_a_slow_run_is_reported_as_a_timeout(scale, tmp_path):
    path = tmp_path / "s.xml"
    path.write_text(scale.scenario_text(3))
    run = scale.run_in_child(path, "pd", 120.0, timeout=0.05)
    assert run == {"status": "timeout > 0.05 s"}
    assert scale.row(3, "pd", run, 120.0)[3] == "timeout > 0.05 s"


def test_a_bad_controller_is_an_error_row(scale, tmp_path):
    path = tmp_path / "s.xml"
    path.write_text(scale.scenario_text(3))
    run = scale.run_in_child(path, "no-such-controller", 1.0, timeout=120)
    assert run["status"].startswith("error: ") and "no-such-controller" in run["status"]


def test_one_short_run_reports_what_the_harness_measured(scale, tmp_path):
    path = tmp_path / "s.xml"
    path.write_text(scale.scenario_text(3))
    run = scale.one_run(str(path), "harness", 2.0)
    assert run["periods"] == 40 and run["n_robots"] == 3 and run["arrived"] == 0
    assert run["violations"] == 0 and run["j_per_robot"] is None
    assert math.isclose(run["min_separation"], 300 * math.sin(math.pi / 3), rel_tol=1e-2)
    cells = scale.row(3, "harness", {"status": "ok", **run}, 2.0)
    assert cells[5] == "0/3" and cells[8] == "-"


def test_the_fitted_exponent_is_the_power(scale):
    sizes = [8, 16, 32, 64, 128]
    assert scale.fit_exponent(sizes, [3e-4 * n**1.5 for n in sizes]) == pytest.approx(1.5)
    assert scale.fit_exponent([8], [1.0]) is None
    assert scale.N_LOG_N == pytest.approx(1.31, abs=0.01)


def test_a_config_learner_runs_with_its_settings(scale, tmp_path):
    path = tmp_path / "s.xml"
    path.write_text(scale.scenario_text(3))
    shipped = scale.one_run(str(path), "irl", 4.0)
    same = scale.one_run(str(path), 'irl+{"prior_ridge": 0.01}', 4.0)  # the shipped value
    assert same["min_separation"] == shipped["min_separation"]
    other = scale.one_run(str(path), 'irl+{"pair": {"margin": 0.0, "price": 0.0}}', 4.0)
    assert other["min_separation"] != shipped["min_separation"]  # no pair term: other paths


def test_a_bad_config_is_one_line():
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "scale.py"), "--config", '{"no_such": 1}'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert "--config" in done.stderr and "no_such" in done.stderr
    assert "Traceback" not in done.stderr


def test_no_controller_to_run_is_one_line():
    # '' names no controller (as in bench/random_scenarios.py): with nothing else to run, an
    # error that says so, not a table of "unknown controller ''" rows
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "scale.py"), "--controllers", "", "--sizes", "3"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert "nothing to run" in done.stderr and "Traceback" not in done.stderr
