"""The plan around parked robots and obstacles (mtepp.irl.plan_around) and its use in the input
law: headings on constructed maps, the segment distances against brute force, the stuck robot of
a generated layout, and the settings' validation."""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.geometry import Obstacle
from mtepp.irl.pair_term import PairTerm, PairTermError
from mtepp.irl.plan_around import PlanAround, PlanAroundError, _shape_table, segment_clearance
from mtepp.irl.team import TeamConfig, TeamIRLController
from mtepp.problem import TeamProblem

R_S = 30.0


def _planner(goals, obstacles=(), margin: float = 6.0, **settings) -> PlanAround:
    goals = np.asarray(goals, dtype=float)
    radius = np.zeros(len(goals))
    return PlanAround(obstacles, goals, radius, R_S + margin + radius, **settings)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b)))


def _clears(planner: PlanAround, i: int, start, direction, length, parked) -> bool:
    """Whether the segment from ``start`` along ``direction`` keeps robot i's clearance."""
    table = planner._map(i, tuple(int(j) for j in np.flatnonzero(parked)))[0]
    end = np.asarray(start) + length * np.asarray(direction)
    got = segment_clearance(table, np.asarray(start)[None], end[None])[0]
    return bool(np.all(got >= planner.clearance[i] * (1 - 1e-6)))


def test_a_free_straight_path_keeps_the_goal_direction() -> None:
    # robot 0 from (0, 0) to (200, 0); robot 1 parked 50 m off the line (C = 36 m)
    planner = _planner([[200.0, 0.0], [100.0, 50.0]])
    positions = np.array([[0.0, 0.0], [100.0, 50.0]])
    directions, blocked = planner.headings(positions, np.array([False, True]))
    assert not blocked[0]
    np.testing.assert_allclose(directions[0], [1.0, 0.0])


@pytest.mark.parametrize("offset", [0.0, 10.0, -20.0])
def test_a_parked_robot_on_the_path_is_passed_on_the_shorter_side(offset: float) -> None:
    planner = _planner([[200.0, 0.0], [100.0, offset]])
    positions = np.array([[0.0, 0.0], [100.0, offset]])
    parked = np.array([False, True])
    directions, blocked = planner.headings(positions, parked)
    assert blocked[0] and not blocked[1]
    assert not planner.by_map[0]  # only a parked robot: the plan waits until the robot is stuck
    turn = _angle(np.array([1.0, 0.0]), directions[0])
    # the disc's cone from (0, 0): asin(36 / 100) = 21 degrees; the heading is outside it
    bearing = np.degrees(np.arctan2(offset, 100.0))
    assert abs(turn - bearing) >= np.degrees(np.arcsin(36.0 / np.hypot(100.0, offset))) - 1e-6
    if offset != 0.0:  # the disc lies to one side: go round the other
        assert np.sign(turn) == -np.sign(offset)
    # the first leg clears the disc (up to the vertex it heads for)
    assert _clears(planner, 0, positions[0], directions[0], 80.0, parked)


def test_two_parked_robots_closer_than_two_clearances_are_passed_outside() -> None:
    # discs 60 m apart on the line x = 100 (gap 60 m < 2 C = 72 m): no way between them
    goals = [[200.0, 0.0], [100.0, 30.0], [100.0, -30.0]]
    planner = _planner(goals)
    positions = np.array([[0.0, 0.0], [100.0, 30.0], [100.0, -30.0]])
    parked = np.array([False, True, True])
    directions, blocked = planner.headings(positions, parked)
    assert blocked[0]
    # outside both cones: the outer tangent is above atan(30/100) + asin(36/104.4)
    outer = np.degrees(np.arctan2(30.0, 100.0) + np.arcsin(36.0 / np.hypot(100.0, 30.0)))
    assert abs(_angle(np.array([1.0, 0.0]), directions[0])) >= outer - 1e-6


def test_a_gap_wider_than_two_clearances_is_taken() -> None:
    # discs 80 m apart (gap 80 m > 72 m): the straight path between them is clear
    goals = [[200.0, 0.0], [100.0, 40.0], [100.0, -40.0]]
    planner = _planner(goals)
    positions = np.array([[0.0, 0.0], [100.0, 40.0], [100.0, -40.0]])
    directions, blocked = planner.headings(positions, np.array([False, True, True]))
    assert not blocked[0]
    np.testing.assert_allclose(directions[0], [1.0, 0.0])


@pytest.mark.parametrize("fraction", [0.94, None])
def test_a_gap_closed_at_the_clearance_but_open_at_the_gap_clearance(fraction) -> None:
    # discs 70 m apart on x = 100: closed at C = 36 m (2 C (1 + slack) = 73.4 m), open at the
    # gap clearance 0.94 C = 33.8 m (69.0 m): the plan goes through its middle, at once
    goals = [[200.0, 0.0], [100.0, 35.0], [100.0, -35.0]]
    planner = _planner(goals, gap_fraction=fraction)
    positions = np.array([[0.0, 0.0], [100.0, 35.0], [100.0, -35.0]])
    parked = np.array([False, True, True])
    directions, blocked = planner.headings(positions, parked, allowed=np.zeros(3, dtype=bool))
    if fraction is None:  # not stuck: no plan yet; once stuck, round the outside
        assert not blocked[0]
        directions, blocked = planner.headings(positions, parked)
        outer = np.degrees(np.arctan2(35.0, 100.0) + np.arcsin(36.0 / np.hypot(100.0, 35.0)))
        assert blocked[0]
        assert abs(_angle(np.array([1.0, 0.0]), directions[0])) >= outer - 1e-6
    else:  # through the gap node (100, 0), before the robot is stuck
        assert blocked[0] and planner.by_map[0]
        np.testing.assert_allclose(directions[0], [1.0, 0.0], atol=1e-9)
        # the leg keeps the gap clearance from both discs, and from its far end the goal
        table = planner._map(0, (1, 2))[0]
        got = segment_clearance(table, positions[:1], np.array([[100.0, 0.0]]))[0]
        assert np.all(got >= 0.94 * 36.0 * (1 - 1e-6)) and np.all(got < 36.0)


def test_a_gap_narrower_than_two_gap_clearances_stays_closed() -> None:
    # discs 66 m apart: below 2 (0.94 C) (1 + slack) = 69.0 m, the plan goes round the outside
    goals = [[200.0, 0.0], [100.0, 33.0], [100.0, -33.0]]
    planner = _planner(goals, gap_fraction=0.94)
    positions = np.array([[0.0, 0.0], [100.0, 33.0], [100.0, -33.0]])
    directions, blocked = planner.headings(positions, np.array([False, True, True]))
    assert blocked[0] and not planner.by_map[0]
    outer = np.degrees(np.arctan2(33.0, 100.0) + np.arcsin(36.0 / np.hypot(100.0, 33.0)))
    assert abs(_angle(np.array([1.0, 0.0]), directions[0])) >= outer - 1e-6


@pytest.mark.parametrize("value", [0.0, -0.5, 1.5, float("nan")])
def test_the_gap_fraction_is_validated(value: float) -> None:
    with pytest.raises(
        PlanAroundError, match=r"PlanAround gap_fraction must be in \(0, 1\] or None; got"
    ):
        _planner([[200.0, 0.0]], gap_fraction=value)


def test_a_parked_robot_whose_disc_holds_the_goal_is_not_planned_around() -> None:
    planner = _planner([[200.0, 0.0], [220.0, 0.0]])  # robot 1 parked 20 m from robot 0's goal
    positions = np.array([[0.0, 0.0], [220.0, 0.0]])
    _, blocked = planner.headings(positions, np.array([False, True]))
    assert not blocked[0]


def test_a_wall_is_passed_through_its_gap() -> None:
    # a wall along x = 0 with a gap |y| < 50 (the doorway's shape): from (-100, 120) to
    # (100, 120) the plan heads for the gap, not over the wall's far end at y = 290
    walls = (
        Obstacle("south", "box", (0.0, -170.0), 0.0, (5.0, 120.0)),
        Obstacle("north", "box", (0.0, 170.0), 0.0, (5.0, 120.0)),
    )
    planner = _planner([[100.0, 120.0]], obstacles=walls, margin=4.0)
    directions, blocked = planner.headings(np.array([[-100.0, 120.0]]), np.array([False]))
    assert blocked[0] and planner.by_map[0]  # a wall of the map: the plan is taken at once
    # the ray along the heading crosses x = -5 (the wall's face) inside the gap
    t = 95.0 / directions[0, 0]
    assert directions[0, 0] > 0 and abs(120.0 + t * directions[0, 1]) < 50.0


def test_a_blind_spot_free_map_changes_nothing() -> None:
    planner = _planner([[100.0, 0.0], [0.0, 100.0]])
    positions = np.array([[0.0, 0.0], [50.0, 50.0]])
    directions, blocked = planner.headings(positions, np.array([False, False]))
    assert not np.any(blocked)
    np.testing.assert_allclose(directions[1], [-np.sqrt(0.5), np.sqrt(0.5)])


@pytest.mark.parametrize("kind", ["disc", "box", "capsule", "ellipse"])
def test_segment_clearance_is_the_distance_or_a_tight_lower_bound(kind: str) -> None:
    sizes = {"disc": (7.0,), "box": (8.0, 3.0), "capsule": (6.0, 2.0), "ellipse": (9.0, 4.0)}
    shape = Obstacle("s", kind, (3.0, -2.0), 0.6, sizes[kind])
    rng = np.random.default_rng(4)
    starts = rng.uniform(-60, 60, (200, 2))
    ends = rng.uniform(-60, 60, (200, 2))
    got = segment_clearance(_shape_table([shape]), starts, ends)[:, 0]
    s = np.linspace(0, 1, 4001)
    brute = np.array(
        [
            shape.signed_distance(a[None] + s[:, None] * (b - a)[None]).min()
            for a, b in zip(starts, ends)
        ]
    )
    outside = brute > 0.5
    if kind == "disc":  # exact (the brute force samples the segment: it can only be above)
        assert np.all(got[outside] <= brute[outside] + 1e-9)
        np.testing.assert_allclose(got[outside], brute[outside], atol=0.05)
    else:  # never above the distance, within 0.2% of the distance to the shape's far side
        assert np.all(got[outside] <= brute[outside] + 1e-9)
        assert np.all(got[outside] >= brute[outside] - 2e-3 * (brute[outside] + 10.0))


def _stuck_team() -> tuple[TeamIRLController, np.ndarray]:
    """Robot 0 from (0, 0) to (200, 0), robot 1 parked at (100, 0) on its path."""
    problem = TeamProblem(
        starts=np.array([[0.0, 0.0], [100.0, 0.0]]),
        goals=np.array([[200.0, 0.0], [100.0, 0.0]]),
        safety_distance=R_S,
    )
    controller = TeamIRLController()
    controller.reset(problem, rng=0)
    controller.law.parked[1] = True
    z = np.array([[-150.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])  # robot 0 at (50, 0), still
    return controller, z


def test_a_stuck_robot_reads_its_own_value_on_the_planned_heading() -> None:
    controller, z = _stuck_team()
    law = controller.law
    u = law(z, 10.0, probing=False)
    assert law.planning[0] and not law.planning[1] and law.plan_periods == 1
    # the own value read at the virtual error: a goal 150 m away along the planned heading
    directions, blocked = law.planner.headings(z[:, :2] + controller.problem.goals, law.parked)
    assert blocked[0]
    read = z.copy()
    read[0, :2] = -150.0 * directions[0]
    own = law.own_arguments(read, law.table.values, law.table.has, shared=law.shared)
    assert (
        abs(own[0] @ np.array([-directions[0, 1], directions[0, 0]]))
        < 1e-9 * np.linalg.norm(own[0]) + 1e-12
    )  # the own argument points along the planned heading only
    assert abs(u[0, 1]) > 0.1  # the robot turns off the line through the parked robot
    # without the plan the still robot on the line only accelerates along it (no way round)
    plain = TeamIRLController(team=TeamConfig(pair=PairTerm(plan_around=False)))
    plain.reset(controller.problem, rng=0)
    plain.law.parked[1] = True
    assert abs(plain.law(z, 10.0, probing=False)[0, 1]) < 1e-9


def test_a_robot_making_progress_keeps_its_own_way_until_it_is_stuck() -> None:
    controller, z = _stuck_team()
    law = controller.law
    moving = z.copy()
    moving[0, 2:] = [3.0, 0.0]  # 3 m/s towards its goal: above plan_progress
    law(moving, 10.0, probing=False)
    assert not law.planning[0] and law.plan_periods == 0
    law(z, 10.05, probing=False)  # stopped: engaged
    assert law.planning[0]
    law(moving, 10.1, probing=False)  # still blocked: kept (the leave condition is a free path)
    assert law.planning[0]
    free = moving.copy()
    free[0, :2] = [-50.0, 60.0]  # at (150, 60): the straight path is clear
    law(free, 10.15, probing=False)
    assert not law.planning[0]
    law.reset_counts()
    assert law.plan_periods == 0 and not np.any(law.planning)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("static_margin", -1.0),
        ("static_margin", float("nan")),
        ("plan_progress", -0.5),
        ("plan_progress", float("nan")),
    ],
)
def test_the_plan_settings_are_validated(field: str, value: float) -> None:
    with pytest.raises(PairTermError, match=rf"PairTerm\.{field} must be a number >= 0; got"):
        PairTerm(**{field: value})


def test_an_infinite_plan_progress_is_a_setting() -> None:
    # documented: every robot whose straight path a parked neighbour blocks plans at once
    assert PairTerm(plan_progress=float("inf")).plan_progress == float("inf")


def test_the_static_margin_scales_with_the_safety_distance() -> None:
    term = PairTerm().at_safety_distance(15.0)
    assert term.static_margin == pytest.approx(PairTerm().static_margin / 2)
    assert term.plan_progress == PairTerm().plan_progress  # a speed, not a length


def test_the_barrier_of_a_pair_with_a_parked_robot_uses_the_static_margin() -> None:
    # robot 0 at (0, 0) moving at (5, 0) towards robot 1 parked 60 m ahead and 45 m aside: the
    # miss distance 45 m is inside the movers' barrier (r_s + 24 = 54 m), outside the static
    # one (r_s + 12 = 42 m), and outside the urgency disc (r_s + 4 m)
    problem = TeamProblem(
        starts=np.array([[0.0, 0.0], [60.0, 45.0]]),
        goals=np.array([[300.0, 0.0], [60.0, 45.0]]),
        safety_distance=R_S,
    )
    # a movers' margin wider than the static one (the default margin equals it since the horizon)
    # (and the constant-velocity prediction: with stop_at_goals the standing robot 1 gets the
    # static disc whether parked or not)
    term = PairTerm(plan_around=False, margin=24.0, stop_at_goals=False)
    controller = TeamIRLController(team=TeamConfig(pair=term))
    controller.reset(problem, rng=0)
    z = np.array([[-300.0, 0.0, 5.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    law = controller.law
    assert np.any(law.pair_argument(z)[0] != 0)  # not parked: the movers' barrier acts
    law.parked[1] = True
    np.testing.assert_array_equal(law.pair_argument(z)[0], 0.0)


def test_the_robot_behind_a_parked_neighbour_gets_home(tmp_path) -> None:
    # generated_n5_s110 (bench/random_scenarios.py) with the movers' barrier of before the
    # horizon (24 m, every conflict priced): robot 5 waits for robot 4, whose goal then lies
    # between it and its own behind the parked robots 1 and 4; without the plan it crawls in
    # front of them and is not home at 150 s (with the default horizon it passes first)
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario
    from harness.scenario.generate import generate_scenario

    path = tmp_path / "generated_n5_s110.xml"
    path.write_text(generate_scenario(n_robots=5, seed=110))
    scenario = load_scenario(path)
    # (and the constant-velocity prediction of before the stop prediction: with the stop
    # prediction every robot of this run is home without the plan)
    before = PairTerm(margin=24.0, horizon=float("inf"), stop_at_goals=False)
    controller = TeamIRLController(team=TeamConfig(pair=before))
    result = run_episode(scenario, controller, settings=RunSettings(duration=150.0), rng=0)
    assert all(result.arrived), result.arrival_times
    assert not result.safety.violations
    assert result.learner["pair_term"]["plan_periods"] > 0


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ('{"pair": {"static_margin": -1}}', "PairTerm.static_margin must be a number >= 0; got -1"),
        ('{"pair": {"plan_progres": 1}}', "unexpected keyword argument 'plan_progres'"),
        ("[1, 2]", "expected a JSON object of settings"),
    ],
)
def test_the_bench_refuses_bad_plan_settings_in_one_line(config: str, message: str) -> None:
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    done = subprocess.run(
        [sys.executable, str(root / "bench" / "random_scenarios.py"), "--config", config],
        capture_output=True,
        text=True,
        cwd=root,
        timeout=120,
    )
    assert done.returncode == 2
    assert message in done.stderr and "--config" in done.stderr
    assert "Traceback" not in done.stdout + done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_the_possible_gap_pairs_cover_every_gap_a_robot_finds() -> None:
    # goals spread so that some pairs are 79-86 m apart (a gap at the defaults, C_i = 42 m)
    every = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        n = 7
        goals = rng.uniform(0, 180, (n, 2))
        radius = rng.choice([0.0, 1.0], n)
        planner = PlanAround((), goals, radius, 42.0 + radius)
        possible = planner.gap_pairs()
        assert np.array_equal(possible, possible.T) and not possible.diagonal().any()
        found = set()
        for i in range(n):
            others = tuple(j for j in range(n) if j != i)
            shapes = [
                s for s in planner._shapes(others) if s.signed_distance(goals[i][None])[0] >= 42.0
            ]
            _, pairs = planner._gaps(i, shapes, np.zeros(len(shapes), dtype=bool))
            robot = [int(s.name.split("_")[1]) for s in shapes]
            found |= {tuple(sorted((robot[a], robot[b]))) for a, b in pairs}
        assert all(possible[j, k] for j, k in found), seed
        every += len(found)
        off = PlanAround((), goals, radius, 42.0 + radius, gap_fraction=None)
        assert not off.gap_pairs().any()
    assert every > 0  # the layouts have gaps to find


def test_a_batch_skips_the_plan_only_without_a_possible_gap() -> None:
    from mtepp.irl.batched import BatchedIRL
    from mtepp.irl.team import TeamIRLController
    from mtepp.problem import TeamProblem

    # robots 1 and 2 parked 82 m apart (a possible gap) and robot 3 far from both
    problem = TeamProblem(
        starts=np.array([[0.0, 0.0], [100.0, -41.0], [100.0, 41.0], [400.0, 400.0]]),
        goals=np.array([[200.0, 0.0], [100.0, -41.0], [100.0, 41.0], [400.0, 400.0]]),
        safety_distance=30.0,
    )
    members = []
    for _ in range(2):
        controller = TeamIRLController()
        controller.reset(problem, rng=0)
        members.append(controller)
    law = BatchedIRL.make(members)._law((0, 1))
    pairs = members[0].law.planner.gap_pairs()
    assert pairs[1, 2] and not pairs[1, 3] and not pairs[2, 3]
    z = np.zeros((8, 4))
    z[[0, 4]] = [-150.0, 0.0, 3.0, 0.0]  # robot 0 moving at its goal, not stuck
    z[[3, 6]] = [-10.0, 0.0, 3.0, 0.0]  # the other unparked robots too: none is stuck
    law.parked = np.array([False, True, True, False, False, True, False, True])
    assert law._may_plan(z).tolist() == [True, False]  # run 2: parked 1 and 3, no gap
