"""The PettingZoo and Gymnasium environments: the standard checkers, and the same world as a run."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("pettingzoo")
pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from harness.controllers import ControllerOptions, make_controller
from harness.rl.parallel import TeamParallelEnv
from harness.rl.single import TeamEnv
from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario

PAPER = "models/paper_three_robots.xml"


def test_the_parallel_env_passes_pettingzoo_s_api_test():
    env = TeamParallelEnv(PAPER, duration=3.0)
    parallel_api_test(env, num_cycles=40)
    assert env.possible_agents == ["robot_1", "robot_2", "robot_3"]
    assert env.observation_space("robot_1").shape == (12,)
    assert np.array_equal(env.action_space("robot_2").high, [1.0, 1.0])


def test_the_single_agent_env_passes_gymnasium_s_checker():
    env = TeamEnv("models/single_robot.xml", duration=3.0)
    check_env(env, skip_render_check=True)
    team = TeamEnv(PAPER, duration=3.0)
    check_env(team, skip_render_check=True)
    assert team.action_space.shape == (6,) and team.observation_space.shape == (12,)


def test_a_controller_through_the_env_moves_the_robots_as_mtepp_run_does():
    """The PD baseline driven through the Gymnasium env ends where run_episode ends it."""
    scenario = load_scenario(PAPER)
    controller = make_controller("pd", ControllerOptions())
    reference = run_episode(scenario, controller, settings=RunSettings(duration=6.0), rng=0)

    env = TeamEnv(scenario, duration=6.0, control_period=controller.control_period)
    env.reset(seed=0)
    controller.reset(scenario.problem, rng=np.random.default_rng(0))
    done = False
    rewards = []
    while not done:
        inputs = controller.act(env.sensed())
        _, reward, terminated, truncated, info = env.step(np.ravel(inputs))
        rewards.append(reward)
        done = terminated or truncated
    assert np.allclose(env.sensed().positions, reference.trajectory.positions[-1])
    assert info["time"] == pytest.approx(6.0)
    # the reward is minus the declared cost, which the harness integrates the same way
    assert all(r < 0 for r in rewards)
    assert info["min_separation"] >= reference.safety.min_separation - 1e-9


def test_rewards_are_shared_actions_clipped_and_a_seed_repeats_the_episode():
    env = TeamParallelEnv(PAPER, disturbance="random-constant:max_speed=2", duration=1.5)

    def episode(seed: int, scale: float) -> tuple[list[dict], list[dict]]:
        observations, _ = env.reset(seed=seed)
        seen, rewards = [observations], []
        while env.agents:
            actions = {agent: np.full(2, scale) for agent in env.agents}
            observations, reward, _, _, _ = env.step(actions)
            seen.append(observations)
            rewards.append(reward)
        return seen, rewards

    first, rewards = episode(4, 1.0)
    again, _ = episode(4, 1.0)
    clipped, _ = episode(4, 50.0)  # beyond the bound: held at U_M
    other, _ = episode(5, 1.0)
    assert all(len(set(r.values())) == 1 for r in rewards)  # one team reward
    for a, b, c in zip(first, again, clipped):
        for agent in a:
            assert np.array_equal(a[agent], b[agent]) and np.array_equal(a[agent], c[agent])
    assert not np.array_equal(first[-1]["robot_1"], other[-1]["robot_1"])  # another wind


def test_a_bad_control_period_is_refused_with_the_fix():
    from harness.scenario import ScenarioError

    with pytest.raises(ScenarioError, match=re.escape("does not divide the control period 0.015")):
        TeamParallelEnv(PAPER, control_period=0.015)


def test_the_tutorial_runs(capsys):
    """docs/rl.md's code blocks run as written; the learner gets every robot home safely."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "rl.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 2
    for block in blocks:
        exec(compile(block, "docs/rl.md", "exec"), {})
    random_line, learner_line = capsys.readouterr().out.strip().splitlines()
    assert random_line.startswith("return -") and "min separation" in random_line
    assert learner_line.startswith("home [ True  True  True]") and "violations 0" in learner_line
