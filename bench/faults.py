"""What each controller survives: Monte Carlo suites per scenario, controller and fault.

    python bench/faults.py [--scenarios models/a.xml ...] [--controllers irl pd orca cbf]
        [--faults none noise latency ... | --fault-set NAME=SPEC+SPEC ...] [--runs 10]
        [--seed 0] [--disturbance random-constant:max_speed=2] [--duration 80]
        [--workers 1] [--markdown] [--out DIR]

``--controllers`` takes registered names; ``irl+filter`` is the learner with its explicit safety
filter (``mtepp run --safety-filter``), ``irl+stop`` the learner with its stop barrier
(``mtepp run --stop-barrier``), ``irl-difference`` the learner with the paper's
differencing wind estimate instead of its Kalman filter (``IRLConfig(wind_estimate=
"difference")``, the learner's default before the filter; its records' ``reproduce`` command
names the factory ``bench.faults:irl_difference``), ``irl-sensed`` the learner on the sensed
state instead of the filter's (``IRLConfig(state_estimate="sensed")``).

Runs one suite (:func:`harness.suite.run_suite`, the wind drawn per run and hidden from every
controller, the faults drawn per run from its seed) for every scenario, controller and fault
set, and prints one row each: the runs that crossed ``r_s`` with the exact one-sided 95 %
Clopper-Pearson upper bound on that rate, the runs in which a violation involved the faulty
robot (``degrade``, ``stop``), the runs where a robot that still responds did not arrive
(a stopped robot is not expected home), the worst margin and the errors. Suites stream to
``--out`` (default a temporary folder) and resume from it.

The fault sets (``--faults``; ``--fault-set NAME=SPEC+SPEC`` adds one):

==============  ====================================================================
``none``        no fault
``noise``       ``noise:position=0.5,velocity=0.1``
``latency``     ``latency:2``
``drop``        ``drop:0.2``
``degrade``     ``degrade:strength=0.7`` (one robot, drawn per run)
``combined``    noise, latency and degrade together (the acceptance target)
``stop-drift``  ``stop:start=10,end=40`` (one robot, drawn per run, zero input from then on)
``stop-hold``   ``stop:start=10,end=40,mode=hold`` (it stays where it stopped)
==============  ====================================================================
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.controllers.registry import ControllerOptions  # noqa: E402
from harness.faults import FaultError, parse_faults  # noqa: E402
from harness.suite import SuiteConfig, read_results, run_suite  # noqa: E402
from harness.suite.statistics import collision_upper_bound  # noqa: E402
from mtepp.interface import Controller  # noqa: E402

SCENARIOS = ["paper_three_robots", "four_robot_crossing"]
FACTORIES = {
    "irl-difference": "bench.faults:irl_difference",
    "irl-sensed": "bench.faults:irl_sensed",
}
"""Controllers of this script that are not registered names: ``name -> module:factory``."""
CONTROLLERS = ["irl", "pd", "orca", "cbf"]
"""Registered names; ``NAME+filter`` runs ``NAME`` with the explicit safety filter and
``NAME+stop`` with the stop barrier (``irl``)."""
FAULT_SETS: dict[str, tuple[str, ...]] = {
    "none": (),
    "noise": ("noise:position=0.5,velocity=0.1",),
    "latency": ("latency:2",),
    "drop": ("drop:0.2",),
    "degrade": ("degrade:strength=0.7",),
    "combined": ("noise:position=0.5,velocity=0.1", "latency:2", "degrade:strength=0.7"),
    "stop-drift": ("stop:start=10,end=40",),
    "stop-hold": ("stop:start=10,end=40,mode=hold",),
}


def _learner(options: ControllerOptions, **settings: object) -> Controller:
    """The team learner as ``mtepp run`` makes it, with ``settings`` of ``IRLConfig``."""
    from mtepp.irl.team import SafetyFilter, TeamConfig, TeamIRLController

    team = TeamConfig(
        time_accounting=options.time_cost or "per-robot",
        safety_filter=SafetyFilter() if options.safety_filter else None,
    )
    return TeamIRLController(episodes=options.episodes, team=team, **settings)


def irl_difference(options: ControllerOptions) -> Controller:
    """The team learner with the differencing wind estimate (``--controllers irl-difference``)."""
    return _learner(options, wind_estimate="difference")


def irl_sensed(options: ControllerOptions) -> Controller:
    """The team learner on the sensed state instead of the Kalman filter's
    (``--controllers irl-sensed``; its wind estimate is still the filter's)."""
    return _learner(options, state_estimate="sensed")


def _faulty_robots(record: dict) -> set[str]:
    return {f["robot_name"] for f in record.get("faults", ()) if "robot_name" in f}


def _stopped_robots(record: dict) -> set[str]:
    return {
        f["robot_name"]
        for f in record.get("faults", ())
        if f.get("kind") == "stop" and f.get("stopped_at") is not None
    }


def _row(scenario: str, controller: str, fault: str, records: list[dict], wall: float) -> dict:
    ok = [r for r in records if r.get("status") == "ok"]
    violating = [r for r in ok if r.get("violations")]
    involving = [
        r
        for r in violating
        if any(set(v["pair"]) & _faulty_robots(r) for v in r.get("violation_events", ()))
    ]

    def others_home(record: dict) -> bool:
        stopped = _stopped_robots(record)
        return all(
            arrived or name in stopped for name, arrived in zip(record["robots"], record["arrived"])
        )

    margins = [r["worst_margin"] for r in ok if r.get("worst_margin") is not None]
    return {
        "scenario": scenario,
        "controller": controller,
        "fault": fault,
        "runs": len(ok),
        "violating": len(violating),
        "violation_upper95": collision_upper_bound(len(violating), len(ok)),
        "involving_faulty_robot": len(involving),
        "not_home": sum(1 for r in ok if not others_home(r)),
        "worst_margin": min(margins) if margins else None,
        "errors": len(records) - len(ok),
        "wall_s": wall,
    }


def _fault_sets(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict:
    chosen = {}
    for name in args.faults:
        if name not in FAULT_SETS:
            parser.error(f"--faults {name!r}: unknown (known: {', '.join(FAULT_SETS)})")
        chosen[name] = FAULT_SETS[name]
    for text in args.fault_set:
        name, equals, specs = text.partition("=")
        if not equals or not name:
            parser.error(f"--fault-set {text!r}: expected NAME=SPEC+SPEC, e.g. 'lag3=latency:3'")
        chosen[name] = tuple(s for s in specs.split("+") if s)
    for name, specs in chosen.items():
        try:
            parse_faults(specs)
        except FaultError as error:
            parser.error(f"fault set {name!r}: {error}")
    return chosen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenarios", nargs="+", default=[f"models/{name}.xml" for name in SCENARIOS]
    )
    parser.add_argument("--controllers", nargs="+", default=CONTROLLERS)
    parser.add_argument("--faults", nargs="+", default=list(FAULT_SETS), metavar="NAME")
    parser.add_argument("--fault-set", action="append", default=[], metavar="NAME=SPEC+SPEC")
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--disturbance", default="random-constant:max_speed=2")
    parser.add_argument("--duration", type=float, default=80.0, help="seconds per run")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default=None, help="folder for the suites (default: temporary)")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    fault_sets = _fault_sets(parser, args)
    folder = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="mtepp-faults-"))
    rows = []
    for scenario in args.scenarios:
        for controller in args.controllers:
            for name, specs in fault_sets.items():
                out = folder / f"{Path(scenario).stem}-{controller}-{name}-seed{args.seed}"
                base = controller.removesuffix("+filter").removesuffix("+stop")
                config = SuiteConfig(
                    scenario=str(ROOT / scenario) if not Path(scenario).is_absolute() else scenario,
                    runs=args.runs,
                    disturbance=args.disturbance,
                    controller=FACTORIES.get(base, base),
                    safety_filter=controller.endswith("+filter"),
                    stop_barrier=controller.endswith("+stop"),
                    seed=args.seed,
                    duration=args.duration,
                    faults=specs,
                )
                started = time.perf_counter()
                run_suite(config, out=out, workers=args.workers)
                records = read_results(out / "results.jsonl")
                wall = time.perf_counter() - started
                rows.append(_row(Path(scenario).stem, controller, name, records, wall))
                print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(
        f"suites: {folder}; {args.runs} runs each, seed {args.seed}, {args.disturbance}, "
        f"{args.duration:g} s"
    )
    if not args.markdown:
        for row in rows:
            print(json.dumps(row))
        return
    print(
        "| scenario | controller | fault | runs violating r_s | rate bound (95%) | "
        "violations at the faulty robot | responding robots not home | worst margin (m) | "
        "errors |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        margin = "-" if r["worst_margin"] is None else f"{r['worst_margin']:.2f}"
        print(
            f"| {r['scenario']} | {r['controller']} | {r['fault']} | "
            f"{r['violating']}/{r['runs']} | {r['violation_upper95']:.1%} | "
            f"{r['involving_faulty_robot']} | {r['not_home']}/{r['runs']} | {margin} | "
            f"{r['errors']} |"
        )


if __name__ == "__main__":
    main()
