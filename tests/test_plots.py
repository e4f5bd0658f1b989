"""Plots: files exist, are real pictures, and `mtepp replay` writes the same set from a log."""

import argparse

import numpy as np
import pytest
from PIL import Image

from harness.cli.replay import register
from harness.controllers import ControllerOptions, make_controller
from harness.log.writer import McapLogger
from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario
from harness.view.plots import write_run_plots
from harness.view.suite_plots import write_suite_plots

SCENARIO = "models/paper_three_robots.xml"
RUN_PLOTS = {
    "states_robot_1.png",
    "states_robot_2.png",
    "states_robot_3.png",
    "trajectories.png",
    "inputs.png",
    "separations.png",
    "learner.png",
}


def _is_picture(path):
    image = np.asarray(Image.open(path).convert("L"), dtype=float)
    return path.stat().st_size > 10_000 and image.shape[0] > 200 and image.std() > 5


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 5 s run, logged; its result carries a (made-up) learner history."""
    folder = tmp_path_factory.mktemp("plots")
    scenario = load_scenario(SCENARIO)
    logger = McapLogger(folder / "run.mcap", scenario, command=["test"])
    result = None
    try:
        result = run_episode(
            scenario,
            make_controller("pd", ControllerOptions()),
            settings=RunSettings(duration=5.0),
            observers=[logger],
        )
        history = [
            {"iteration": k, "weight_change": 2.0**-k, "accepted": k % 3 != 2, "cost": 150.0 - k}
            for k in range(8)
        ]
        result = type(result)(**{**result.__dict__, "learner": {"mode": "irl", "history": history}})
    finally:
        logger.close(result)
    return folder, scenario, result


def test_run_plots_are_pictures(run):
    folder, scenario, result = run
    paths = write_run_plots(scenario, result, folder / "direct")
    assert {p.name for p in paths} == RUN_PLOTS
    assert all(_is_picture(p) for p in paths), [p for p in paths if not _is_picture(p)]


def test_replay_writes_the_same_plots_from_the_log(run, capsys):
    folder, _, _ = run
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        ["replay", str(folder / "run.mcap"), "--plots", str(folder / "replayed")]
    )
    assert args.handler(args) == 0
    written = sorted((folder / "replayed").glob("*.png"))
    assert {p.name for p in written} == RUN_PLOTS
    assert all(_is_picture(p) for p in written)
    assert capsys.readouterr().out.count("wrote ") == len(RUN_PLOTS)


def test_replay_of_a_missing_log_is_one_line(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["replay", str(tmp_path / "nope.mcap"), "--plots", str(tmp_path)])
    assert args.handler(args) == 2
    assert "no such file" in capsys.readouterr().err


SUITE_PLOTS = {
    "suite_margin.png",
    "suite_margin_vs_wind.png",
    "suite_cost.png",
    "suite_cost_vs_wind.png",
}


def _suite_record(run, rng):
    """A ``results.jsonl`` line of a finished run under a random constant wind."""
    speed, direction = rng.uniform(0, 3), rng.uniform(0, 2 * np.pi)
    separation = 30 + rng.normal(10, 5)
    return {
        "run": run,
        "status": "ok",
        "min_separation": separation,
        "safety_distance": 30.0,
        "worst_margin": separation - 30.0,
        "J_team": 70 + rng.normal(0, 3),
        "J_per_robot": 150 + rng.normal(0, 5),
        "success": bool(rng.random() > 0.1),
        "disturbance": {
            "spec": "random-constant:max_speed=3",
            "kind": "random-constant",
            "speed": speed,
            "direction": direction,
            "wx": speed * np.cos(direction),
            "wy": speed * np.sin(direction),
        },
    }


def test_suite_plots(tmp_path):
    rng = np.random.default_rng(0)
    results = [_suite_record(k, rng) for k in range(40)]
    results.append(  # an `mtepp run --json` dict of a single robot without wind: nothing to plot
        {
            "min_separation": None,
            "safety_distance": 30.0,
            "worst_margin": None,
            "J_team": None,
            "J_per_robot": None,
            "disturbance": {"spec": "none"},
        }
    )
    paths = write_suite_plots(results, tmp_path)
    assert {p.name for p in paths} == SUITE_PLOTS
    assert all(p.stat().st_size > 0 and _is_picture(p) for p in paths)


def test_suite_plots_leave_error_runs_out(tmp_path):
    rng = np.random.default_rng(1)
    results = [_suite_record(k, rng) for k in range(12)]
    drawn = dict(results[0]["disturbance"])
    results += [  # the lines of runs that raised: no margin, no cost, maybe no disturbance
        {"run": 12, "status": "error", "disturbance": drawn, "error": "RuntimeError: boom"},
        {"run": 13, "status": "error", "disturbance": None, "error": "RuntimeError: boom"},
        {"run": 14, "status": "error", "worst_margin": -99.0, "J_team": "nan?"},
    ]
    paths = write_suite_plots(results, tmp_path / "mixed")
    assert {p.name for p in paths} == SUITE_PLOTS
    assert all(p.stat().st_size > 0 and _is_picture(p) for p in paths)
    assert write_suite_plots(results[12:], tmp_path / "only-errors") == []


def test_suite_plots_without_pairs_skip_the_margins(tmp_path):
    rng = np.random.default_rng(2)
    results = [
        {**_suite_record(k, rng), "min_separation": None, "worst_margin": None} for k in range(6)
    ]
    paths = write_suite_plots(results, tmp_path)
    assert {p.name for p in paths} == {"suite_cost.png", "suite_cost_vs_wind.png"}
