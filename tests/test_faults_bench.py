"""bench/faults.py, bench/learner_settings.py and bench/prior_vs_learning.py: the learner
variants they run and their refusals of bad arguments (exit 2, one line, no traceback)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _bench(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "bench" / script), *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


def test_irl_difference_is_the_learner_with_the_differencing_wind_estimate():
    sys.path.insert(0, str(ROOT))
    from bench.faults import FACTORIES, irl_difference
    from harness.controllers.registry import ControllerOptions, make_controller

    controller = irl_difference(ControllerOptions(safety_filter=True))
    assert controller.config.wind_estimate == "difference"
    assert controller.team.safety_filter is not None
    assert make_controller("irl").config.wind_estimate == "kalman"
    built = make_controller(FACTORIES["irl-difference"], ControllerOptions())
    assert built.config.wind_estimate == "difference"
    sensed = make_controller(FACTORIES["irl-sensed"], ControllerOptions())
    assert (sensed.config.state_estimate, sensed.config.wind_estimate) == ("sensed", "kalman")
    assert make_controller("irl").config.state_estimate == "auto"


@pytest.mark.parametrize(
    ("script", "args", "words"),
    [
        ("faults.py", ["--faults", "gusty"], "--faults 'gusty': unknown (known: none, noise"),
        (
            "learner_settings.py",
            ["wind-estimate", "--values", "ekf"],
            "wind-estimate --values 'ekf': expected difference:TAU, kalman or kalman:DRIFT",
        ),
        ("learner_settings.py", ["park-gain", "--values", "x"], "must be numbers (rad/s)"),
        (
            "prior_vs_learning.py",
            ["--configs", "frozen,learn from nominal"],
            "--configs: unknown learn from nominal; choose from frozen, learn,",
        ),
        ("prior_vs_learning.py", ["--layouts", "maze"], "--layouts: unknown maze"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(script, args, words):
    done = _bench(script, *args)
    assert done.returncode == 2
    assert words in done.stderr
    assert "Traceback" not in done.stderr + done.stdout
