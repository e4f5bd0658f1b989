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
