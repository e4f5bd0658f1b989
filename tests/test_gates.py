"""``mtepp check``: gates on a suite summary, exit codes, baseline regressions."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from harness import gates


def check(*argv: str) -> int:
    parser = argparse.ArgumentParser(prog="mtepp")
    gates.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["check", *argv])
    return args.handler(args)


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


def write(path: Path, records: list[dict], runs: int | None = None) -> Path:
    summary = gates.summarise(records, runs=len(records) if runs is None else runs)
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
            "0.99",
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
        (["--min-success-rate", "0.995"], "success rate"),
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
