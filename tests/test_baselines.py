"""The peers (ORCA, CBF-QP filter) through the controller interface, and the benchmark script.

Behavioural tests need the optional extra ``peers`` (``pyrvo``, ``qpsolvers``, ``clarabel``,
``osqp``) and skip without it; the missing-package messages are tested either way.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.controllers import make_controller
from harness.controllers.peers import PeerUnavailable
from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario
from mtepp.interface import Controller, Observation
from mtepp.pd import PDGains
from mtepp.problem import ProblemError

PAPER = "models/paper_three_robots.xml"
HAVE_PYRVO = importlib.util.find_spec("pyrvo") is not None
HAVE_QP = all(importlib.util.find_spec(m) for m in ("qpsolvers", "clarabel", "osqp"))
needs_pyrvo = pytest.mark.skipif(not HAVE_PYRVO, reason="needs pyrvo (pip install 'mtepp[peers]')")
needs_qp = pytest.mark.skipif(
    not HAVE_QP, reason="needs qpsolvers, clarabel, osqp ('mtepp[peers]')"
)


def team_scenario(path: Path, starts, goals, *, wind: str, safety_distance: float = 30.0):
    """Write and load a point-mass team scenario (the conventions of models/README.md)."""
    robots, motors = [], []
    for k, (start, goal) in enumerate(zip(starts, goals), start=1):
        robots.append(
            f'<site name="goal_{k}" pos="{goal[0]:.6f} {goal[1]:.6f} 0"/>'
            f'<body name="robot_{k}" pos="{start[0]:.6f} {start[1]:.6f} 0">'
            f'<joint name="robot_{k}_x" axis="1 0 0"/><joint name="robot_{k}_y" axis="0 1 0"/>'
            f'<geom name="robot_{k}"/></body>'
        )
        motors.append(
            f'<motor name="robot_{k}_ux" joint="robot_{k}_x"/>'
            f'<motor name="robot_{k}_uy" joint="robot_{k}_y"/>'
        )
    path.write_text(
        f'<mujoco model="{path.stem}"><option timestep="0.01" integrator="RK4" gravity="0 0 0"/>'
        f'<custom><numeric name="mtepp_safety_distance" data="{safety_distance:g}"/>'
        f'<text name="mtepp_wind" data="{wind}"/></custom>'
        '<default><joint type="slide" limited="false"/>'
        '<geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>'
        '<motor ctrlrange="-1 1" gear="1"/><site type="cylinder" size="1.5 0.05"/></default>'
        f"<worldbody>{''.join(robots)}</worldbody><actuator>{''.join(motors)}</actuator></mujoco>"
    )
    return load_scenario(path)


def head_on(tmp_path: Path, wind: str = "constant:1.5,-1"):
    """Two robots 200 m apart on one line, each to the other's start."""
    return team_scenario(
        tmp_path / "head_on.xml", [(0, 0), (200, 0)], [(200, 0), (0, 0)], wind=wind
    )


def assert_safe_arrival(result) -> None:
    assert all(t is not None for t in result.arrival_times), result.arrival_times
    assert len(result.safety.violations) == 0
    assert result.safety.min_separation >= result.safety.safety_distance
    assert result.max_abs_u <= result.input_bound + 1e-12


# --------------------------------------------------------------------------- missing packages
@pytest.mark.parametrize(
    ("controller", "module", "package"),
    [
        ("orca", "pyrvo", "pyrvo"),
        ("cbf", "qpsolvers", "qpsolvers"),
        ("cbf", "clarabel", "clarabel"),
    ],
)
def test_missing_package_says_how_to_install(monkeypatch, controller, module, package):
    if HAVE_QP:  # qpsolvers lists its solvers once, at import: import it with all of them first
        import qpsolvers  # noqa: F401
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` raise ImportError
    with pytest.raises(PeerUnavailable) as caught:
        make_controller(controller)
    assert str(caught.value) == (
        f"the {controller} controller needs {package}: pip install 'mtepp[peers]'"
    )


def test_registry_knows_the_peers():
    from harness.controllers import CONTROLLERS

    assert {"pd", "orca", "cbf"} <= set(CONTROLLERS)


@needs_pyrvo
@needs_qp
def test_parameters_are_validated():
    from harness.controllers.cbf import CBFParameters
    from harness.controllers.orca import ORCAParameters

    with pytest.raises(ProblemError, match="time_horizon must be positive"):
        ORCAParameters(time_horizon=0)
    with pytest.raises(ProblemError, match="max_neighbors"):
        ORCAParameters(max_neighbors=0)
    with pytest.raises(ProblemError, match="solver must be one of clarabel, osqp"):
        CBFParameters(solver="quadprog")
    with pytest.raises(ProblemError, match="alpha_1 must be positive"):
        CBFParameters(alpha_1=-1)


@needs_pyrvo
@needs_qp
@pytest.mark.parametrize("name", ["orca", "cbf"])
def test_peers_implement_the_interface(name):
    controller = make_controller(name)
    problem = load_scenario(PAPER).problem
    controller.reset(problem, rng=np.random.default_rng(0))
    assert isinstance(controller, Controller)  # running_cost exists from reset on
    observation = Observation(0.0, problem.starts.copy(), np.zeros((3, 2)), 0.0)
    inputs = controller.act(observation)
    assert inputs.shape == (3, 2)
    assert np.all(np.abs(inputs) <= problem.input_bound)


# --------------------------------------------------------------------------- the paper team
@pytest.mark.slow
@needs_pyrvo
def test_orca_brings_the_paper_team_home():
    result = run_episode(
        load_scenario(PAPER), make_controller("orca"), settings=RunSettings(duration=80), rng=0
    )
    assert_safe_arrival(result)
    assert result.j_per_robot < 190.5  # the paper's printed J


@pytest.mark.slow
@needs_qp
def test_cbf_brings_the_paper_team_home():
    result = run_episode(
        load_scenario(PAPER), make_controller("cbf"), settings=RunSettings(duration=100), rng=0
    )
    assert_safe_arrival(result)
    summary = result.learner
    assert summary["relaxed_periods"] == 0 and summary["solver_failures"] == 0


@needs_pyrvo
def test_orca_margin_is_thin_with_radius_exactly_half_rs():
    """ORCA assumes instant velocity changes: with radius r_s / 2 and a short horizon the
    double integrator dips below r_s (measured 29.85 m); a 1 m radius margin keeps it."""
    from harness.controllers.orca import ORCAController, ORCAParameters

    scenario = load_scenario(PAPER)
    thin = run_episode(
        scenario,
        ORCAController(
            ORCAParameters(radius_margin=0, time_horizon=5, max_speed=9, tracking_gain=1)
        ),
        settings=RunSettings(duration=60),
        rng=0,
    )
    assert 29.0 < thin.safety.min_separation < 30.0
    assert len(thin.safety.violations) >= 1


# --------------------------------------------------------------------------- the CBF filter
@needs_qp
@pytest.mark.parametrize("wind", ["model", "none", "constant:1.5,-1"])
def test_cbf_keeps_barrier_head_on_with_wind_unknown(tmp_path, wind):
    """The filter alone (nominal PD without repulsion) keeps h = d^2 - r_s^2 >= 0 head-on:
    ``models/two_robot_head_on.xml`` (crosswind 0, 1.5) and a 200 m line, still air and a wind
    along and across it."""
    from harness.controllers.cbf import CBFController

    if wind == "model":
        scenario = load_scenario("models/two_robot_head_on.xml")
    else:
        scenario = head_on(tmp_path, wind)
    controller = CBFController(nominal_gains=PDGains(repulsion_gain=0.0))
    result = run_episode(scenario, controller, settings=RunSettings(duration=90), rng=0)
    separations = result.trajectory.separations[:, 0]
    assert np.min(separations) >= 30.0
    assert len(result.safety.violations) == 0
    assert result.learner["solves"] > 0
    assert result.learner["relaxed_periods"] == 0
    assert all(t is not None for t in result.arrival_times)


def _approach(n_steps: int = 120, dt: float = 0.05) -> list[Observation]:
    """Two robots closing at 6 m/s, 2 m off a head-on line, from 100 m (a forced open-loop
    approach: every QP along it is solved, feasible or not)."""
    observations = []
    for k in range(n_steps):
        gap = 100.0 - 6.0 * k * dt
        positions = np.array([[-gap / 2, -1.0], [gap / 2, 1.0], [0.0, 300.0]])
        velocities = np.array([[3.0, 0.0], [-3.0, 0.0], [0.0, 0.0]])
        observations.append(Observation(k * dt, positions, velocities, 0.0))
    return observations


@needs_qp
def test_cbf_clarabel_is_exact_osqp_slips_by_its_tolerance():
    """The same QPs with both solvers: clarabel meets the constraints to ~1e-8, OSQP at its
    default tolerance (eps 1e-3) lets them slip by ~1e-4..1e-3 m/s^2; tightened, it doesn't."""
    from harness.controllers.cbf import CBFController, CBFParameters

    problem = load_scenario(PAPER).problem
    tight = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 100000}
    slips = {}
    for label, parameters in [
        ("clarabel", CBFParameters(solver="clarabel")),
        ("osqp", CBFParameters(solver="osqp")),
        ("osqp tight", CBFParameters(solver="osqp", solver_options=tight)),
    ]:
        controller = CBFController(parameters, nominal_gains=PDGains(repulsion_gain=0.0))
        controller.reset(problem, rng=np.random.default_rng(0))
        for observation in _approach():
            inputs = controller.act(observation)
            assert np.all(np.abs(inputs) <= 1.0)
        summary = controller.summary().to_dict()
        assert summary["solves"] > 20 and summary["solver_failures"] == 0
        slips[label] = summary["max_constraint_slip"]
    assert slips["clarabel"] < 1e-6
    assert 1e-5 < slips["osqp"] < 1e-2
    assert slips["osqp tight"] < 1e-5


@needs_qp
def test_cbf_relaxes_instead_of_crashing_when_braking_is_impossible():
    """Robots 31 m apart closing at 8 m/s: no input in the box meets the barrier condition
    (it needs 2|v|^2 + 2 d a >= 4 alpha d v - alpha^2 h with a <= 2 m/s^2 of relative braking),
    so the slack relaxes the QP, the period is counted, and the inputs stay in the box."""
    from harness.controllers.cbf import CBFController

    problem = load_scenario(PAPER).problem
    controller = CBFController()
    controller.reset(problem, rng=np.random.default_rng(0))
    positions = np.array([[0.0, 0.0], [31.0, 0.0], [200.0, 200.0]])
    velocities = np.array([[4.0, 0.0], [-4.0, 0.0], [0.0, 0.0]])
    inputs = controller.act(Observation(0.0, positions, velocities, 0.0))
    summary = controller.summary().to_dict()
    assert summary["relaxed_periods"] == 1
    assert summary["solver_failures"] == 0
    assert np.all(np.abs(inputs) <= 1.0)
    assert inputs[0, 0] < -0.99 and inputs[1, 0] > 0.99  # both brake as hard as they can


# --------------------------------------------------------------------------- ORCA failure modes
@needs_pyrvo
def test_orca_passes_an_exact_head_on(tmp_path):
    """RVO2's tie-break passes a perfectly symmetric two-robot head-on (both to their right)."""
    result = run_episode(
        head_on(tmp_path, "none"), make_controller("orca"), settings=RunSettings(duration=60), rng=0
    )
    assert_safe_arrival(result)


@pytest.mark.slow
@needs_pyrvo
def test_orca_deadlocks_on_the_antipodal_swap():
    """The eight-robot swap, measured: the tuned ORCA jams at the centre (nobody arrives in
    120 s, no violation); 0.1 m/s of noise on the preferred velocities unjams it; the faster,
    softer prototype setting pushes through but crosses r_s (ORCA assumes instant velocity
    changes, a bounded double integrator cannot make them in a crowd)."""
    from harness.controllers.orca import ORCAController, ORCAParameters

    scenario = load_scenario("models/eight_robot_swap.xml")
    settings = RunSettings(duration=120)
    jammed = run_episode(scenario, make_controller("orca"), settings=settings, rng=0)
    assert all(t is None for t in jammed.arrival_times)
    assert len(jammed.safety.violations) == 0
    assert max(jammed.learner["stalled_time_s"]) > 60
    perturbed = ORCAController(ORCAParameters(perturbation=0.1))
    assert_safe_arrival(run_episode(scenario, perturbed, settings=settings, rng=0))
    pushy = ORCAController(ORCAParameters(max_speed=9, tracking_gain=1))
    crowded = run_episode(scenario, pushy, settings=settings, rng=0)
    assert all(t is not None for t in crowded.arrival_times)
    assert crowded.safety.min_separation < 25.0


# --------------------------------------------------------------------------- the benchmark
def _compare_module():
    path = Path(__file__).resolve().parents[1] / "bench" / "compare.py"
    spec = importlib.util.spec_from_file_location("bench_compare", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_compare_prints_one_table_per_scenario(capsys):
    compare = _compare_module()
    status = compare.main(
        ["--scenarios", "models/single_robot.xml", "--controllers", "pd,nope", "--duration", "5"]
    )
    captured = capsys.readouterr()
    assert status == 0
    assert "single_robot" in captured.out and "pd" in captured.out
    assert "wall/fastest" in captured.out
    assert "skipping nope" in captured.err


def test_compare_reference_options(capsys):
    pytest.importorskip("casadi")
    compare = _compare_module()
    assert compare.ReferenceSettings().starts_for(8) == compare.LARGE_TEAM_STARTS
    assert compare.ReferenceSettings().starts_for(3) == compare.SMALL_TEAM_STARTS
    assert compare.ReferenceSettings(starts=5).starts_for(8) == 5
    status = compare.main(
        [
            "--scenarios",
            "models/single_robot.xml",
            "--controllers",
            "reference",
            "--reference-starts",
            "1",
            "--reference-budget",
            "60",
        ]
    )
    out = capsys.readouterr().out
    assert status == 0
    assert "optimum (team)" in out and "optimum (per-robot)" in out
    assert "best of 1 starts" in out and "upper bound" not in out  # one robot: one combination
    with pytest.raises(SystemExit):
        compare.main(["--reference-budget", "-1", "--scenarios", "models/single_robot.xml"])
    assert "reference budget" in capsys.readouterr().err


def test_compare_markdown_and_ratios():
    compare = _compare_module()
    rows = [
        compare.Row("a", "1/1", (10.0,), 20.0, 20.0, 31.0, 0, 0.9, 2.0),
        compare.Row(
            "optimum (team)", "plan", (8.0,), 10.0, 10.0, 30.0, None, 0.7, 5.0, is_reference=True
        ),
    ]
    for row in rows:
        row.ratios = {"team": row.j_team / 10.0, "per-robot": None}
    table = compare.format_table("t", rows, markdown=True, safety_distance=30)
    assert table.splitlines()[0] == "### t"
    assert "| a | 1/1 | 10.0 | 20.00 | 2.000 |" in table
    assert "| 1.0 |" in table  # the fastest controller's wall-time ratio
