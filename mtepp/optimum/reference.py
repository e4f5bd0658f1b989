"""The offline optimum of Problem 1 (eq. 3) with the wind known: the yardstick for every planner.

Problem 1 is the paper's [Problem1]_; it is solved with CasADi and IPOPT [CasADi2019]_.

:func:`solve_reference` transcribes the problem by direct multiple shooting with the exact
discretisation of eq. 1 under held inputs (:mod:`mtepp.optimum.shooting`; CasADi + IPOPT, imported
lazily: the ``reference`` extra is optional), searches over arrival orders and passing sides from
many starts (this module), and returns a :class:`~mtepp.optimum.result.ReferenceResult` with
the exact between-node separation. ``|U| <= U_M``, ``L(T) = L_f``, ``dL/dt(T) = 0`` and
``d_ij >= r_s + radius_i + radius_j`` (at every node and at ``collision_substeps`` points inside
every interval) are constraints; the final time is free. The single robot's minimum time in
closed form is :func:`~mtepp.optimum.minimum_time.minimum_time_closed_form`.

Two accountings of time (see ``DESIGN.md``):

* ``"team"``: eq. 3 as printed, :math:`J = \\rho T + \\int_0^T U^T P U\\,dt`;
* ``"per-robot"``: :math:`J = \\sum_i \\int_0^{T_i} (\\rho + U_i^T P_i U_i)\\,dt`. The horizon is
  split into ``n_robots`` phases; at the end of phase ``k`` the ``k``-th robot of an arrival
  order arrives and then sits at its goal (``V = -W``, ``U = 0``), still counted for collisions.
  Phase ``k`` is paid by the ``n_robots - k`` robots still moving. Phase durations are ``>= 0``, so
  one order covers all solutions whose arrival times are sorted that way; orders are enumerated
  (or sampled for large teams) together with the passing sides.

Locally optimal solutions differ by the side on which each pair passes (the winding of the pair).
Every start first solves with a side constraint for each conflicting pair at its closest approach
in the initial guess, then releases it and re-solves warm-started. The starts run on a coarse
search grid (``search_nodes``); the distinct local optima within 1 % of the best are re-solved on
the full grid (``nodes``, warm-started by exact resampling) and the best is reported with the
number of starts that reached it (``best_hits``, within 1e-3 relative on the search grid).

References
----------
.. [Problem1] Paper of ``seed/000_7e8159ce7b81467a.txt``, Problem 1 (eq. 3).
.. [CasADi2019] J. A. E. Andersson et al., "CasADi: a software framework for nonlinear
   optimization and optimal control", Math. Prog. Comp. 11, 2019.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from typing import Any, Literal

import numpy as np

from mtepp.optimum.minimum_time import minimum_time_closed_form
from mtepp.optimum.result import ReferenceError, ReferenceResult, _result
from mtepp.optimum.shooting import (
    ReferenceUnavailable,
    _build_nlp,
    _guess,
    _import_casadi,
    _Layout,
    _Outcome,
    _resample,
    _side_constraints,
    _Structure,
    _variable_bounds,
)
from mtepp.problem import TeamProblem

__all__ = [
    "ReferenceError",
    "ReferenceResult",
    "ReferenceUnavailable",
    "minimum_time_closed_form",
    "solve_reference",
]

Accounting = Literal["team", "per-robot"]

_HIT_TOLERANCE = 1e-3
_REFINE_BAND = 0.01  # refine search optima within 1 % of the best on the full grid
_MAX_REFINED = 4


# --------------------------------------------------------------------------- arguments
def _normalise_wind(wind: object, n_robots: int) -> np.ndarray:
    try:
        array = np.asarray(wind, dtype=float)
    except (TypeError, ValueError):
        array = np.full((0,), np.nan)
    if array.shape == (2,):
        array = np.broadcast_to(array, (n_robots, 2))
    if array.shape != (n_robots, 2) or not np.all(np.isfinite(array)):
        raise ReferenceError(
            f"wind must be a finite constant pair (W_x, W_y) in m/s or an array of shape "
            f"({n_robots}, 2); got {wind!r}"
        )
    return np.array(array, dtype=float)


def _check_geometry(problem: TeamProblem) -> None:
    for i, j in problem.pairs.tolist():
        limit = problem.safety_distance + problem.robot_radius[i] + problem.robot_radius[j]
        for what, points in (("starts", problem.starts), ("goals", problem.goals)):
            d = float(np.linalg.norm(points[i] - points[j]))
            if d < limit:
                raise ReferenceError(
                    f"{what} of {problem.robot_names[i]} and {problem.robot_names[j]} are "
                    f"{d:.3f} m apart, below the safety distance {limit:.3f} m: the problem is "
                    f"infeasible (move them apart or lower safety_distance)"
                )


def _normalise_rng(rng: int | np.random.Generator | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def _phase_intervals(nodes: int, durations: np.ndarray, floor: int) -> tuple[int, ...]:
    share = durations / durations.sum()
    counts = np.maximum(floor, np.round(share * nodes)).astype(int)
    return tuple(int(c) for c in counts)


def _start_plan(
    n_robots: int,
    guessed_arrival: np.ndarray,
    n_conflicts: int,
    per_robot: bool,
    starts: int,
    rng: np.random.Generator,
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """(order, sides) of every start; the guessed order and all-positive sides come first.

    Side ``+1`` puts pair ``(i, j)`` left of its relative motion (``-1``: right), so all ``+1``
    is one coherent sense of rotation for every pair, all ``-1`` the other.
    """
    natural = tuple(int(i) for i in np.argsort(guessed_arrival, kind="stable"))
    n_orders = math.factorial(n_robots) if per_robot else 1
    total = n_orders * 2**n_conflicts

    def sides_of(index: int) -> tuple[int, ...]:
        return tuple(1 if (index >> b) & 1 == 0 else -1 for b in range(n_conflicts))

    if total <= starts:
        orders = [natural]
        if per_robot:
            orders += [p for p in itertools.permutations(range(n_robots)) if p != natural]
        return [(o, sides_of(s)) for s in range(2**n_conflicts) for o in orders]
    # too many to enumerate: both coherent patterns (every pair passing the same way round, a
    # roundabout in either sense), then random orders and sides.
    positive = tuple([1] * n_conflicts)
    negative = tuple([-1] * n_conflicts)
    plan = [(natural, positive), (natural, negative)][:starts]
    seen = set(plan)
    while len(plan) < starts:
        order = tuple(int(i) for i in rng.permutation(n_robots)) if per_robot else natural
        candidate = (order, tuple(int(v) for v in rng.choice([-1, 1], size=n_conflicts)))
        if candidate not in seen:
            seen.add(candidate)
            plan.append(candidate)
    return plan


def solve_reference(
    problem: TeamProblem,
    *,
    wind: np.ndarray | tuple[float, float],
    accounting: Accounting = "team",
    nodes: int = 120,
    starts: int = 64,
    collision_substeps: int = 1,
    search_nodes: int | None = None,
    collision_avoidance: bool = True,
    final_time: float | None = None,
    rng: int | np.random.Generator | None = None,
    max_iter: int = 3000,
    time_budget: float | None = None,
) -> ReferenceResult:
    """Solve Problem 1 (eq. 3) offline with the wind known, multi-start over passing sides.

    .. math::

        \\min_{U, T} J \\quad \\text{s.t. eq. 1}, \\; |U| \\le U_M, \\; L(0) = L_0, \\; V(0) = 0,
        \\; L(T) = L_f, \\; \\dot L(T) = 0, \\; d_{ij} \\ge r_s.

    Parameters
    ----------
    problem : TeamProblem
        Starts, goals, ``U_M``, ``B_s``, ``rho``, ``P``, ``r_s`` and radii (surface distances).
    wind : (2,) or (n_robots, 2) array
        The constant wind ``W`` in m/s, known to this solver.
    accounting : {"team", "per-robot"}
        ``rho T`` with one team time (eq. 3 as printed) or ``rho sum_i T_i``.
    nodes : int
        Total number of shooting intervals (split over the phases in ``"per-robot"``).
    starts : int
        Largest number of starts; all (order, sides) combinations are tried if they fit, else
        a sample drawn with ``rng``.
    collision_substeps : int
        Extra collision points inside each interval (0: nodes only).
    search_nodes : int or None
        Intervals of the multi-start search grid; the optima within 1 % of the best are then
        re-solved on ``nodes`` intervals. ``None``: ``min(nodes, 40)``.
    collision_avoidance : bool
        ``False`` drops ``d_ij >= r_s`` (a check of the constraint's price).
    final_time : float or None
        Fix the team's final time ``T`` (``"team"`` only), e.g. the paper's 40 s.
    rng : int, numpy.random.Generator or None
        Seeds the sampling of starts (only used when not all combinations fit).
    max_iter : int
        IPOPT's iteration limit per solve.
    time_budget : float or None
        Wall-time budget of the whole call, seconds. No new start begins once it is spent (the
        first always runs), only the best search optimum is refined after that, and every IPOPT
        solve is capped at ``time_budget`` (``ipopt.max_wall_time``). A soft bound: the solves
        under way when it runs out finish. ``grid`` reports ``planned_starts``,
        ``budget_exhausted``, ``combinations`` (arrival orders times passing-side patterns) and
        ``orders_searched`` of ``orders_total``; with fewer starts than combinations the result
        is the best local optimum found, an upper bound on the optimum. ``None``: no budget.

    Returns
    -------
    ReferenceResult
        ``converged=False`` (with a warning) if IPOPT failed on every start.

    Raises
    ------
    ReferenceUnavailable
        CasADi is not installed.
    ReferenceError
        A bad argument (wind shape, accounting, grid) or an infeasible geometry.
    """
    if accounting not in ("team", "per-robot"):
        raise ReferenceError(f"accounting must be 'team' or 'per-robot'; got {accounting!r}")
    if not isinstance(problem, TeamProblem):
        raise ReferenceError(f"problem must be a TeamProblem; got {type(problem).__name__}")
    wind = _normalise_wind(wind, problem.n_robots)
    n = problem.n_robots
    per_robot = accounting == "per-robot" and n > 1
    phases = n if per_robot else 1
    if int(nodes) != nodes or nodes < 4 * phases:
        raise ReferenceError(f"nodes must be an integer >= {4 * phases}; got {nodes!r}")
    if search_nodes is not None and (
        int(search_nodes) != search_nodes or search_nodes < 4 * phases
    ):
        raise ReferenceError(
            f"search_nodes must be None or an integer >= {4 * phases}; got {search_nodes!r}"
        )
    if int(starts) != starts or starts < 1:
        raise ReferenceError(f"starts must be a positive integer; got {starts!r}")
    if int(collision_substeps) != collision_substeps or collision_substeps < 0:
        raise ReferenceError(
            f"collision_substeps must be a non-negative integer; got {collision_substeps!r}"
        )
    if time_budget is not None and not (
        isinstance(time_budget, (int, float)) and math.isfinite(time_budget) and time_budget > 0
    ):
        raise ReferenceError(
            f"time_budget must be None or a positive number of seconds; got {time_budget!r}"
        )
    if final_time is not None:
        if accounting != "team" and n > 1:
            raise ReferenceError(
                "final_time fixes the team's T: use accounting='team' or final_time=None"
            )
        final_time = float(final_time)
        if not np.isfinite(final_time) or final_time <= 0:
            raise ReferenceError(
                f"final_time must be a positive number of seconds; got {final_time}"
            )
    if collision_avoidance:
        _check_geometry(problem)
    ca = _import_casadi()
    generator = _normalise_rng(rng)
    clock = time.perf_counter()

    bound = problem.input_bound * problem.input_gain
    fastest = np.array(
        [
            minimum_time_closed_form(problem.starts[i], problem.goals[i], wind[i], bound[i])
            for i in range(n)
        ]
    )
    guessed_arrival = 1.4 * np.maximum(fastest, 1e-3)
    if per_robot:
        ranked = np.sort(guessed_arrival)
        phase_guess = np.diff(np.concatenate([[0.0], ranked]))
        phase_guess = np.maximum(phase_guess, 0.05 * ranked[-1])
        phase_weights = np.arange(n, 0, -1, dtype=float)
    else:
        phase_guess = np.array([1.1 * guessed_arrival.max()])
        phase_weights = np.array([float(n) if accounting == "per-robot" else 1.0])
    search = min(int(nodes), 40) if search_nodes is None else int(search_nodes)
    search_layout = _Layout(n, _phase_intervals(search, phase_guess, 4))
    layout = _Layout(n, _phase_intervals(int(nodes), phase_guess, max(4, int(nodes) // 20)))
    options = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.max_iter": int(max_iter),
        "ipopt.tol": 1e-9,
        "ipopt.acceptable_tol": 1e-6,
    }
    if time_budget is not None:
        options["ipopt.max_wall_time"] = float(time_budget)
    deadline = math.inf if time_budget is None else clock + float(time_budget)
    build = _Structure(
        problem,
        wind,
        phase_weights,
        int(collision_substeps),
        options,
        collision_avoidance=bool(collision_avoidance),
        final_time=final_time,
    )

    natural = tuple(int(i) for i in np.argsort(guessed_arrival, kind="stable"))
    _, guess_positions = _guess(problem, wind, search_layout, phase_guess, natural)
    side_nodes = _side_constraints(problem, wind, guess_positions) if collision_avoidance else []
    plan = _start_plan(n, guessed_arrival, len(side_nodes), per_robot, int(starts), generator)
    n_orders = math.factorial(n) if per_robot else 1
    outcomes = _search(ca, build, search_layout, phase_guess, side_nodes, plan, deadline)
    good = [o for o in outcomes if o.success]
    pool = sorted(good or outcomes, key=lambda o: o.cost)
    hits = sum(1 for o in good if o.cost - pool[0].cost <= _HIT_TOLERANCE * abs(pool[0].cost))

    if layout.phase_intervals == search_layout.phase_intervals:
        best = pool[0]
        refined = 0
    else:  # refine every distinct local optimum close to the best on the full grid
        candidates, seen = [], set()
        for outcome in pool:
            key = (outcome.order, round(outcome.cost, 3))
            if outcome.cost > (1 + _REFINE_BAND) * pool[0].cost or key in seen:
                continue
            seen.add(key)
            candidates.append(outcome)
            if len(candidates) == _MAX_REFINED:
                break
        nlp = _build_nlp(ca, build, layout, [])
        g_lb, g_ub = nlp.constraint_bounds(None)
        fine = []
        for outcome in candidates:
            if fine and time.perf_counter() > deadline:
                break  # out of budget: the best search optimum is refined, no more
            lbx, ubx = _variable_bounds(build, layout, outcome.order)
            x0 = np.clip(_resample(problem, wind, search_layout, outcome.x, layout), lbx, ubx)
            solution = nlp.polish(x0=x0, lbx=lbx, ubx=ubx, lbg=g_lb, ubg=g_ub)
            stats = nlp.polish.stats()
            fine.append(
                _Outcome(
                    float(solution["f"]),
                    bool(stats["success"]),
                    str(stats["return_status"]),
                    np.array(solution["x"]).ravel(),
                    outcome.order,
                )
            )
        refined = len(fine)
        best = min([o for o in fine if o.success] or fine, key=lambda o: o.cost)
    solve_time = time.perf_counter() - clock
    if not best.success:
        warnings.warn(
            f"reference: IPOPT did not converge ({best.status}) on the best of "
            f"{len(outcomes)} starts; the result is an unconverged iterate",
            RuntimeWarning,
            stacklevel=2,
        )
    return _result(
        build,
        accounting,
        layout,
        best,
        hits=hits,
        n_starts=len(outcomes),
        solve_time=solve_time,
        per_robot=per_robot,
        extra_grid={
            "search_intervals": search_layout.n_intervals,
            "planned_starts": len(plan),
            "time_budget_s": None if time_budget is None else float(time_budget),
            "budget_exhausted": len(outcomes) < len(plan) or time.perf_counter() > deadline,
            "combinations": n_orders * 2 ** len(side_nodes),
            "orders_total": n_orders,
            "orders_searched": len({o.order for o in outcomes}),
            "refined_candidates": refined,
            "conflicting_pairs": [list(p[:2]) for p in side_nodes],
        },
    )


def _search(
    ca: Any,
    build: _Structure,
    layout: _Layout,
    phase_guess: np.ndarray,
    side_nodes: list,
    plan: list,
    deadline: float = math.inf,
) -> list[_Outcome]:
    """Every start: solve with its passing sides imposed, then released (warm-started); no new
    start after ``deadline`` (``time.perf_counter()`` seconds), the first always runs.
    """
    problem, wind = build.problem, build.wind
    nlp = _build_nlp(ca, build, layout, side_nodes)
    g_lb, g_ub = nlp.constraint_bounds(None)
    outcomes = []
    for order, sides in plan:
        if outcomes and time.perf_counter() > deadline:
            break
        x0, _ = _guess(problem, wind, layout, phase_guess, order)
        lbx, ubx = _variable_bounds(build, layout, order)
        x0 = np.clip(x0, lbx, ubx)
        if nlp.guide is not None:
            side_lb, side_ub = nlp.constraint_bounds(sides)
            x0 = np.array(nlp.guide(x0=x0, lbx=lbx, ubx=ubx, lbg=side_lb, ubg=side_ub)["x"])
        solution = nlp.polish(x0=x0, lbx=lbx, ubx=ubx, lbg=g_lb, ubg=g_ub)
        stats = nlp.polish.stats()
        outcomes.append(
            _Outcome(
                float(solution["f"]),
                bool(stats["success"]),
                str(stats["return_status"]),
                np.array(solution["x"]).ravel(),
                order,
            )
        )
    return outcomes
