"""``mtepp generate``: seeded, valid scenarios (every file passes the checker), the geometry it
promises, and one clear line for settings that admit no layout."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.scenario import check_scenario, load_scenario
from harness.scenario.generate import GenerateError, GeneratorSettings, generate_scenario


@pytest.mark.parametrize("n_robots", [1, 2, 5, 8])
@pytest.mark.parametrize("seed", [0, 7])
def test_generated_scenarios_pass_the_checker_and_keep_the_rules(tmp_path, n_robots, seed):
    path = tmp_path / "g.xml"
    path.write_text(generate_scenario(n_robots=n_robots, seed=seed))
    assert check_scenario(str(path)) == []  # no error, no warning
    scenario = load_scenario(str(path))
    problem = scenario.problem
    settings = GeneratorSettings()
    assert problem.n_robots == n_robots
    assert problem.safety_distance == settings.safety_distance
    trips = np.linalg.norm(problem.goals - problem.starts, axis=1)
    assert np.all(trips >= settings.min_trip - 0.2) and np.all(trips <= settings.max_trip + 0.2)
    for i, j in problem.pairs:
        assert np.linalg.norm(problem.starts[i] - problem.starts[j]) >= 40.0 - 0.2
        assert np.linalg.norm(problem.goals[i] - problem.goals[j]) >= 60.0 - 0.2
    kind, numbers = scenario.wind.split(":")
    assert kind == "constant"
    assert np.hypot(*map(float, numbers.split(","))) <= settings.max_wind + 0.01


def test_same_seed_same_text_other_seed_other_layout():
    a = generate_scenario(n_robots=4, seed=3)
    assert a == generate_scenario(n_robots=4, seed=3)
    assert a != generate_scenario(n_robots=4, seed=4)


def _cli(argv):
    """The command as the console script runs it (errors mapped to one line and exit 2)."""
    from harness.cli import main

    return main(argv)


def test_the_command_writes_a_file(tmp_path, capsys):
    out = tmp_path / "s.xml"
    assert _cli(["generate", "--robots", "3", "--seed", "2", "--out", str(out)]) == 0
    assert out.read_text() == generate_scenario(n_robots=3, seed=2)
    assert capsys.readouterr().out.strip() == f"wrote {out}"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--robots", "30", "--box", "100"], "could not place 30 robots in a 100 m box"),
        (["--robots", "2", "--min-trip", "200", "--max-trip", "100"], "min_trip 200 m is above"),
        (["--robots", "2", "--min-trip", "500", "--max-trip", "600"], "does not fit in a 300 m"),
        (["--robots", "2", "--max-wind", "-1"], "max_wind must be a finite number >= 0"),
    ],
)
def test_settings_without_a_layout_are_one_clear_line(argv, message, capsys):
    assert _cli(["generate", *argv]) == 2
    captured = capsys.readouterr()
    assert message in captured.err and captured.err.count("\n") == 1
    assert "Traceback" not in captured.err + captured.out


def test_bad_counts_are_refused():
    with pytest.raises(GenerateError, match="n_robots must be a whole number >= 1"):
        generate_scenario(n_robots=0, seed=0)


def test_mtepp_validate_accepts_a_generated_file(tmp_path, capsys):
    from harness.cli import main

    path = tmp_path / "generated.xml"
    path.write_text(generate_scenario(n_robots=6, seed=11))
    assert main(["validate", str(path)]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == f"{path}: ok" and "Traceback" not in captured.err


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--margin", "nan"], "argument --margin: expected a finite number"),
        (["--max-wind", "500"], "max_wind 500 m/s is above 200 m/s"),
        (["--out", "."], "--out .: is a folder; give a file name (e.g. scenario.xml)"),
        (["--out", "scenario.txt"], "unknown extension '.txt'; use one of .xml"),
    ],
)
def test_bad_settings_and_outputs_are_one_line_and_nothing_is_written(argv, says, tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "harness.cli", "generate", "--robots", "2", *argv],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])},
    )
    assert done.returncode == 2 and says in done.stderr
    assert "Traceback" not in done.stderr and done.stdout == ""


# --- large teams: the circle swap and the shipped 64-robot files ------------------------------

MODELS = Path(__file__).resolve().parents[1] / "models"


def test_the_circle_swap_at_64_robots_is_the_shipped_file_and_valid(tmp_path):
    from harness.scenario.generate import circle_swap_scenario

    text = circle_swap_scenario(n_robots=64, radius=150, safety_distance=5)
    assert text == (MODELS / "circle_64_swap.xml").read_text()
    path = tmp_path / "c.xml"
    path.write_text(text)
    assert check_scenario(str(path)) == []
    problem = load_scenario(str(path)).problem
    assert problem.n_robots == 64 and problem.safety_distance == 5
    np.testing.assert_allclose(problem.goals, -problem.starts)
    np.testing.assert_allclose(np.linalg.norm(problem.starts, axis=1), 150, atol=1e-3)
    gaps = np.linalg.norm(problem.starts - np.roll(problem.starts, 1, axis=0), axis=1)
    np.testing.assert_allclose(gaps, 2 * 150 * np.sin(np.pi / 64), atol=2e-3)


@pytest.mark.parametrize("n_robots", [2, 3, 128])
def test_circle_swaps_of_other_sizes_pass_the_checker(tmp_path, n_robots):
    from harness.scenario.generate import circle_swap_scenario

    path = tmp_path / "c.xml"
    path.write_text(circle_swap_scenario(n_robots=n_robots, radius=210, safety_distance=2.5))
    assert check_scenario(str(path)) == []
    assert load_scenario(str(path)).problem.n_robots == n_robots


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_robots": 64, "radius": 100}, "64 robots on a 100 m circle are 9.8 m apart, below"),
        ({"n_robots": 1, "radius": 100}, "n_robots must be a whole number >= 2; got 1"),
        ({"n_robots": 4, "radius": float("nan")}, "radius must be a positive number"),
        ({"n_robots": 4, "radius": 100, "wind": (150.0, 150.0)}, "must be finite and at most"),
    ],
)
def test_circle_swaps_that_cannot_be_written_are_refused(kwargs, message):
    from harness.scenario.generate import circle_swap_scenario

    with pytest.raises(GenerateError, match=message.replace("(", r"\(")):
        circle_swap_scenario(safety_distance=5, **kwargs)


def test_the_random_64_robot_file_is_what_its_command_writes(tmp_path, capsys):
    out = tmp_path / "r.xml"
    argv = ["--robots", "64", "--seed", "0", "--box", "300", "--safety-distance", "5"]
    argv += ["--margin", "5", "--max-trip", "250", "--max-wind", "2", "--out", str(out)]
    assert _cli(["generate", *argv]) == 0
    assert out.read_text() == (MODELS / "random_64.xml").read_text()
    assert check_scenario(str(out)) == []
    problem = load_scenario(str(out)).problem
    assert problem.n_robots == 64
    assert "Traceback" not in capsys.readouterr().err
