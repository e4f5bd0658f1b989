"""Every controller beside every other, and beside the offline optimum, on every scenario.

Run ``python bench/compare.py`` (all of ``models/``), or e.g.
``python bench/compare.py --scenarios models/paper_three_robots.xml --markdown``.

Per scenario it runs, in this one process and one after the other, each controller of
:data:`harness.controllers.CONTROLLERS` that is importable (``pd``, ``cbf``, ``orca``, and ``irl``,
the team learner :class:`mtepp.irl.team.TeamIRLController`), with the wind hidden from them, and
then, when :mod:`mtepp.optimum.reference` and CasADi are importable and the wind is constant, the
offline optimum with the wind *known* in both accountings (a lower bound, not a competitor). It
prints one table:

========== ================================================================================
arrived    robots within 1 m of their goal, ground speed below 0.1 m/s, held to the end
T_i        arrival time of each robot, s (``-`` never arrived)
J_team     ``rho max_i T_i + int U^T P U dt`` (eq. 3 as printed; run end if one never arrived)
J_robot    ``sum_i int_0^{T_i} (rho + U_i^T P_i U_i) dt`` (``-`` unless all arrived)
/J*        the same divided by the optimum of that accounting (``J*_team``, ``J*_robot``)
min sep    smallest surface distance of any pair, m (``r_s`` in the title)
viol       stretches of time with a pair closer than ``r_s``
max|u|     largest input component (the bound is ``U_M``)
wall       wall time of the run, s, and as a multiple of the fastest controller in this run
notes      what the controller reports about itself (QP relaxations, stalls, convergence)
========== ================================================================================

The reference rows evaluate the optimal plan with the same arrival test and cost functions as
the controllers (``mtepp.cost.arrival_cost``), so both accountings appear for both plans; their
wall time is the solver's, not a simulation's. The optimum is a multi-start search over arrival
orders (``per-robot``) and passing sides: teams below :data:`LARGE_TEAM` robots get
:data:`SMALL_TEAM_STARTS` starts, larger ones :data:`LARGE_TEAM_STARTS` (an eight-robot team has
8! orders and 2^28 side patterns), and every solve has a wall-time budget
(``--reference-budget``, default :data:`DEFAULT_REFERENCE_BUDGET` s: no new start after it).
When the starts do not cover every combination the notes say how many were searched and that
``J*`` is then the best plan found, an upper bound on the optimum (so ``/J*`` may understate a
controller's true ratio). ``--reference-starts N`` sets the starts for every scenario.

``--sweep NAME`` (``orca``, ``orca-fine``, ``cbf``, ``cbf-fine``) instead runs that tuning grid
on the paper scenario (in parallel with ``--jobs``) and prints every setting, best first; the
defaults of :class:`~harness.controllers.orca.ORCAParameters` and
:class:`~harness.controllers.cbf.CBFParameters` come from these sweeps.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import itertools
import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.controllers import CONTROLLERS, ControllerOptions, make_controller
from harness.runner import ARRIVAL_RADIUS, ARRIVAL_SPEED, RunSettings, run_episode
from harness.scenario import Scenario, load_scenario
from harness.wind import ConstantWind, parse_disturbance
from mtepp.cost import arrival_cost
from mtepp.interface import Controller

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "paper_three_robots.xml"
DEFAULT_CONTROLLERS = ("pd", "cbf", "orca", "orca-perturbed", "irl", "reference")
SEED = 0
LARGE_TEAM = 5
"""Teams of this many robots or more get :data:`LARGE_TEAM_STARTS` optimum starts by default."""
LARGE_TEAM_STARTS = 2
"""Starts per accounting for a large team: the two coherent roundabouts (every pair passing the
same way round, in either sense) in the guessed arrival order."""
SMALL_TEAM_STARTS = 64
DEFAULT_REFERENCE_BUDGET = 120.0
"""Seconds of solver wall time per optimum (scenario and accounting), see ``--reference-budget``."""


@dataclass(frozen=True)
class ReferenceSettings:
    """How hard the offline optimum is searched.

    Attributes
    ----------
    starts : int or None
        Starts per accounting; ``None``: :data:`SMALL_TEAM_STARTS`, or :data:`LARGE_TEAM_STARTS`
        from :data:`LARGE_TEAM` robots on.
    time_budget : float or None
        Wall-time budget of one solve (``solve_reference(time_budget=...)``), seconds.
    """

    starts: int | None = None
    time_budget: float | None = DEFAULT_REFERENCE_BUDGET

    def __post_init__(self) -> None:
        if self.starts is not None and (int(self.starts) != self.starts or self.starts < 1):
            raise ValueError(f"reference starts must be a positive integer; got {self.starts!r}")
        budget = self.time_budget
        if budget is not None and not (math.isfinite(budget) and budget > 0):
            raise ValueError(
                f"reference budget must be a positive number of seconds; got {budget!r}"
            )

    def starts_for(self, n_robots: int) -> int:
        """Starts for a team of ``n_robots``."""
        if self.starts is not None:
            return int(self.starts)
        return LARGE_TEAM_STARTS if n_robots >= LARGE_TEAM else SMALL_TEAM_STARTS


def _orca_perturbed() -> Controller:
    from harness.controllers.orca import ORCAController, ORCAParameters

    return ORCAController(ORCAParameters(perturbation=0.1))


VARIANTS: dict[str, Callable[[], Controller]] = {"orca-perturbed": _orca_perturbed}
"""Benchmark-only settings of registered controllers: ``orca-perturbed`` adds the usual
remedy for symmetric deadlocks (0.1 m/s of seeded noise on the preferred velocities; 0.5 m/s
costs 25% on the paper scenario, 0.01 m/s does not unjam the eight-robot swap)."""


@dataclass
class Row:
    """One line of a table (a controller run or a reference plan)."""

    controller: str
    arrived: str
    arrival_times: tuple[float | None, ...]
    j_team: float | None
    j_per_robot: float | None
    min_separation: float | None
    violations: int | None
    max_abs_u: float | None
    wall_time_s: float
    notes: str = ""
    is_reference: bool = False
    ratios: dict[str, float | None] = field(default_factory=dict)


# --------------------------------------------------------------------------- controllers
def available_controllers(names: Iterable[str]) -> tuple[list[str], list[str]]:
    """Split ``names`` into those that can run here and notes on those that cannot."""
    runnable, skipped = [], []
    for name in names:
        if name == "reference":
            reason = _reference_missing()
        elif name == "irl":
            present = importlib.util.find_spec("mtepp.irl.team")
            reason = None if present else "mtepp.irl.team not present"
        elif name not in CONTROLLERS and name not in VARIANTS:
            known = ", ".join([*sorted(CONTROLLERS), *VARIANTS, "reference"])
            reason = f"unknown (known: {known})"
        else:
            reason = None
        if reason is None:
            runnable.append(name)
        else:
            skipped.append(f"{name}: {reason}")
    return runnable, skipped


def _reference_missing() -> str | None:
    if importlib.util.find_spec("mtepp.optimum.reference") is None:
        return "mtepp.optimum.reference not present"
    if importlib.util.find_spec("casadi") is None:
        return "casadi not installed (pip install 'mtepp[reference]')"
    try:
        module = importlib.import_module("mtepp.optimum.reference")
    except Exception as error:  # a colleague's module mid-edit must not stop the benchmark
        return f"mtepp.optimum.reference failed to import ({type(error).__name__}: {error})"
    if not hasattr(module, "solve_reference"):
        return "mtepp.optimum.reference has no solve_reference yet"
    return None


def _notes(name: str, summary: dict) -> str:
    if name == "cbf" or summary.get("filter") == "cbf-qp":
        solves = summary.get("solves", 0)
        slip = summary.get("max_constraint_slip", 0.0)
        return (
            f"{summary.get('parameters', {}).get('solver', '?')}: {solves} QPs, "
            f"{summary.get('relaxed_periods', 0)} relaxed, "
            f"{summary.get('solver_failures', 0)} failed, slip {slip:.1e}"
        )
    if name.startswith("orca"):
        stalled = summary.get("stalled_time_s", [])
        worst = max(stalled, default=0.0)
        return f"longest stall {worst:.1f} s" if worst > 1.0 else ""
    if name == "irl":
        keys = ("mode", "time_cost", "converged", "iterations")
        return ", ".join(f"{k} {summary[k]}" for k in keys if k in summary)
    return ""


def run_controller(scenario: Scenario, name: str, *, wind: str | None, duration: float) -> Row:
    """Run controller ``name`` once (seed :data:`SEED`) and tabulate it."""
    try:
        if name in VARIANTS:
            controller = VARIANTS[name]()
        else:
            controller = make_controller(name, ControllerOptions())
        result = run_episode(
            scenario,
            controller,
            disturbance=wind,
            settings=RunSettings(duration=duration),
            rng=SEED,
        )
    except Exception as error:  # report a failing controller in its row, go on with the rest
        message = f"{type(error).__name__}: {error}"
        return Row(name, "error", (), None, None, None, None, None, math.nan, message[:90])
    arrived = sum(t is not None for t in result.arrival_times)
    return Row(
        controller=name,
        arrived=f"{arrived}/{len(result.arrival_times)}",
        arrival_times=result.arrival_times,
        j_team=result.j_team,
        j_per_robot=result.j_per_robot,
        min_separation=result.safety.min_separation,
        violations=len(result.safety.violations),
        max_abs_u=result.max_abs_u,
        wall_time_s=result.wall_time_s,
        notes=_notes(name, result.learner),
    )


# --------------------------------------------------------------------------- reference
def constant_wind(scenario: Scenario, wind: str | None) -> np.ndarray | None:
    """The run's wind as the runner draws it (seed :data:`SEED`), if it is constant."""
    spec = parse_disturbance(wind or scenario.wind or "none")
    wind_rng, _ = np.random.default_rng(SEED).spawn(2)
    drawn = spec.draw(wind_rng)
    if not isinstance(drawn, ConstantWind):
        return None
    return np.array([drawn.wx, drawn.wy])


def _plan_arrivals(result: object, wind: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """First node from which each robot stays within the arrival test (as the runner's)."""
    positions = np.asarray(result.positions)
    ground = np.asarray(result.velocities) + wind
    ok = (np.linalg.norm(positions - goals, axis=2) <= ARRIVAL_RADIUS + 1e-6) & (
        np.linalg.norm(ground, axis=2) < ARRIVAL_SPEED
    )
    times = np.asarray(result.times)
    arrival = np.full(goals.shape[0], np.nan)
    for robot in range(goals.shape[0]):
        failed = np.flatnonzero(~ok[:, robot])
        first = 0 if failed.size == 0 else failed[-1] + 1
        if first < len(times):
            arrival[robot] = times[first]
    return arrival


def run_reference(
    scenario: Scenario,
    wind: np.ndarray,
    accounting: str,
    settings: ReferenceSettings | None = None,
) -> Row:
    """Solve the offline optimum in ``accounting`` and tabulate its plan."""
    from mtepp.optimum.reference import solve_reference

    settings = settings or ReferenceSettings()
    problem = scenario.problem
    started = time.perf_counter()
    try:
        result = solve_reference(
            problem,
            wind=wind,
            accounting=accounting,
            starts=settings.starts_for(problem.n_robots),
            time_budget=settings.time_budget,
            rng=SEED,
        )
    except Exception as error:
        message = f"{type(error).__name__}: {error}"
        return Row(
            f"optimum ({accounting})",
            "error",
            (),
            None,
            None,
            None,
            None,
            None,
            time.perf_counter() - started,
            message[:90],
            is_reference=True,
        )
    arrival = _plan_arrivals(result, wind, problem.goals)
    j_team, j_per_robot = arrival_cost(
        result.times, result.inputs, arrival, rho=problem.rho, energy_weight=problem.energy_weight
    )
    if accounting == "team":
        j_team = float(result.J)  # the solver's own objective (same paths, no 1 m tolerance)
    else:
        j_per_robot = float(result.J)
    return Row(
        controller=f"optimum ({accounting})",
        arrived="plan",
        arrival_times=tuple(None if np.isnan(t) else float(t) for t in arrival),
        j_team=j_team,
        j_per_robot=j_per_robot,
        min_separation=float(result.min_separation),
        violations=None,
        max_abs_u=float(result.max_abs_u),
        wall_time_s=float(result.solve_time_s),
        notes=_reference_notes(result, problem.n_robots),
        is_reference=True,
    )


def _reference_notes(result: object, n_robots: int) -> str:
    """Convergence, the starts, and how much of the search space they covered."""
    grid = result.grid
    notes = [
        f"wind known; {'converged' if result.converged else 'NOT converged'}",
        f"best of {result.starts} starts hit {result.best_hits}x",
    ]
    combinations = grid.get("combinations")
    if combinations is not None and result.starts < combinations:
        sides = f"2^{len(grid.get('conflicting_pairs', []))}"
        if grid.get("orders_total", 1) > 1:
            space = (
                f"{n_robots}! x {sides} (order, passing sides) combinations "
                f"({grid['orders_searched']} of {grid['orders_total']} orders)"
            )
        else:
            space = f"{sides} passing-side patterns"
        notes.append(f"searched {result.starts} of {space}: J* is an upper bound")
    if grid.get("budget_exhausted"):
        notes.append(
            f"budget {grid['time_budget_s']:g} s spent after {result.starts} of "
            f"{grid['planned_starts']} starts"
        )
    return "; ".join(notes)


# --------------------------------------------------------------------------- tables
def compare_scenario(
    scenario: Scenario,
    controllers: Sequence[str],
    *,
    wind: str | None,
    duration: float,
    reference: ReferenceSettings | None = None,
) -> list[Row]:
    """Run every controller (and the optimum, searched as ``reference`` says) on one scenario."""
    rows = [
        run_controller(scenario, n, wind=wind, duration=duration)
        for n in controllers
        if n != "reference"
    ]
    if "reference" in controllers:
        vector = constant_wind(scenario, wind)
        if vector is not None:
            rows += [run_reference(scenario, vector, a, reference) for a in ("team", "per-robot")]
    optimum = {
        "team": next((r.j_team for r in rows if r.controller == "optimum (team)"), None),
        "per-robot": next(
            (r.j_per_robot for r in rows if r.controller == "optimum (per-robot)"), None
        ),
    }
    for row in rows:
        row.ratios = {
            "team": _ratio(row.j_team, optimum["team"]),
            "per-robot": _ratio(row.j_per_robot, optimum["per-robot"]),
        }
    return rows


def _ratio(value: float | None, best: float | None) -> float | None:
    if value is None or best is None or not best > 0:
        return None
    return value / best


def _number(value: float | None, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def format_table(title: str, rows: Sequence[Row], *, markdown: bool, safety_distance: float) -> str:
    """One table (plain text or Markdown) for a scenario."""
    timed = [r.wall_time_s for r in rows if not r.is_reference and math.isfinite(r.wall_time_s)]
    fastest = min(timed, default=math.nan)
    header = [
        "controller",
        "arrived",
        "T_i (s)",
        "J_team",
        "/J*_team",
        "J_robot",
        "/J*_robot",
        f"min sep (r_s {safety_distance:g})",
        "viol",
        "max abs u",
        "wall (s)",
        "wall/fastest",
        "notes",
    ]
    lines = []
    for r in rows:
        times = " / ".join("-" if t is None else f"{t:.1f}" for t in r.arrival_times) or "-"
        lines.append(
            [
                r.controller,
                r.arrived,
                times,
                _number(r.j_team),
                _number(r.ratios.get("team"), 3),
                _number(r.j_per_robot),
                _number(r.ratios.get("per-robot"), 3),
                _number(r.min_separation),
                "-" if r.violations is None else str(r.violations),
                _number(r.max_abs_u, 3),
                _number(r.wall_time_s),
                _number(r.wall_time_s / fastest if fastest > 0 else None, 1),
                r.notes,
            ]
        )
    if markdown:
        out = [
            f"### {title}",
            "",
            "| " + " | ".join(header) + " |",
            "|" + "|".join("---" for _ in header) + "|",
        ]
        out += ["| " + " | ".join(cell.replace("|", "/") for cell in line) + " |" for line in lines]
        return "\n".join(out) + "\n"
    widths = [max(len(h), *(len(line[k]) for line in lines)) for k, h in enumerate(header)]
    render = [title, "  ".join(h.ljust(w) for h, w in zip(header, widths))]
    render += ["  ".join(c.ljust(w) for c, w in zip(line, widths)) for line in lines]
    return "\n".join(render) + "\n"


# --------------------------------------------------------------------------- sweeps
SWEEPS: dict[str, tuple[str, dict[str, tuple[float, ...]]]] = {
    # coarse grids first, then a finer one around the best admissible coarse setting
    "orca": (
        "orca",
        {
            "radius_margin": (0.0, 1.0, 2.0),
            "time_horizon": (5.0, 7.5, 10.0, 15.0),
            "max_speed": (6.0, 9.0, 12.0),
            "tracking_gain": (1.0, 2.0),
        },
    ),
    "orca-fine": (
        "orca",
        {
            "radius_margin": (1.0,),
            "time_horizon": (10.0,),
            "max_speed": (8.0, 9.0, 10.0),
            "tracking_gain": (1.5, 2.0, 3.0),
            "approach_deceleration": (0.35, 0.5, 0.7),
        },
    ),
    "cbf": (
        "cbf",
        {
            "alpha": (0.15, 0.3, 0.6),
            "position_gain": (0.08, 0.15, 0.3),
            "velocity_gain": (0.6, 1.2),
            "max_speed": (5.0, 8.0, 11.0),
            "repulsion_gain": (0.0, 3.0),
        },
    ),
    "cbf-fine": (
        "cbf",
        {
            "alpha": (0.3,),
            "position_gain": (0.2, 0.3, 0.45),
            "velocity_gain": (1.2, 2.0),
            "max_speed": (7.0, 8.0, 9.0),
            "repulsion_gain": (3.0,),
        },
    ),
}
"""Tuning grids: name -> (peer, parameter -> values). ``alpha`` sets both CBF poles; the
other CBF keys are :class:`~mtepp.pd.PDGains` of the nominal PD+APF."""


def _sweep_one(task: tuple[str, dict, float]) -> dict:
    peer, setting, duration = task
    from mtepp.pd import PDGains

    scenario = load_scenario(PAPER)
    if peer == "orca":
        from harness.controllers.orca import ORCAController, ORCAParameters

        controller = ORCAController(ORCAParameters(**setting))
    else:
        from harness.controllers.cbf import CBFController, CBFParameters

        alpha = setting["alpha"]
        gains = {k: v for k, v in setting.items() if k != "alpha"}
        controller = CBFController(
            CBFParameters(alpha_1=alpha, alpha_2=alpha), nominal_gains=PDGains(**gains)
        )
    result = run_episode(scenario, controller, settings=RunSettings(duration=duration), rng=SEED)
    summary = result.learner
    return {
        "setting": setting,
        "arrival": result.arrival_times,
        "j_team": result.j_team,
        "j_per_robot": result.j_per_robot,
        "min_separation": result.safety.min_separation,
        "violations": len(result.safety.violations),
        "relaxed": summary.get("relaxed_periods"),
        "wall": result.wall_time_s,
    }


def sweep(name: str, *, jobs: int, duration: float, markdown: bool) -> str:
    """Run the grid :data:`SWEEPS` ``[name]`` on the paper scenario; a table, best admissible
    (all arrived, no violation) first, by ``J_per_robot``."""
    peer, grid = SWEEPS[name]
    keys = list(grid)
    tasks = [
        (peer, dict(zip(keys, values)), duration) for values in itertools.product(*grid.values())
    ]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        results = list(pool.map(_sweep_one, tasks))

    def rank(entry: dict) -> tuple:
        admissible = entry["j_per_robot"] is not None and entry["violations"] == 0
        return (not admissible, entry["j_per_robot"] or math.inf, entry["j_team"])

    results.sort(key=rank)
    header = [*keys, "T_i (s)", "J_team", "J_robot", "min sep", "viol"]
    if peer == "cbf":
        header.append("relaxed")
    lines = []
    for entry in results:
        times = " / ".join("-" if t is None else f"{t:.1f}" for t in entry["arrival"])
        line = [f"{entry['setting'][k]:g}" for k in keys] + [
            times,
            _number(entry["j_team"]),
            _number(entry["j_per_robot"]),
            _number(entry["min_separation"]),
            str(entry["violations"]),
        ]
        if peer == "cbf":
            line.append(str(entry["relaxed"]))
        lines.append(line)
    title = f"{name} sweep on {PAPER.name}: {len(results)} settings, best admissible first"
    if markdown:
        out = [
            f"### {title}",
            "",
            "| " + " | ".join(header) + " |",
            "|" + "|".join("---" for _ in header) + "|",
        ]
        out += ["| " + " | ".join(line) + " |" for line in lines]
        return "\n".join(out) + "\n"
    widths = [max(len(h), *(len(line[k]) for line in lines)) for k, h in enumerate(header)]
    render = [title, "  ".join(h.ljust(w) for h, w in zip(header, widths))]
    render += ["  ".join(c.ljust(w) for c, w in zip(line, widths)) for line in lines]
    return "\n".join(render) + "\n"


# --------------------------------------------------------------------------- command line
def scenario_paths(given: Sequence[str] | None) -> list[Path]:
    """The scenarios to run: those given, else every ``models/*.xml``."""
    if given:
        return [Path(p) for p in given]
    return sorted((ROOT / "models").glob("*.xml"))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenarios",
        nargs="+",
        metavar="FILE",
        help="scenario files (default: every models/*.xml)",
    )
    parser.add_argument(
        "--controllers",
        default=",".join(DEFAULT_CONTROLLERS),
        help="comma-separated (default: %(default)s); 'reference' is the optimum",
    )
    parser.add_argument(
        "--wind",
        help="disturbance spec for every scenario (default: each scenario's own mtepp_wind)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=120.0,
        help="simulated seconds per run (default: %(default)s)",
    )
    parser.add_argument(
        "--reference-starts",
        type=int,
        metavar="N",
        help=(
            f"optimum starts per accounting (default: {SMALL_TEAM_STARTS}, or "
            f"{LARGE_TEAM_STARTS} for teams of {LARGE_TEAM}+ robots)"
        ),
    )
    parser.add_argument(
        "--reference-budget",
        type=float,
        default=DEFAULT_REFERENCE_BUDGET,
        metavar="SECONDS",
        help=(
            "solver wall time per optimum; no new start after it, 0 for none (default: %(default)g)"
        ),
    )
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    parser.add_argument(
        "--sweep",
        choices=tuple(SWEEPS),
        help="run that peer's tuning grid on the paper scenario instead",
    )
    parser.add_argument("--jobs", type=int, default=2, help="processes for --sweep")
    args = parser.parse_args(argv)

    if args.sweep:
        print(sweep(args.sweep, jobs=args.jobs, duration=args.duration, markdown=args.markdown))
        return 0
    try:
        reference = ReferenceSettings(
            starts=args.reference_starts, time_budget=args.reference_budget or None
        )
    except ValueError as error:
        parser.error(str(error))
    if args.wind:
        parse_disturbance(args.wind)  # fail on a typo before any run
    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    controllers, skipped = available_controllers(names)
    for note in skipped:
        print(f"compare: skipping {note}", file=sys.stderr)
    for path in scenario_paths(args.scenarios):
        scenario = load_scenario(path)
        wind = args.wind or scenario.wind or "none"
        rows = compare_scenario(
            scenario, controllers, wind=args.wind, duration=args.duration, reference=reference
        )
        title = (
            f"{scenario.name} ({scenario.problem.n_robots} robots, wind {wind}, "
            f"{args.duration:g} s, seed {SEED})"
        )
        print(
            format_table(
                title,
                rows,
                markdown=args.markdown,
                safety_distance=scenario.problem.safety_distance,
            )
        )
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
