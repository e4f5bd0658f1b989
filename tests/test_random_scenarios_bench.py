"""``bench/random_scenarios.py``: the fixed set is the documented one, the held-out set is the
same cycle of team sizes from another seed, and bad set arguments are one line."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location(
        "bench_random_scenarios", ROOT / "bench" / "random_scenarios.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_fixed_set_is_24_layouts_from_seed_100(bench):
    assert bench.layouts() == bench.LAYOUTS
    assert bench.LAYOUTS[:8] == (
        (2, 100),
        (3, 101),
        (4, 102),
        (5, 103),
        (6, 104),
        (7, 105),
        (8, 106),
        (2, 107),
    )
    assert len(bench.LAYOUTS) == 24


def test_the_held_out_set_shares_no_layout_with_the_fixed_one(bench):
    held_out = bench.layouts(bench.HELD_OUT_SEED)
    assert [n for n, _ in held_out] == [n for n, _ in bench.LAYOUTS]
    assert not {s for _, s in held_out} & {s for _, s in bench.LAYOUTS}
    assert bench.layouts(200, 3) == ((2, 200), (3, 201), (4, 202))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--layouts", "0"], "--layouts >= 1; got 100 and 0"),
        (["--first-seed", "-5"], "--first-seed must be >= 0"),
    ],
)
def test_bad_set_arguments_are_one_line(args, message):
    done = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "random_scenarios.py"), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr


def _runs(js: dict[tuple[str, str, int], float]) -> list[dict]:
    return [
        {
            "path": path,
            "controller": name,
            "seed": seed,
            "all_arrived": True,
            "violations": 0,
            "within_bound": True,
            "j_per_robot": j,
        }
        for (path, name, seed), j in js.items()
    ]


def _row(text: str, name: str) -> list[str]:
    line = next(x for x in text.splitlines() if x.startswith(f"| {name} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_the_table_counts_a_learner_within_1_percent_of_its_better_prior(bench):
    stars = {"a.xml": {"j_star": 100.0}, "b.xml": {"j_star": 100.0}}
    js = {}
    for seed in (0, 1):
        js |= {
            ("a.xml", "irl", seed): 101.4,  # 1.4% above the nominal prior
            ("a.xml", "irl-nominal-frozen", seed): 100.0,
            ("a.xml", "irl-pd-frozen", seed): 250.0,
            ("a.xml", "orca", seed): 120.0,
            ("b.xml", "irl-nominal-frozen", seed): 110.0,
            ("b.xml", "irl-pd-frozen", seed): 105.0,  # the better prior here
            ("b.xml", "orca", seed): 130.0,
        }
    js[("b.xml", "irl", 0)] = 106.0  # within 1% of 105
    js[("b.xml", "irl", 1)] = 105.0
    controllers = ["irl", "irl-nominal-frozen", "irl-pd-frozen", "orca"]
    text = bench.table(_runs(js), stars, controllers, duration=150.0, per_layout=True)
    irl = _row(text, "irl")
    assert irl[1:6] == ["2/2", "1.032", "1.060", "2/2", "1/2"]
    assert irl[6] == "b (seed 0)"
    assert "--seed 0" in irl[7]
    assert _row(text, "orca")[5] == "-"  # not a learner: no prior column
    assert _row(text, "b")[2] == "1.055 (spread 1.0%)"  # mean over the seeds, and the spread
    js[("b.xml", "irl", 1)] = 107.0  # one seed 1.9% above: the layout no longer counts
    text = bench.table(_runs(js), stars, controllers, duration=150.0, per_layout=False)
    assert _row(text, "irl")[5] == "0/2"


def test_bad_seeds_are_one_line(bench, capsys):
    with pytest.raises(SystemExit) as done:
        bench.main(["--seeds", "1,x"])
    assert done.value.code == 2
    assert "--seeds must be comma-separated integers >= 0" in capsys.readouterr().err


def test_a_config_learner_is_reproduced_with_its_config(bench):
    stars = {"a.xml": {"j_star": 100.0}}
    name = 'irl+{"prior_ridge": 0.03}'
    js = {("a.xml", name, 0): 110.0, ("a.xml", "orca", 0): 120.0}
    text = bench.table(_runs(js), stars, [name, "orca"], duration=150.0, per_layout=False)
    command = _row(text, name)[7]
    assert "--only a --controllers orca --config '{\"prior_ridge\": 0.03}'" in command


def test_a_learner_not_home_is_not_within_its_prior_and_a_missing_optimum_is_no_error(bench):
    stars = {"a.xml": {"j_star": None}}
    js = {
        ("a.xml", "irl", 0): 90.0,
        ("a.xml", "irl-nominal-frozen", 0): 100.0,
        ("a.xml", "orca", 0): 120.0,
    }
    runs = _runs(js)
    runs[0]["all_arrived"] = False  # cheaper only because a robot never got home
    text = bench.table(
        runs, stars, ["irl", "irl-nominal-frozen", "orca"], duration=150.0, per_layout=True
    )
    assert _row(text, "irl")[1] == "0/1" and _row(text, "irl")[5] == "0/1"
    runs[0]["all_arrived"] = True
    text = bench.table(
        runs, stars, ["irl", "irl-nominal-frozen", "orca"], duration=150.0, per_layout=True
    )
    assert _row(text, "irl")[5] == "1/1"
