"""Controllers that know the map: the learner's obstacle value (closed forms, finite-difference
gradients), ORCA's RVO2 polygons and roadmap, the CBF-QP's obstacle rows, the reference's smooth
obstacle constraints and the RL simulation's obstacle violations."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario
from mtepp.geometry import Obstacle
from mtepp.irl.obstacle_term import (
    ObstacleTerm,
    ObstacleTermError,
    obstacle_argument,
    obstacle_values,
    predicted_clearance,
    support,
)
from mtepp.irl.pair_term import conflict_geometry

ROOT = Path(__file__).resolve().parents[1]
HAVE_PYRVO = importlib.util.find_spec("pyrvo") is not None
HAVE_QP = all(importlib.util.find_spec(m) for m in ("qpsolvers", "clarabel"))
HAVE_CASADI = importlib.util.find_spec("casadi") is not None
needs_pyrvo = pytest.mark.skipif(not HAVE_PYRVO, reason="needs pyrvo ('mtepp[peers]')")
needs_qp = pytest.mark.skipif(not HAVE_QP, reason="needs qpsolvers, clarabel ('mtepp[peers]')")

SHAPES = [
    Obstacle("disc", "disc", (10.0, -5.0), 0.0, (8.0,)),
    Obstacle("box", "box", (-20.0, 15.0), 0.6, (12.0, 4.0)),
    Obstacle("capsule", "capsule", (30.0, 30.0), -0.4, (9.0, 3.0)),
    Obstacle("ellipse", "ellipse", (-5.0, -40.0), 1.1, (11.0, 4.0)),
]


def wall_scenario(path: Path) -> Path:
    """One robot from (-100, 10) to (100, 10) behind a wall at x = 0, off its middle (r_s 10 m)."""
    path.write_text(
        '<mujoco model="wall"><option timestep="0.01" integrator="RK4" gravity="0 0 0"/>'
        '<custom><numeric name="mtepp_safety_distance" data="10"/>'
        '<text name="mtepp_wind" data="none"/></custom>'
        '<default><joint type="slide" limited="false"/>'
        '<geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>'
        '<motor ctrlrange="-1 1" gear="1"/><site type="cylinder" size="1.5 0.05"/></default>'
        '<worldbody><geom name="wall" type="box" size="5 40 10" pos="0 0 0"/>'
        '<site name="goal_1" pos="100 10 0"/>'
        '<body name="robot_1" pos="-100 10 0"><joint name="robot_1_x" axis="1 0 0"/>'
        '<joint name="robot_1_y" axis="0 1 0"/><geom name="robot_1"/></body></worldbody>'
        '<actuator><motor name="robot_1_ux" joint="robot_1_x"/>'
        '<motor name="robot_1_uy" joint="robot_1_y"/></actuator></mujoco>'
    )
    return path


# --------------------------------------------------------------------------- the obstacle value
@pytest.mark.parametrize("obstacle", SHAPES, ids=lambda o: o.kind)
def test_support_is_the_largest_projection_of_the_outline(obstacle):
    directions = np.stack([np.cos(t := np.linspace(0, 6.28, 50)), np.sin(t)], axis=1)
    outline = obstacle.outline(4000)
    brute = np.max(directions @ outline.T, axis=1)
    exact = support([obstacle], directions[:, None])[:, 0]
    assert np.all(exact >= brute - 1e-9) and np.allclose(exact, brute, atol=0.05)


@pytest.mark.parametrize("obstacle", SHAPES, ids=lambda o: o.kind)
def test_positive_predicted_clearance_is_the_ray_minimum(obstacle):
    rng = np.random.default_rng(3)
    positions = rng.uniform(-90, 90, (40, 2))
    velocities = rng.normal(0, 3, (40, 2))
    clearance, _, _ = predicted_clearance([obstacle], positions, velocities)
    t = np.linspace(0, 600, 60001)
    for p, g, m in zip(positions, velocities, clearance[:, 0]):
        ray = obstacle.signed_distance(p + np.outer(t, g / np.linalg.norm(g)))
        if m > 0:
            assert m == pytest.approx(ray.min(), abs=1e-3)
        else:  # the ray enters the obstacle
            assert ray.min() <= 1e-6


def test_a_disc_gives_the_pair_terms_miss_distance_against_a_parked_robot():
    disc = SHAPES[0]
    rng = np.random.default_rng(4)
    positions = rng.uniform(-80, 80, (60, 2))
    velocities = rng.normal(0, 4, (60, 2))
    clearance, _, _ = predicted_clearance([disc], positions, velocities, speed_floor=1e-9)
    t_star, d2, *_ = conflict_geometry(positions - disc.centre, velocities, 1e-9)
    closing = (t_star > 0) & (clearance[:, 0] > 0)
    assert closing.sum() > 5
    np.testing.assert_allclose(clearance[closing, 0] + 8.0, np.sqrt(d2[closing]), atol=1e-6)


@pytest.mark.parametrize("obstacle", SHAPES, ids=lambda o: o.kind)
def test_the_velocity_gradient_matches_finite_differences(obstacle):
    rng = np.random.default_rng(5)
    n = 30
    positions = rng.uniform(-80, 80, (n, 2))
    velocities = rng.normal(0, 3, (n, 2))
    goals = rng.uniform(-100, 100, (n, 2))
    kw = dict(safety_distance=10.0, robot_radius=np.full(n, 1.0), acceleration=np.ones(n))

    def value(g):
        return obstacle_values(positions, g, goals, [obstacle], ObstacleTerm(), **kw)

    _, gradient = value(velocities)
    assert np.any(np.abs(gradient) > 1e-3)
    step = 1e-6
    numeric = np.zeros_like(gradient)
    for axis in range(2):
        e = np.zeros_like(velocities)
        e[:, axis] = step
        numeric[:, axis] = (value(velocities + e)[0] - value(velocities - e)[0]) / (2 * step)
    np.testing.assert_allclose(gradient, numeric, atol=1e-4 * (1 + np.abs(gradient).max()))


def test_a_robot_aimed_at_a_wall_is_turned_towards_the_nearer_end():
    wall = Obstacle("wall", "box", (0.0, -160.0), 0.0, (5.0, 120.0))  # top end at y = -40
    positions = np.array([[-100.0, -60.0]])
    ground = np.array([[5.0, 0.0]])  # straight at the wall, 20 m below its top end
    term = ObstacleTerm(urgency_price=0.0, bias=0.0)
    _, dv = obstacle_values(
        positions,
        ground,
        np.array([[150.0, -60.0]]),
        [wall],
        term,
        safety_distance=30.0,
        robot_radius=np.zeros(1),
        acceleration=np.ones(1),
    )
    # the policy moves along -dV/dg: up, towards the gap
    assert -dv[0, 1] > 0 and abs(dv[0, 0]) < 1e-9


def test_the_argument_is_half_r_inverse_b_transpose_the_gradient_and_zero_without_a_map():
    scenario = load_scenario(ROOT / "models" / "doorway_swap.xml")
    problem = scenario.problem
    positions = problem.starts + np.array([100.0, 0.0])
    ground = np.tile([[4.0, 0.0]], (problem.n_robots, 1))
    term = ObstacleTerm()
    _, dv = obstacle_values(
        positions,
        ground,
        problem.goals,
        problem.obstacles,
        term,
        safety_distance=problem.safety_distance,
        robot_radius=problem.robot_radius,
        acceleration=np.min(problem.input_bound * problem.input_gain, axis=1),
    )
    argument = obstacle_argument(positions, ground, problem, term)
    np.testing.assert_allclose(argument, 0.5 * dv * problem.input_gain / problem.input_weight)
    assert np.any(argument != 0)
    plain = load_scenario(ROOT / "models" / "paper_three_robots.xml").problem
    assert not np.any(obstacle_argument(plain.starts, plain.starts * 0 + 1, plain, term))


def test_bad_settings_name_the_setting():
    with pytest.raises(ObstacleTermError, match=r"ObstacleTerm.bias must be in \[0, 1\); got 1"):
        ObstacleTerm(bias=1.0)
    with pytest.raises(ObstacleTermError, match=r"ObstacleTerm.range must be a positive number"):
        ObstacleTerm(range=0.0)
    with pytest.raises(ObstacleTermError, match=r"ground_velocities must have shape \(2, 2\)"):
        obstacle_values(
            np.zeros((2, 2)),
            np.zeros((2, 3)),
            np.zeros((2, 2)),
            SHAPES,
            ObstacleTerm(),
            safety_distance=1.0,
            robot_radius=np.zeros(2),
            acceleration=np.ones(2),
        )


# --------------------------------------------------------------------------- ORCA
@needs_pyrvo
@pytest.mark.parametrize("obstacle", SHAPES, ids=lambda o: o.kind)
def test_the_orca_polygon_is_counter_clockwise_and_holds_the_grown_shape(obstacle):
    from harness.controllers.orca_map import obstacle_polygon

    polygon = obstacle_polygon(obstacle, 6.0, 32)
    edges = np.roll(polygon, -1, axis=0) - polygon
    area = 0.5 * np.sum(
        polygon[:, 0] * np.roll(polygon[:, 1], -1) - np.roll(polygon[:, 0], -1) * polygon[:, 1]
    )
    assert area > 0
    outline = obstacle.outline(2000)
    grown = outline + 6.0 * obstacle.gradient(outline)
    # inside every edge's left half-plane (counter-clockwise)
    cross = edges[:, None, 0] * (grown[None, :, 1] - polygon[:, None, 1]) - edges[:, None, 1] * (
        grown[None, :, 0] - polygon[:, None, 0]
    )
    assert np.all(cross >= -1e-6)


@needs_pyrvo
def test_orca_polygon_refuses_a_negative_inflation():
    from harness.controllers.orca_map import obstacle_polygon
    from mtepp.problem import ProblemError

    with pytest.raises(ProblemError, match="inflation must be >= 0 m; got -1"):
        obstacle_polygon(SHAPES[0], -1.0)


@needs_pyrvo
def test_orca_goes_round_a_wall_through_the_cli(tmp_path):
    scenario = wall_scenario(tmp_path / "wall.xml")
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "run",
            str(scenario),
            "--controller",
            "orca",
            "--duration",
            "80",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stdout + run.stderr
    assert "robot_1          yes" in run.stdout
    assert "obstacle violations 0" in run.stdout


@needs_pyrvo
def test_orca_caps_its_speed_towards_a_wall_at_what_it_can_stop_from(tmp_path):
    from harness.controllers.orca import ORCAController

    problem = load_scenario(wall_scenario(tmp_path / "wall.xml")).problem
    orca = ORCAController()
    orca.reset(problem, rng=np.random.default_rng(0))
    par = orca.parameters
    edge = problem.safety_distance + par.obstacle_margin + float(problem.robot_radius[0])
    # the wall's face is x = -5 in front of the robot (y = 10 is within its length)
    positions = np.array([[-60.0, 10.0], [-60.0, 10.0], [-60.0, 10.0], [-5.0 - edge - 1, 10.0]])
    positions = np.vstack([positions, [[-5.0 - edge + 0.5, 10.0]]])
    velocities = np.array([[8.0, 0.0], [0.0, 8.0], [-3.0, 1.0], [8.0, 0.0], [8.0, 3.0]])
    capped = orca._brake_for_obstacles(positions, velocities)
    stop = np.sqrt(2 * par.obstacle_braking * (55.0 - edge))
    np.testing.assert_allclose(capped[0], [stop, 0.0])  # heading at it: the braking speed
    np.testing.assert_array_equal(capped[1:3], velocities[1:3])  # along it, away from it
    np.testing.assert_allclose(capped[3], [np.sqrt(2 * par.obstacle_braking * 1.0), 0.0])
    # inside the edge: no speed towards the wall at all, the rest kept
    np.testing.assert_allclose(capped[4], [0.0, 3.0], atol=1e-12)


@needs_pyrvo
@pytest.mark.slow
@pytest.mark.parametrize("name", ["doorway_swap", "corridor_head_on", "cluttered_field"])
def test_orca_brings_every_robot_home_on_the_obstacle_scenarios(name):
    from harness.controllers.orca import ORCAController

    scenario = load_scenario(ROOT / "models" / f"{name}.xml")
    result = run_episode(scenario, ORCAController(), settings=RunSettings(duration=200.0), rng=0)
    assert all(result.arrived), result.arrival_times
    assert not result.safety.violations and not result.safety.obstacle_violations


# --------------------------------------------------------------------------- CBF
@needs_qp
def test_cbf_has_one_row_per_obstacle_in_range_with_the_barrier_condition(tmp_path):
    from harness.controllers.cbf import CBFController, CBFParameters

    scenario = load_scenario(wall_scenario(tmp_path / "wall.xml"))
    par = CBFParameters(activation_distance=100.0)
    cbf = CBFController(par)
    cbf.reset(scenario.problem, rng=np.random.default_rng(0))
    positions, ground = np.array([[-40.0, 10.0]]), np.array([[3.0, 0.0]])
    rows, bounds, barriers = cbf.obstacle_constraints(positions, ground)
    h = 40.0 - 5.0 - 10.0  # clearance minus r_s
    np.testing.assert_allclose(rows, [[-1.0, 0.0]])  # the wall's normal at the robot, times B
    np.testing.assert_allclose(barriers, [h])
    rate = -3.0
    np.testing.assert_allclose(bounds, [-(0.3 + 0.3) * rate - 0.3 * 0.3 * h])
    far = cbf.obstacle_constraints(np.array([[-200.0, 0.0]]), ground)
    assert far[0].shape == (0, 2)


@needs_qp
def test_cbf_stops_a_robot_before_the_wall(tmp_path):
    from harness.controllers.cbf import CBFController

    scenario = load_scenario(wall_scenario(tmp_path / "wall.xml"))
    result = run_episode(scenario, CBFController(), settings=RunSettings(duration=60.0), rng=0)
    assert not result.safety.obstacle_violations
    assert result.safety.min_obstacle_clearance >= 10.0


# --------------------------------------------------------------------------- reference
@pytest.mark.parametrize("obstacle", SHAPES, ids=lambda o: o.kind)
def test_the_reference_barrier_holds_the_grown_obstacle(obstacle):
    from mtepp.optimum.shooting import obstacle_barrier

    points = np.random.default_rng(6).uniform(-120, 120, (60000, 2))
    feasible = obstacle_barrier(obstacle, 10.0)(points) >= 1
    assert feasible.mean() > 0.5
    assert obstacle.signed_distance(points[feasible]).min() >= 10.0 - 1e-9


@pytest.mark.skipif(not HAVE_CASADI, reason="needs casadi ('mtepp[reference]')")
def test_the_reference_goes_round_a_wall(tmp_path):
    from mtepp.optimum.reference import solve_reference

    problem = load_scenario(wall_scenario(tmp_path / "wall.xml")).problem
    result = solve_reference(problem, wind=(0.0, 0.0), nodes=30, starts=1, collision_substeps=3)
    assert result.converged
    assert result.grid["min_obstacle_clearance_m"] >= 10.0 - 0.5  # between constrained points
    straight = solve_reference(
        problem, wind=(0.0, 0.0), nodes=30, starts=1, collision_avoidance=False
    )
    assert result.J > straight.J  # the detour costs


# --------------------------------------------------------------------------- RL simulation
def test_the_rl_simulation_counts_obstacle_violations(tmp_path):
    from harness.rl.simulation import TeamSimulation

    simulation = TeamSimulation(wall_scenario(tmp_path / "wall.xml"), duration=60.0)
    simulation.reset(np.random.default_rng(0))
    outcome = None
    for _ in range(200):
        outcome = simulation.step(np.array([[1.0, 0.0]]))  # straight into the wall
        if outcome.obstacle_violations:
            break
    assert outcome is not None and outcome.obstacle_violations == 1


def test_the_learner_with_its_obstacle_term_goes_round_a_wall(tmp_path):
    # TeamConfig.obstacle_term (off by default): blind (no wall barrier) and without its plan
    # around the map, the learner drives through the wall; with the term, it goes round it and
    # still arrives; the shipped learner (no term, the plan and the wall barrier on) goes round
    # it too; the wall barrier alone (no plan) keeps it out of the wall
    from mtepp.irl.team import PairTerm, TeamConfig, TeamIRLController

    scenario = load_scenario(wall_scenario(tmp_path / "wall.xml"))
    settings = RunSettings(duration=120)
    unplanned = TeamIRLController(
        team=TeamConfig(pair=PairTerm(plan_around=False), wall_barrier=None)
    )
    blind = run_episode(scenario, unplanned, settings=settings, rng=0).to_dict()
    braked = TeamIRLController(team=TeamConfig(pair=PairTerm(plan_around=False)))
    held = run_episode(scenario, braked, settings=settings, rng=0).to_dict()
    assert held["obstacle_violations"] == 0 and held["min_obstacle_clearance"] > 10.0
    assert held["learner"]["wall_barrier"]["margin"] == pytest.approx(1.0)  # 3 m at r_s 30
    planned = run_episode(scenario, TeamIRLController(), settings=settings, rng=0).to_dict()
    assert planned["all_arrived"] and planned["obstacle_violations"] == 0
    mapped = TeamIRLController(team=TeamConfig(obstacle_term=ObstacleTerm()))
    seeing = run_episode(scenario, mapped, settings=settings, rng=0).to_dict()
    assert blind["obstacle_violations"] == 1 and blind["min_obstacle_clearance"] < 0
    assert "obstacle_term" not in blind["learner"] and "wall_barrier" not in blind["learner"]
    assert seeing["all_arrived"] and seeing["obstacle_violations"] == 0
    assert seeing["min_obstacle_clearance"] > 10.0  # r_s
    assert seeing["learner"]["obstacle_term"] == vars(ObstacleTerm())
