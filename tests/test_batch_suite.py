"""Suites in lockstep batches: the same records for every --batch, resume, bad values."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from harness.suite import SuiteConfig, SuiteError, run_suite, strip_timings
from harness.suite.run_suite import suite_tasks
from harness.suite.runs import execute_batch, execute_run

PAPER = "models/paper_three_robots.xml"
WIND = "random-constant:max_speed=2"


def config(**overrides: object) -> SuiteConfig:
    settings = {
        "scenario": PAPER,
        "runs": 5,
        "disturbance": WIND,
        "duration": 10.0,
        "controller": "irl",
    }
    return SuiteConfig(**{**settings, **overrides})


def lines(folder: Path) -> list[dict]:
    return [strip_timings(json.loads(line)) for line in (folder / "results.jsonl").open()]


@pytest.mark.parametrize("controller", ["irl", "pd"])
def test_a_suite_gives_the_same_records_for_every_batch_size(
    tmp_path: Path, controller: str
) -> None:
    run_suite(config(controller=controller), out=tmp_path / "one", workers=1, batch=1)
    run_suite(config(controller=controller), out=tmp_path / "three", workers=1, batch=3)
    run_suite(config(controller=controller), out=tmp_path / "all", workers=1, batch=64)
    expected = lines(tmp_path / "one")
    assert [r["run"] for r in expected] == list(range(5))
    assert lines(tmp_path / "three") == expected
    assert lines(tmp_path / "all") == expected


def test_a_batched_suite_resumes_only_the_missing_runs(tmp_path: Path) -> None:
    run_suite(config(runs=2), out=tmp_path / "suite", workers=1, batch=4)
    seen: list[int] = []
    summary = run_suite(
        config(runs=5),
        out=tmp_path / "suite",
        workers=1,
        batch=4,
        on_record=lambda record: seen.append(int(record["run"])),
    )
    assert sorted(seen) == [2, 3, 4]
    assert summary["complete"] and summary["finished"] == 5
    run_suite(config(runs=5), out=tmp_path / "alone", workers=1, batch=1)
    assert lines(tmp_path / "suite") == lines(tmp_path / "alone")


def test_execute_batch_gives_each_task_its_own_record(tmp_path: Path) -> None:
    tasks = suite_tasks(config(runs=3, duration=5.0), range(3))
    together = execute_batch(tasks)
    alone = [execute_run(task) for task in tasks]
    assert [json.dumps(strip_timings(r)) for r in together] == [
        json.dumps(strip_timings(r)) for r in alone
    ]  # (as text: NaN fields equal)
    assert all(r["cpu_time_s"] > 0 for r in together)


def test_a_run_that_raises_in_a_batch_is_an_error_line_and_the_others_finish(
    tmp_path: Path, monkeypatch
) -> None:
    from harness.controllers import CONTROLLERS
    from mtepp.pd import PDController

    class Exploding(PDController):
        def act(self, observation):
            if observation.time > 1.0 and abs(observation.positions[0, 0]) < 1e9:
                if getattr(self, "explode", False):
                    raise RuntimeError("boom")
            return super().act(observation)

    made: list[Exploding] = []

    def factory(options):
        controller = Exploding()
        # made[0] is run_suite's check of the name, then runs 0, 1, 2: run 1 raises
        controller.explode = len(made) == 2
        made.append(controller)
        return controller

    monkeypatch.setitem(CONTROLLERS, "exploding", factory)
    summary = run_suite(config(controller="exploding", runs=3), out=tmp_path, workers=1, batch=3)
    records = lines(tmp_path)
    assert [r["status"] for r in records] == ["ok", "error", "ok"]
    assert records[1]["error"] == "RuntimeError: boom"
    assert summary["errors"] == 1


@pytest.mark.parametrize("value", [0, -2, 2.5, "4", True])
def test_bad_batch_values_are_refused_before_anything_is_written(
    tmp_path: Path, value: object
) -> None:
    with pytest.raises(SuiteError, match="--batch must be a whole number >= 1"):
        run_suite(config(runs=1), out=tmp_path / "suite", batch=value)  # type: ignore[arg-type]
    assert not (tmp_path / "suite").exists()


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("0", "argument --batch: expected a whole number >= 1, got 0"),
        ("-3", "argument --batch: expected a whole number >= 1, got -3"),
        ("2.5", "argument --batch: expected a whole number, got '2.5'"),
        ("many", "argument --batch: expected a whole number, got 'many'"),
    ],
)
def test_the_cli_refuses_bad_batch_values_with_exit_2(
    tmp_path: Path, value: str, message: str
) -> None:
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "montecarlo",
            PAPER,
            "--runs",
            "2",
            "--disturbance",
            WIND,
            "--batch",
            value,
            "--out",
            str(tmp_path / "suite"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if "error:" in line]
    assert errors == [f"mtepp montecarlo: error: {message}"]
    assert "Traceback" not in done.stdout + done.stderr
    assert not (tmp_path / "suite").exists()


def test_the_cli_runs_a_batched_suite(tmp_path: Path) -> None:
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "montecarlo",
            PAPER,
            "--runs",
            "3",
            "--disturbance",
            WIND,
            "--controller",
            "pd",
            "--duration",
            "5",
            "--workers",
            "1",
            "--batch",
            "2",
            "--quiet",
            "--out",
            str(tmp_path / "suite"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "runs 3/3 finished: 3 completed" in done.stdout
    assert "Traceback" not in done.stdout + done.stderr


def test_an_episodic_suite_gives_the_same_records_batched(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    settings = {"runs": 3, "duration": 8.0, "episodes": 1}
    run_suite(config(**settings), out=tmp_path / "one", workers=1, batch=1, policy_cache=cache)
    run_suite(config(**settings), out=tmp_path / "three", workers=1, batch=3, policy_cache=cache)
    expected = lines(tmp_path / "one")
    assert all(r["status"] == "ok" for r in expected)
    assert json.dumps(lines(tmp_path / "three")) == json.dumps(expected)
