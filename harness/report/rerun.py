"""The runs of a suite worth looking at, done again with a video, plots and an MCAP log.

:func:`choose_runs` picks them from the records:

``worst``
    the run with the smallest safety margin and the run with the highest ``J_per_robot``;
``failures``
    every run that crossed ``r_s``, left a robot away from its goal, or raised an error;
``all``
    every run.

Each choice is capped at ``limit`` runs (the worst first). :func:`render_runs` does each chosen
run again from the suite's configuration and the run's seed (:func:`harness.suite.suite_tasks`:
the same task a worker ran, so the same record, wherever the run first ran) into
``DIR/runs/run-<k>/``: ``run.json`` (the record), ``run.mcap``, ``video.mp4``, ``still.png``
(the frame at the closest approach) and ``plots/``. A run whose ``run.json`` is already there is
skipped: rendering resumes like the suite.
"""

from __future__ import annotations

import json
import shlex
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from harness.jsondata import jsonable
from harness.log.writer import McapLogger
from harness.suite import SuiteConfig, strip_timings, suite_tasks
from harness.suite.runs import reproduce_command, run_task
from harness.view.plots import write_run_plots
from harness.view.render import Frames, render_run

__all__ = [
    "RENDER_CHOICES",
    "ChosenRun",
    "choose_runs",
    "render_runs",
    "run_folder",
    "same_record",
]

RENDER_CHOICES = ("worst", "failures", "all")
"""What ``--render`` takes."""


@dataclass(frozen=True)
class ChosenRun:
    """A run to render and why (``"smallest margin"``, ``"crossed r_s"``, ...)."""

    run: int
    reasons: tuple[str, ...]


def _failures(record: Mapping[str, object]) -> list[str]:
    if record.get("status") != "ok":
        return [f"error: {record.get('error_type') or 'raised'}"]
    reasons = []
    if int(record.get("violations") or 0) > 0:
        reasons.append("crossed r_s")
    if not record.get("all_arrived"):
        reasons.append("not every robot home")
    if record.get("finite_costs") is False:
        reasons.append("non-finite cost")
    return reasons


def choose_runs(
    records: Sequence[Mapping[str, object]], choice: str, *, limit: int
) -> list[ChosenRun]:
    """The runs ``choice`` selects (module table), at most ``limit``, worst first.

    Raises
    ------
    ValueError
        An unknown ``choice`` or a ``limit`` below 1.
    """
    if choice not in RENDER_CHOICES:
        raise ValueError(f"--render must be one of {', '.join(RENDER_CHOICES)}; got {choice!r}")
    if limit < 1:
        raise ValueError(f"--render-limit must be at least 1; got {limit}")
    ok = [r for r in records if r.get("status") == "ok"]
    by_margin = sorted(
        (r for r in ok if r.get("worst_margin") is not None),
        key=lambda r: (float(r["worst_margin"]), int(r["run"])),
    )
    chosen: dict[int, list[str]] = {}
    if choice == "worst":
        if by_margin:
            chosen.setdefault(int(by_margin[0]["run"]), []).append("smallest margin")
        costly = [r for r in ok if r.get("J_per_robot") is not None]
        if costly:
            top = max(costly, key=lambda r: (float(r["J_per_robot"]), -int(r["run"])))
            chosen.setdefault(int(top["run"]), []).append("highest J_per_robot")
    elif choice == "failures":
        failing = [(r, _failures(r)) for r in records]
        failing = [(r, why) for r, why in failing if why]
        margin = {int(r["run"]): float(r["worst_margin"]) for r in by_margin}
        failing.sort(
            key=lambda item: (margin.get(int(item[0]["run"]), -float("inf")), int(item[0]["run"]))
        )
        for record, why in failing:
            chosen[int(record["run"])] = why
    else:
        for record in sorted(records, key=lambda r: int(r["run"])):
            chosen[int(record["run"])] = _failures(record) or ["every run"]
    return [ChosenRun(run, tuple(why)) for run, why in list(chosen.items())[:limit]]


def run_folder(out: Path, run: int) -> Path:
    """``DIR/runs/run-<k>/``."""
    return Path(out) / "runs" / f"run-{run}"


def _still(scenario, result, path: Path, *, width: int, height: int) -> None:
    """The frame at the run's closest approach (the start for a single robot)."""
    from PIL import Image

    time = result.safety.worst_time if result.safety.worst_time is not None else 0.0
    with Frames(
        scenario, result.trajectory, width=width, height=height, title=result.controller
    ) as frames:
        Image.fromarray(frames.frame(float(time))).save(path)


def render_runs(
    config: SuiteConfig,
    out: str | Path,
    chosen: Sequence[ChosenRun],
    *,
    video_speed: float = 4.0,
    width: int = 640,
    height: int = 480,
    policy_cache: str | Path | None = None,
    announce: Callable[[str], None] | None = None,
) -> list[Path]:
    """Do each chosen run again into :func:`run_folder` (module docstring); return the folders.

    A run already rendered (its ``run.json`` exists) is not done again.

    Raises
    ------
    harness.view.backend.RenderError
        No headless OpenGL backend (check before the suite with
        :func:`harness.view.backend.gl_backend`).
    """
    out = Path(out)
    todo = [c for c in chosen if not (run_folder(out, c.run) / "run.json").is_file()]
    runs = [c.run for c in todo]
    tasks = {t.run: t for t in suite_tasks(config, runs, policy_cache=policy_cache)}
    folders = []
    for choice in chosen:
        folder = run_folder(out, choice.run)
        folders.append(folder)
        if choice not in todo:
            continue
        if announce is not None:
            announce(f"rendering run {choice.run} ({', '.join(choice.reasons)}) into {folder}")
        folder.mkdir(parents=True, exist_ok=True)
        task = tasks[choice.run]
        scenario = task.source.load()
        command = shlex.split(reproduce_command(task))
        logger = McapLogger(folder / "run.mcap", scenario, command=command)
        result = None
        try:
            record, result = run_task(task, observers=[logger])
        finally:
            logger.close(result)
        record = {**record, "render_reasons": list(choice.reasons)}
        if result is not None:
            write_run_plots(scenario, result, folder / "plots")
            render_run(
                scenario,
                result,
                video=str(folder / "video.mp4"),
                frames_dir=None,
                width=width,
                height=height,
                fps=10,
                speed=video_speed,
            )
            _still(scenario, result, folder / "still.png", width=width, height=height)
        # written last: its presence means the folder is complete
        (folder / "run.json").write_text(json.dumps(jsonable(record), indent=2) + "\n")
    return folders


def same_record(rendered: Mapping[str, object], record: Mapping[str, object]) -> bool:
    """Whether a rendered run's record is the suite's record, apart from timings."""
    mine = {k: v for k, v in rendered.items() if k != "render_reasons"}
    return strip_timings(jsonable(mine)) == strip_timings(jsonable(dict(record)))
