"""Episodic Monte Carlo suites: learn once per scenario and learner settings, then cache.

``learn_once`` runs the one learning session of an episodic suite (``--episodes``) for a
controller that can export what it learned, and keeps the state in the policy cache
(``default_policy_cache``: ``$XDG_CACHE_HOME/mtepp/policies``) for later suites.
"""

from __future__ import annotations

import hashlib
import json
import os
import time as wallclock
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path

import numpy as np

from harness.controllers import make_controller
from harness.jsondata import jsonable
from harness.runner import HarnessSimulator
from harness.scenario import Scenario
from harness.suite.config import SuiteConfig
from harness.suite.results import atomic_write
from harness.wind import parse_disturbance
from mtepp.interface import Controller, LearnsOnce

__all__ = [
    "default_policy_cache",
    "learn_once",
]


def default_policy_cache() -> Path:
    """The folder of learned states: ``$XDG_CACHE_HOME/mtepp/policies`` (else ``~/.cache``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mtepp" / "policies"


def _learner_settings(controller: Controller) -> object:
    settings = getattr(controller, "learner_settings", None)
    if callable(settings):
        return settings()
    config = getattr(controller, "config", None)
    return repr(config) if config is not None else None


def learn_once(
    config: SuiteConfig,
    scenario: Scenario,
    scenario_sha256: str,
    *,
    cache_dir: Path,
    relearn: bool,
) -> tuple[Mapping[str, object] | None, dict[str, object]]:
    """For an episodic suite whose controller can export what it learned
    (:class:`mtepp.interface.LearnsOnce`: ``export_state`` and ``load_state``), learn once and
    cache the state in ``cache_dir`` under a key of the scenario's hash, the controller, its
    options and learner settings, the learning wind and the seed. Returns ``(state or None, info)``.
    """
    controller = make_controller(config.controller, config.options)
    if not isinstance(controller, LearnsOnce):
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
    state = jsonable(controller.export_state())
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        atomic_write(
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
