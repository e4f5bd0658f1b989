"""The offline optimum (``mtepp.optimum.reference``) against closed forms and the DESIGN.md
numbers."""

from __future__ import annotations

import builtins
import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest

from mtepp.cost import arrival_cost
from mtepp.optimum.reference import (
    ReferenceError,
    ReferenceUnavailable,
    minimum_time_closed_form,
    solve_reference,
)
from mtepp.problem import TeamProblem

needs_casadi = pytest.mark.skipif(
    importlib.util.find_spec("casadi") is None, reason="the reference extra (casadi) is missing"
)

STARTS = [(185.0, 160.0), (0.0, 160.0), (90.0, 150.0)]
GOALS = [(0.0, 0.0), (185.0, 0.0), (0.0, 60.0)]
WIND = (2.0, 2.0)


def paper_problem(**overrides) -> TeamProblem:
    return TeamProblem(starts=STARTS, goals=GOALS, **overrides)


def single(index: int, **overrides) -> TeamProblem:
    return TeamProblem(starts=[STARTS[index]], goals=[GOALS[index]], **overrides)


def close(value: float, target: float, rel: float = 5e-3) -> bool:
    return abs(value - target) <= rel * abs(target)


# --------------------------------------------------------------------------- closed form
@pytest.mark.parametrize(("index", "expected"), [(0, 29.35), (1, 27.46), (2, 21.18)])
def test_closed_form_minimum_time_matches_design(index: int, expected: float) -> None:
    value = minimum_time_closed_form(STARTS[index], GOALS[index], WIND, 1.0)
    assert value == pytest.approx(expected, abs=5e-3)


def test_closed_form_without_wind_is_the_rest_to_rest_bang_bang() -> None:
    # rest to rest over distance D with |a| <= 1: T = 2 sqrt(D).
    assert minimum_time_closed_form((0, 0), (100, 36), (0, 0), 1.0) == pytest.approx(20.0)


def test_closed_form_simulated_bang_bang_arrives() -> None:
    """The axis formula's switch time drives (x0, w) exactly to (xf, 0)."""
    a, w, p0 = 0.7, 1.5, -40.0  # goal ahead, wind helps
    t_total = minimum_time_closed_form((0.0, 0.0), (-p0, 0.0), (w, 0.0), (a, 1.0))
    # u = +a then -a (switching function < 0): g rises from w to w + a t1, then falls to 0.
    t1 = (t_total * a - w) / (2 * a)
    g1 = w + a * t1
    x = w * t1 + 0.5 * a * t1**2 + g1 * (t_total - t1) - 0.5 * a * (t_total - t1) ** 2
    assert g1 - a * (t_total - t1) == pytest.approx(0.0, abs=1e-12)
    assert x == pytest.approx(-p0, rel=1e-12)


@needs_casadi
@pytest.mark.parametrize("index", [0, 1, 2])
def test_solver_reaches_the_closed_form_minimum_time(index: int) -> None:
    problem = single(index, energy_weight=1e-6)
    result = solve_reference(problem, wind=WIND, accounting="team", nodes=120)
    expected = minimum_time_closed_form(STARTS[index], GOALS[index], WIND, 1.0)
    assert result.converged
    # piecewise-constant inputs cannot switch inside an interval: T is a tight upper bound.
    assert expected - 1e-6 <= result.T <= expected * 1.001
    assert result.max_abs_u <= 1.0


# --------------------------------------------------------------------------- single robots
@needs_casadi
@pytest.mark.parametrize(
    ("index", "target", "arrival"), [(0, 57.12, 41.2), (1, 51.50, None), (2, 43.04, None)]
)
def test_single_robot_time_energy_optimum(index: int, target: float, arrival) -> None:
    for accounting in ("team", "per-robot"):
        result = solve_reference(single(index), wind=WIND, accounting=accounting)
        assert result.converged
        assert close(result.J, target), result.J
        horizon = result.T if accounting == "team" else result.arrival_times[0]
        if arrival is not None:
            assert horizon == pytest.approx(arrival, abs=0.1)
        assert result.J == pytest.approx(horizon + result.energy, rel=1e-9)


# --------------------------------------------------------------------------- the paper's team
@pytest.fixture(scope="module")
def team_result():
    return solve_reference(paper_problem(), wind=WIND, accounting="team")


@needs_casadi
def test_paper_team_optimum(team_result) -> None:
    r = team_result
    assert r.converged, r.message
    assert close(r.J, 70.47)
    assert close(r.T, 50.74)
    assert close(r.energy, 19.73)
    assert r.max_abs_u == pytest.approx(0.70, abs=0.02)
    assert r.starts == 8 and 1 <= r.best_hits <= r.starts
    # safe at every constrained point; the exact between-node dip is small and reported.
    assert r.node_min_separation >= 30.0 - 1e-5
    assert r.min_separation >= 30.0 - 0.1
    assert r.grid["worst_between_node_dip_m"] == pytest.approx(
        r.node_min_separation - r.min_separation, abs=0.05
    )


@needs_casadi
def test_team_trajectory_is_consistent(team_result, tmp_path) -> None:
    r = team_result
    k, n = r.inputs.shape[:2]
    assert r.times.shape == (k + 1,) and r.positions.shape == (k + 1, n, 2)
    assert r.times[-1] == pytest.approx(r.T)
    np.testing.assert_allclose(r.positions[0], STARTS)
    np.testing.assert_allclose(r.positions[-1], GOALS, atol=1e-6)
    np.testing.assert_allclose(r.velocities[-1], -np.broadcast_to(WIND, (n, 2)), atol=1e-6)
    # replaying the held inputs with the exact discretisation reproduces the nodes.
    h = np.diff(r.times)[:, None, None]
    pos, vel = r.positions[0].copy(), r.velocities[0].copy()
    for step in range(k):
        pos = pos + (vel + WIND) * h[step] + 0.5 * r.inputs[step] * h[step] ** 2
        vel = vel + r.inputs[step] * h[step]
    np.testing.assert_allclose(pos, GOALS, atol=1e-4)
    j_team, _ = arrival_cost(
        r.times, r.inputs, np.full(n, r.T), rho=1.0, energy_weight=np.ones((n, 2))
    )
    assert j_team == pytest.approx(r.J, rel=1e-6)
    summary = json.loads(json.dumps(r.to_dict()))
    for key in (
        "J",
        "T",
        "energy",
        "min_separation",
        "max_abs_u",
        "solve_time_s",
        "converged",
        "starts",
        "best_hits",
        "grid",
    ):
        assert key in summary
    assert "arrival_times" not in summary and "positions" not in summary
    saved = np.load(r.save_trajectory(tmp_path / "team.npz"))
    np.testing.assert_array_equal(saved["inputs"], r.inputs)


@needs_casadi
@pytest.mark.slow
def test_paper_per_robot_optimum() -> None:
    r = solve_reference(paper_problem(), wind=WIND, accounting="per-robot")
    assert r.converged, r.message
    assert close(r.J, 153.30)
    np.testing.assert_allclose(r.arrival_times, [39.7, 41.8, 29.7], atol=0.2)
    assert r.node_min_separation >= 30.0 - 1e-5
    _, j_per_robot = arrival_cost(
        r.times, r.inputs, r.arrival_times, rho=1.0, energy_weight=np.ones((3, 2))
    )
    assert j_per_robot == pytest.approx(r.J, rel=1e-6)
    # a robot that arrived sits at its goal (V = -W, U = 0) and still counts for collisions.
    for robot, t_i in enumerate(r.arrival_times):
        after = r.times >= t_i - 1e-9
        np.testing.assert_allclose(
            r.positions[after, robot], [GOALS[robot]] * after.sum(), atol=1e-6
        )
        assert np.all(r.inputs[after[:-1], robot] == 0.0)
    assert "arrival_times" in r.to_dict() and "T" not in r.to_dict()


@needs_casadi
@pytest.mark.slow
def test_without_wind_and_without_collision_avoidance() -> None:
    calm = solve_reference(paper_problem(), wind=(0.0, 0.0), accounting="team")
    assert close(calm.J, 63.56)
    free = solve_reference(paper_problem(), wind=WIND, accounting="team", collision_avoidance=False)
    assert close(free.J, 69.76)
    assert free.starts == 1 and free.min_separation < 30.0  # the constraint binds


@needs_casadi
@pytest.mark.slow
def test_fixed_final_time_costs_more(team_result) -> None:
    fixed = solve_reference(paper_problem(), wind=WIND, accounting="team", final_time=40.0)
    assert fixed.T == pytest.approx(40.0)
    assert close(fixed.J, 76.80)
    assert fixed.J > team_result.J


# --------------------------------------------------------------------------- errors
def test_missing_casadi_says_how_to_install(monkeypatch) -> None:
    real_import = builtins.__import__

    def no_casadi(name, *args, **kwargs):
        if name == "casadi" or name.startswith("casadi."):
            raise ImportError("No module named 'casadi'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_casadi)
    with pytest.raises(ReferenceUnavailable, match=r"pip install 'mtepp\[reference\]'"):
        solve_reference(single(0), wind=WIND)
    assert issubclass(ReferenceUnavailable, RuntimeError)


@pytest.mark.parametrize("wind", [(1.0, 2.0, 3.0), [[1.0, 2.0]] * 2, (np.nan, 0.0), "east"])
def test_bad_wind_is_rejected(wind) -> None:
    with pytest.raises((ReferenceError, ValueError), match="wind"):
        solve_reference(paper_problem(), wind=wind)


def test_accounting_typo_is_caught_before_the_wind_array() -> None:
    with pytest.raises(ReferenceError, match="accounting"):
        solve_reference(paper_problem(), wind=np.zeros((3, 2)), accounting="per_robot")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"accounting": "team-time"}, "accounting must be 'team' or 'per-robot'"),
        ({"nodes": 2}, "nodes"),
        ({"nodes": 50.5}, "nodes"),
        ({"starts": 0}, "starts"),
        ({"collision_substeps": -1}, "collision_substeps"),
        ({"search_nodes": 1}, "search_nodes"),
        ({"final_time": -1.0}, "final_time"),
        ({"final_time": 40.0, "accounting": "per-robot"}, "final_time"),
        ({"time_budget": 0.0}, "time_budget"),
        ({"time_budget": float("inf")}, "time_budget"),
    ],
)
def test_bad_arguments_are_rejected(kwargs, match) -> None:
    with pytest.raises(ReferenceError, match=match):
        solve_reference(paper_problem(), wind=WIND, **kwargs)
    assert issubclass(ReferenceError, ValueError)


def test_infeasible_geometry_is_explained() -> None:
    problem = TeamProblem(starts=[(0, 0), (10, 0)], goals=[(100, 0), (0, 100)])
    message = "starts of robot_1 and robot_2 are 10.000 m apart"
    with pytest.raises(ReferenceError, match=re.escape(message)):
        solve_reference(problem, wind=WIND)


@needs_casadi
def test_sampled_starts_are_reproducible() -> None:
    kwargs = {"wind": WIND, "accounting": "per-robot", "nodes": 24, "starts": 3}
    a = solve_reference(paper_problem(), rng=7, **kwargs)
    b = solve_reference(paper_problem(), rng=7, **kwargs)
    assert a.starts == b.starts == 3
    assert a.J == b.J and a.order == b.order


@needs_casadi
def test_time_budget_stops_starting_new_starts(monkeypatch) -> None:
    import mtepp.optimum.reference as reference

    class Clock:  # every reading is 100 s later: the 50 s budget is spent after the first start
        now = 0.0

        @classmethod
        def perf_counter(cls) -> float:
            cls.now += 100.0
            return cls.now

    monkeypatch.setattr(reference, "time", Clock)
    result = solve_reference(
        paper_problem(),
        wind=WIND,
        accounting="per-robot",
        nodes=24,
        starts=3,
        rng=7,
        time_budget=50.0,
    )
    grid = result.grid
    assert result.starts == 1 and grid["planned_starts"] == 3
    assert grid["budget_exhausted"] and grid["time_budget_s"] == 50.0
    assert grid["orders_total"] == 6 and grid["orders_searched"] == 1
    assert grid["combinations"] == 6 * 2 ** len(grid["conflicting_pairs"])
    assert result.converged  # IPOPT's own cap (the real 50 s) was not reached


# --------------------------------------------------------------------------- command line
def _reference_cli(argv: list[str]) -> int:
    import argparse

    reference_command = pytest.importorskip("harness.cli.reference")
    parser = argparse.ArgumentParser(prog="mtepp")
    reference_command.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["reference", *argv])
    return args.handler(args)


MODELS = Path(__file__).resolve().parents[1] / "models"


@needs_casadi
def test_cli_writes_json_and_trajectory(tmp_path, capsys) -> None:
    out, trajectory = tmp_path / "ref.json", tmp_path / "ref.npz"
    status = _reference_cli(
        [
            str(MODELS / "single_robot.xml"),
            "--wind",
            "constant:2,2",
            "--accounting",
            "per-robot",
            "--json",
            str(out),
            "--trajectory",
            str(trajectory),
        ]
    )
    assert status == 0
    summary = json.loads(out.read_text())
    for key in (
        "J",
        "arrival_times",
        "energy",
        "min_separation",
        "max_abs_u",
        "solve_time_s",
        "converged",
        "starts",
        "best_hits",
    ):
        assert key in summary
    assert np.load(trajectory)["positions"].shape[1] == 1
    assert "J = " in capsys.readouterr().out


@pytest.mark.parametrize(
    ("wind", "match"),
    [("gust:sigma=1,tau=2", "needs a known constant wind, not 'gust'"), ("constant:2", "wy")],
)
def test_cli_refuses_non_constant_winds(wind, match, capsys) -> None:
    assert _reference_cli([str(MODELS / "single_robot.xml"), "--wind", wind]) == 2
    assert match in capsys.readouterr().err


def test_cli_without_casadi_says_how_to_install(monkeypatch, capsys) -> None:
    real_import = builtins.__import__

    def no_casadi(name, *args, **kwargs):
        if name == "casadi":
            raise ImportError("No module named 'casadi'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_casadi)
    assert _reference_cli([str(MODELS / "single_robot.xml")]) == 2
    err = capsys.readouterr().err
    assert "pip install 'mtepp[reference]'" in err and "Traceback" not in err


@needs_casadi
def test_optimal_trajectory_replays_open_loop_in_mujoco(team_result) -> None:
    """Held inputs, averaged over each physics step, drive the MuJoCo world to the goals."""
    pytest.importorskip("mujoco")
    from harness.scenario import load_scenario
    from harness.wind import ConstantWind
    from harness.world import World

    scenario = load_scenario(MODELS / "paper_three_robots.xml")
    np.testing.assert_array_equal(scenario.problem.starts, STARTS)
    np.testing.assert_array_equal(scenario.problem.goals, GOALS)
    r = team_result
    world = World(scenario, ConstantWind(*WIND))
    dt = world.timestep
    closest = np.inf
    for step in range(int(np.ceil(r.T / dt))):
        t0, t1 = step * dt, (step + 1) * dt
        share = (np.clip(r.times[1:], t0, t1) - np.clip(r.times[:-1], t0, t1)) / dt
        world.step(np.tensordot(share, r.inputs, axes=1))
        p = world.positions
        closest = min(closest, *(np.linalg.norm(p[i] - p[j]) for i, j in ((0, 1), (0, 2), (1, 2))))
    np.testing.assert_allclose(world.positions, GOALS, atol=1e-3)
    np.testing.assert_allclose(world.velocities, -np.broadcast_to(WIND, (3, 2)), atol=1e-3)
    assert closest >= 30.0 - r.grid["worst_between_node_dip_m"] - 1e-3
