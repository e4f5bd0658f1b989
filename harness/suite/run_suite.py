"""The Monte Carlo suite runner: :func:`run_suite` runs (or resumes) a suite into a folder.

It locks the folder (one writer at a time), checks its ``suite.json`` against the suite,
reads back the runs already finished in ``results.jsonl``, learns once for an episodic suite,
sends the missing runs to an executor, appends each record as it arrives and keeps
``summary.json`` up to date
(:mod:`harness.suite` describes the files).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
import time as wallclock
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from harness.controllers import make_controller
from harness.faults import check_fault_robots, parse_faults
from harness.jsondata import jsonable
from harness.scenario import load_scenario
from harness.suite.config import DEFAULT_BATCH, SuiteConfig, SuiteError, check_batch
from harness.suite.executors import check_executor, make_executor, worker_count
from harness.suite.learning import default_policy_cache, learn_once
from harness.suite.progress import make_progress
from harness.suite.results import FolderLock, atomic_write, read_results, result_line
from harness.suite.runs import RunTask, run_seed
from harness.suite.source import ScenarioSource, read_scenario_source
from harness.suite.statistics import summarise
from harness.wind import parse_disturbance
from harness.world import World

__all__ = ["run_suite", "suite_tasks"]

_SUMMARY_INTERVAL = 1.0  # seconds between summary rewrites while the suite runs


def _prepare_folder(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".probe-"):
            pass
    except OSError as exc:
        raise SuiteError(
            f"--out {out}: cannot write there ({exc.strerror or exc}); choose a writable folder"
        ) from None


def _differences(stored: Mapping[str, object], identity: Mapping[str, object]) -> list[str]:
    """What differs between a folder's ``suite.json`` and this suite, in words."""
    differences = []
    for key, value in identity.items():
        old = stored.get(key, {} if key == "scenario_files" else None)
        if key == "scenario" or old == value:
            continue
        if key == "scenario_files" and isinstance(old, dict):
            new_files = value if isinstance(value, dict) else {}
            for name in sorted(set(old) | set(new_files)):
                if name not in new_files:
                    differences.append(f"the scenario no longer reads {name}")
                elif name not in old:
                    differences.append(f"the scenario now also reads {name}")
                elif old[name] != new_files[name]:
                    differences.append(f"included file {name} changed since the suite started")
        elif key == "scenario_sha256":
            if stored.get("scenario_files", {}) == identity.get("scenario_files"):
                differences.append(
                    f"scenario file {identity['scenario']} changed since the suite started "
                    f"(sha256 {str(old)[:12]}... -> {str(value)[:12]}...)"
                )
        else:
            differences.append(f"{key} {old!r} -> {value!r}")
    return differences


def _check_identity(out: Path, identity: Mapping[str, object]) -> bool:
    """Refuse a folder that holds another suite; ``True`` when it holds none yet (its
    ``suite.json`` is to be written).
    """
    suite_file = out / "suite.json"
    if not suite_file.exists():
        if (out / "results.jsonl").exists():
            raise SuiteError(
                f"--out {out}: has results.jsonl but no suite.json, so it was not made by "
                "mtepp montecarlo (use another folder)"
            )
        return True
    try:
        stored = json.loads(suite_file.read_text())
    except ValueError:
        raise SuiteError(f"{suite_file} is not JSON (delete the folder or use another)") from None
    if not isinstance(stored, dict):
        raise SuiteError(f"{suite_file} is not a suite description (use another folder)")
    differences = _differences(stored, identity)
    if differences:
        raise SuiteError(
            f"--out {out} holds a different suite ({'; '.join(differences)}); "
            "rerun with its settings and files to resume, or choose another --out folder"
        )
    return False


def _task(
    config: SuiteConfig, source: ScenarioSource, state: Mapping[str, object] | None, run: int
) -> RunTask:
    return RunTask(
        run=run,
        seed=run_seed(config.seed, run),
        source=source,
        controller=config.controller,
        options=config.options,
        disturbance=config.disturbance,
        coupling=config.coupling,
        duration=config.duration,
        episodic=config.episodes is not None and state is None,
        learned_state=state,
        faults=config.faults,
    )


def suite_tasks(
    config: SuiteConfig,
    runs: Sequence[int],
    *,
    policy_cache: str | Path | None = None,
) -> list[RunTask]:
    """The tasks of ``runs`` exactly as :func:`run_suite` hands them to its workers (the same
    seeds, scenario files and, for an episodic suite, the same cached learned state), so that a
    run done again gives its record again, wherever it first ran.

    Raises
    ------
    SuiteError, ScenarioError
        As :func:`run_suite`.
    """
    scenario = load_scenario(config.scenario)
    source = read_scenario_source(config.scenario)
    state = None
    if config.episodes is not None:
        cache = Path(policy_cache) if policy_cache is not None else default_policy_cache()
        state, _ = learn_once(config, scenario, source.sha256, cache_dir=cache, relearn=False)
    return [_task(config, source, state, int(k)) for k in runs]


def run_suite(
    config: SuiteConfig,
    *,
    out: str | Path,
    workers: int | None = None,
    executor: str = "local",
    progress: bool = False,
    retry_errors: bool = False,
    relearn: bool = False,
    policy_cache: str | Path | None = None,
    on_record: Callable[[Mapping[str, object]], None] | None = None,
    batch: int = DEFAULT_BATCH,
) -> dict[str, object]:
    """Run (or resume) a suite into folder ``out``; return the final summary.

    Parameters
    ----------
    config : SuiteConfig
    out : path
        The suite's folder (created). A folder holding a different suite is refused.
    workers : int or None
        Local processes; ``None`` uses every core, 1 runs in this process. Never more than
        the cores nor the runs left to do (a note on stderr says so when lowered).
    executor : {"local", "dask://HOST:PORT"}
    progress : bool
        Show progress on stderr: a tqdm bar on a terminal, else a line every 5 % of the
        runs or 30 s (:mod:`harness.suite.progress`).
    retry_errors : bool
        Run again the runs recorded as errors (their lines are replaced).
    relearn : bool
        Episodic suites: learn again even if the policy cache holds a state.
    policy_cache : path or None
        Folder of learned states (default ``$XDG_CACHE_HOME/mtepp/policies``).
    on_record : callable or None
        Called with each new record after it is written.
    batch : int
        Runs a worker steps together in lockstep (:func:`harness.runner.batch.run_batch`),
        >= 1; the records are the same for every value (but for the timing fields). The
        missing runs are cut into batches in run order, no larger than needed to give every
        local worker one.

    Returns
    -------
    dict
        :func:`summarise` of the suite (also in ``out/summary.json``).

    Raises
    ------
    SuiteError, DisturbanceError, ScenarioError, UnknownControllerError
        Before anything is written; :class:`SuiteError` also when another process holds
        the folder (its lock file ``out/.lock``) or the folder holds a different suite.
    KeyboardInterrupt
        After the records finished so far and the summary are on disk.
    """
    started = wallclock.perf_counter()
    out = Path(out)
    scenario = load_scenario(config.scenario)  # ScenarioError lists the problems
    source = read_scenario_source(config.scenario)
    make_controller(config.controller, config.options)  # unknown names fail here
    # a wind the world refuses for this scenario (a gust tau below its timestep) fails here
    # once, not as an error record in every run
    first_draw = parse_disturbance(config.disturbance).draw(np.random.default_rng(0))
    World(scenario, first_draw, coupling=config.coupling)
    # a fault's robot that the scenario does not have fails here too
    check_fault_robots(parse_faults(config.faults), scenario.problem.robot_names, scenario.name)
    identity = config.identity(source.sha256, source.file_hashes())
    check_executor(executor)
    batch = check_batch(batch)
    if workers is not None and workers < 1:
        raise SuiteError(f"--workers must be at least 1; got {workers}")
    pool = None if executor == "local" else make_executor(executor, 0)  # a cluster: reach it now
    lock = None
    try:
        _prepare_folder(out)
        lock = FolderLock(out)
        new_suite = _check_identity(out, identity)
        results_path, summary_path = out / "results.jsonl", out / "summary.json"
        stored = read_results(results_path, repair=True)
        records = [r for r in stored if r.get("status") == "ok"] if retry_errors else stored
        finished = {int(r["run"]) for r in records}
        missing = [k for k in range(config.runs) if k not in finished]
        if pool is None:
            count, note = worker_count(workers, len(missing))
            if note is not None:
                print(f"mtepp: note: {note}", file=sys.stderr)
            pool = make_executor(executor, count)
        if new_suite:
            atomic_write(out / "suite.json", json.dumps(identity, indent=2) + "\n")
        if len(records) < len(stored):  # --retry-errors: the error lines go
            atomic_write(results_path, "".join(result_line(r) for r in records))
        previous_wall = 0.0
        with contextlib.suppress(OSError, ValueError, TypeError):
            previous_wall = float(json.loads(summary_path.read_text())["wall_time_s"] or 0.0)

        state, learning = None, None
        if config.episodes is not None and missing:
            cache = Path(policy_cache) if policy_cache is not None else default_policy_cache()
            state, learning = learn_once(
                config, scenario, source.sha256, cache_dir=cache, relearn=relearn
            )
        suite_info = {**identity, "runs": config.runs, "learning": learning}

        def write_summary() -> dict[str, object]:
            summary = summarise(
                records,
                runs=config.runs,
                suite=suite_info,
                wall_time_s=previous_wall + wallclock.perf_counter() - started,
            )
            atomic_write(summary_path, json.dumps(jsonable(summary), indent=2) + "\n")
            return summary

        tasks = [_task(config, source, state, k) for k in missing]
        size = batch
        if executor == "local" and tasks:  # every worker gets a batch
            size = max(1, min(batch, -(-len(tasks) // max(1, getattr(pool, "workers", 1)))))
        batches = [tasks[k : k + size] for k in range(0, len(tasks), size)]
        display = make_progress(records, config.runs, progress and bool(missing))
        last_summary = wallclock.monotonic()
        try:
            write_summary()
            with open(results_path, "a") as results:
                for record in pool.map_unordered(batches):
                    results.write(result_line(record))
                    results.flush()
                    os.fsync(results.fileno())
                    records.append(record)
                    if display is not None:
                        display.update(record)
                    if on_record is not None:
                        on_record(record)
                    if wallclock.monotonic() - last_summary > _SUMMARY_INTERVAL:
                        write_summary()
                        last_summary = wallclock.monotonic()
        finally:
            if display is not None:
                display.close()
            summary = write_summary()
        if summary["complete"]:  # canonical order: the same file whatever the scheduling
            records.sort(key=lambda r: int(r["run"]))
            atomic_write(results_path, "".join(result_line(r) for r in records))
        return summary
    finally:
        if pool is not None:
            pool.close()
        if lock is not None:
            lock.release()
