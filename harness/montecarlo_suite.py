"""The Monte Carlo suite runner: :func:`run_suite` runs (or resumes) a suite into a folder.

It checks the folder's ``suite.json`` against the suite, reads back the runs already finished
in ``results.jsonl``, learns once for an episodic suite, sends the missing runs to an executor,
appends each record as it arrives and keeps ``summary.json`` up to date
(:mod:`harness.montecarlo` describes the files).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
import time as wallclock
from collections.abc import Callable, Mapping
from pathlib import Path

from harness.gates import summarise
from harness.jsondata import jsonable
from harness.montecarlo_config import SuiteConfig, SuiteError, make_suite_controller
from harness.montecarlo_executors import _executor
from harness.montecarlo_learning import _default_policy_cache, _learn_once
from harness.montecarlo_results import _atomic_write, _line, read_results
from harness.montecarlo_runs import _RunTask, _sha256, run_seed
from harness.scenario import load_scenario

__all__ = ["run_suite"]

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


def _check_identity(out: Path, identity: Mapping[str, object]) -> None:
    suite_file = out / "suite.json"
    if not suite_file.exists():
        if (out / "results.jsonl").exists():
            raise SuiteError(
                f"--out {out}: has results.jsonl but no suite.json, so it was not made by "
                "mtepp montecarlo (use another folder)"
            )
        _atomic_write(suite_file, json.dumps(identity, indent=2) + "\n")
        return
    try:
        stored = json.loads(suite_file.read_text())
    except ValueError:
        raise SuiteError(f"{suite_file} is not JSON (delete the folder or use another)") from None
    differences = [
        f"{key} {stored.get(key)!r} -> {value!r}"
        for key, value in identity.items()
        if key != "scenario" and stored.get(key) != value
    ]
    if differences:
        raise SuiteError(
            f"--out {out} holds a different suite ({'; '.join(differences)}); "
            "rerun with its settings to resume, or choose another --out folder"
        )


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
) -> dict[str, object]:
    """Run (or resume) a suite into folder ``out``; return the final summary.

    Parameters
    ----------
    config : SuiteConfig
    out : path
        The suite's folder (created). A folder holding a different suite is refused.
    workers : int or None
        Local processes; ``None`` uses every core, 1 runs in this process.
    executor : {"local", "dask://HOST:PORT"}
    progress : bool
        Show a tqdm bar on stderr (only if stderr is a terminal).
    retry_errors : bool
        Run again the runs recorded as errors (their lines are replaced).
    relearn : bool
        Episodic suites: learn again even if the policy cache holds a state.
    policy_cache : path or None
        Folder of learned states (default ``$XDG_CACHE_HOME/mtepp/policies``).
    on_record : callable or None
        Called with each new record after it is written.

    Returns
    -------
    dict
        :func:`summarise` of the suite (also in ``out/summary.json``).

    Raises
    ------
    SuiteError, DisturbanceError, ScenarioError, UnknownControllerError
        Before anything is written.
    KeyboardInterrupt
        After the records finished so far and the summary are on disk.
    """
    started = wallclock.perf_counter()
    out = Path(out)
    scenario_text = Path(config.scenario).read_text() if Path(config.scenario).is_file() else ""
    scenario = load_scenario(config.scenario)  # ScenarioError lists the problems
    make_suite_controller(config.controller, config.options)  # unknown names fail here
    sha = _sha256(scenario_text)
    identity = config.identity(sha)
    pool = _executor(executor, workers)
    try:
        _prepare_folder(out)
        _check_identity(out, identity)
        results_path, summary_path = out / "results.jsonl", out / "summary.json"
        records = read_results(results_path, repair=True)
        if retry_errors and any(r.get("status") != "ok" for r in records):
            records = [r for r in records if r.get("status") == "ok"]
            _atomic_write(results_path, "".join(_line(r) for r in records))
        previous_wall = 0.0
        with contextlib.suppress(OSError, ValueError, TypeError):
            previous_wall = float(json.loads(summary_path.read_text())["wall_time_s"] or 0.0)
        finished = {int(r["run"]) for r in records}
        missing = [k for k in range(config.runs) if k not in finished]

        state, learning = None, None
        if config.episodes is not None and missing:
            cache = Path(policy_cache) if policy_cache is not None else _default_policy_cache()
            state, learning = _learn_once(config, scenario, sha, cache_dir=cache, relearn=relearn)
        suite_info = {**identity, "runs": config.runs, "learning": learning}

        def write_summary() -> dict[str, object]:
            summary = summarise(
                records,
                runs=config.runs,
                suite=suite_info,
                wall_time_s=previous_wall + wallclock.perf_counter() - started,
            )
            _atomic_write(summary_path, json.dumps(jsonable(summary), indent=2) + "\n")
            return summary

        tasks = [
            _RunTask(
                run=k,
                seed=run_seed(config.seed, k),
                scenario_path=config.scenario,
                scenario_sha256=sha,
                scenario_text=scenario_text,
                controller=config.controller,
                options=config.options,
                disturbance=config.disturbance,
                coupling=config.coupling,
                duration=config.duration,
                episodic=config.episodes is not None and state is None,
                learned_state=state,
            )
            for k in missing
        ]
        bar = _progress_bar(
            config.runs,
            len(finished & set(range(config.runs))),
            progress,
            failures=sum(not r.get("success") for r in records),
        )
        last_summary = wallclock.monotonic()
        try:
            write_summary()
            with open(results_path, "a") as results:
                for record in pool.map_unordered(tasks):
                    results.write(_line(record))
                    results.flush()
                    os.fsync(results.fileno())
                    records.append(record)
                    if bar is not None:
                        bar.failures += not record.get("success")
                        bar.set_postfix_str(f"failed {bar.failures}", refresh=False)
                        bar.update(1)
                    if on_record is not None:
                        on_record(record)
                    if wallclock.monotonic() - last_summary > _SUMMARY_INTERVAL:
                        write_summary()
                        last_summary = wallclock.monotonic()
        finally:
            if bar is not None:
                bar.close()
            summary = write_summary()
        if summary["complete"]:  # canonical order: the same file whatever the scheduling
            records.sort(key=lambda r: int(r["run"]))
            _atomic_write(results_path, "".join(_line(r) for r in records))
        return summary
    finally:
        pool.close()


def _progress_bar(total: int, initial: int, enabled: bool, *, failures: int) -> object | None:
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        initial=initial,
        unit="run",
        desc="montecarlo",
        file=sys.stderr,
        dynamic_ncols=True,
    )
    bar.failures = failures
    bar.set_postfix_str(f"failed {failures}")
    return bar
