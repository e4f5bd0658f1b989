"""Robustness of the team learner: Monte Carlo suites per scenario and pair-term setting.

    python bench/robustness.py [--scenarios models/a.xml ...] [--runs 40] [--seed 0]
        [--disturbance random-constant:max_speed=2] [--coupling current] [--duration 80]
        [--pair '{"urgency_price": 0}' ...] [--markdown] [--out DIR]

Runs one suite (``harness.suite.run_suite``, IRL online, the wind drawn per run and hidden
from the learner) for every scenario and every ``--pair`` setting (JSON fields of
:class:`mtepp.irl.team.PairTerm` changed from the shipped defaults; ``{}`` is the shipped learner)
and prints one row each: runs that violate ``r_s``, runs where some robot did not arrive, the worst
and 1 % / 50 % margins, the mean ``J_per_robot`` over the runs where every robot arrived (``-``
when none did) and the wall time. Suites stream to
``--out`` (default a temporary folder) and resume from it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from harness.controllers import ControllerOptions  # noqa: E402
from harness.suite import SuiteConfig, read_results, run_suite  # noqa: E402
from mtepp.interface import Controller  # noqa: E402
from mtepp.irl.pair_term import PairTerm, PairTermError  # noqa: E402

PAIR_ENVIRONMENT = "MTEPP_BENCH_PAIR"
SCENARIOS = ["paper_three_robots", "two_robot_head_on", "four_robot_crossing", "eight_robot_swap"]


def irl(options: ControllerOptions) -> Controller:
    """The shipped IRL controller with the pair-term fields of ``$MTEPP_BENCH_PAIR`` changed
    (the suite's workers import this module by name: ``robustness:irl``)."""
    from mtepp.irl.team import TeamConfig, TeamIRLController

    pair = PairTerm(**json.loads(os.environ.get(PAIR_ENVIRONMENT, "{}")))
    return TeamIRLController(episodes=options.episodes, team=TeamConfig(pair=pair))


def _row(scenario: str, pair: str, records: list[dict], wall: float) -> dict[str, object]:
    margins = sorted(r["worst_margin"] for r in records if r.get("worst_margin") is not None)
    costs = [r["J_per_robot"] for r in records if r.get("J_per_robot") is not None]

    def quantile(p: float) -> float:
        return margins[min(int(p * len(margins)), len(margins) - 1)]

    return {
        "scenario": scenario,
        "pair": pair,
        "runs": len(records),
        "violating": sum(1 for r in records if r.get("violations")),
        "not_arrived": sum(1 for r in records if not r.get("all_arrived")),
        "errors": sum(1 for r in records if r.get("status") != "ok"),
        "worst_margin": margins[0] if margins else None,
        "margin_1pct": quantile(0.01) if margins else None,
        "margin_median": quantile(0.5) if margins else None,
        "mean_J_per_robot": sum(costs) / len(costs) if costs else None,
        "wall_s": wall,
    }


def _number(value: float | None) -> str:
    """Two decimals, or ``-`` when no run gave the number (e.g. no run arrived: no cost)."""
    return "-" if value is None else f"{value:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=[str(ROOT / "models" / f"{name}.xml") for name in SCENARIOS],
    )
    parser.add_argument(
        "--pair",
        nargs="+",
        default=["{}"],
        help="JSON PairTerm changes, one suite per value ('{}': shipped)",
    )
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--disturbance", default="random-constant:max_speed=2")
    parser.add_argument("--coupling", default="current", choices=["current", "force"])
    parser.add_argument("--duration", type=float, default=80.0, help="seconds per run")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--out", default=None, help="folder for the suites (default: temporary)")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    for text in args.pair:
        try:
            fields = json.loads(text)
        except json.JSONDecodeError as error:
            parser.error(f"--pair {text!r} is not JSON ({error}); e.g. '{{\"urgency_price\": 0}}'")
        if not isinstance(fields, dict):
            parser.error(f"--pair {text!r} must be a JSON object, e.g. '{{\"urgency_price\": 0}}'")
        try:  # check here, once, not in every run of every suite
            PairTerm(**fields)
        except (TypeError, PairTermError) as error:
            parser.error(f"--pair {text!r}: {error} (fields: see mtepp.irl.pair_term.PairTerm)")
    # spawned workers import `robustness:irl` and read the setting from the environment
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).resolve().parent), str(ROOT), os.environ.get("PYTHONPATH", "")]
    )
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="mtepp-robustness-"))
    rows = []
    for scenario in args.scenarios:
        for text in args.pair:
            os.environ[PAIR_ENVIRONMENT] = text
            label = "".join(c if c.isalnum() else "_" for c in text).strip("_") or "shipped"
            out = base / f"{Path(scenario).stem}-{label}-seed{args.seed}"
            config = SuiteConfig(
                scenario=scenario,
                runs=args.runs,
                disturbance=args.disturbance,
                coupling=args.coupling,
                controller="robustness:irl",
                seed=args.seed,
                duration=args.duration,
            )
            started = time.perf_counter()
            run_suite(config, out=out, workers=args.workers, relearn=True)
            rows.append(
                _row(
                    Path(scenario).stem,
                    text,
                    read_results(out / "results.jsonl"),
                    time.perf_counter() - started,
                )
            )
            print(json.dumps(rows[-1]), file=sys.stderr)
    print(
        f"suites: {base}; {args.runs} runs each, seed {args.seed}, {args.disturbance}, "
        f"{args.coupling}, {args.duration:g} s, IRL online"
    )
    if args.markdown:
        print(
            "| scenario | pair term | runs violating r_s | runs not all arrived | worst margin "
            "(m) | 1% / 50% margin (m) | mean J_per_robot | wall s |"
        )
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(
                f"| {r['scenario']} | `{r['pair']}` | {r['violating']}/{r['runs']} | "
                f"{r['not_arrived']}/{r['runs']} | {_number(r['worst_margin'])} | "
                f"{_number(r['margin_1pct'])} / {_number(r['margin_median'])} | "
                f"{_number(r['mean_J_per_robot'])} | {r['wall_s']:.0f} |"
            )
    else:
        for r in rows:
            print(json.dumps(r))


if __name__ == "__main__":
    main()
