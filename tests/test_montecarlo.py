"""Monte Carlo suites: determinism, resume, error lines, statistics, bad input, executors."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import beta

from harness import gates, montecarlo, montecarlo_runs
from harness.controllers import CONTROLLERS
from harness.montecarlo import SuiteConfig, SuiteError, read_results, run_suite, strip_timings
from mtepp.pd import PDController

PAPER = "models/paper_three_robots.xml"
WIND = "random-constant:max_speed=2"


def config(**overrides: object) -> SuiteConfig:
    settings = {"scenario": PAPER, "runs": 3, "disturbance": WIND, "duration": 10.0}
    return SuiteConfig(**{**settings, **overrides})


def cli(*argv: str) -> int:
    parser = argparse.ArgumentParser(prog="mtepp")
    commands = parser.add_subparsers(dest="command", required=True)
    montecarlo.register(commands)
    gates.register(commands)
    args = parser.parse_args(list(argv))
    return args.handler(args)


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
    drawn = montecarlo_runs._drawn_disturbance(WIND, seed, "current")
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
    assert records[0]["disturbance"] == montecarlo_runs._drawn_disturbance(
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
    assert _plotted_suite(tmp_path, 1, "exploding") == 0
    assert "no plots written: no finished run" in capsys.readouterr().out
    assert not list((tmp_path / "plots").glob("*.png"))


def test_plots_without_matplotlib_is_one_line_before_any_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises
    monkeypatch.delitem(sys.modules, "harness.suite_plots", raising=False)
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

    def reset(self, problem, *, rng, simulator=None) -> None:
        super().reset(problem, rng=rng, simulator=simulator)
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

    def export_state(self) -> dict:
        return dict(self.state)

    def load_state(self, state) -> None:
        self.state = {**state, "source": "cache"}

    def summary(self) -> dict:
        return {"mode": "episodic", "converged": True, **self.state}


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
        def reset(self, problem, *, rng, simulator=None) -> None:
            episodic.append(simulator is not None)
            super().reset(problem, rng=rng, simulator=simulator)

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
        """
    )
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.fixture
def pytester_free_run(tmp_path: Path):
    """Run pytest on a test file in a subprocess with the plugin enabled (entry point or -p)."""
    import subprocess
    import sys
    import textwrap
    from importlib.metadata import entry_points

    root = Path(__file__).resolve().parents[1]
    registered = any(ep.value == "harness.pytest_plugin" for ep in entry_points(group="pytest11"))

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
