"""Reproduce the offline optimum's reference numbers of ``DESIGN.md`` and print one table.

Every row is one solve of :func:`mtepp.optimum.reference.solve_reference` (or the closed-form
minimum time) with the ratio of the value to the number recorded in ``DESIGN.md``; rows
within 0.5 % are marked ``ok``.

Examples
--------
python bench/reference.py                 # every row (about a minute)
python bench/reference.py --nodes 200     # a finer grid
python bench/reference.py --json out.json # also write the rows
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mtepp.optimum.reference import minimum_time_closed_form, solve_reference  # noqa: E402
from mtepp.problem import TeamProblem  # noqa: E402

STARTS = [(185.0, 160.0), (0.0, 160.0), (90.0, 150.0)]
GOALS = [(0.0, 0.0), (185.0, 0.0), (0.0, 60.0)]
WIND = (2.0, 2.0)
TOLERANCE = 5e-3


def _rows(nodes: int) -> list[dict]:
    team = TeamProblem(starts=STARTS, goals=GOALS)
    rows: list[dict] = []

    def add(
        case: str,
        quantity: str,
        value: float,
        target: float | None,
        result=None,
        tolerance: float = TOLERANCE,
    ) -> None:
        row = {"case": case, "quantity": quantity, "value": value, "target": target}
        row["ratio"] = None if target is None else value / target
        row["tolerance"] = tolerance
        if result is not None:
            row.update(
                converged=result.converged,
                starts=result.starts,
                best_hits=result.best_hits,
                min_separation=result.min_separation,
                dip=result.grid["worst_between_node_dip_m"],
                intervals=result.grid["intervals"],
                time_s=result.solve_time_s,
            )
        rows.append(row)

    r = solve_reference(team, wind=WIND, accounting="team", nodes=nodes)
    add("paper, team", "J*", r.J, 70.47, r)
    add("paper, team", "T*", r.T, 50.74)
    add("paper, team", "energy", r.energy, 19.73)
    # "about 0.70": the peak of piecewise-constant inputs still grows slowly with the grid.
    add("paper, team", "max |u|", r.max_abs_u, 0.70, tolerance=0.02)

    r = solve_reference(team, wind=WIND, accounting="per-robot", nodes=nodes)
    add("paper, per-robot", "J*", r.J, 153.30, r)
    for k, target in enumerate((39.7, 41.8, 29.7)):
        add("paper, per-robot", f"T_{k + 1}", r.arrival_times[k], target)
    add("paper, per-robot", "energy", r.energy, None)

    r = solve_reference(team, wind=WIND, accounting="team", nodes=nodes, final_time=40.0)
    add("paper, team, T = 40 s", "J", r.J, 76.80, r)
    r = solve_reference(team, wind=WIND, accounting="team", nodes=nodes, collision_avoidance=False)
    add("paper, team, no collision avoidance", "J*", r.J, 69.76, r)
    r = solve_reference(team, wind=(0.0, 0.0), accounting="team", nodes=nodes)
    add("paper, team, no wind", "J*", r.J, 63.56, r)

    for k, (target, arrival) in enumerate(((57.12, 41.2), (51.50, None), (43.04, None))):
        alone = TeamProblem(starts=[STARTS[k]], goals=[GOALS[k]])
        r = solve_reference(alone, wind=WIND, accounting="per-robot", nodes=nodes)
        add(f"robot {k + 1} alone", "J*", r.J, target, r)
        add(f"robot {k + 1} alone", "arrival", r.arrival_times[0], arrival)

    for k, target in enumerate((29.35, 27.46, 21.18)):
        closed = minimum_time_closed_form(STARTS[k], GOALS[k], WIND, 1.0)
        add(f"robot {k + 1} min time", "closed form", closed, target)
        fast = TeamProblem(starts=[STARTS[k]], goals=[GOALS[k]], energy_weight=1e-6)
        r = solve_reference(fast, wind=WIND, accounting="team", nodes=nodes)
        add(f"robot {k + 1} min time", "solver (P = 1e-6)", r.T, closed, r)
    return rows


def _within(row: dict) -> bool:
    return abs(row["ratio"] - 1) <= row["tolerance"]


def _fmt(value, spec: str) -> str:
    if value is None or value == float("inf"):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    return format(value, spec)


def _print(rows: list[dict]) -> None:
    header = (
        f"{'case':<38} {'quantity':<18} {'value':>9} {'target':>8} {'ratio':>7} {'':>3} "
        f"{'conv':>4} {'hits':>6} {'min d':>7} {'dip':>6} {'K':>4} {'time s':>7}"
    )
    print(header)
    print("-" * len(header))
    for row in rows:
        ok = "" if row["ratio"] is None else ("ok" if _within(row) else "!!")
        hits = "" if "starts" not in row else f"{row['best_hits']}/{row['starts']}"
        print(
            f"{row['case']:<38} {row['quantity']:<18} {row['value']:>9.3f} "
            f"{_fmt(row['target'], '8.2f'):>8} {_fmt(row['ratio'], '7.4f'):>7} {ok:>3} "
            f"{_fmt(row.get('converged'), ''):>4} {hits:>6} "
            f"{_fmt(row.get('min_separation'), '7.3f'):>7} {_fmt(row.get('dip'), '6.3f'):>6} "
            f"{_fmt(row.get('intervals'), 'd'):>4} {_fmt(row.get('time_s'), '7.1f'):>7}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=120, help="shooting intervals per solve")
    parser.add_argument("--json", metavar="OUT", help="also write the rows as JSON")
    args = parser.parse_args(argv)
    clock = time.perf_counter()
    rows = _rows(args.nodes)
    _print(rows)
    n_checked = sum(r["ratio"] is not None for r in rows)
    bad = [r for r in rows if r["ratio"] is not None and not _within(r)]
    print(
        f"\n{n_checked - len(bad)}/{n_checked} checked values within {TOLERANCE:.1%} of their "
        f"targets (max |u|: 2 %); wall time {time.perf_counter() - clock:.0f} s.\n"
        "min d: exact smallest separation incl. between nodes (r_s = 30 m); dip: its worst "
        "shortfall below the constrained points; hits: starts reaching the best / starts."
    )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
