"""``mtepp check``: gates on a suite summary, exit codes, baseline regressions."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from harness.suite import gates


def check(*argv: str) -> int:
    """``mtepp check`` as the console script runs it (errors reported as one line)."""
    from harness.cli import main

    return main(["check", *argv])


def record(run: int, margin: float, *, violations: int = 0, success: bool = True) -> dict:
    return {
        "run": run,
        "status": "ok",
        "seed": run,
        "success": success,
        "all_arrived": True,
        "violations": violations,
        "worst_margin": margin,
        "J_team": 70.0,
        "J_per_robot": 150.0,
        "arrival_times": [40.0],
        "robots": ["a"],
        "learner": {"mode": "none"},
        "wall_time_s": 1.0,
    }


SUITE = {
    "format": 1,
    "scenario": "models/paper_three_robots.xml",
    "scenario_sha256": "ab" * 32,
    "scenario_files": {},
    "disturbance": "random-constant:max_speed=2.0,min_speed=0.0",
    "coupling": "current",
    "controller": "pd",
    "seed": 0,
    "duration": 80.0,
    "episodes": None,
    "safety_filter": False,
    "learn_disturbance": None,
    "runs": 300,
    "learning": None,
}


def write(
    path: Path, records: list[dict], runs: int | None = None, suite: dict | None = None
) -> Path:
    summary = gates.summarise(
        records, runs=len(records) if runs is None else runs, suite=suite or SUITE
    )
    path.write_text(json.dumps(summary))
    return path


@pytest.fixture
def clean(tmp_path: Path) -> Path:
    """300 collision-free runs, worst margin 2 m, 297 successes."""
    return write(tmp_path / "clean.json", [record(k, 2.0 + k, success=k >= 3) for k in range(300)])


def test_every_gate_holds(clean: Path, capsys) -> None:
    assert (
        check(
            str(clean),
            "--min-margin",
            "1.5",
            "--max-collision-rate",
            "0.01",
            "--min-success-rate",
            "0.97",
        )
        == 0
    )
    out = capsys.readouterr().out
    assert out.splitlines()[0].split() == ["gate", "threshold", "measured", "verdict"]
    assert "collision rate, 95% upper bound" in out and "0.99% (0/300 runs)" in out
    assert "0 collisions in 300 runs: rate below 1.0% with 95% confidence" in out
    assert "FAIL" not in out and "all gates hold" in out
    assert check(str(clean.parent / "clean.json")) == 0


@pytest.mark.parametrize(
    ("arguments", "gate"),
    [
        (["--min-margin", "2.5"], "worst margin (m)"),
        (["--max-collision-rate", "0.005"], "collision rate"),
        (["--min-success-rate", "0.98"], "success rate, 95% lower bound"),
    ],
)
def test_a_failing_gate_exits_1_and_says_which(clean: Path, capsys, arguments, gate) -> None:
    assert check(str(clean), *arguments) == 1
    out = capsys.readouterr().out
    failing = [line for line in out.splitlines() if line.endswith("FAIL")]
    assert len(failing) == 1 and failing[0].startswith(gate)


def test_the_collision_gate_uses_the_bound_not_the_observed_rate(tmp_path: Path, capsys) -> None:
    small = write(tmp_path / "small.json", [record(k, 3.0) for k in range(50)])
    assert check(str(small), "--max-collision-rate", "0.01") == 1
    out = capsys.readouterr().out
    assert "5.82% (0/50 runs)" in out and "at least 299 collision-free runs" in out
    some = write(
        tmp_path / "some.json",
        [record(k, -1.0 if k < 2 else 3.0, violations=int(k < 2)) for k in range(400)],
    )
    assert check(str(some), "--max-collision-rate", "0.02") == 0  # bound 1.57 %
    assert check(str(some), "--max-collision-rate", "0.015") == 1


def test_errors_and_incomplete_suites_fail_by_default(tmp_path: Path, capsys) -> None:
    records = [record(0, 3.0), {"run": 1, "status": "error", "error": "x", "seed": 1}]
    with_error = write(tmp_path / "error.json", records)
    assert check(str(with_error)) == 1
    assert check(str(with_error), "--max-errors", "1") == 0
    partial = write(tmp_path / "partial.json", [record(0, 3.0)], runs=5)
    assert check(str(partial)) == 1
    assert "5 runs" in capsys.readouterr().out
    assert check(str(partial), "--allow-incomplete") == 0
    nothing = write(tmp_path / "nothing.json", [], runs=5)
    assert check(str(nothing), "--allow-incomplete", "--min-margin", "0") == 1  # no data fails


def test_baseline_regressions_beyond_the_tolerance(tmp_path: Path, clean: Path, capsys) -> None:
    # clean: worst margin 2.0, success 99 %
    slightly = write(
        tmp_path / "slightly.json", [record(k, 1.95 + k, success=k >= 6) for k in range(300)]
    )
    assert check(str(slightly), "--baseline", str(clean), "--tolerance", "0.05") == 0
    worse_margin = write(tmp_path / "margin.json", [record(k, 1.5 + k) for k in range(300)])
    assert check(str(worse_margin), "--baseline", str(clean)) == 1
    out = capsys.readouterr().out
    assert [line.split("  ")[0] for line in out.splitlines() if line.endswith("FAIL")] == [
        "worst margin vs baseline (m)"
    ]
    assert check(str(worse_margin), "--baseline", str(clean), "--margin-tolerance", "0.6") == 0
    worse_success = write(
        tmp_path / "success.json", [record(k, 2.0 + k, success=k >= 30) for k in range(300)]
    )
    assert check(str(worse_success), "--baseline", str(clean), "--tolerance", "0.05") == 1
    assert "success rate vs baseline" in capsys.readouterr().out
    assert check(str(worse_success), "--baseline", str(clean), "--tolerance", "0.1") == 0


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file"),
        ("{not json", "not JSON"),
        ('{"runs": 3}', "not a mtepp montecarlo summary (missing finished"),
        ("[1, 2]", "not a mtepp montecarlo summary"),
    ],
)
def test_missing_or_malformed_files_exit_2(
    tmp_path: Path, clean: Path, capsys, content, message
) -> None:
    path = tmp_path / "bad.json"
    if content is not None:
        path.write_text(content)
    assert check(str(path)) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and message in error
    assert check(str(clean), "--baseline", str(path)) == 2
    assert "--baseline" in capsys.readouterr().err


def test_bad_thresholds_are_usage_errors(clean: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        check(str(clean), "--max-collision-rate", "5")
    assert exit_info.value.code == 2
    assert "expected a fraction in [0, 1]" in capsys.readouterr().err


# --- the success-rate bound -----------------------------------------------------------------
def test_the_success_gate_uses_the_lower_bound_not_the_observed_rate(
    tmp_path: Path, capsys
) -> None:
    perfect = write(tmp_path / "perfect.json", [record(k, 3.0) for k in range(20)])
    stored = json.loads(perfect.read_text())
    assert stored["success_rate"] == 1.0
    assert stored["success_rate_lower95"] == pytest.approx(0.05 ** (1 / 20))  # 86.09 %
    assert stored["success_bound"]["statement"].startswith(
        "20 successes in 20 runs: rate above 86.1% with 95% confidence"
    )
    assert check(str(perfect), "--min-success-rate", "0.9") == 1
    out = capsys.readouterr().out
    failing = [line for line in out.splitlines() if line.endswith("FAIL")]
    assert len(failing) == 1 and failing[0].startswith("success rate, 95% lower bound")
    assert "86.09% (20/20 runs)" in failing[0]
    assert "20 successes in 20 runs: rate above 86.1%" in out
    assert check(str(perfect), "--min-success-rate", "0.86") == 0
    assert gates.success_lower_bound(0, 0) == 0.0
    assert gates.success_lower_bound(5, 10) == pytest.approx(
        1 - gates.collision_upper_bound(5, 10), rel=1e-9
    )


# --- summaries that cannot be trusted ---------------------------------------------------------
def _edited(tmp_path: Path, name: str = "edited.json", **changes: object) -> Path:
    path = write(tmp_path / name, [record(k, 3.0) for k in range(10)])
    summary = json.loads(path.read_text())
    summary.update(changes)
    path.write_text(json.dumps(summary))
    return path


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"errors": "lots"}, "errors must be a whole number >= 0, got 'lots'"),
        ({"completed": 10.0}, "completed must be a whole number >= 0, got 10.0"),
        ({"collisions": True}, "collisions must be a whole number >= 0, got True"),
        ({"errors": -1, "completed": 11}, "errors must be a whole number >= 0, got -1"),
        ({"worst_margin": "far"}, "worst_margin must be a finite number or null, got 'far'"),
        ({"collisions": 11}, "inconsistent counts (collisions 11 > completed 10"),
        ({"finished": 12}, "finished 12 > runs 10"),
        ({"runs": 0, "finished": 0}, "runs is 0"),
        ({"success_rate": 0.5}, "success_rate 0.5 is not successes / finished = 10/10"),
        (
            {"collision_rate_upper95": 0.001},
            "collision_rate_upper95 0.001 is not the bound its counts give (0 collisions in 10",
        ),
        ({"success_rate_lower95": 0.99}, "success_rate_lower95 0.99 is not the bound"),
        ({"suite": "mine"}, "suite must be an object or null"),
    ],
)
def test_a_damaged_or_edited_summary_exits_2_and_names_the_field(
    tmp_path: Path, clean: Path, capsys, changes: dict, message: str
) -> None:
    path = _edited(tmp_path, **changes)
    assert check(str(path), "--max-collision-rate", "0.5") == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1, error
    assert error.startswith(f"mtepp: error: summary {path}: ") and message in error
    assert check(str(clean), "--baseline", str(path)) == 2
    assert f"--baseline {path}: " in capsys.readouterr().err


def test_the_gates_recompute_the_bound_from_the_counts(tmp_path: Path) -> None:
    summary = json.loads(_edited(tmp_path).read_text())
    summary["collision_rate_upper95"] = 0.0  # evaluate_gates never reads it: refused
    with pytest.raises(gates.SummaryError, match="not the bound its counts give"):
        gates.evaluate_gates(summary, max_collision_rate=0.5)


def test_a_suite_without_a_completed_run_fails_whatever_the_thresholds(
    tmp_path: Path, capsys
) -> None:
    errors = [{"run": k, "status": "error", "error": "x", "seed": k} for k in range(3)]
    path = write(tmp_path / "errors.json", errors)
    assert check(str(path), "--max-errors", "3") == 1
    out = capsys.readouterr().out
    failing = [line.split()[:2] for line in out.splitlines() if line.endswith("FAIL")]
    assert failing == [["completed", "runs"]]
    assert "no completed runs: nothing is known about the collision rate" in out
    nothing = write(tmp_path / "nothing.json", [], runs=5)
    assert check(str(nothing), "--allow-incomplete") == 1


# --- baselines of another suite -----------------------------------------------------------
@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"controller": "irl"}, "controller 'pd' vs 'irl'"),
        ({"disturbance": "constant:2.0,2.0"}, "disturbance 'random-constant:max_speed=2.0"),
        ({"duration": 40.0}, "duration 80.0 vs 40.0"),
        (
            {"scenario": "models/other.xml", "scenario_sha256": "cd" * 32},
            "scenario 'models/paper_three_robots.xml' (sha256 abababababab) vs "
            "'models/other.xml' (sha256 cdcdcdcdcdcd)",
        ),
        ({"scenario_files": {"parts/goals.xml": "ef" * 32}}, "included files differ"),
    ],
)
def test_a_baseline_of_another_suite_is_refused_unless_allowed(
    tmp_path: Path, clean: Path, capsys, change: dict, message: str
) -> None:
    other = write(
        tmp_path / "other.json",
        [record(k, 2.0 + k, success=k >= 3) for k in range(300)],
        suite={**SUITE, **change},
    )
    assert check(str(other), "--baseline", str(clean)) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1, error
    assert f"--baseline {clean} is another suite than {other}" in error
    assert message in error and "--allow-different-baseline" in error
    assert check(str(other), "--baseline", str(clean), "--allow-different-baseline") == 0
    assert "worst margin vs baseline" in capsys.readouterr().out


def test_a_baseline_may_differ_in_seed_and_runs(tmp_path: Path, clean: Path) -> None:
    other = write(
        tmp_path / "other.json",
        [record(k, 2.0 + k) for k in range(100)],
        suite={**SUITE, "seed": 7, "runs": 100},
    )
    assert check(str(other), "--baseline", str(clean)) == 0


def test_a_baseline_without_completed_runs_or_suite_block_is_refused(
    tmp_path: Path, clean: Path, capsys
) -> None:
    errors = [{"run": k, "status": "error", "error": "x", "seed": k} for k in range(3)]
    empty = write(tmp_path / "empty.json", errors)
    assert check(str(clean), "--baseline", str(empty)) == 2
    error = capsys.readouterr().err
    assert "0 completed runs, so nothing to compare against" in error
    anonymous = tmp_path / "anonymous.json"
    anonymous.write_text(json.dumps(gates.summarise([record(0, 3.0)], runs=1)))
    assert check(str(clean), "--baseline", str(anonymous)) == 2
    assert "does not say which suite it is" in capsys.readouterr().err


def test_the_command_line_never_prints_a_traceback(tmp_path: Path) -> None:
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    bad = _edited(tmp_path, errors="lots")
    other = write(tmp_path / "other.json", [record(0, 3.0)], suite={**SUITE, "controller": "x"})
    for argv, message in (
        ([str(bad)], "errors must be a whole number >= 0, got 'lots'"),
        ([str(other), "--baseline", str(_edited(tmp_path, "ok.json"))], "controller 'pd' vs 'x'"),
    ):
        done = subprocess.run(
            [sys.executable, "-m", "harness.cli", "check", *argv],
            cwd=root,
            capture_output=True,
            text=True,
            env={**__import__("os").environ, "PYTHONPATH": str(root)},
        )
        assert done.returncode == 2, done.stderr
        assert message in done.stderr
        assert "Traceback" not in done.stdout + done.stderr


def test_junit_and_markdown_reports_mark_exactly_the_failed_gates(clean: Path, tmp_path) -> None:
    import xml.etree.ElementTree as ElementTree

    junit, markdown = tmp_path / "gates.xml", tmp_path / "step_summary.md"
    markdown.write_text("earlier step\n")
    status = check(
        str(clean),
        "--min-margin",
        "2.5",
        "--max-collision-rate",
        "0.01",
        "--junit",
        str(junit),
        "--summary-markdown",
        str(markdown),
    )
    assert status == 1
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    failed = [c.get("name") for c in suite.findall("testcase") if c.find("failure") is not None]
    assert failed == ["worst margin (m)"]
    assert int(suite.get("tests")) == len(suite.findall("testcase")) >= 3
    text = markdown.read_text()
    assert text.startswith("earlier step\n### ")  # appended, as $GITHUB_STEP_SUMMARY expects
    assert "| worst margin (m) | >= 2.5 | 2.000 | **FAIL** |" in text


def test_a_report_path_that_cannot_be_written_is_refused_before_checking(
    clean: Path, tmp_path, capsys
) -> None:
    from harness.cli import main

    assert main(["check", str(clean), "--junit", str(tmp_path)]) == 2  # a folder
    err = capsys.readouterr().err
    assert "--junit" in err and "Traceback" not in err
    assert main(["check", str(clean), "--summary-markdown", str(clean)]) == 2  # the summary
    assert "overwrite" in capsys.readouterr().err
    assert main(["check", str(clean), "--junit", str(tmp_path / "gates.txt")]) == 2
    assert "use one of .xml" in capsys.readouterr().err


def _obstacle_record(run: int, clearance: float) -> dict:
    """A run on a scenario with obstacles (r_s 30): clearance below r_s is a violation."""
    return {
        **record(run, 5.0, success=clearance >= 30.0),
        "safety_distance": 30.0,
        "obstacles": 2,
        "min_obstacle_clearance": clearance,
        "worst_obstacle": ["a", "wall"],
        "obstacle_violations": int(clearance < 30.0),
    }


def test_obstacle_violations_are_collisions_and_the_margin_gate_sees_obstacles(
    tmp_path: Path, capsys
) -> None:
    records = [_obstacle_record(k, 40.0 + k) for k in range(59)] + [_obstacle_record(59, 12.0)]
    summary = gates.summarise(records, runs=60, suite=SUITE)
    assert summary["collisions"] == 1 and summary["obstacle_collisions"] == 1
    assert summary["worst_obstacle_margin"] == -18.0 and summary["worst_obstacle_run"]["run"] == 59
    assert "worst obstacle margin -18.00 m" in gates.format_summary(summary)
    path = write(tmp_path / "summary.json", records)
    capsys.readouterr()
    assert check(str(path), "--min-margin", "0") == 1
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    line = next(row for row in out.splitlines() if row.startswith("worst obstacle margin (m)"))
    assert "-18.000" in line and line.rstrip().endswith("FAIL")
    row = next(row for row in out.splitlines() if row.startswith("worst margin (m)"))
    assert row.rstrip().endswith("pass")  # the pairs kept their margin


def test_a_scenario_without_obstacles_has_no_obstacle_gate(clean: Path, capsys) -> None:
    summary = json.loads(clean.read_text())
    assert summary["obstacle_collisions"] == 0 and summary["worst_obstacle_margin"] is None
    assert check(str(clean), "--min-margin", "0") == 0
    out, _ = capsys.readouterr()
    assert "obstacle" not in out


def test_an_edited_obstacle_count_is_refused(tmp_path: Path, capsys) -> None:
    summary = gates.summarise([_obstacle_record(0, 12.0)], runs=1, suite=SUITE)
    summary["obstacle_collisions"] = 3
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(summary))
    capsys.readouterr()
    assert check(str(path)) == 2
    _, err = capsys.readouterr()
    assert "obstacle_collisions 3 > collisions 1" in err and "Traceback" not in err


def test_the_goal_drift_gate_names_the_run_that_was_pushed_away(tmp_path: Path, capsys) -> None:
    records = [
        {**record(k, 5.0), "worst_goal_drift": 0.3 + 0.01 * k, "all_settled": True}
        for k in range(20)
    ]
    records[7]["worst_goal_drift"] = 175.0  # a parked robot blown away by a gust
    records[7]["all_settled"] = False
    summary = gates.summarise(records, runs=20, suite=SUITE)
    assert summary["worst_goal_drift"] == 175.0 and summary["worst_goal_drift_run"]["run"] == 7
    assert summary["all_settled_rate"] == 0.95
    path = write(tmp_path / "summary.json", records)
    capsys.readouterr()
    assert check(str(path), "--max-goal-drift", "2") == 1
    out, err = capsys.readouterr()
    line = next(row for row in out.splitlines() if row.startswith("worst goal drift"))
    assert "175.000" in line and line.rstrip().endswith("FAIL") and "Traceback" not in out + err
    records[7]["worst_goal_drift"] = 1.5
    assert check(str(write(tmp_path / "ok.json", records)), "--max-goal-drift", "2") == 0


def test_an_edited_goal_drift_is_refused(clean: Path, capsys) -> None:
    summary = json.loads(clean.read_text())
    summary["worst_goal_drift"] = "far"
    clean.write_text(json.dumps(summary))
    capsys.readouterr()
    assert check(str(clean), "--max-goal-drift", "2") == 2
    _, err = capsys.readouterr()
    assert "worst_goal_drift must be a finite number or null" in err and "Traceback" not in err
