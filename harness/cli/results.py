"""What ``mtepp run`` prints and writes: the short result table and standard JSON."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from harness.cli.outputs import STDOUT

if TYPE_CHECKING:
    from harness.runner import EpisodeResult

__all__ = ["format_result", "write_json"]


def _format_time(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def _short(value: object) -> str:
    return format(value, ".4g") if isinstance(value, float) else str(value)


def _fault_line(fault: dict) -> str:
    """One drawn fault in words: ``degrade:0.7 (robot_2, drawn)``."""
    drawn = []
    if "robot_name" in fault:
        drawn.append(f"{fault['robot_name']}{', drawn' if fault.get('robot_drawn') else ''}")
    if fault.get("kind") == "stop":
        stopped = fault.get("stopped_at")
        drawn.append(
            f"stops at {fault['time']:.2f} s"
            + (f", stopped at {stopped:.2f} s" if stopped is not None else ", run ended first")
        )
    if fault.get("kind") == "drop":
        drawn.append(f"{fault['dropped']} observations dropped")
    return fault["spec"] + (f" ({'; '.join(drawn)})" if drawn else "")


def format_result(result: EpisodeResult) -> str:
    """The short table ``mtepp run`` prints."""
    data = result.to_dict()
    lines = [
        f"scenario {data['scenario']}  controller {data['controller']}  "
        f"wind {data['disturbance']['spec']} ({data['disturbance']['coupling']})",
    ]
    for fault in data.get("faults", ()):
        lines.append(f"fault {_fault_line(fault)}")
    lines += [
        f"{'robot':<12}{'arrived':>8}{'T (s)':>10}",
    ]
    for name, arrived, t in zip(data["robots"], data["arrived"], data["arrival_times"]):
        lines.append(f"{name:<12}{'yes' if arrived else 'NO':>8}{_format_time(t):>10}")

    def number(value: object, fmt: str = ".2f") -> str:
        return "-" if value is None else format(value, fmt)

    lines += [
        f"J_team {number(data['J_team'])}   J_per_robot {number(data['J_per_robot'])}   "
        f"V {number(data['V'])}   |J-V|/J team {number(data['gap_team'], '.1%')}, "
        f"per robot {number(data['gap_per_robot'], '.1%')}",
        f"min separation {number(data['min_separation'])} m (safety distance "
        f"{data['safety_distance']:g} m, worst margin {number(data['worst_margin'])} m)   "
        f"violations {data['violations']}",
    ]
    if data.get("obstacles"):
        worst = data["worst_obstacle"]
        lines.append(
            f"min obstacle clearance {number(data['min_obstacle_clearance'])} m"
            + (f" ({worst[0]} at {worst[1]})" if worst else "")
            + f" of {data['obstacles']} obstacle(s)   obstacle violations "
            f"{data['obstacle_violations']}"
        )
    lines += [
        f"max |u| {data['max_abs_u']:.3f} (bound {data['input_bound']:g})   "
        f"wall time {data['wall_time_s']:.2f} s",
    ]
    learner = data["learner"]
    if learner and learner.get("mode") not in (None, "none"):
        shown = ("mode", "time_cost", "converged", "iterations", "weight_change", "basis_size")
        fields = [f"{key} {_short(learner[key])}" for key in shown if key in learner]
        lines.append("learner: " + ", ".join(fields))
        if learner.get("reason"):
            lines.append(f"  {learner['reason']}")
    return "\n".join(lines)


def _json_default(value: object) -> object:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _clean(value: object) -> object:
    """Non-finite floats become null so the JSON is standard."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def write_json(path: str | Path, payload: dict) -> None:
    """Write ``payload`` as standard JSON (``NaN``/``inf`` as null); ``"-"`` is stdout."""
    text = json.dumps(_clean(payload), indent=2, default=_json_default, allow_nan=False) + "\n"
    if str(path) == STDOUT:
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        Path(path).write_text(text)
