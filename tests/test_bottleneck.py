"""The bottleneck rule of the plan around the map (mtepp.irl.plan_around.Bottlenecks): the
passing test on a corridor and a doorway against their closed forms, who goes first, the plug in
the yielding robot's plan, its release, the settings' validation, and the corridor scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario
from mtepp.geometry import Obstacle
from mtepp.irl.obstacle_term import ObstacleTermError, WallBarrier
from mtepp.irl.pair_term import PairTerm, PairTermError
from mtepp.irl.plan_around import (
    Bottleneck,
    Bottlenecks,
    PlanAround,
    PlanAroundError,
    narrow_stretch,
)
from mtepp.irl.stop_barrier import StopBarrier

ROOT = Path(__file__).resolve().parents[1]
R_S = 30.0
# a corridor 300 m long, 100 m wide (inner faces at y = +-50), walls 10 m thick
CORRIDOR = (
    Obstacle("south", "box", (0.0, -55.0), 0.0, (150.0, 5.0)),
    Obstacle("north", "box", (0.0, 55.0), 0.0, (150.0, 5.0)),
)
# a wall along x = 0 with a gap 80 m wide at y = 0
DOORWAY = (
    Obstacle("south", "box", (0.0, -160.0), 0.0, (5.0, 120.0)),
    Obstacle("north", "box", (0.0, 160.0), 0.0, (5.0, 120.0)),
)


def test_two_robots_cannot_pass_in_the_corridor_over_its_length() -> None:
    # free band |y| <= 50 - 34 = 16 m, passing needs 34 m: narrow from x = -150 to 150, and
    # beyond each end until the corner is 34 m away (sqrt(34^2 - 16^2) ~ 30 m with the band's
    # edge), so about 300-360 m; the band's half width at the middle is at most 16 m
    length, first, last, middle, half = narrow_stretch(
        CORRIDOR, (-180.0, 0.0), (180.0, 0.0), wall_clearance=34.0, passing=34.0, step=2.0
    )
    assert -180.0 < first[0] < -150.0 and 150.0 < last[0] < 180.0
    assert 300.0 <= length <= 360.0
    np.testing.assert_allclose(middle, [0.0, 0.0], atol=2.0)
    assert 14.0 <= half <= 16.0
    # a corridor twice as wide lets them pass
    wide = [Obstacle(o.name, o.kind, (0.0, 2 * o.centre[1]), 0.0, o.sizes) for o in CORRIDOR]
    assert narrow_stretch(wide, (-180, 0), (180, 0), wall_clearance=34, passing=34, step=2)[0] == 0


def test_a_doorway_in_a_thin_wall_is_a_short_narrow_stretch() -> None:
    # free band |y| <= 40 - 30 = 10 m in the gap, passing needs 30 m: narrow only near the wall
    length, _, _, middle, _ = narrow_stretch(
        DOORWAY, (-150.0, 0.0), (150.0, 0.0), wall_clearance=30.0, passing=30.0, step=2.0
    )
    assert 20.0 < length < 90.0
    np.testing.assert_allclose(middle, [0.0, 0.0], atol=2.0)
    # a line through the wall itself: no robot passes there, so no bottleneck
    assert (
        narrow_stretch(
            DOORWAY, (-150.0, -90.0), (150.0, -90.0), wall_clearance=30.0, passing=30.0, step=2.0
        )[0]
        < 20.0
    )


def _rule(starts, goals, obstacles=CORRIDOR) -> tuple[Bottlenecks, np.ndarray]:
    goals = np.asarray(goals, dtype=float)
    rule = Bottlenecks(obstacles, goals, np.full(len(goals), 4.0), R_S, Bottleneck())
    return rule, np.asarray(starts, dtype=float)


def test_on_a_tie_the_lower_index_goes_first_and_the_other_gets_a_plug() -> None:
    rule, starts = _rule([[-180.0, 0.0], [180.0, 0.0]], [[180.0, 0.0], [-180.0, 0.0]])
    plugs = rule.update(starts, np.zeros(2, dtype=bool))
    assert plugs[0] is None and plugs[1] is not None
    assert rule.first == [None, 0] and rule.events == 1
    plug = plugs[1]
    assert plug.kind == "box" and plug.name == "bottleneck_0"
    assert abs(plug.centre[0]) < 5.0 and abs(plug.centre[1]) < 1e-9
    # it spans the free band: inflated by the plan's clearance it reaches both walls
    assert plug.sizes[1] + 46.0 > 50.0
    # the robot deeper in the passage goes first
    rule, starts = _rule([[-180.0, 0.0], [60.0, 0.0]], [[180.0, 0.0], [-180.0, 0.0]])
    plugs = rule.update(starts, np.zeros(2, dtype=bool))
    assert plugs[0] is not None and plugs[1] is None and rule.first == [1, None]


def test_robots_that_do_not_meet_or_meet_in_the_open_get_no_plug() -> None:
    # the same direction (one follows the other): no head-on meeting
    rule, starts = _rule([[-180.0, 0.0], [-230.0, 0.0]], [[180.0, 0.0], [200.0, 0.0]])
    assert rule.update(starts, np.zeros(2, dtype=bool)) == [None, None]
    # head-on through the doorway: a short stretch, shorter than Bottleneck.length
    rule, starts = _rule(
        [[-150.0, 0.0], [150.0, 0.0]], [[150.0, 0.0], [-150.0, 0.0]], obstacles=DOORWAY
    )
    assert rule.update(starts, np.zeros(2, dtype=bool)) == [None, None]


def test_the_plug_is_released_once_the_first_robot_is_parked() -> None:
    rule, starts = _rule([[-180.0, 0.0], [180.0, 0.0]], [[180.0, 0.0], [-180.0, 0.0]])
    assert rule.update(starts, np.zeros(2, dtype=bool))[1] is not None
    moved = np.array([[0.0, 0.0], [200.0, 60.0]])
    assert rule.update(moved, np.zeros(2, dtype=bool))[1] is not None  # kept while it drives
    assert rule.update(moved, np.array([True, False])) == [None, None]
    rule.reset()
    assert rule.events == 0 and rule.first == [None, None]


def test_the_yielding_robot_plans_round_the_corridor() -> None:
    goals = np.array([[180.0, 0.0], [-180.0, 0.0]])
    positions = np.array([[-180.0, 0.0], [180.0, 0.0]])
    planner = PlanAround(CORRIDOR, goals, np.full(2, 4.0), np.full(2, 46.0))
    rule = Bottlenecks(CORRIDOR, goals, np.full(2, 4.0), R_S, Bottleneck())
    parked = np.zeros(2, dtype=bool)
    directions, blocked = planner.headings(positions, parked)
    assert not np.any(blocked)  # the straight path keeps 46 m from both walls... at y = 0
    directions, blocked = planner.headings(positions, parked, plugs=rule.update(positions, parked))
    assert not blocked[0] and blocked[1] and planner.by_map[1]
    np.testing.assert_allclose(directions[0], [1.0, 0.0])
    assert abs(directions[1][1]) > 0.5  # robot 2 turns out of the corridor's line


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("length", 0.0, "Bottleneck.length must be a positive number; got 0.0"),
        ("step", float("inf"), "Bottleneck.step must be a positive number; got inf"),
        ("margin", -1.0, "Bottleneck.margin must be a number >= 0; got -1.0"),
        ("check_every", 0, "Bottleneck.check_every must be a positive integer; got 0"),
        ("check_every", 2.5, "Bottleneck.check_every must be a positive integer; got 2.5"),
        (
            "reference_safety_distance",
            0.0,
            "positive number of metres or None (absolute lengths); got 0.0",
        ),
    ],
)
def test_bad_bottleneck_settings_say_which(field: str, value: float, message: str) -> None:
    with pytest.raises(PlanAroundError) as caught:
        Bottleneck(**{field: value})
    assert message in str(caught.value)


def test_the_bottleneck_lengths_scale_with_the_safety_distance() -> None:
    scaled = Bottleneck().at_safety_distance(10.0)
    assert (scaled.length, scaled.margin, scaled.step) == pytest.approx((60.0, 1.0, 5.0 / 3))
    assert scaled.reference_safety_distance is None
    assert Bottleneck().at_safety_distance(30.0) == Bottleneck(reference_safety_distance=None)


@pytest.mark.slow
def test_in_the_corridor_one_robot_goes_round_and_nothing_is_violated() -> None:
    from mtepp.irl.team import TeamConfig, TeamIRLController

    scenario = load_scenario(ROOT / "models" / "corridor_head_on.xml")
    settings = RunSettings(duration=120)
    out = run_episode(
        scenario, TeamIRLController(team=TeamConfig()), settings=settings, rng=0
    ).to_dict()
    assert out["all_arrived"] and out["violations"] == 0 and out["obstacle_violations"] == 0
    assert out["learner"]["bottleneck"]["events"] == 1


def test_the_bench_has_the_learner_with_and_without_its_wall_rules() -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_obstacles", ROOT / "bench/obstacles.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    shipped, plan_only = bench.make("irl"), bench.make("irl-plan")
    assert shipped.team.wall_barrier is not None and shipped.team.bottleneck is not None
    assert plan_only.team.wall_barrier is None and plan_only.team.bottleneck is None
    assert plan_only.name == "irl-plan"
    with pytest.raises(SystemExit, match="unknown controller 'irl-blind'"):
        bench.make("irl-blind")


def test_the_bench_refuses_a_negative_first_seed_in_one_line() -> None:
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, str(ROOT / "bench/obstacles.py"), "--suite", "1", "--first-seed", "-2"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "--first-seed must be >= 0; got -2" in done.stderr
    assert "Traceback" not in done.stdout + done.stderr


@pytest.mark.parametrize(
    ("settings", "error"),
    [
        (PairTerm(), PairTermError),
        (WallBarrier(), ObstacleTermError),
        (Bottleneck(), PlanAroundError),
        (StopBarrier(), PairTermError),
    ],
)
@pytest.mark.parametrize("safety_distance", [0.0, -5.0, float("nan"), float("inf")])
def test_every_scaled_setting_refuses_a_bad_safety_distance(
    settings: object, error: type[Exception], safety_distance: float
) -> None:
    with pytest.raises(error, match="safety_distance must be a positive number of metres"):
        settings.at_safety_distance(safety_distance)


def test_a_setting_in_absolute_lengths_is_returned_as_is() -> None:
    for settings in (PairTerm(), WallBarrier(), Bottleneck(), StopBarrier()):
        absolute = settings.at_safety_distance(10.0)
        assert absolute.reference_safety_distance is None
        assert absolute.at_safety_distance(99.0) is absolute
