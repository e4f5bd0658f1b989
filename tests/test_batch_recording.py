"""The replay buffer's one-interval path (every period of every run) stores what the general one
does, to the bit."""

import numpy as np

from mtepp.irl.intervals import ReplayBuffer


def test_one_interval_at_a_time_stores_what_many_at_once_do() -> None:
    rng = np.random.default_rng(0)
    n, m, k = 3, 4, 9
    states = rng.normal(size=(k, m + 1, n, 4))
    inputs = rng.normal(size=(k, m, n, 2))
    costs = rng.normal(size=(k, n))
    states[2, 1, 0, 3] = np.nan  # robot 0 drops interval 2
    inputs[5, 0, 2, 1] = np.inf  # robot 2 drops interval 5
    costs[7, 1] = np.nan  # robot 1 drops interval 7
    at_once = ReplayBuffer(n, m, capacity=2)
    at_once.add(states, inputs, costs)
    one_by_one = ReplayBuffer(n, m, capacity=2)  # grown by the one-interval path too
    for j in range(k):
        one_by_one.add(states[j : j + 1], inputs[j : j + 1], costs[j : j + 1])
    assert one_by_one.count.tolist() == at_once.count.tolist() == [8, 8, 8]
    for i in range(n):
        assert np.array_equal(one_by_one.states(i), at_once.states(i))
        assert np.array_equal(one_by_one.inputs(i), at_once.inputs(i))
        assert np.array_equal(one_by_one.costs(i), at_once.costs(i))
    assert np.array_equal(one_by_one.states(1)[2], states[2, :, 1])  # kept by robot 1
    assert np.array_equal(one_by_one.states(0)[2], states[3, :, 0])  # robot 0 moved on
