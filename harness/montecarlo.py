"""Monte Carlo suites: one scenario, many disturbance draws, statistics a CI job can trust.

``mtepp montecarlo FILE --runs N --disturbance SPEC`` runs ``N`` episodes (:func:`run_episode`),
each under its own draw of ``SPEC``, in local processes or on a Dask cluster, and keeps

``DIR/suite.json``
    What the suite is (scenario hash, disturbance, coupling, controller, seed, duration); a
    rerun into the same ``DIR`` resumes only if it describes the same suite.
``DIR/results.jsonl``
    One JSON line per finished run, appended, flushed and fsync'd by the driver as each run
    finishes: the ``mtepp run --json`` fields plus ``run``, ``status`` (``"ok"``/``"error"``),
    ``seed`` (the run's own seed) and ``disturbance`` (the drawn parameters). A run that raised
    is an ``"error"`` line with its message. When the suite completes the file is rewritten
    in run order, so a finished suite is the same file whatever the number of workers.
``DIR/summary.json``
    :func:`summarise` of the results so far, replaced atomically as the suite progresses.

Reproducibility: run ``k`` of seed ``S`` uses the seed :func:`run_seed` ``(S, k)``; every line
carries the ``mtepp run`` command that replays it alone. The same command gives the same
files, byte for byte, apart from the timing fields :data:`TIMING_KEYS`.

The collision bound is the exact one-sided Clopper-Pearson upper bound at 95 %: with ``k``
collisions in ``n`` runs, the true collision rate ``p`` satisfies
``P(Binomial(n, p) <= k) >= 0.05`` only for ``p`` below it. With 0 collisions it is
``1 - 0.05^(1/n)``: about ``3 / n`` (299 runs bound the rate below 1 %).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import hashlib
import json
import math
import multiprocessing
import os
import shlex
import signal
import sys
import tempfile
import time as wallclock
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from harness.arguments import positive_number, whole_number
from harness.controllers import ControllerOptions, make_controller
from harness.disturbance import DISTURBANCE_HELP, parse_disturbance
from harness.gates import format_summary, summarise
from harness.runner import HarnessSimulator, RunSettings, run_episode
from harness.scenario import Scenario, load_scenario
from harness.world import COUPLINGS
from mtepp.interface import Controller

__all__ = [
    "TIMING_KEYS",
    "SuiteConfig",
    "SuiteError",
    "make_suite_controller",
    "read_results",
    "register",
    "run_seed",
    "run_suite",
    "strip_timings",
]

TIMING_KEYS = frozenset({"wall_time_s", "learning_wall_time_s", "run_wall_time_s"})
"""Keys whose values are wall-clock timings: the only fields that differ between reruns."""
SUITE_FORMAT = 1
_SUMMARY_INTERVAL = 1.0  # seconds between summary rewrites while the suite runs


class SuiteError(ValueError):
    """A suite cannot start or resume (bad argument, unwritable folder, different suite)."""


# --- configuration ------------------------------------------------------------------------
@dataclass(frozen=True)
class SuiteConfig:
    """What a suite is; everything except ``runs`` must match to resume a folder.

    Attributes
    ----------
    scenario : str
        Path of the MJCF scenario.
    runs : int
        Number of runs, >= 1 (a rerun with a larger ``runs`` extends the suite).
    disturbance : str
        Disturbance spec, e.g. ``"random-constant:max_speed=2"``, drawn once per run.
    coupling : {"current", "force"}
    controller : str
        A registered controller name (``"pd"``, ``"irl"``) or ``"package.module:factory"``, a
        callable taking :class:`~harness.controllers.ControllerOptions`.
    seed : int
        Suite seed, >= 0; run ``k`` uses :func:`run_seed` ``(seed, k)``.
    duration : float
        Simulated seconds per run.
    episodes : int or None
        Episodic learning over this many simulated episodes (``None``: online / no learning).
    safety_filter : bool
        Passed to the controller (:class:`~harness.controllers.ControllerOptions`).
    learn_disturbance : str or None
        Wind of the one learning session of an episodic suite (default: the scenario's
        ``mtepp_wind``, else ``none``).
    """

    scenario: str
    runs: int
    disturbance: str
    coupling: str = "current"
    controller: str = "pd"
    seed: int = 0
    duration: float = 80.0
    episodes: int | None = None
    safety_filter: bool = False
    learn_disturbance: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, (int, np.integer)):
            raise SuiteError(f"runs must be a whole number >= 1; got {self.runs!r}")
        if self.runs < 1:
            raise SuiteError(f"--runs must be at least 1; got {self.runs} (e.g. --runs 50)")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise SuiteError(f"--seed must be a whole number >= 0; got {self.seed!r}")
        if self.coupling not in COUPLINGS:
            raise SuiteError(
                f"--coupling must be one of {', '.join(COUPLINGS)}; got {self.coupling!r}"
            )
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise SuiteError(
                f"--duration must be a positive number of seconds; got {self.duration}"
            )
        if self.episodes is not None and self.episodes < 1:
            raise SuiteError(f"--episodes must be at least 1; got {self.episodes}")
        parse_disturbance(self.disturbance)  # DisturbanceError names the problem
        if self.learn_disturbance is not None:
            parse_disturbance(self.learn_disturbance)

    @property
    def options(self) -> ControllerOptions:
        return ControllerOptions(episodes=self.episodes, safety_filter=self.safety_filter)

    def identity(self, scenario_sha256: str) -> dict[str, object]:
        """The suite's identity as stored in ``suite.json`` (``runs`` excluded)."""
        return {
            "format": SUITE_FORMAT,
            "scenario": self.scenario,
            "scenario_sha256": scenario_sha256,
            "disturbance": parse_disturbance(self.disturbance).canonical,
            "coupling": self.coupling,
            "controller": self.controller,
            "seed": int(self.seed),
            "duration": float(self.duration),
            "episodes": self.episodes,
            "safety_filter": self.safety_filter,
            "learn_disturbance": (
                None
                if self.learn_disturbance is None
                else parse_disturbance(self.learn_disturbance).canonical
            ),
        }


def run_seed(seed: int, run: int) -> int:
    """The seed of run ``run`` of a suite seeded ``seed``: 63 bits of
    ``numpy.random.SeedSequence([seed, run])``, independent streams for every run, usable as
    ``mtepp run --seed``."""
    state = np.random.SeedSequence([int(seed), int(run)]).generate_state(1, dtype=np.uint64)[0]
    return int(state >> np.uint64(1))


def make_suite_controller(name: str, options: ControllerOptions) -> Controller:
    """A registered controller, or ``"package.module:factory"`` called with ``options``
    (importable in every worker process, so users can plug in their own)."""
    if ":" not in name:
        return make_controller(name, options)
    module_name, _, attribute = name.partition(":")
    import importlib

    try:
        factory = getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as exc:
        raise SuiteError(
            f"--controller {name!r}: cannot import {attribute!r} from {module_name!r} ({exc}); "
            "give a registered name or 'package.module:factory'"
        ) from None
    return factory(options)


# --- one run (executed in a worker) -------------------------------------------------------
@dataclass(frozen=True)
class _RunTask:
    """Everything a worker needs for one run (picklable; carries the scenario text so a
    remote worker without the file can still load it)."""

    run: int
    seed: int
    scenario_path: str
    scenario_sha256: str
    scenario_text: str = field(repr=False)
    controller: str
    options: ControllerOptions
    disturbance: str
    coupling: str
    duration: float
    episodic: bool
    learned_state: Mapping[str, object] | None = field(default=None, repr=False)


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


@lru_cache(maxsize=4)
def _scenario(path: str, sha256: str, text: str) -> Scenario:
    local = Path(path)
    if local.is_file() and _sha256(local.read_text()) == sha256:
        return load_scenario(local)
    with tempfile.TemporaryDirectory(prefix="mtepp-") as folder:
        copy = Path(folder) / local.name
        copy.write_text(text)
        return load_scenario(copy)


def _drawn_disturbance(spec_text: str, seed: int, coupling: str) -> dict[str, object]:
    """The disturbance :func:`run_episode` draws with ``rng=seed`` (same generator split)."""
    spec = parse_disturbance(spec_text)
    wind_rng, _ = np.random.default_rng(seed).spawn(2)
    return {"spec": spec.text, "coupling": coupling, **spec.draw(wind_rng).describe()}


def _reproduce(task: _RunTask) -> str:
    words = [
        "mtepp",
        "run",
        task.scenario_path,
        "--controller",
        task.controller,
        "--wind",
        task.disturbance,
        "--coupling",
        task.coupling,
        "--duration",
        f"{task.duration:g}",
        "--seed",
        str(task.seed),
    ]
    if task.options.episodes is not None:
        words += ["--episodes", str(task.options.episodes)]
    if task.options.safety_filter:
        words.append("--safety-filter")
    return shlex.join(words)


def _execute(task: _RunTask) -> dict[str, object]:
    """Run one episode; any exception becomes an ``"error"`` record (never raises one)."""
    head: dict[str, object] = {"run": task.run, "status": "ok"}
    try:
        scenario = _scenario(task.scenario_path, task.scenario_sha256, task.scenario_text)
        controller = make_suite_controller(task.controller, task.options)
        if task.learned_state is not None:
            controller.load_state(task.learned_state)
        result = run_episode(
            scenario,
            controller,
            disturbance=task.disturbance,
            settings=RunSettings(duration=task.duration, coupling=task.coupling),
            rng=task.seed,
            episodic=task.episodic,
        )
        return {**head, **result.to_dict(), "reproduce": _reproduce(task)}
    except Exception as exc:  # noqa: BLE001 - a failing run is a result, not a crash
        try:
            drawn: object = _drawn_disturbance(task.disturbance, task.seed, task.coupling)
        except Exception:  # noqa: BLE001
            drawn = _drawn_disturbance(task.disturbance, task.seed, task.coupling)
        return _error_record(task, f"{type(exc).__name__}: {exc}", type(exc).__name__, drawn)


def _error_record(task: _RunTask, message: str, kind: str, drawn: object) -> dict[str, object]:
    return {
        "run": task.run,
        "status": "error",
        "seed": task.seed,
        "scenario": Path(task.scenario_path).stem,
        "controller": task.controller,
        "disturbance": drawn,
        "error": message,
        "error_type": kind,
        "reproduce": _reproduce(task),
    }


def _ignore_interrupts() -> None:
    """Worker initialiser: Ctrl-C is the driver's to handle (it stops the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# --- JSON ---------------------------------------------------------------------------------
def _plain(value: object) -> object:
    """JSON-ready plain data: numpy to Python, non-finite floats to null."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _line(record: Mapping[str, object]) -> str:
    return json.dumps(_plain(record), allow_nan=False, separators=(",", ":")) + "\n"


def _atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``."""
    temporary = path.with_name(f".{path.name}.tmp")
    with open(temporary, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def strip_timings(value: object) -> object:
    """``value`` without the :data:`TIMING_KEYS` (at any depth): what reruns must reproduce."""
    if isinstance(value, dict):
        return {k: strip_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [strip_timings(v) for v in value]
    return value


def read_results(path: str | Path, *, repair: bool = False) -> list[dict[str, object]]:
    """Read ``results.jsonl``; a torn last line (an interrupted write) is dropped, and cut
    from the file if ``repair``. A damaged line elsewhere raises :class:`SuiteError`."""
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    records: list[dict[str, object]] = []
    good_end = 0
    for number, raw in enumerate(lines, start=1):
        last = number == len(lines)
        if not raw.strip():
            good_end += len(raw) + (0 if last else 1)
            continue
        try:
            record = json.loads(raw)
            if last or not isinstance(record, dict) or not isinstance(record.get("run"), int):
                raise ValueError("incomplete")
        except ValueError:
            if last or number == len(lines) - 1 and lines[-1] == b"":
                break  # torn tail
            raise SuiteError(
                f"{path}: line {number} is not a run record; the file was edited or damaged "
                "(remove that line, or start a new --out folder)"
            ) from None
        records.append(record)
        good_end += len(raw) + 1
    if repair and good_end < len(data):
        with open(path, "r+b") as handle:
            handle.truncate(good_end)
    return records


# --- episodic learning, once per scenario and learner settings ----------------------------
def _default_policy_cache() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mtepp" / "policies"


def _learner_settings(controller: Controller) -> object:
    settings = getattr(controller, "learner_settings", None)
    if callable(settings):
        return settings()
    config = getattr(controller, "config", None)
    return repr(config) if config is not None else None


def _learn_once(
    config: SuiteConfig,
    scenario: Scenario,
    scenario_sha256: str,
    *,
    cache_dir: Path,
    relearn: bool,
) -> tuple[Mapping[str, object] | None, dict[str, object]]:
    """For an episodic suite whose controller can export what it learned
    (``export_state() -> dict`` and ``load_state(dict)``), learn once and cache the state in
    ``cache_dir`` under a key of the scenario's hash, the controller, its options and learner
    settings, the learning wind and the seed. Returns ``(state or None, info)``."""
    controller = make_suite_controller(config.controller, config.options)
    if not (
        callable(getattr(controller, "export_state", None))
        and callable(getattr(controller, "load_state", None))
    ):
        return None, {
            "mode": "per-run",
            "reason": (
                f"controller {config.controller!r} has no export_state/load_state: every run "
                "learns on its own"
            ),
        }
    learn_spec = config.learn_disturbance or scenario.wind or "none"
    key_data = {
        "scenario_sha256": scenario_sha256,
        "controller": config.controller,
        "options": asdict(config.options),
        "learner": _learner_settings(controller),
        "learn_disturbance": parse_disturbance(learn_spec).canonical,
        "coupling": config.coupling,
        "seed": int(config.seed),
    }
    key = hashlib.sha256(json.dumps(key_data, sort_keys=True, default=str).encode()).hexdigest()
    path = (
        cache_dir / f"{Path(config.scenario).stem}-{config.controller.replace(':', '_')}-"
        f"{key[:16]}.json"
    )
    info: dict[str, object] = {"mode": "cached", "cache_file": str(path), "key": key}
    if path.is_file() and not relearn:
        try:
            stored = json.loads(path.read_text())
            if stored.get("key") == key:
                return stored["state"], {
                    **info,
                    "reused": True,
                    "learning_wall_time_s": stored["learning_wall_time_s"],
                }
        except (ValueError, KeyError):
            pass  # a damaged cache file is relearned and replaced
    wind = parse_disturbance(learn_spec).draw(np.random.default_rng([int(config.seed), 1]))
    simulator = HarnessSimulator(scenario, wind, coupling=config.coupling)
    started = wallclock.perf_counter()
    controller.reset(
        scenario.problem, rng=np.random.default_rng([int(config.seed), 2]), simulator=simulator
    )
    learning = wallclock.perf_counter() - started
    state = _plain(controller.export_state())
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        _atomic_write(
            path,
            json.dumps(
                {
                    "key": key,
                    "settings": key_data,
                    "state": state,
                    "learning_wall_time_s": learning,
                },
                default=str,
            )
            + "\n",
        )
    except OSError as exc:
        info["cache_error"] = f"could not write {path}: {exc}"
    return state, {
        **info,
        "reused": False,
        "episodes": simulator.episodes,
        "learning_wall_time_s": learning,
    }


# --- executors ----------------------------------------------------------------------------
def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _InProcess:
    """``--workers 1``: runs in the driver, one after another (no process start-up)."""

    def map_unordered(self, tasks: Sequence[_RunTask]) -> Iterator[dict[str, object]]:
        for task in tasks:
            yield _execute(task)

    def close(self) -> None:
        pass


class _LocalPool:
    """``--workers K``: a spawn-context process pool (MuJoCo and FCL are not fork-safe and
    FCL holds the GIL, so processes, started fresh). A dead worker breaks the pool: it is
    restarted and the unfinished runs resubmitted; a run in flight during two breaks is
    recorded as an error."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.pool = self._start()

    def _start(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_ignore_interrupts,
        )

    def map_unordered(self, tasks: Sequence[_RunTask]) -> Iterator[dict[str, object]]:
        queue = list(reversed(tasks))
        breaks: dict[int, int] = {}
        in_flight: dict[cf.Future, _RunTask] = {}
        limit = 4 * self.workers
        while queue or in_flight:
            while queue and len(in_flight) < limit:
                task = queue.pop()
                in_flight[self.pool.submit(_execute, task)] = task
            done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
            broken: list[_RunTask] = []
            for future in done:
                task = in_flight.pop(future)
                try:
                    yield future.result()
                except cf.process.BrokenProcessPool:
                    broken.append(task)
            if broken:
                broken += list(in_flight.values())
                in_flight.clear()
                self.pool.shutdown(wait=False, cancel_futures=True)
                self.pool = self._start()
                for task in broken:
                    breaks[task.run] = breaks.get(task.run, 0) + 1
                    if breaks[task.run] >= 2:
                        yield _error_record(
                            task,
                            "WorkerDied: the worker process died twice while running this "
                            "run (out of memory, a crash in native code, or killed)",
                            "WorkerDied",
                            _drawn_disturbance(task.disturbance, task.seed, task.coupling),
                        )
                    else:
                        queue.append(task)

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)


class _DaskPool:
    """``--executor dask://HOST:PORT``: runs on an existing Dask distributed scheduler; results
    come back to the driver, which alone writes the files."""

    def __init__(self, address: str, *, timeout: float = 3.0) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise SuiteError(
                "--executor dask:// needs dask and distributed (pip install 'mtepp[cluster]')"
            ) from None
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise SuiteError(
                f"--executor: cannot reach the Dask scheduler at {address} within {timeout:g} s "
                f"({type(exc).__name__}); start one (dask scheduler) or check HOST:PORT"
            ) from None
        self.limit = max(4, 4 * sum(self.client.nthreads().values()))

    def map_unordered(self, tasks: Sequence[_RunTask]) -> Iterator[dict[str, object]]:
        from distributed import as_completed

        queue = list(reversed(tasks))
        by_key: dict[str, _RunTask] = {}

        def submit() -> object:
            task = queue.pop()
            future = self.client.submit(_execute, task, pure=False)
            by_key[future.key] = task
            return future

        pending = as_completed(
            [submit() for _ in range(min(self.limit, len(queue)))], loop=self.client.loop
        )
        for future in pending:
            task = by_key.pop(future.key)
            try:
                yield future.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost connection, ...
                yield _error_record(
                    task,
                    f"{type(exc).__name__}: {exc}",
                    type(exc).__name__,
                    _drawn_disturbance(task.disturbance, task.seed, task.coupling),
                )
            if queue:
                pending.add(submit())

    def close(self) -> None:
        self.client.close()


def _executor(executor: str, workers: int | None) -> _InProcess | _LocalPool | _DaskPool:
    if executor == "local":
        count = _default_workers() if workers is None else workers
        if count < 1:
            raise SuiteError(f"--workers must be at least 1; got {count}")
        return _InProcess() if count == 1 else _LocalPool(count)
    if executor.startswith("dask://"):
        return _DaskPool("tcp://" + executor.removeprefix("dask://"))
    if executor.startswith(("tcp://", "tls://", "inproc://")):
        return _DaskPool(executor)
    raise SuiteError(f"--executor must be 'local' or 'dask://HOST:PORT'; got {executor!r}")


# --- the suite ----------------------------------------------------------------------------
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
            _atomic_write(summary_path, json.dumps(_plain(summary), indent=2) + "\n")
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


# --- reports and the command --------------------------------------------------------------
def _write_plots(out: Path, records: Sequence[Mapping[str, object]]) -> list[Path]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SuiteError("--plots needs matplotlib (pip install matplotlib)") from None
    ok = [r for r in records if r.get("status") == "ok" and r.get("worst_margin") is not None]
    folder = out / "plots"
    folder.mkdir(exist_ok=True)
    paths = []
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    margins = [r["worst_margin"] for r in ok]
    left.hist(margins, bins=min(40, max(5, len(ok) // 5)))
    left.axvline(0.0, color="red")
    left.set(xlabel="worst margin  min separation - r_s (m)", ylabel="runs")
    direction = [r["disturbance"].get("direction") for r in ok]
    speed = [r["disturbance"].get("speed") for r in ok]
    if all(d is not None for d in direction) and ok:
        scatter = right.scatter(direction, margins, c=speed, s=10)
        figure.colorbar(scatter, ax=right, label="wind speed (m/s)")
        right.set(xlabel="wind direction (rad)", ylabel="worst margin (m)")
    else:
        right.hist([r["J_team"] for r in ok if r.get("J_team") is not None], bins=30)
        right.set(xlabel="J_team", ylabel="runs")
    figure.tight_layout()
    paths.append(folder / "margins.png")
    figure.savefig(paths[-1], dpi=120)
    plt.close(figure)
    return paths


def _montecarlo_command(args: argparse.Namespace) -> int:
    from harness.controllers import UnknownControllerError
    from harness.disturbance import DisturbanceError
    from harness.scenario import ScenarioError

    try:
        config = SuiteConfig(
            scenario=args.file,
            runs=args.runs,
            disturbance=args.disturbance,
            coupling=args.coupling,
            controller=args.controller,
            seed=args.seed,
            duration=args.duration,
            episodes=args.episodes,
            safety_filter=args.safety_filter,
            learn_disturbance=args.learn_disturbance,
        )
        out = Path(args.out or f"montecarlo-{Path(args.file).stem}-seed{args.seed}")
        summary = run_suite(
            config,
            out=out,
            workers=args.workers,
            executor=args.executor,
            progress=not args.quiet,
            retry_errors=args.retry_errors,
            relearn=args.relearn,
            policy_cache=args.policy_cache,
        )
    except ScenarioError as exc:
        for finding in exc.findings:
            if finding.severity == "error":
                print(f"{exc.path}: {finding}", file=sys.stderr)
        return 2
    except (SuiteError, DisturbanceError, UnknownControllerError) as exc:
        print(f"mtepp: error: {exc}", file=sys.stderr)
        return 2
    print(format_summary(summary))
    print(f"wrote {out / 'results.jsonl'} and {out / 'summary.json'}")
    if args.plots:
        for path in _write_plots(out, read_results(out / "results.jsonl")):
            print(f"wrote {path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mtepp montecarlo`` to the CLI's subcommands."""
    parser = subparsers.add_parser(
        "montecarlo",
        help="run a Monte Carlo suite over disturbance draws",
        description="Run N episodes of a controller under N draws of a disturbance, resumable, "
        "in parallel; write DIR/results.jsonl (a line per run) and DIR/summary.json "
        "(success and collision rates with an exact 95%% bound, safety margins, costs).",
        epilog=DISTURBANCE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE")
    parser.add_argument("--runs", type=whole_number(1), required=True, metavar="N")
    parser.add_argument("--disturbance", required=True, metavar="SPEC")
    parser.add_argument("--coupling", default="current", choices=COUPLINGS)
    parser.add_argument(
        "--controller",
        default="irl",
        metavar="NAME",
        help="registered name (irl: the learning planner, default; pd, cbf, orca) or "
        "package.module:factory",
    )
    parser.add_argument("--seed", type=whole_number(0), default=0, metavar="S")
    parser.add_argument("--duration", type=positive_number, default=80.0, metavar="SECONDS")
    parser.add_argument(
        "--out", metavar="DIR", help="suite folder (default montecarlo-<scenario>-seed<S>)"
    )
    parser.add_argument(
        "--workers",
        type=whole_number(1),
        metavar="K",
        help="local processes (default: all cores; 1 runs in this process)",
    )
    parser.add_argument("--executor", default="local", metavar="local|dask://HOST:PORT")
    parser.add_argument(
        "--episodes",
        type=whole_number(1),
        metavar="K",
        help="episodic learning over K simulated episodes (learned once, cached)",
    )
    parser.add_argument(
        "--learn-disturbance",
        metavar="SPEC",
        help="wind of the learning session (default: the scenario's mtepp_wind)",
    )
    parser.add_argument("--relearn", action="store_true", help="ignore the policy cache")
    parser.add_argument(
        "--policy-cache",
        metavar="DIR",
        help="learned-state cache (default ~/.cache/mtepp/policies)",
    )
    parser.add_argument("--safety-filter", action="store_true")
    parser.add_argument(
        "--retry-errors", action="store_true", help="rerun the runs recorded as errors"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--plots", action="store_true", help="write DIR/plots/margins.png")
    parser.set_defaults(handler=_montecarlo_command)
