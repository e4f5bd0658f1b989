"""The per-period bookkeeping as array work, against plain loops: the broadphase finds every
close pair, the watch gives the safety monitor's report of every sample, the arrival clock and
the integrated costs are those of the loops they replaced (kept here as references)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from harness.runner.stepping import (
    PeriodStepper,
    SeparationWatch,
    candidate_pairs,
    update_arrivals,
    update_reached,
)
from harness.scenario import load_scenario
from harness.wind import parse_disturbance
from harness.world import World
from harness.world.safety import SafetyMonitor
from mtepp.cost import RunningCost


@pytest.mark.parametrize("seed", range(5))
def test_candidate_pairs_hold_every_pair_of_close_boxes_and_no_duplicates(seed):
    rng = np.random.default_rng(seed)
    n = 60
    lower = rng.uniform(0, 200, size=(n, 2))
    upper = lower + rng.uniform(0, 15, size=(n, 2))
    reach = 7.5
    i, j = candidate_pairs(lower, upper, reach)
    found = set(zip(i.tolist(), j.tolist()))
    assert len(found) == len(i) and all(a < b for a, b in found)
    expected = set()
    for a in range(n):
        for b in range(a + 1, n):
            gap = np.maximum(lower[b] - upper[a], lower[a] - upper[b])  # per axis
            if np.all(gap < reach):
                expected.add((a, b))
    assert found == expected
    assert 0 < len(expected) < n * (n - 1) // 2  # the test has both kinds of pair


def test_candidate_pairs_of_far_boxes_are_none():
    lower = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]])
    i, j = candidate_pairs(lower, lower + 1.0, 10.0)
    assert i.size == 0 and j.size == 0


def _crowd(seed, n_robots=12, n_periods=40, substeps=5):
    """Random walks that meet, overlap and part, ``(n_periods, substeps, n_robots, 2)``."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(0, 60, size=(n_robots, 2))
    steps = rng.normal(scale=0.8, size=(n_periods * substeps, n_robots, 2))
    path = start + np.cumsum(steps, axis=0)
    return path.reshape(n_periods, substeps, n_robots, 2)


@pytest.mark.parametrize("n_robots", [5, 12])  # every pair measured; the broadphase
@pytest.mark.parametrize("seed", range(4))
def test_the_watch_gives_the_report_of_every_sample(seed, n_robots):
    path = _crowd(seed, n_robots=n_robots)
    n_periods, substeps, n_robots, _ = path.shape
    names = [f"robot_{k}" for k in range(1, n_robots + 1)]
    radius = np.full(n_robots, 0.5)
    every, watched = (SafetyMonitor(names, radius, 6.0) for _ in range(2))
    watch = SeparationWatch(watched, radius, 6.0)
    times = np.arange(n_periods * substeps, dtype=float).reshape(n_periods, substeps) * 0.01
    for k in range(n_periods):
        for t, p in zip(times[k], path[k]):
            every.update(float(t), p)
        watch(times[k], path[k])
    end = float(times[-1, -1]) + 0.01
    expected, got = every.report(end), watched.report(end)
    assert expected.violations  # the walks come within r_s
    assert got == expected


def _arrivals_reference(held_since, times, arrived):
    """The loop the array version replaced."""
    for robot in range(arrived.shape[1]):
        failed = np.flatnonzero(~arrived[:, robot])
        if failed.size == 0:
            if np.isnan(held_since[robot]):
                held_since[robot] = times[0]
        elif failed[-1] == len(times) - 1:
            held_since[robot] = np.nan
        else:
            held_since[robot] = times[failed[-1] + 1]


@pytest.mark.parametrize("seed", range(6))
def test_the_arrival_clock_equals_the_loop(seed):
    rng = np.random.default_rng(seed)
    n_robots, substeps = 9, 5
    held, reference = np.full(n_robots, np.nan), np.full(n_robots, np.nan)
    for period in range(30):
        times = period * substeps * 0.01 + 0.01 * np.arange(1, substeps + 1)
        arrived = rng.random((substeps, n_robots)) < rng.choice([0.2, 0.9, 1.0])
        update_arrivals(held, times, arrived)
        _arrivals_reference(reference, times, arrived)
        np.testing.assert_array_equal(held, reference)
    assert np.isfinite(held).any() or np.isnan(held).all()


def test_the_integrated_costs_equal_a_trapezoid_loop():
    scenario = load_scenario("models/four_robot_crossing.xml")
    problem = scenario.problem
    wind = parse_disturbance("constant:1,-0.5").draw(np.random.default_rng(0))
    world = World(scenario, wind)
    world.reset(np.array([[0.0, 0.0], [29.0, 3.0], [-10.0, 28.0], [60.0, 60.0]]))  # within r_s
    paper = RunningCost.from_problem(problem)
    declared = RunningCost.from_problem(problem, time_cost="per-robot", collision_weight=3.0)
    stepper = PeriodStepper(world, declared, paper)
    rng = np.random.default_rng(1)
    substeps, dt = 5, world.timestep
    declared_sum, paper_sum = 0.0, np.zeros(3)
    for _ in range(20):
        inputs = rng.uniform(-1, 1, size=(problem.n_robots, 2))
        before = world.positions
        _, positions, _ = stepper.period(inputs, substeps)
        samples = [before, *positions]
        for a, b in itertools.pairwise(samples):  # trapezoid, one physics step at a time
            declared_sum += 0.5 * dt * (float(declared(a, inputs)) + float(declared(b, inputs)))
            for k, term in enumerate(("time", "energy", "collision")):
                ta = float(getattr(paper.terms(a, inputs), term))
                tb = float(getattr(paper.terms(b, inputs), term))
                paper_sum[k] += 0.5 * dt * (ta + tb)
    assert stepper.cost_integral == pytest.approx(declared_sum, rel=1e-12)
    np.testing.assert_allclose(stepper.paper_terms, paper_sum, rtol=1e-12)
    assert stepper.paper_terms[2] > 0 and stepper.cost_integral != pytest.approx(
        float(stepper.paper_terms.sum())
    )  # the declared cost differs from the paper's


def test_the_collision_cost_of_near_pairs_equals_all_pairs_in_a_large_team():
    # 64 robots: the stepper sums eq. 11 over the pairs its broadphase finds within the
    # repulsor's reach; the pairs it leaves out add exactly 0
    scenario = load_scenario("models/circle_64_swap.xml")
    problem = scenario.problem
    world = World(scenario, parse_disturbance("none").draw(np.random.default_rng(0)))
    rng = np.random.default_rng(2)
    starts = rng.uniform(-40, 40, size=(problem.n_robots, 2))  # crowded: many pairs near r_s
    world.reset(starts)
    paper = RunningCost.from_problem(problem)
    stepper = PeriodStepper(world, paper, paper)
    reference = 0.0
    for _ in range(10):
        inputs = rng.uniform(-1, 1, size=(problem.n_robots, 2))
        before = world.positions
        _, positions, _ = stepper.period(inputs, 5)
        samples = np.concatenate([before[None], positions])
        near = stepper._cost_pairs(samples)
        assert near is not None and 0 < len(near) < len(problem.pairs)
        _, everything = paper.state_terms(samples)  # all 2016 pairs
        weights = np.full(len(samples), world.timestep)
        weights[[0, -1]] *= 0.5
        reference += float(weights @ everything)
    assert stepper.paper_terms[2] > 0
    assert stepper.paper_terms[2] == pytest.approx(reference, rel=1e-12)


def test_the_repulsor_is_exactly_zero_beyond_its_reach():
    from mtepp.shapes import repulsor, repulsor_parameters, repulsor_reach

    for safety_distance in (5.0, 30.0):
        c, sigma = repulsor_parameters(safety_distance=safety_distance, delta=1, kappa=(0.95, 0.2))
        reach = repulsor_reach(c, sigma)
        assert repulsor(np.array([reach, 2 * reach, 1e6]), c, sigma).tolist() == [0.0] * 3
        assert repulsor(np.array([0.99 * reach]), c, sigma)[0] > 0


@pytest.mark.parametrize("seed", range(6))
def test_the_goal_drift_equals_a_sample_by_sample_loop(seed):
    rng = np.random.default_rng(seed)
    n_robots, substeps = 7, 5
    reached, drift = np.full(n_robots, np.nan), np.full(n_robots, np.nan)
    first, farthest = [None] * n_robots, [None] * n_robots
    for period in range(30):
        times = period * substeps * 0.01 + 0.01 * np.arange(1, substeps + 1)
        distance = rng.uniform(0, 5, size=(substeps, n_robots))
        arrived = (distance < 1.0) & (rng.random((substeps, n_robots)) < 0.3)
        update_reached(reached, drift, times, distance, arrived)
        for k in range(substeps):  # the plain reference
            for robot in range(n_robots):
                if first[robot] is None and arrived[k, robot]:
                    first[robot] = times[k]
                if first[robot] is not None:
                    farthest[robot] = max(farthest[robot] or 0.0, distance[k, robot])
        expected_first = np.array([np.nan if t is None else t for t in first])
        expected_far = np.array([np.nan if d is None else d for d in farthest])
        np.testing.assert_array_equal(reached, expected_first)
        np.testing.assert_array_equal(drift, expected_far)
    assert np.isfinite(reached).any()  # the draws reach some goals
