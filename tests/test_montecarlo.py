"""Monte Carlo suites: determinism, resume, error lines, statistics, bad input, executors."""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import beta

import harness.cli.montecarlo as montecarlo_command
import harness.suite as montecarlo
from harness.controllers import CONTROLLERS
from harness.suite import SuiteConfig, SuiteError, gates, read_results, run_suite, strip_timings
from harness.suite import executors as montecarlo_executors
from harness.suite import results as montecarlo_results
from harness.suite import runs as montecarlo_runs
from harness.suite import source as montecarlo_source
from mtepp.interface import ControllerReport
from mtepp.pd import PDController

PAPER = "models/paper_three_robots.xml"
WIND = "random-constant:max_speed=2"


def config(**overrides: object) -> SuiteConfig:
    settings = {
        "scenario": PAPER,
        "runs": 3,
        "disturbance": WIND,
        "duration": 10.0,
        "controller": "pd",
    }
    return SuiteConfig(**{**settings, **overrides})


def cli(*argv: str) -> int:
    """The command line as the console script runs it (errors reported as one line)."""
    from harness.cli import main

    return main(list(argv))


def lines_without_timings(folder: Path) -> list[dict]:
    return [strip_timings(json.loads(line)) for line in (folder / "results.jsonl").open()]


# --- seeds and determinism ----------------------------------------------------------------
def test_run_seeds_are_distinct_stable_and_usable_by_mtepp_run() -> None:
    seeds = [montecarlo.run_seed(0, k) for k in range(100)]
    assert len(set(seeds)) == 100
    assert all(0 <= s < 2**63 for s in seeds)
    assert montecarlo.run_seed(0, 5) == montecarlo.run_seed(0, 5) != montecarlo.run_seed(1, 5)


def test_same_seed_gives_the_same_files_apart_from_timings(tmp_path: Path) -> None:
    first = run_suite(config(), out=tmp_path / "a", workers=1)
    second = run_suite(config(), out=tmp_path / "b", workers=1)
    assert lines_without_timings(tmp_path / "a") == lines_without_timings(tmp_path / "b")
    assert strip_timings(first) == strip_timings(second)
    text = (tmp_path / "a" / "results.jsonl").read_text()
    assert "wall_time_s" in text  # the only field that differs
    records = read_results(tmp_path / "a" / "results.jsonl")
    assert [r["run"] for r in records] == [0, 1, 2]
    assert [r["seed"] for r in records] == [montecarlo.run_seed(0, k) for k in range(3)]
    assert len({r["disturbance"]["direction"] for r in records}) == 3
    for record in records:  # the mtepp run fields, plus run, seed and the drawn wind
        assert {"J_team", "min_separation", "worst_margin", "success", "learner"} <= set(record)
        assert record["disturbance"]["kind"] == "random-constant"
        assert "--seed " + str(record["seed"]) in record["reproduce"]
    other = run_suite(config(seed=1), out=tmp_path / "c", workers=1)
    assert strip_timings(other)["worst_margin"] != strip_timings(first)["worst_margin"]


def test_a_process_pool_writes_the_same_suite_as_one_process(tmp_path: Path) -> None:
    run_suite(config(runs=4), out=tmp_path / "one", workers=1)
    run_suite(config(runs=4), out=tmp_path / "pool", workers=2)
    assert lines_without_timings(tmp_path / "one") == lines_without_timings(tmp_path / "pool")


def test_the_drawn_disturbance_of_an_error_line_is_the_one_the_run_would_draw() -> None:
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario

    seed = montecarlo.run_seed(3, 7)
    result = run_episode(
        load_scenario(PAPER),
        PDController(),
        disturbance=WIND,
        rng=seed,
        settings=RunSettings(duration=1.0),
    )
    drawn = montecarlo_runs.drawn_disturbance(WIND, seed, "current")
    assert drawn == result.to_dict()["disturbance"]


# --- resume -------------------------------------------------------------------------------
def test_resume_after_a_kill_keeps_finished_runs_and_repairs_the_torn_line(
    tmp_path: Path,
) -> None:
    out = tmp_path / "suite"
    run_suite(config(runs=4), out=out, workers=1)
    complete = (out / "results.jsonl").read_bytes()
    lines = complete.splitlines(keepends=True)
    (out / "results.jsonl").write_bytes(lines[0] + lines[1] + lines[2][: len(lines[2]) // 2])
    assert [r["run"] for r in read_results(out / "results.jsonl")] == [0, 1]

    summary = run_suite(config(runs=4), out=out, workers=1)
    records = read_results(out / "results.jsonl")
    assert sorted(r["run"] for r in records) == [0, 1, 2, 3]
    assert summary["finished"] == 4 and summary["complete"]
    assert lines_without_timings(out) == [
        strip_timings(json.loads(line)) for line in complete.splitlines()
    ]
    # a third run finds nothing to do and duplicates nothing
    run_suite(config(runs=4), out=out, workers=1)
    assert len((out / "results.jsonl").read_text().splitlines()) == 4


def test_a_larger_runs_extends_the_suite(tmp_path: Path) -> None:
    run_suite(config(runs=2), out=tmp_path, workers=1)
    summary = run_suite(config(runs=3), out=tmp_path, workers=1)
    assert [r["run"] for r in read_results(tmp_path / "results.jsonl")] == [0, 1, 2]
    assert summary["runs"] == 3 and summary["finished"] == 3


def test_resuming_a_different_suite_is_refused(tmp_path: Path, capsys) -> None:
    run_suite(config(runs=1), out=tmp_path, workers=1)
    before = (tmp_path / "results.jsonl").read_bytes()
    for change in (
        {"seed": 4},
        {"disturbance": "constant:1,1"},
        {"duration": 5.0},
        {"scenario": "models/single_robot.xml"},
        {"coupling": "force"},
    ):
        with pytest.raises(SuiteError, match="holds a different suite"):
            run_suite(config(runs=1, **change), out=tmp_path, workers=1)
    assert (tmp_path / "results.jsonl").read_bytes() == before
    # spelled differently, the same spec is the same suite
    run_suite(config(runs=1, disturbance="random-constant:2"), out=tmp_path, workers=1)
    assert (
        cli(
            "montecarlo",
            PAPER,
            "--runs",
            "1",
            "--disturbance",
            WIND,
            "--seed",
            "9",
            "--duration",
            "10",
            "--out",
            str(tmp_path),
            "--quiet",
        )
        == 2
    )
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "seed 0 -> 9" in error


def test_a_damaged_line_in_the_middle_is_refused_not_dropped(tmp_path: Path) -> None:
    run_suite(config(runs=2), out=tmp_path, workers=1)
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    (tmp_path / "results.jsonl").write_text("\n".join([lines[0][:20], lines[1]]) + "\n")
    with pytest.raises(SuiteError, match="line 1 is not a run record"):
        run_suite(config(runs=2), out=tmp_path, workers=1)


def test_interrupt_keeps_what_finished_and_the_summary(tmp_path: Path) -> None:
    seen = []

    def interrupt_after_two(record: dict) -> None:
        seen.append(record["run"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_suite(config(runs=4), out=tmp_path, workers=1, on_record=interrupt_after_two)
    assert [r["run"] for r in read_results(tmp_path / "results.jsonl")] == [0, 1]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["finished"] == 2 and summary["pending"] == 2 and not summary["complete"]
    assert run_suite(config(runs=4), out=tmp_path, workers=1)["finished"] == 4


# --- errors -------------------------------------------------------------------------------
class _Exploding(PDController):
    name = "exploding"

    def act(self, observation):
        if observation.time >= 1.0:
            raise ZeroDivisionError("the controller divided by zero")
        return super().act(observation)


def test_a_raising_run_is_an_error_line_and_the_suite_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(CONTROLLERS, "exploding", lambda options: _Exploding())
    summary = run_suite(config(controller="exploding"), out=tmp_path, workers=1)
    records = read_results(tmp_path / "results.jsonl")
    assert [r["status"] for r in records] == ["error"] * 3
    assert records[0]["error"] == "ZeroDivisionError: the controller divided by zero"
    assert records[0]["disturbance"] == montecarlo_runs.drawn_disturbance(
        WIND, records[0]["seed"], "current"
    )
    assert summary["errors"] == 3 and summary["completed"] == 0
    assert summary["success_rate"] == 0.0 and summary["collision_rate_upper95"] == 1.0
    assert summary["error_runs"][0]["error"].startswith("ZeroDivisionError")
    # error lines count as finished; --retry-errors runs them again (and replaces them)
    assert run_suite(config(controller="exploding"), out=tmp_path, workers=1)["errors"] == 3
    run_suite(config(controller="exploding"), out=tmp_path, workers=1, retry_errors=True)
    assert len(read_results(tmp_path / "results.jsonl")) == 3


# --- statistics ---------------------------------------------------------------------------
def _record(
    run: int,
    margin: float,
    *,
    violations: int = 0,
    success: bool = True,
    converged: bool | None = None,
) -> dict:
    learner = (
        {"mode": "none"} if converged is None else {"mode": "episodic", "converged": converged}
    )
    return {
        "run": run,
        "status": "ok",
        "seed": run,
        "success": success,
        "all_arrived": success,
        "violations": violations,
        "worst_margin": margin,
        "J_team": 70.0 + run,
        "J_per_robot": 150.0 + run,
        "arrival_times": [40.0 + run, 30.0],
        "robots": ["a", "b"],
        "learner": learner,
        "wall_time_s": 1.0,
    }


def test_summary_statistics_match_a_hand_computation() -> None:
    margins = np.linspace(-2.0, 17.0, 20)
    records = [
        _record(k, float(m), violations=int(m < 0), success=m >= 0, converged=k % 4 != 0)
        for k, m in enumerate(margins)
    ]
    records.append({"run": 20, "status": "error", "error": "RuntimeError: boom", "seed": 20})
    records.append(_record(25, -50.0))  # beyond runs: ignored
    summary = gates.summarise(records, runs=22)
    assert (summary["finished"], summary["completed"], summary["errors"]) == (21, 20, 1)
    assert summary["pending"] == 1 and not summary["complete"]
    collisions = int(np.sum(margins < 0))
    assert summary["collisions"] == collisions == 2
    assert summary["collision_rate"] == pytest.approx(2 / 20)
    # the one-sided Clopper-Pearson upper bound is the Beta(k + 1, n - k) 95 % quantile
    assert summary["collision_rate_upper95"] == pytest.approx(beta.ppf(0.95, 3, 18), rel=1e-9)
    assert summary["success_rate"] == pytest.approx(18 / 21)  # the error counts as a failure
    assert summary["worst_margin"] == -2.0 and summary["worst_run"]["run"] == 0
    for key, q in (("q01", 0.01), ("q05", 0.05), ("q50", 0.5)):
        assert summary["margin_quantiles"][key] == pytest.approx(np.quantile(margins, q))
    assert summary["J_team"]["mean"] == pytest.approx(np.mean(70.0 + np.arange(20)))
    assert summary["J_team"]["std"] == pytest.approx(np.std(70.0 + np.arange(20), ddof=1))
    team = [40.0 + k for k, m in enumerate(margins) if m >= 0]
    assert summary["arrival_time"]["median"] == pytest.approx(np.median(team))
    assert summary["learner"] == {"reported": 20, "converged": 15, "convergence_rate": 0.75}


def test_the_bound_with_zero_collisions_and_its_statement() -> None:
    for n in (1, 50, 299, 300, 1000):
        assert gates.collision_upper_bound(0, n) == pytest.approx(1 - 0.05 ** (1 / n))
    assert gates.collision_upper_bound(0, 299) < 0.01 < gates.collision_upper_bound(0, 298)
    assert gates.runs_needed(0.01) == 299
    assert gates.bound_statement(0, 300) == (
        "0 collisions in 300 runs: rate below 1.0% with 95% confidence"
    )
    assert gates.bound_statement(1, 50).startswith("1 collision in 50 runs: rate below 9.1%")
    assert gates.collision_upper_bound(0, 0) == 1.0


# --- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--disturbance", "hurricane"], "unknown disturbance 'hurricane'"),
        (["--disturbance", "constant:2,abc"], "disturbance 'constant:2,abc'"),
        (["--disturbance", "random-constant:max_speed=-1"], "max_speed"),
        (["--controller", "nope"], "unknown controller 'nope'"),
        (["--controller", "no_such_module:factory"], "cannot import"),
        (["--executor", "dask://127.0.0.1:1"], "cannot reach the Dask scheduler"),
        (["--executor", "slurm"], "--executor must be"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path: Path, capsys, arguments: list[str], message: str
) -> None:
    out = tmp_path / "suite"
    argv = [
        "montecarlo",
        PAPER,
        "--runs",
        "2",
        "--disturbance",
        WIND,
        "--out",
        str(out),
        "--duration",
        "5",
        "--quiet",
        *arguments,
    ]
    assert cli(*argv) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1, error
    assert message in error
    assert not out.exists()


def test_runs_zero_and_a_missing_scenario_and_an_unwritable_out(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli("montecarlo", PAPER, "--runs", "0", "--disturbance", WIND)
    assert exit_info.value.code == 2
    assert "argument --runs: expected a whole number >= 1, got 0" in capsys.readouterr().err
    with pytest.raises(SuiteError, match="--runs must be at least 1"):
        config(runs=0)

    assert (
        cli(
            "montecarlo",
            "models/missing.xml",
            "--runs",
            "1",
            "--disturbance",
            WIND,
            "--out",
            str(tmp_path / "x"),
        )
        == 2
    )
    assert "no such file" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    assert (
        cli(
            "montecarlo",
            PAPER,
            "--runs",
            "1",
            "--disturbance",
            WIND,
            "--duration",
            "5",
            "--out",
            str(blocker / "suite"),
        )
        == 2
    )
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "cannot write there" in error


# --- the command, plots -------------------------------------------------------------------
SUITE_PLOTS = (
    "suite_margin.png",
    "suite_margin_vs_wind.png",
    "suite_cost.png",
    "suite_cost_vs_wind.png",
)


def _plotted_suite(tmp_path: Path, runs: int, controller: str = "pd") -> int:
    return cli(
        "montecarlo",
        PAPER,
        "--runs",
        str(runs),
        "--disturbance",
        WIND,
        "--duration",
        "5",
        "--workers",
        "1",
        "--controller",
        controller,
        "--out",
        str(tmp_path),
        "--quiet",
        "--plots",
    )


def test_the_command_plots_a_suite_with_an_error_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    made = iter(range(100))  # the second controller made explodes, whichever run it serves
    monkeypatch.setitem(
        CONTROLLERS,
        "one-explodes",
        lambda options: _Exploding() if next(made) == 1 else PDController(),
    )
    assert _plotted_suite(tmp_path, 3, "one-explodes") == 0
    statuses = [r["status"] for r in read_results(tmp_path / "results.jsonl")]
    assert sorted(statuses) == ["error", "ok", "ok"]
    report = capsys.readouterr().out
    for name in SUITE_PLOTS:
        assert (tmp_path / "plots" / name).stat().st_size > 0, name
        assert f"wrote {tmp_path / 'plots' / name}\n" in report


def test_the_command_says_so_when_only_errors_are_left_to_plot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.setitem(CONTROLLERS, "exploding", lambda options: _Exploding())
    assert _plotted_suite(tmp_path, 1, "exploding") == 1  # every run raised
    assert "no plots written: no finished run" in capsys.readouterr().out
    assert not list((tmp_path / "plots").glob("*.png"))


def test_plots_without_matplotlib_is_one_line_before_any_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises
    monkeypatch.delitem(sys.modules, "harness.view.suite_plots", raising=False)
    assert _plotted_suite(tmp_path / "suite", 1) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1, error
    assert error.startswith("mtepp: error: --plots needs matplotlib (pip install matplotlib)")
    assert not (tmp_path / "suite").exists()


def test_the_command_prints_the_report_and_plots(tmp_path: Path, capsys) -> None:
    assert (
        cli(
            "montecarlo",
            PAPER,
            "--runs",
            "2",
            "--disturbance",
            WIND,
            "--duration",
            "10",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
            "--quiet",
            "--plots",
        )
        == 0
    )
    report = capsys.readouterr().out
    assert "0 collisions in 2 runs: rate below 77.6% with 95% confidence" in report
    assert "worst run" in report
    for name in SUITE_PLOTS:
        assert (tmp_path / "plots" / name).stat().st_size > 0, name
        assert f"wrote {tmp_path / 'plots' / name}\n" in report
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["suite"]["disturbance"] == "random-constant:max_speed=2.0,min_speed=0.0"
    assert json.loads((tmp_path / "suite.json").read_text())["seed"] == 0


# --- learn once, cache --------------------------------------------------------------------
class _Learner(PDController):
    """Learns a 'gain' in the simulator; exports and loads it (the caching protocol)."""

    name = "learner"
    sessions = 0

    def __init__(self) -> None:
        super().__init__()
        self.state: dict | None = None

    def reset(self, problem, *, rng, simulator=None):
        setup = super().reset(problem, rng=rng, simulator=simulator)
        if self.state is None:
            if simulator is None:
                raise RuntimeError("episodic learner without a simulator or a loaded state")
            rollout = simulator.rollout(
                lambda o: np.zeros((problem.n_robots, 2)),
                duration=1.0,
                control_period=0.05,
                running_cost=self.running_cost,
            )
            type(self).sessions += 1
            self.state = {"gain": float(rollout.cost_integrals[-1]), "source": "learned"}
        return setup

    def export_state(self) -> dict:
        return dict(self.state)

    def load_state(self, state) -> None:
        self.state = {**state, "source": "cache"}

    def summary(self):
        return ControllerReport(mode="episodic", converged=True, details=dict(self.state))


def test_an_episodic_suite_learns_once_and_reuses_the_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(CONTROLLERS, "learner", lambda options: _Learner())
    monkeypatch.setattr(_Learner, "sessions", 0)
    cache = tmp_path / "cache"
    suite = config(controller="learner", episodes=2)
    first = run_suite(suite, out=tmp_path / "a", workers=1, policy_cache=cache)
    assert _Learner.sessions == 1 and not first["suite"]["learning"]["reused"]
    records = read_results(tmp_path / "a" / "results.jsonl")
    assert {r["learner"]["source"] for r in records} == {"cache"}
    assert len({r["learner"]["gain"] for r in records}) == 1
    assert first["learner"]["convergence_rate"] == 1.0
    second = run_suite(suite, out=tmp_path / "b", workers=1, policy_cache=cache)
    assert _Learner.sessions == 1 and second["suite"]["learning"]["reused"]
    run_suite(suite, out=tmp_path / "c", workers=1, policy_cache=cache, relearn=True)
    assert _Learner.sessions == 2
    # other learner settings (here: the learning wind) are another cache entry
    run_suite(
        config(controller="learner", episodes=2, learn_disturbance="none"),
        out=tmp_path / "d",
        workers=1,
        policy_cache=cache,
    )
    assert _Learner.sessions == 3 and len(list(cache.iterdir())) == 2


def test_a_controller_without_the_protocol_learns_in_every_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    episodic = []

    class Plain(PDController):
        def reset(self, problem, *, rng, simulator=None):
            episodic.append(simulator is not None)
            return super().reset(problem, rng=rng, simulator=simulator)

    monkeypatch.setitem(CONTROLLERS, "plain", lambda options: Plain())
    summary = run_suite(config(controller="plain", episodes=1, runs=2), out=tmp_path, workers=1)
    assert summary["suite"]["learning"]["mode"] == "per-run"
    assert episodic[-2:] == [True, True]


# --- Dask ---------------------------------------------------------------------------------
def test_a_dask_cluster_runs_the_same_suite(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    run_suite(config(), out=tmp_path / "local", workers=1)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address.removeprefix("tcp://")
        summary = run_suite(config(), out=tmp_path / "dask", executor=f"dask://{address}")
    assert summary["complete"]
    assert lines_without_timings(tmp_path / "local") == lines_without_timings(tmp_path / "dask")


# --- the pytest plugin --------------------------------------------------------------------
def test_the_pytest_fixture_runs_a_suite_in_a_users_test(pytester_free_run) -> None:
    result = pytester_free_run(
        """
        def test_suite(mtepp_suite):
            suite = mtepp_suite("models/paper_three_robots.xml", runs=2, duration=5.0,
                                disturbance="random-constant:max_speed=2", controller="pd",
                                seed=0, workers=1)
            assert suite.errors == 0 and suite.worst_margin > 0
            assert abs(suite.collision_rate_upper95 - (1 - 0.05 ** 0.5)) < 1e-9
            assert suite.statement.startswith("0 collisions in 2 runs")
            assert len(suite.records) == 2 and suite.success_rate == 0.0
            assert suite.success_rate_lower95 == 0.0

        def test_the_default_controller_is_the_commands(mtepp_suite):
            import inspect
            from harness.suite import DEFAULT_CONTROLLER
            default = inspect.signature(mtepp_suite).parameters["controller"].default
            assert default == DEFAULT_CONTROLLER == "irl"
        """
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 passed" in result.stdout


def test_one_default_controller_for_the_command_and_the_config() -> None:
    parser = argparse.ArgumentParser(prog="mtepp")
    montecarlo_command.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["montecarlo", PAPER, "--runs", "1", "--disturbance", WIND])
    default = SuiteConfig(scenario=PAPER, runs=1, disturbance=WIND).controller
    assert args.controller == default == montecarlo.DEFAULT_CONTROLLER == "irl"


@pytest.fixture
def pytester_free_run(tmp_path: Path):
    """Run pytest on a test file in a subprocess with the plugin enabled (entry point or -p)."""
    import subprocess
    import sys
    import textwrap
    from importlib.metadata import entry_points

    root = Path(__file__).resolve().parents[1]
    plugin = "harness.pytest_plugin"
    registered = any(ep.value == plugin for ep in entry_points(group="pytest11"))

    def run(source: str):
        test_file = tmp_path / "test_user_suite.py"
        test_file.write_text(textwrap.dedent(source))
        plugin = [] if registered else ["-p", "harness.pytest_plugin"]
        return subprocess.run(
            [
                sys.executable,
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:cacheprovider",
                *plugin,
                str(test_file),
                "--rootdir",
                str(tmp_path),
            ],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=300,
        )

    return run


def test_summary_json_is_standard_json(tmp_path: Path) -> None:
    run_suite(config(runs=1, scenario="models/single_robot.xml"), out=tmp_path, workers=1)
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    summary = json.loads(text)
    assert summary["worst_margin"] is None and summary["collisions"] == 0
    assert math.isclose(summary["collision_rate_upper95"], 0.95)


# --- the scenario's identity covers its included files --------------------------------------
def _included_scenario(folder: Path, goal: str = "185 0 0") -> Path:
    """The paper scenario with goal_2 moved into an included file, parts/goals.xml."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "parts").mkdir(exist_ok=True)
    (folder / "parts" / "goals.xml").write_text(
        f'<mujoco><worldbody><site name="goal_2" pos="{goal}"/></worldbody></mujoco>\n'
    )
    text = Path(PAPER).read_text()
    line = next(row for row in text.splitlines() if 'name="goal_2"' in row)
    text = text.replace(line + "\n", "").replace(
        "  <worldbody>", '  <include file="parts/goals.xml"/>\n  <worldbody>', 1
    )
    path = folder / "included.xml"
    path.write_text(text)
    return path


def _suite_argv(scenario: Path, out: Path, *extra: str) -> list[str]:
    return [
        "montecarlo",
        str(scenario),
        "--runs",
        "1",
        "--disturbance",
        WIND,
        "--duration",
        "2",
        "--controller",
        "pd",
        "--workers",
        "1",
        "--out",
        str(out),
        "--quiet",
        *extra,
    ]


def test_the_source_holds_every_included_file_in_the_loaders_order(tmp_path: Path) -> None:
    scenario = _included_scenario(tmp_path / "s")
    source = montecarlo_source.read_scenario_source(scenario)
    assert [name for name, _ in source.files] == ["included.xml", "parts/goals.xml"]
    assert source.file_hashes().keys() == {"parts/goals.xml"}
    before = source.sha256
    _included_scenario(tmp_path / "s", goal="180 0 0")
    assert montecarlo_source.read_scenario_source(scenario).sha256 != before
    # without includes, the hash is the main file's (what earlier suite.json files hold)
    plain = montecarlo_source.read_scenario_source(PAPER)
    assert plain.sha256 == hashlib.sha256(Path(PAPER).read_bytes()).hexdigest()
    assert plain.file_hashes() == {}


def test_resuming_after_an_included_file_changed_is_refused(tmp_path: Path, capsys) -> None:
    scenario = _included_scenario(tmp_path / "s")
    out = tmp_path / "suite"
    assert cli(*_suite_argv(scenario, out)) == 0
    identity = json.loads((out / "suite.json").read_text())
    assert list(identity["scenario_files"]) == ["parts/goals.xml"]
    before = (out / "results.jsonl").read_bytes()
    capsys.readouterr()
    _included_scenario(tmp_path / "s", goal="180 0 0")
    assert cli(*_suite_argv(scenario, out, "--runs", "2")) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1, error
    assert f"--out {out} holds a different suite" in error
    assert "included file parts/goals.xml changed since the suite started" in error
    assert "Traceback" not in error
    assert (out / "results.jsonl").read_bytes() == before
    # the main file changing is named too
    _included_scenario(tmp_path / "s")
    scenario.write_text(scenario.read_text().replace("<worldbody>", "<!-- x -->\n  <worldbody>"))
    assert cli(*_suite_argv(scenario, out, "--runs", "2")) == 2
    assert f"scenario file {scenario} changed since the suite started" in capsys.readouterr().err


def test_a_suite_folder_from_before_the_file_hashes_still_resumes(tmp_path: Path) -> None:
    run_suite(config(runs=1), out=tmp_path, workers=1)
    identity = json.loads((tmp_path / "suite.json").read_text())
    del identity["scenario_files"]  # as written before included files were hashed
    (tmp_path / "suite.json").write_text(json.dumps(identity))
    assert run_suite(config(runs=2), out=tmp_path, workers=1)["finished"] == 2


def test_a_worker_without_the_files_rebuilds_the_exact_model(tmp_path: Path) -> None:
    import pickle

    scenario = _included_scenario(tmp_path / "s", goal="170 5 0")
    source = montecarlo_source.read_scenario_source(scenario)
    task = montecarlo_runs.RunTask(
        run=0,
        seed=1,
        source=source,
        controller="pd",
        options=config().options,
        disturbance=WIND,
        coupling="current",
        duration=2.0,
        episodic=False,
    )
    here = montecarlo_runs.execute_run(task)
    (tmp_path / "s").rename(tmp_path / "elsewhere")  # a remote worker has no such folder
    remote = pickle.loads(pickle.dumps(task))
    montecarlo_source._load.cache_clear()  # a fresh worker process
    loaded = remote.source.load()
    assert loaded.path != scenario
    assert loaded.problem.goals[1].tolist() == [170.0, 5.0]
    there = montecarlo_runs.execute_run(remote)
    assert there["status"] == "ok", there.get("error")
    assert strip_timings(there) == strip_timings(here)


def test_the_policy_cache_key_covers_the_included_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(CONTROLLERS, "learner", lambda options: _Learner())
    monkeypatch.setattr(_Learner, "sessions", 0)
    cache = tmp_path / "cache"
    scenario = _included_scenario(tmp_path / "s")
    suite = config(scenario=str(scenario), controller="learner", episodes=1, runs=1)
    run_suite(suite, out=tmp_path / "a", workers=1, policy_cache=cache)
    run_suite(suite, out=tmp_path / "b", workers=1, policy_cache=cache)
    assert _Learner.sessions == 1  # reused
    _included_scenario(tmp_path / "s", goal="180 0 0")
    run_suite(suite, out=tmp_path / "c", workers=1, policy_cache=cache)
    assert _Learner.sessions == 2 and len(list(cache.iterdir())) == 2


# --- one writer per folder ----------------------------------------------------------------
def test_a_second_writer_on_the_same_folder_is_refused(tmp_path: Path, capsys) -> None:
    import subprocess

    out = tmp_path / "suite"
    out.mkdir()
    root = Path(__file__).resolve().parents[1]
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from pathlib import Path; "
            "from harness.suite.results import FolderLock; "
            "lock = FolderLock(Path(sys.argv[1])); print('locked', flush=True); time.sleep(120)",
            str(out),
        ],
        cwd=root,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert cli(*_suite_argv(Path(PAPER), out)) == 2
        error = capsys.readouterr().err.strip()
        assert len(error.splitlines()) == 1, error
        assert error == (
            f"mtepp: error: --out {out} is in use by another mtepp montecarlo "
            f"(pid {holder.pid}); wait for it to finish, stop it, or choose another --out folder"
        )
        assert not (out / "results.jsonl").exists() and not (out / "suite.json").exists()
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone: its lock file is left behind, and does not block
    assert (out / ".lock").read_text().strip() == str(holder.pid)
    assert cli(*_suite_argv(Path(PAPER), out)) == 0
    assert len(read_results(out / "results.jsonl")) == 1


def test_the_lock_is_released_when_the_suite_ends(tmp_path: Path) -> None:
    run_suite(config(runs=1), out=tmp_path, workers=1)
    lock = montecarlo_results.FolderLock(tmp_path)  # would raise if still held
    lock.release()


def test_atomic_writes_use_unique_temporary_files(tmp_path: Path) -> None:
    (tmp_path / ".summary.json.tmp").mkdir()  # the old fixed name, taken
    montecarlo_results.atomic_write(tmp_path / "summary.json", "{}\n")
    assert (tmp_path / "summary.json").read_text() == "{}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".summary.json.tmp", "summary.json"]


# --- exit status, CPU time, help, workers -------------------------------------------------
def test_a_suite_whose_every_run_raised_exits_1(tmp_path: Path) -> None:
    import subprocess

    (tmp_path / "boom.py").write_text(
        "from mtepp.pd import PDController\n\n\n"
        "class Boom(PDController):\n"
        "    def act(self, observation):\n"
        "        raise RuntimeError('boom')\n\n\n"
        "def make(options):\n"
        "    return Boom()\n"
    )
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "suite"
    argv = _suite_argv(Path(PAPER), out, "--runs", "2", "--controller", "boom:make")
    done = subprocess.run(
        [sys.executable, "-m", "harness.cli", *argv],
        cwd=root,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{tmp_path}"},
    )
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stdout + done.stderr
    assert done.stderr.strip() == (
        f"mtepp: error: every run of the suite raised an error (2 of 2; see error_runs in "
        f"{out / 'summary.json'}); fix the cause, then rerun with --retry-errors"
    )
    assert "run 0 failed: RuntimeError: boom" in done.stdout


def test_cpu_time_is_measured_per_run_and_summed(tmp_path: Path, capsys) -> None:
    assert cli(*_suite_argv(Path(PAPER), tmp_path, "--runs", "2")) == 0
    report = capsys.readouterr().out
    records = read_results(tmp_path / "results.jsonl")
    cpu = [r["cpu_time_s"] for r in records]
    assert all(isinstance(c, float) and c > 0 for c in cpu)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["run_cpu_time_s"]["total"] == pytest.approx(sum(cpu))
    assert summary["run_cpu_time_s"]["runs"] == 2
    wall = summary["run_wall_time_s"]["total"]
    assert (
        f"s (runs: {wall:.1f} s of wall time, {sum(cpu):.1f} s of CPU time, summed over runs)"
        in report
    )
    assert {"cpu_time_s", "run_cpu_time_s"} <= montecarlo.TIMING_KEYS


def test_the_help_shows_percent_signs_once(capsys) -> None:
    with pytest.raises(SystemExit):
        cli("montecarlo", "--help")
    text = capsys.readouterr().out
    assert "exact 95% bounds" in text and "%%" not in text
    assert "1 every run raised an error" in " ".join(text.split())


def test_workers_are_capped_at_the_cores_and_the_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.setattr(montecarlo_executors, "_default_workers", lambda: 2)
    assert montecarlo_executors.worker_count(64, 20) == (
        2,
        "--workers 64 lowered to 2 (2 cores available)",
    )
    assert montecarlo_executors.worker_count(None, 20) == (2, None)
    assert montecarlo_executors.worker_count(2, 20) == (2, None)
    assert montecarlo_executors.worker_count(None, 1) == (1, None)
    assert montecarlo_executors.worker_count(2, 1) == (1, "--workers 2 lowered to 1 (1 run to do)")
    argv = _suite_argv(Path(PAPER), tmp_path)
    argv[argv.index("--workers") + 1] = "64"
    assert cli(*argv) == 0
    assert "mtepp: note: --workers 64 lowered to 1 (1 run to do)" in capsys.readouterr().err


# --- progress in a log ----------------------------------------------------------------------
def test_progress_without_a_terminal_is_lines(tmp_path: Path, capsys) -> None:
    argv = [a for a in _suite_argv(Path(PAPER), tmp_path, "--runs", "4") if a != "--quiet"]
    assert cli(*argv) == 0
    lines = [
        line for line in capsys.readouterr().err.splitlines() if line.startswith("montecarlo:")
    ]
    assert lines[0] == (
        "montecarlo: 0/4 runs (0%), 0 failed, 0 errors, 0 collisions: no completed run yet"
    )
    assert [line.split()[1] for line in lines] == ["0/4", "1/4", "2/4", "3/4", "4/4"]
    assert lines[-1].endswith("0 errors, 0 collisions: rate below 52.7% (95%)")
    assert "\r" not in "".join(lines)


def test_progress_lines_come_every_five_percent(capsys) -> None:
    from harness.suite import progress as montecarlo_progress

    counts = montecarlo_progress._Counts([], 100)
    lines = montecarlo_progress._Lines(counts, sys.stderr)
    for k in range(100):
        lines.update({"run": k, "status": "ok", "success": True, "violations": int(k == 10)})
    lines.close()
    printed = capsys.readouterr().err.splitlines()
    assert [line.split()[1] for line in printed] == [f"{k}/100" for k in range(0, 101, 5)]
    assert printed[-1] == (
        "montecarlo: 100/100 runs (100%), 0 failed, 0 errors, 1 collision: rate below 4.7% (95%)"
    )


def test_the_source_holds_asset_files_relative_to_the_compiler_folders(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "rock.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n")
    scenario = tmp_path / "rocks.xml"
    scenario.write_text(
        '<mujoco><compiler meshdir="meshes"/><asset><mesh name="rock" file="rock.obj"/>'
        "</asset><worldbody/></mujoco>\n"
    )
    source = montecarlo_source.read_scenario_source(scenario)
    assert [name for name, _ in source.files] == ["rocks.xml", "meshes/rock.obj"]
    before = source.sha256
    (tmp_path / "meshes" / "rock.obj").write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nv 0 0 1\n")
    assert montecarlo_source.read_scenario_source(scenario).sha256 != before


def test_progress_lines_come_every_30_seconds_too(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    from harness.suite import progress as montecarlo_progress

    clock = iter([0.0, 10.0, 31.0, 31.0, 62.0, 62.0])  # one per update, one per printed line

    class Clock:
        @staticmethod
        def monotonic() -> float:
            return next(clock)

    monkeypatch.setattr(montecarlo_progress, "wallclock", Clock)
    lines = montecarlo_progress._Lines(montecarlo_progress._Counts([], 1000), sys.stderr)
    for k in range(3):  # far below 5 % of 1000 runs: only the clock prints
        lines.update({"run": k, "status": "error", "error": "x"})
    printed = capsys.readouterr().err.splitlines()
    assert [line.split()[1] for line in printed] == ["0/1000", "2/1000", "3/1000"]
    assert printed[-1] == (
        "montecarlo: 3/1000 runs (0%), 3 failed, 3 errors, 0 collisions: no completed run yet"
    )


def test_a_file_system_without_locks_runs_unlocked_and_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    import errno
    import fcntl

    def refuse(descriptor: int, operation: int) -> None:
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", refuse)
    assert cli(*_suite_argv(Path(PAPER), tmp_path)) == 0
    error = capsys.readouterr().err
    assert (
        f"mtepp: note: --out {tmp_path} cannot be locked (No locks available); make sure no "
        "other mtepp montecarlo writes there"
    ) in error
    assert len(read_results(tmp_path / "results.jsonl")) == 1


def test_a_wind_the_world_refuses_is_refused_before_any_run(tmp_path: Path, capsys) -> None:
    """A gust time constant below the scenario's timestep: one line, no record written."""
    out = tmp_path / "suite"
    status = cli(
        "montecarlo",
        PAPER,
        "--runs",
        "3",
        "--disturbance",
        "gust:sigma=0.5,tau=0.001",
        "--controller",
        "pd",
        "--out",
        str(out),
        "--quiet",
    )
    captured = capsys.readouterr()
    assert status == 2
    assert "tau" in captured.err and "timestep" in captured.err
    assert "Traceback" not in captured.out + captured.err
    assert not (out / "results.jsonl").exists()
