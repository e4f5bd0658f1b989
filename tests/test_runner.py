"""Episodes end to end: arrival, accounting, determinism, the controller contract."""

import json
import re

import numpy as np
import pytest

from harness.cli import main
from harness.runner import ControllerError, RunSettings, run_episode
from harness.scenario import load_scenario
from mtepp.cost import RunningCost
from mtepp.interface import ControllerReport, EpisodeSetup
from mtepp.pd import PDController


@pytest.fixture(scope="module")
def paper():
    return load_scenario("models/paper_three_robots.xml")


@pytest.fixture(scope="module")
def single():
    return load_scenario("models/single_robot.xml")


class OpenLoop:
    """Plays a fixed input schedule (for closed-form checks)."""

    name = "open-loop"
    control_period = 0.05

    def __init__(self, inputs):
        self.inputs = np.asarray(inputs, dtype=float)

    def reset(self, problem, *, rng, simulator=None):
        self.running_cost = RunningCost.from_problem(problem)
        return EpisodeSetup(self.control_period, self.running_cost)

    def act(self, observation):
        return self.inputs

    def summary(self):
        return ControllerReport(mode="none")


def test_pd_brings_the_paper_team_home_safely(paper):
    result = run_episode(paper, PDController(), rng=0)
    assert all(result.arrived)
    assert result.safety.min_separation >= 30 and not result.safety.violations
    assert result.max_abs_u <= 1.0
    data = result.to_dict()
    for key in (
        "scenario",
        "controller",
        "disturbance",
        "robots",
        "arrived",
        "arrival_times",
        "J_team",
        "J_per_robot",
        "V",
        "min_separation",
        "safety_distance",
        "violations",
        "max_abs_u",
        "input_bound",
        "wall_time_s",
    ):
        assert key in data
    # J_per_robot >= J_team: each robot pays its own time
    assert data["J_per_robot"] > data["J_team"] > max(data["arrival_times"])


def test_costs_of_an_open_loop_run_match_closed_form(single):
    # no wind, constant input: V = int (rho tanh(|e|^2) + Phi(u)) dt, the time term is ~rho
    u = np.array([[0.5, 0.0]])
    result = run_episode(
        single, OpenLoop(u), disturbance="none", settings=RunSettings(duration=10.0), rng=0
    )
    cost = RunningCost.from_problem(single.problem)
    assert result.cost_terms["energy"] == pytest.approx(10 * float(cost.energy(u)), rel=1e-9)
    assert result.cost_terms["time"] == pytest.approx(10.0, rel=1e-9)
    assert result.arrival_times == (None,)
    assert result.j_team == pytest.approx(10 * (1 + 0.25), rel=1e-9)  # T = end of run
    assert result.j_per_robot is None
    final = result.trajectory.positions[-1, 0]
    assert np.allclose(final, single.problem.starts[0] + [0.5 * 0.5 * 100, 0], atol=1e-9)


def test_arrival_requires_holding_position_and_speed(single):
    # sitting at the start with the wind blowing: never arrives; at the goal in no wind: t = 0
    result = run_episode(single, OpenLoop([[0.0, 0.0]]), settings=RunSettings(duration=2.0))
    assert result.arrival_times == (None,)


def _without_timings(data):
    """Drop the wall-clock fields (named ``*wall_time_s``) at any depth."""
    if isinstance(data, dict):
        return {k: _without_timings(v) for k, v in data.items() if not k.endswith("wall_time_s")}
    return data


def test_same_seed_gives_identical_json(paper, tmp_path):
    outputs = []
    for name in ("a", "b"):
        path = tmp_path / f"{name}.json"
        assert (
            main(
                [
                    "run",
                    "models/paper_three_robots.xml",
                    "--wind",
                    "random-constant:max_speed=2",
                    "--seed",
                    "7",
                    "--duration",
                    "20",
                    "--json",
                    str(path),
                ]
            )
            == 0
        )
        outputs.append(_without_timings(json.loads(path.read_text())))
    assert outputs[0] == outputs[1]
    path = tmp_path / "c.json"
    main(
        [
            "run",
            "models/paper_three_robots.xml",
            "--wind",
            "random-constant:max_speed=2",
            "--seed",
            "8",
            "--duration",
            "20",
            "--json",
            str(path),
        ]
    )
    assert json.loads(path.read_text())["disturbance"] != outputs[0]["disturbance"]


def test_controller_contract_violations_are_clear(single):
    with pytest.raises(ControllerError, match=r"shape \(3,\).*expected \(1, 2\)"):
        run_episode(single, OpenLoop([1.0, 2.0, 3.0]), settings=RunSettings(duration=1.0))
    with pytest.raises(ControllerError, match="non-finite"):
        run_episode(single, OpenLoop([[np.nan, 0.0]]), settings=RunSettings(duration=1.0))
    bad = OpenLoop([[0.0, 0.0]])
    bad.control_period = 0.033
    with pytest.raises(ControllerError, match="integer multiple of the physics timestep"):
        run_episode(single, bad, settings=RunSettings(duration=1.0))


def test_wind_is_hidden_from_the_controller(single):
    seen = []

    class Spy(OpenLoop):
        def act(self, observation):
            seen.append(observation)
            return self.inputs

    run_episode(single, Spy([[0.0, 0.0]]), settings=RunSettings(duration=1.0))
    fields = set(vars(seen[0]))
    assert fields == {"time", "positions", "velocities", "cost_integral"}
    # own velocity stays zero with no input although the robot drifts with the wind
    assert np.allclose(seen[-1].velocities, 0) and seen[-1].positions[0, 0] > 185.0


# --- a run whose physics diverged is an error, never a success ------------------------------
def test_mtepp_run_of_a_diverging_scenario_exits_2_with_the_reason(tmp_path, diverging_scenario):
    import subprocess
    import sys

    path = diverging_scenario
    assert main(["validate", str(path)]) == 0  # it validates; only running shows it
    out = tmp_path / "out.json"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "run",
            str(path),
            "--duration",
            "5",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stdout + done.stderr
    assert "error: simulation: the simulation diverged after t = 0.01 s" in done.stderr
    assert "mjWARN_BADQ" in done.stderr and "masses" in done.stderr
    assert not out.exists()  # no result is reported for a run that diverged
    assert "J_team" not in done.stdout


def test_monte_carlo_turns_a_diverging_run_into_an_error_record(tmp_path, diverging_scenario):
    from harness.suite import SuiteConfig, read_results, run_suite

    path = diverging_scenario
    config = SuiteConfig(
        scenario=str(path), runs=2, disturbance="constant:2,2", duration=2.0, controller="pd"
    )
    run_suite(config, out=tmp_path / "suite", workers=1)
    records = read_results(tmp_path / "suite" / "results.jsonl")
    assert [r["status"] for r in records] == ["error", "error"]
    assert {r["error_type"] for r in records} == {"SimulationError"}
    assert all("diverged" in r["error"] and "\n" not in r["error"] for r in records)
    assert not any(r.get("success") for r in records)


def test_non_finite_costs_are_never_a_success(single):
    import dataclasses

    result = run_episode(single, PDController(), rng=0)
    assert result.success and result.finite_costs
    for change in ({"v": float("nan")}, {"j_team": float("inf")}, {"j_per_robot": float("nan")}):
        broken = dataclasses.replace(result, **change)
        assert not broken.success and not broken.finite_costs
        data = broken.to_dict()
        assert data["success"] is False and data["finite_costs"] is False
    terms = dict(result.cost_terms, collision=float("nan"))
    assert not dataclasses.replace(result, cost_terms=terms).success


class _NoSetup(OpenLoop):
    def reset(self, problem, *, rng, simulator=None):
        super().reset(problem, rng=rng, simulator=simulator)  # forgets to return the setup


class _TooStrong(OpenLoop):
    pass


def test_the_controller_contract_is_enforced_by_the_runner(paper):
    with pytest.raises(
        ControllerError, match=re.escape("reset() returned NoneType, not a mtepp.interface")
    ):
        run_episode(paper, _NoSetup(np.zeros((3, 2))), settings=RunSettings(duration=1.0))
    inputs = np.zeros((3, 2))
    inputs[1, 0] = 1.5  # the bound is 1
    with pytest.raises(ControllerError, match=re.escape("returned |u| = 1.5 for robot 2 (x)")):
        run_episode(paper, _TooStrong(inputs), settings=RunSettings(duration=1.0))


def test_a_batch_of_diverging_runs_ends_each_with_its_own_simulation_error(diverging_scenario):
    # the batch checks its worlds at once (check_worlds) and each world that may fail alone:
    # every run ends with the message it gets alone
    from harness.runner import run_batch
    from harness.world import SimulationError

    scenario = load_scenario(diverging_scenario)
    settings = RunSettings(duration=1.0)
    with pytest.raises(SimulationError) as alone:
        run_episode(scenario, PDController(), disturbance="constant:2,2", rng=0, settings=settings)
    outcomes = run_batch(
        scenario,
        [PDController(), PDController()],
        disturbances=["constant:2,2", "constant:1,0"],
        settings=settings,
        rngs=[0, 1],
    )
    assert all(isinstance(o, SimulationError) for o in outcomes)
    assert str(outcomes[0]) == str(alone.value)
    assert "diverged after t = 0.01 s" in str(outcomes[1]) and "mjWARN_BADQ" in str(outcomes[1])


def test_check_worlds_flags_exactly_the_worlds_whose_check_fails(single):
    import mujoco

    from harness.wind import ConstantWind
    from harness.world import SimulationError, World
    from harness.world.physics import check_worlds

    worlds = [World(single, ConstantWind(1.0, 0.0)) for _ in range(3)]
    n = single.problem.n_robots
    positions, ground, times = np.zeros((3, 4, n, 2)), np.zeros((3, 4, n, 2)), np.zeros((3, 4))
    starts = np.array([w.data.time for w in worlds])
    for r, world in enumerate(worlds):
        world.advance(np.zeros((n, 2)), positions[r], ground[r], times[r], check=False)
    assert check_worlds(worlds, starts, 4, positions, ground, times) == []
    ground[1, -1, 0, 0] = np.nan  # what a non-finite final velocity reads
    worlds[1].data.qvel[0] = np.nan
    worlds[2].data.warning.number[int(mujoco.mjtWarning.mjWARN_BADQACC)] += 1  # MuJoCo's own
    assert check_worlds(worlds, starts, 4, positions, ground, times) == [1, 2]
    for world in worlds[1:]:
        with pytest.raises(SimulationError):
            world.check(float(starts[0]), 4)
    assert check_worlds(worlds, starts, 3, positions, ground, times) == [0, 1, 2]  # clocks off


@pytest.mark.parametrize("coupling", ["current", "force"])
def test_sense_worlds_reads_what_each_worlds_sense_reads(single, coupling):
    from harness.wind import ConstantWind, ShearWind
    from harness.world import World
    from harness.world.physics import sense_worlds

    n = single.problem.n_robots
    for winds in (
        [ConstantWind(1.0, -0.5), ConstantWind(0.25, 2.0)],  # as one array
        [ConstantWind(1.0, -0.5), ShearWind(rate=0.01, wx=0.3)],  # each its own
    ):
        worlds = [World(single, wind, coupling=coupling) for wind in winds]
        positions, ground, times = np.zeros((2, 3, n, 2)), np.zeros((2, 3, n, 2)), np.zeros((2, 3))
        for r, world in enumerate(worlds):
            world.advance(np.full((n, 2), 0.3 * r), positions[r], ground[r], times[r])
        got = sense_worlds(worlds, positions[:, -1], ground[:, -1])
        for world, reading in zip(worlds, got):
            alone = world.sense()
            assert reading[0] == alone[0]
            for a, b in zip(reading[1:], alone[1:]):
                assert a.shape == b.shape and a.tobytes() == b.tobytes()
