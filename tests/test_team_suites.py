"""The team learner gated on small Monte Carlo suites per shipped scenario, not on single seeds.

Each suite draws a constant wind per run (random direction, up to 2 m/s, hidden from the
learner) and runs the shipped IRL controller online; every run must bring every robot home
without crossing ``r_s``. Single runs with each file's own wind can hide failures that a
suite of random winds finds (a head-on pair, a four-way crossing); these suites are the first
runs of the seed-0 suites of ``bench/robustness.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

GATES = [
    # (scenario, runs); without the urgency term (PairTerm(urgency_price=0)) the crossing's runs
    # 3 and 14 and the swap's runs 5 and 8 of these suites violate r_s (bench/robustness.py)
    ("two_robot_head_on", 8),
    ("paper_three_robots", 8),
    ("four_robot_crossing", 16),
    ("eight_robot_swap", 12),
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "runs"), GATES)
def test_every_run_of_a_random_wind_suite_arrives_without_violation(mtepp_suite, name, runs):
    suite = mtepp_suite(
        ROOT / "models" / f"{name}.xml",
        runs=runs,
        disturbance="random-constant:max_speed=2",
        controller="irl",
        seed=0,
    )
    assert suite.errors == 0
    failed = [
        (r["run"], r["worst_margin"], r["arrived"]) for r in suite.records if not r["success"]
    ]
    assert not failed, f"{name}: runs failing (run, worst margin m, arrived): {failed}"
    assert suite.worst_margin >= 3.0  # the urgency disc keeps about 4 m beyond r_s
