"""Lockstep batches: a run's record is the same alone or in a batch (every field but wall time)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from harness.controllers import ControllerOptions, make_controller
from harness.runner import RunSettings, run_episode
from harness.runner.batch import BatchError, batch_group, run_batch
from harness.scenario import load_scenario

PAPER = "models/paper_three_robots.xml"
WINDS = ["constant:2,2", "random-constant:max_speed=2", "none", "constant:-1.5,0.5"]
SEEDS = [11, 12, 13, 14]


def _without_wall_times(value: object) -> object:
    """The record without its wall-time fields (``wall_time_s``, ``learning_wall_time_s``)."""
    if isinstance(value, dict):
        return {
            k: _without_wall_times(v) for k, v in value.items() if not k.endswith("wall_time_s")
        }
    if isinstance(value, list):
        return [_without_wall_times(v) for v in value]
    return value


def _record(result) -> str:
    return json.dumps(_without_wall_times(result.to_dict()), sort_keys=True)


def _same(alone, together) -> None:
    assert not isinstance(together, Exception), together
    assert _record(alone) == _record(together)
    for name in alone.trajectory.__dataclass_fields__:
        a, b = getattr(alone.trajectory, name), getattr(together.trajectory, name)
        assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), name


def _singles(scenario, controller, settings, faults=()):
    return [
        run_episode(
            scenario,
            make_controller(controller, ControllerOptions()),
            disturbance=wind,
            faults=faults,
            settings=settings,
            rng=seed,
        )
        for wind, seed in zip(WINDS, SEEDS)
    ]


def _batch(scenario, controller, settings, faults=(), *, batched=True):
    return run_batch(
        scenario,
        [make_controller(controller, ControllerOptions()) for _ in SEEDS],
        disturbances=WINDS,
        faults=[faults] * len(SEEDS),
        settings=settings,
        rngs=SEEDS,
        batched=batched,
    )


@pytest.mark.parametrize("controller", ["pd", "irl"])
@pytest.mark.parametrize("batched", [False, True])
def test_batch_records_equal_single_runs(controller: str, batched: bool) -> None:
    scenario = load_scenario(PAPER)
    settings = RunSettings(duration=30.0)
    singles = _singles(scenario, controller, settings)
    together = _batch(scenario, controller, settings, batched=batched)
    for alone, member in zip(singles, together):
        _same(alone, member)


@pytest.mark.parametrize("controller", ["pd", "irl"])
def test_batch_with_faults_equals_single_runs(controller: str) -> None:
    scenario = load_scenario(PAPER)
    settings = RunSettings(duration=20.0)
    faults = ("noise:position=0.3,velocity=0.05", "stop:start=5,end=15")
    singles = _singles(scenario, controller, settings, faults)
    together = _batch(scenario, controller, settings, faults)
    for alone, member in zip(singles, together):
        _same(alone, member)
        assert member.faults


def test_runs_of_different_lengths_leave_the_batch_when_done() -> None:
    scenario = load_scenario(PAPER)
    durations = [5.0, 12.0, 8.0]
    together = run_batch(
        scenario,
        [make_controller("irl", ControllerOptions()) for _ in durations],
        disturbances=["constant:1,1"] * 3,
        settings=[RunSettings(duration=d) for d in durations],
        rngs=[1, 2, 3],
    )
    for d, seed, member in zip(durations, [1, 2, 3], together):
        alone = run_episode(
            scenario,
            make_controller("irl", ControllerOptions()),
            disturbance="constant:1,1",
            settings=RunSettings(duration=d),
            rng=seed,
        )
        _same(alone, member)


def test_a_failing_run_leaves_the_batch_and_the_others_finish() -> None:
    scenario = load_scenario(PAPER)

    class Broken:
        name = "broken"

        def __init__(self, inner):
            self.inner = inner

        def reset(self, problem, *, rng=None, simulator=None):
            return self.inner.reset(problem, rng=rng, simulator=simulator)

        def act(self, observation):
            if observation.time > 2.0:
                return np.full((3, 2), np.nan)
            return self.inner.act(observation)

        def summary(self):
            return self.inner.summary()

    from mtepp.pd import PDController

    controllers = [PDController(), Broken(PDController()), PDController()]
    out = run_batch(
        scenario,
        controllers,
        disturbances=["constant:1,0"] * 3,
        settings=RunSettings(duration=6.0),
        rngs=[4, 5, 6],
    )
    assert isinstance(out[1], Exception) and "non-finite inputs" in str(out[1])
    alone = run_episode(
        scenario,
        PDController(),
        disturbance="constant:1,0",
        settings=RunSettings(duration=6.0),
        rng=6,
    )
    _same(alone, out[2])


def test_mismatched_arguments_are_refused() -> None:
    scenario = load_scenario(PAPER)
    with pytest.raises(BatchError, match="rngs has 1 entries for 2 controllers"):
        run_batch(
            scenario,
            [make_controller("pd", ControllerOptions()) for _ in range(2)],
            disturbances=["none", "none"],
            rngs=[1],
        )


def test_mixed_controller_classes_act_one_by_one() -> None:
    from mtepp.pd import PDController

    irl = make_controller("irl", ControllerOptions())
    assert batch_group([PDController(), irl]) is None


def _reset(controllers, scenario):
    for seed, controller in enumerate(controllers):
        controller.reset(scenario.problem, rng=seed)
    return controllers


def test_pd_and_irl_act_for_the_whole_batch_and_the_safety_filter_one_by_one() -> None:
    from mtepp.irl.batched import BatchedIRL
    from mtepp.pd import BatchedPD

    scenario = load_scenario(PAPER)
    pd = _reset([make_controller("pd", ControllerOptions()) for _ in range(3)], scenario)
    irl = _reset([make_controller("irl", ControllerOptions()) for _ in range(3)], scenario)
    filtered = _reset(
        [make_controller("irl", ControllerOptions(safety_filter=True)) for _ in range(3)],
        scenario,
    )
    assert isinstance(batch_group(pd), BatchedPD)
    assert isinstance(batch_group(irl), BatchedIRL)
    assert batch_group(filtered) is None


@pytest.mark.parametrize(
    "options",
    [ControllerOptions(safety_filter=True), ControllerOptions(stop_barrier=True)],
    ids=["safety-filter", "stop-barrier"],
)
def test_a_batch_of_runs_with_the_learners_options_equals_the_single_runs(options) -> None:
    scenario = load_scenario(PAPER)
    settings = RunSettings(duration=15.0)
    singles = [
        run_episode(
            scenario, make_controller("irl", options), disturbance=w, settings=settings, rng=s
        )
        for w, s in zip(WINDS, SEEDS)
    ]
    together = run_batch(
        scenario,
        [make_controller("irl", options) for _ in SEEDS],
        disturbances=WINDS,
        settings=settings,
        rngs=SEEDS,
    )
    for alone, member in zip(singles, together):
        _same(alone, member)


def test_subclasses_with_their_own_act_act_run_by_run() -> None:
    from mtepp.irl.team import TeamIRLController
    from mtepp.pd import PDController

    class MyPD(PDController):
        def act(self, observation):
            return 0.5 * super().act(observation)

    class MyIRL(TeamIRLController):
        def act(self, observation):
            return 0.5 * super().act(observation)

    scenario = load_scenario(PAPER)
    assert batch_group(_reset([MyPD(), MyPD()], scenario)) is None
    assert batch_group(_reset([MyIRL(), MyIRL()], scenario)) is None


def test_a_batch_plans_around_walls_run_by_run() -> None:
    # the doorway's wall engages each run's plan around it at once: each run's plan, its
    # planning state and its count are its own, so the records still equal the single runs'
    scenario = load_scenario("models/doorway_swap.xml")
    settings = RunSettings(duration=12.0)
    winds, seeds = ["constant:0.5,0", "random-constant:max_speed=1"], [3, 4]
    singles = [
        run_episode(
            scenario,
            make_controller("irl", ControllerOptions()),
            disturbance=wind,
            settings=settings,
            rng=seed,
        )
        for wind, seed in zip(winds, seeds)
    ]
    together = run_batch(
        scenario,
        [make_controller("irl", ControllerOptions()) for _ in seeds],
        disturbances=winds,
        settings=settings,
        rngs=seeds,
    )
    for alone, member in zip(singles, together):
        _same(alone, member)
        assert alone.to_dict()["learner"]["pair_term"]["plan_periods"] > 0


def test_the_batch_plans_only_for_the_runs_that_may_be_given_a_plan(monkeypatch) -> None:
    """The plan round parked robots, for four runs of one team (robot 1 parked on robot 0's
    path, or not): the batch calls each run's own plan only where it may give one (a stuck
    robot, a robot already planning) and gives every run the plan, planning state and count
    it has alone."""
    from mtepp.irl.batched import BatchedIRL
    from mtepp.irl.plan_around import PlanAround
    from mtepp.irl.team import TeamIRLController
    from mtepp.problem import TeamProblem

    problem = TeamProblem(
        starts=np.array([[0.0, 0.0], [100.0, 0.0]]),
        goals=np.array([[200.0, 0.0], [100.0, 0.0]]),
        safety_distance=30.0,
    )
    still = np.array([[-150.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])  # robot 0 at (50, 0)
    moving = still.copy()
    moving[0, 2:] = [3.0, 0.0]  # towards its goal, above plan_progress
    cases = [  # (z, robot 1 parked, robot 0 already planning)
        (still, True, False),  # stuck behind the parked robot: planned
        (moving, True, False),  # making progress: not asked
        (still, False, False),  # nothing parked: not asked
        (moving, True, True),  # planning already: asked, the plan kept
    ]

    def team(parked: bool, planning: bool) -> TeamIRLController:
        controller = TeamIRLController()
        controller.reset(problem, rng=0)
        controller.law.parked[1] = parked
        controller.law.planning[0] = planning
        return controller

    alone = [team(p, q) for _, p, q in cases]
    expected = [c.law.plan_around(z) for c, (z, _, _) in zip(alone, cases)]
    members = [team(p, q) for _, p, q in cases]
    group = BatchedIRL.make(members)
    assert group is not None
    law = group._law(tuple(range(len(cases))))
    law.parked = np.concatenate([c.law.parked for c in members])
    calls = []
    headings = PlanAround.headings

    def counted(self, *args, **kwargs):
        calls.append(self)
        return headings(self, *args, **kwargs)

    monkeypatch.setattr(PlanAround, "headings", counted)
    read = law.plan_around(np.concatenate([z for z, _, _ in cases]))
    assert [c.law.planner for c in (members[0], members[3])] == calls
    assert read is not None
    for b, (a, m) in enumerate(zip(alone, members)):
        rows = slice(2 * b, 2 * b + 2)
        want = cases[b][0] if expected[b] is None else expected[b]
        assert np.array_equal(read[rows], want), b
        assert np.array_equal(m.law.planning, a.law.planning), b
        assert np.array_equal(m.law.planner.by_map, a.law.planner.by_map), b
        assert m.law.plan_periods == a.law.plan_periods, b
    assert alone[0].law.planning[0] and alone[3].law.planning[0]
    assert not alone[1].law.planning[0] and not alone[2].law.planning[0]


def test_the_batch_watch_hands_over_only_periods_that_change_the_report() -> None:
    """Six runs of five robots (random walks that meet, overlap and part): the separations
    measured over the runs at once are each run's own to the bit, and a watch called only
    for the periods that can change it (SeparationWatch.changes) gives each run's monitor the
    report of every sample."""
    from harness.runner.batch import _changes_together, _nearest_together
    from harness.runner.stepping import SeparationWatch
    from harness.world.safety import SafetyMonitor

    rng = np.random.default_rng(5)
    runs, periods, substeps, n = 6, 60, 5, 5
    start = rng.uniform(0, 60, size=(runs, 1, n, 2))
    steps = rng.normal(scale=0.8, size=(runs, periods * substeps, n, 2))
    path = (start + np.cumsum(steps, axis=1)).reshape(runs, periods, substeps, n, 2)
    times = np.arange(periods * substeps, dtype=float).reshape(periods, substeps) * 0.01
    names = [f"robot_{k}" for k in range(1, n + 1)]
    radius = np.full(n, 0.5)
    every = [SafetyMonitor(names, radius, 6.0) for _ in range(runs)]
    watches = [SeparationWatch(SafetyMonitor(names, radius, 6.0), radius, 6.0) for _ in range(runs)]
    assert watches[0].measured
    skipped = 0
    for k in range(periods):
        nearest = _nearest_together(watches[0], path[:, k])
        changes = _changes_together(watches, nearest)
        for b in range(runs):
            assert changes[b] == watches[b].changes(nearest[b])
            for t, p in zip(times[k], path[b, k]):
                every[b].update(float(t), p)
            alone = watches[b].nearest(path[b, k], np.inf)
            assert np.array_equal(nearest[b], alone)
            if watches[b].changes(nearest[b]):
                watches[b](times[k], path[b, k], nearest[b])
            else:
                skipped += 1
    end = float(times[-1, -1]) + 0.01
    for b in range(runs):
        assert watches[b].monitor.report(end) == every[b].report(end), b
    assert skipped > periods and any(e.report(end).violations for e in every)


def test_disturbance_observers_updated_together_equal_each_alone() -> None:
    """DisturbanceObserver.update_together over five runs of four robots (a first observation
    without an applied input, a repeated time, runs that start later): every observer's
    estimate, last sample, count and mean equal its own update's, to the bit."""
    from mtepp.estimation.observer import DisturbanceObserver, DisturbanceObserverConfig

    rng = np.random.default_rng(6)
    runs, n, steps = 5, 4, 60
    gain = rng.uniform(0.5, 2.0, (n, 2))
    config = DisturbanceObserverConfig(time_constant=0.2, max_acceleration=3.0)
    alone = [DisturbanceObserver(gain, config=config) for _ in range(runs)]
    together = [DisturbanceObserver(gain, config=config) for _ in range(runs)]
    applied: list[np.ndarray | None] = [None] * runs
    for k in range(steps):
        live = [b for b in range(runs) if k >= 3 * b]  # run b starts at period 3 b
        times = [0.05 * (k - 1 if (k == 10 and b == 1) else k) for b in live]  # a repeat
        velocities = rng.normal(size=(len(live) * n, 2))
        for row, b in enumerate(live):
            alone[b].update(times[row], velocities[row * n : (row + 1) * n], applied[b])
        assert DisturbanceObserver.update_together(
            [together[b] for b in live], times, velocities, [applied[b] for b in live]
        )
        for b in live:
            applied[b] = rng.uniform(-1, 1, (n, 2))
    for a, t in zip(alone, together):
        assert np.array_equal(a.estimate, t.estimate)
        assert np.array_equal(a.last_sample, t.last_sample)
        assert (a.samples, a.mean_abs) == (t.samples, t.mean_abs)
    assert alone[0].samples == steps - 1 and np.max(np.abs(alone[0].last_sample)) == 3.0
    other = DisturbanceObserver(gain, config=DisturbanceObserverConfig(time_constant=0.5))
    assert not DisturbanceObserver.update_together(
        [alone[0], other], [1.0, 1.0], np.zeros((2 * n, 2)), [None, None]
    )


def test_inputs_checked_for_the_batch_at_once_keep_each_runs_message() -> None:
    """The batch checks its runs' inputs together; a run whose inputs fail (above U_M, the
    wrong shape) gets the message it gets alone, and the others finish as alone."""
    from mtepp.pd import PDController

    scenario = load_scenario(PAPER)

    class Bad(PDController):
        def __init__(self, inputs):
            super().__init__()
            self.bad = inputs

        def act(self, observation):
            return self.bad if observation.time > 1.0 else super().act(observation)

    controllers = [Bad(np.full((3, 2), 5.0)), PDController(), Bad(np.zeros((2, 2)))]
    out = run_batch(
        scenario,
        controllers,
        disturbances=["constant:1,0"] * 3,
        settings=RunSettings(duration=3.0),
        rngs=[4, 5, 6],
    )
    assert isinstance(out[0], Exception) and "above its bound U_M" in str(out[0])
    assert isinstance(out[2], Exception) and "inputs of shape (2, 2)" in str(out[2])
    alone = run_episode(
        scenario,
        PDController(),
        disturbance="constant:1,0",
        settings=RunSettings(duration=3.0),
        rng=5,
    )
    _same(alone, out[1])


def test_the_batch_plans_at_once_through_a_gap_between_parked_robots() -> None:
    """A moving robot (not stuck) whose straight path crosses the gap between two parked robots
    takes the plan at once (``PlanAround.gap_fraction``): the batch must ask its run too."""
    from mtepp.irl.batched import BatchedIRL
    from mtepp.irl.team import TeamIRLController
    from mtepp.problem import TeamProblem

    # robots 1 and 2 parked 82 m apart across robot 0's path: closed at C = 42 m, open to the
    # gap clearance 0.94 C
    problem = TeamProblem(
        starts=np.array([[0.0, 0.0], [100.0, -41.0], [100.0, 41.0]]),
        goals=np.array([[200.0, 0.0], [100.0, -41.0], [100.0, 41.0]]),
        safety_distance=30.0,
    )
    z = np.zeros((3, 4))
    z[0] = [-150.0, 0.0, 3.0, 0.0]  # robot 0 at (50, 0), heading for its goal above plan_progress

    def team() -> TeamIRLController:
        controller = TeamIRLController()
        controller.reset(problem, rng=0)
        controller.law.parked[1:] = True
        return controller

    alone = team()
    expected = alone.law.plan_around(z)
    assert expected is not None and alone.law.planning[0]  # the gap node, at once
    members = [team(), team()]
    group = BatchedIRL.make(members)
    assert group is not None
    law = group._law((0, 1))
    law.parked = np.concatenate([c.law.parked for c in members])
    read = law.plan_around(np.concatenate([z, z]))
    assert read is not None
    for b, member in enumerate(members):
        assert np.array_equal(read[3 * b : 3 * b + 3], expected), b
        assert np.array_equal(member.law.planning, alone.law.planning), b
