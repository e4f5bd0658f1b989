"""Obstacles in the world: MJCF geoms read as obstacles and robot shapes, FCL distances against
closed forms and a brute-force sampler, the clearance monitor between samples (a fast robot
through a thin wall), validation and the run record."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from harness.cli import main
from harness.scenario import load_scenario
from harness.scenario.findings import Findings
from harness.scenario.obstacles import fcl_object, planar_depth, read_geometry, shape_distance
from harness.world.safety import SafetyMonitor

ROOT = Path(__file__).resolve().parents[1]
BASE = re.search(
    r'BASE = """(.*?)"""', (ROOT / "tests" / "test_scenario.py").read_text(), flags=re.S
).group(1)
END_WORLD = "  </worldbody>"


def _geoms(xml_geoms: str) -> tuple:
    """Obstacles and shapes of a model made of the base scenario plus ``xml_geoms``."""
    model = mujoco.MjModel.from_xml_string(BASE.replace(END_WORLD, xml_geoms + END_WORLD))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    found = Findings()
    from harness.scenario.robots import read_robots

    robots = read_robots(model, data, found).robots
    obstacles, shapes = read_geometry(model, data, robots, np.zeros(len(robots)), found)
    assert not found.has_errors, list(found)
    return obstacles, shapes


def _one(xml: str):
    obstacles, _ = _geoms(xml)
    assert len(obstacles) == 1
    return obstacles[0]


def _point(x: float, y: float, radius: float = 0.0):
    body = fcl_object(None, radius)
    body.setTranslation(np.array([x, y, 0.0]))
    return body


def _clearance(point, obstacle, solid) -> float:
    """What the monitor measures for a point robot: FCL, and the planar depth on overlap."""
    distance, _ = shape_distance(_point(*point), solid)
    if distance > 0:
        return distance
    return planar_depth(None, 0.0, np.asarray(point), obstacle.planar, np.zeros(2))[0]


# --- FCL against closed forms -----------------------------------------------------------------
def test_sphere_to_rotated_box_is_the_closed_form():
    box = _one('<geom name="b" type="box" size="3 1 5" pos="10 0 0" euler="0 0 90"/>')
    assert box.planar.kind == "box" and math.isclose(box.planar.angle, math.pi / 2)
    solid = fcl_object(box)
    # the box spans x 9..11, y -3..3 once turned; a sphere of radius 2 at (20, 7)
    distance, normal = shape_distance(_point(20.0, 7.0, 2.0), solid)
    assert math.isclose(distance, math.hypot(9.0, 4.0) - 2.0, rel_tol=1e-9)
    np.testing.assert_allclose(normal, np.array([9.0, 4.0]) / math.hypot(9.0, 4.0), atol=1e-9)
    assert shape_distance(_point(10.5, 0.0, 0.0), solid)[0] <= 0  # FCL: they overlap
    assert math.isclose(_clearance((10.5, 0.0), box, solid), -0.5, abs_tol=1e-12)


def test_capsule_to_capsule_is_the_segment_distance():
    _, _shapes = _geoms("")
    first = _one('<geom name="c" type="capsule" size="1 4" pos="0 0 0" zaxis="1 0 0"/>')
    second = _one('<geom name="d" type="capsule" size="0.5 3" pos="0 10 0" zaxis="0 1 0"/>')
    assert first.planar.kind == "capsule" and second.planar.kind == "capsule"
    # segments x in [-4, 4] at y = 0 and y in [7, 13] at x = 0: 7 m apart, minus both radii
    distance, _ = shape_distance(fcl_object(second), fcl_object(first))
    assert math.isclose(distance, 7.0 - 1.0 - 0.5, rel_tol=1e-6)


def test_fcl_matches_the_planar_map_and_a_brute_force_sampler():
    """For every kind, turned about z: FCL's 3-D distance from points equals the planar
    cross-section's signed distance (mtepp.geometry) and a sampled boundary's."""
    geoms = [
        '<geom name="a" type="box" size="6 2 5" pos="0 0 3" euler="0 0 35"/>',
        '<geom name="a" type="cylinder" size="4 7" pos="0 0 0"/>',
        '<geom name="a" type="cylinder" size="2 5" pos="0 0 0" zaxis="1 2 0"/>',
        '<geom name="a" type="capsule" size="2 5" pos="0 0 0" zaxis="-1 1 0"/>',
        '<geom name="a" type="ellipsoid" size="7 3 4" pos="0 0 0" euler="0 0 -20"/>',
        '<geom name="a" type="sphere" size="5" pos="0 0 9"/>',
    ]
    rng = np.random.default_rng(5)
    points = rng.uniform(-15, 15, size=(60, 2))
    for xml in geoms:
        obstacle = _one(xml)
        solid = fcl_object(obstacle)
        fcl_distances = np.array([_clearance(p, obstacle, solid) for p in points])
        planar = obstacle.planar.signed_distance(points)
        boundary = obstacle.planar.outline(20000)
        brute = np.min(np.linalg.norm(points[:, None] - boundary[None], axis=2), axis=1)
        outside = fcl_distances > 0
        np.testing.assert_allclose(fcl_distances, planar, atol=1e-5, err_msg=xml)
        np.testing.assert_allclose(fcl_distances[outside], brute[outside], atol=2e-3, err_msg=xml)


# --- the monitor -------------------------------------------------------------------------------
def _wall_monitor(thickness: float = 0.2, safety: float = 1.0) -> SafetyMonitor:
    wall = _one(f'<geom name="wall" type="box" size="{thickness / 2:g} 50 5" pos="0 0 0"/>')
    return SafetyMonitor(["fast", "idle"], np.zeros(2), safety, obstacles=[wall])


def test_a_fast_robot_through_a_thin_wall_between_two_samples_is_caught():
    monitor = _wall_monitor()
    monitor.update(0.0, np.array([[-5.0, 0.0], [-40.0, 40.0]]))
    monitor.update(1.0, np.array([[5.0, 0.0], [-40.0, 40.0]]))  # crossed x = 0 in between
    report = monitor.report(2.0)
    assert len(report.obstacle_violations) == 1
    event = report.obstacle_violations[0]
    assert (event.robot, event.obstacle) == ("fast", "wall")
    # inside r_s = 1 of the 0.2 m wall for x in (-1.1, 1.1): t in (0.39, 0.61)
    assert math.isclose(event.start, 0.39, abs_tol=1e-6)
    assert math.isclose(event.end, 0.61, abs_tol=1e-6)
    assert math.isclose(event.min_clearance, -0.1, abs_tol=1e-4)
    assert report.min_obstacle_clearance == event.min_clearance
    assert report.worst_obstacle == ("fast", "wall")
    assert not report.safe and report.violations == ()


def test_a_robot_that_stays_clear_has_no_obstacle_violation():
    monitor = _wall_monitor()
    for k, x in enumerate(np.linspace(-5.0, -1.2, 20)):
        monitor.update(0.1 * k, np.array([[x, 0.0], [-40.0, 40.0]]))
    report = monitor.report(2.0)
    assert report.obstacle_violations == ()
    assert math.isclose(report.min_obstacle_clearance, 1.1, rel_tol=1e-9)
    assert report.to_dict()["obstacle_violations"] == 0


def test_violations_seen_at_samples_follow_the_zero_order_hold():
    monitor = _wall_monitor(thickness=2.0, safety=1.0)
    for t, x in [(0.0, -5.0), (1.0, -1.5), (2.0, 3.0), (3.0, 8.0)]:
        monitor.update(t, np.array([[x, 0.0], [-40.0, 40.0]]))
    (event,) = monitor.report(4.0).obstacle_violations
    # inside at t = 1 (0.5 m), outside at t = 2 (2 m); the straight path between them goes
    # through the wall's middle, 1 m deep: the depth reached between samples is reported
    assert (event.start, event.end) == (1.0, 2.0)
    assert math.isclose(event.min_clearance, -1.0, abs_tol=1e-6)


def test_skipping_far_robots_gives_the_same_report_as_measuring_all():
    """The lower bounds that skip robots are exact: compared with a plain loop of FCL."""
    obstacles, _ = _geoms(
        '<geom name="p" type="cylinder" size="5 5" pos="40 40 0"/>'
        '<geom name="q" type="box" size="10 3 5" pos="-30 60 0" euler="0 0 25"/>'
    )
    rng = np.random.default_rng(7)
    n, steps = 6, 150
    positions = np.cumsum(rng.normal(scale=1.5, size=(steps, n, 2)), axis=0) + rng.uniform(
        -20, 80, size=(1, n, 2)
    )
    monitor = SafetyMonitor([f"r{k}" for k in range(n)], np.zeros(n), 8.0, obstacles=obstacles)
    for t, p in enumerate(positions):
        monitor.update(float(t), p)
    report = monitor.report(float(steps))
    solids = [fcl_object(o) for o in obstacles]
    plain = min(
        _clearance(p, o, solid)
        for step in positions
        for p in step
        for o, solid in zip(obstacles, solids)
    )
    assert math.isclose(report.min_obstacle_clearance, plain, rel_tol=1e-9, abs_tol=1e-9)
    inside = {
        (f"r{k}", o.name)
        for step in positions
        for k, p in enumerate(step)
        for o, solid in zip(obstacles, solids)
        if _clearance(p, o, solid) < 8.0
    }
    assert {(v.robot, v.obstacle) for v in report.obstacle_violations} >= inside


def test_box_robots_are_measured_between_surfaces():
    _, _shapes = _geoms("")
    model_xml = BASE.replace(
        '<geom name="robot_1"/>', '<geom name="robot_1_shape" type="box" size="4 1 1"/>'
    )
    model_xml = model_xml.replace(
        '<geom name="robot_2"/>',
        '<geom name="robot_2_shape" type="capsule" size="1 3" zaxis="0 1 0"/>',
    )
    path = Path(__file__).parent / "data" / "_shapes.xml"
    try:
        path.write_text(model_xml)
        scenario = load_scenario(path)
    finally:
        path.unlink()
    box, capsule = scenario.robot_shapes
    assert box.planar.kind == "box" and capsule.planar.kind == "capsule"
    np.testing.assert_allclose(scenario.problem.robot_radius, [math.hypot(4, 1), 4.0])
    monitor = SafetyMonitor.for_scenario(scenario)
    assert monitor.needs_every_sample
    # box x in [-4, 4], y in [-1, 1] at (0, 0); capsule y in [17, 23] at (0, 20), radius 1
    separation = monitor.update(0.0, np.array([[0.0, 0.0], [0.0, 20.0]]))
    assert math.isclose(separation, 20.0 - 3.0 - 1.0 - 1.0, rel_tol=1e-6)


# --- the scenario and the command line ---------------------------------------------------------
def _validate(tmp_path, capsys, xml: str) -> tuple[int, str]:
    path = tmp_path / "scenario.xml"
    path.write_text(xml)
    status = main(["validate", str(path)])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return status, err


@pytest.mark.parametrize(
    ("geoms", "fragments"),
    [
        (
            '<geom name="wall" type="box" size="2 20 5" pos="10 0 0"/>',
            ["robot_1: start 8.00 m from obstacle 'wall' (surfaces)", "safety distance 30 m"],
        ),
        (
            '<geom name="rock" type="sphere" size="5" pos="100 0 0"/>',
            ["robot_1: goal inside obstacle 'rock'", "move the goal or the obstacle"],
        ),
        (
            '<geom name="slab" type="box" size="2 2 5" pos="300 0 0" euler="20 0 0"/>',
            ["geom 'slab': is tilted out of the plane", "rotate it about z only"],
        ),
        (
            '<geom name="bump" type="capsule" size="2 5" pos="300 0 0" euler="30 0 0"/>',
            ["geom 'bump': is tilted out of the plane", "stand it upright, or lay it flat"],
        ),
        (
            '<body name="cart" pos="300 0 0"><freejoint/><geom name="crate"/></body>',
            ["geom 'crate': is an obstacle on body 'cart', which moves", 'group="2"'],
        ),
    ],
)
def test_validate_refuses_bad_obstacles(tmp_path, capsys, geoms, fragments):
    status, err = _validate(tmp_path, capsys, BASE.replace(END_WORLD, geoms + END_WORLD))
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert status == 2 and len(errors) == 1, err
    for fragment in fragments:
        assert fragment in errors[0], errors[0]


def test_validate_refuses_a_shape_with_a_radius(tmp_path, capsys):
    xml = BASE.replace(
        '<geom name="robot_1"/>', '<geom name="robot_1_shape" type="box" size="2 1 1"/>'
    )
    xml = xml.replace("</custom>", '<numeric name="mtepp_robot_radius" data="1"/></custom>')
    status, err = _validate(tmp_path, capsys, xml)
    assert status == 2
    assert "geom 'robot_1_shape': gives robot_1 its shape, and mtepp_robot_radius" in err


def test_decorations_and_floors_are_not_obstacles(tmp_path, capsys):
    geoms = (
        '<geom name="floor" type="plane" size="300 300 0.1" pos="0 0 -1"/>'
        '<geom name="banner" type="box" size="2 20 5" pos="10 0 0" group="2"/>'
        '<geom name="pillar" type="cylinder" size="3 5" pos="50 60 0" group="1"/>'
    )
    xml = BASE.replace(END_WORLD, geoms + END_WORLD)
    status, err = _validate(tmp_path, capsys, xml)
    assert status == 0, err
    path = tmp_path / "scenario.xml"
    problem = load_scenario(path).problem
    assert [o.name for o in problem.obstacles] == ["pillar"]
    assert problem.obstacles[0].kind == "disc" and problem.obstacles[0].centre == (50.0, 60.0)


def test_a_run_reports_obstacle_fields_only_with_obstacles(tmp_path, capsys):
    out = tmp_path / "run.json"
    args = ["run", "models/corridor_head_on.xml", "--controller", "pd", "--duration", "10"]
    assert main([*args, "--json", str(out)]) == 0
    text = capsys.readouterr().out
    record = json.loads(out.read_text())
    assert record["obstacles"] == 2
    # the box robots (2 m half height) start 48 m from both walls and drift with the wind
    assert 40.0 < record["min_obstacle_clearance"] <= 48.0 + 1e-9
    assert record["obstacle_violations"] == 0
    assert record["worst_obstacle"][1].startswith("corridor")
    assert "min obstacle clearance" in text and "obstacle violations 0" in text
    plain = tmp_path / "plain.json"
    assert (
        main(
            [
                "run",
                "models/two_robot_head_on.xml",
                "--controller",
                "pd",
                "--duration",
                "1",
                "--json",
                str(plain),
            ]
        )
        == 0
    )
    assert not any("obstacle" in key for key in json.loads(plain.read_text()))
