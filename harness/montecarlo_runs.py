"""One run of a Monte Carlo suite: its seed, its drawn disturbance, and its execution.

:func:`run_seed` gives run ``k`` of a suite its own seed. ``_RunTask`` is everything a worker
needs for one run (picklable), and ``_execute`` runs it, in the driver or in a worker, turning
any exception into an ``"error"`` record (``_error_record``) that carries the disturbance the
run would have drawn (``_drawn_disturbance``) and the ``mtepp run`` command that replays it.
"""

from __future__ import annotations

import hashlib
import shlex
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from harness.controllers import ControllerOptions
from harness.disturbance import parse_disturbance
from harness.montecarlo_config import make_suite_controller
from harness.runner import RunSettings, run_episode
from harness.scenario import Scenario, load_scenario

__all__ = ["run_seed"]


def run_seed(seed: int, run: int) -> int:
    """The seed of run ``run`` of a suite seeded ``seed``: 63 bits of
    ``numpy.random.SeedSequence([seed, run])``, independent streams for every run, usable as
    ``mtepp run --seed``."""
    state = np.random.SeedSequence([int(seed), int(run)]).generate_state(1, dtype=np.uint64)[0]
    return int(state >> np.uint64(1))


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
