"""The controller checker: mtepp's controllers and the documented example pass it; every broken
part of the contract is caught with its check's name. Controllers registered by entry point."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.controllers import ControllerOptions, make_controller
from harness.controllers.checker import CHECKS, ControllerCheckError, check_controller
from harness.scenario import load_scenario
from mtepp.interface import ControllerReport
from mtepp.pd import PDController

ROOT = Path(__file__).resolve().parents[1]
PAPER = load_scenario(ROOT / "models" / "paper_three_robots.xml")


def _example_module() -> dict:
    code = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "controllers.md").read_text(), re.S)
    namespace: dict = {}
    exec(compile(code[0], "docs/controllers.md", "exec"), namespace)
    return namespace


@pytest.mark.parametrize("name", ["pd", "irl", "orca", "cbf"])
def test_mtepp_s_controllers_pass(name):
    report = check_controller(lambda: make_controller(name, ControllerOptions()), PAPER)
    assert report.name == name and report.periods == round(3.0 / report.control_period)
    assert 0 < report.max_abs_u <= 1.0


def test_the_documented_example_passes():
    example = _example_module()
    report = check_controller(example["GoalSeeker"], PAPER)
    assert report.name == "goal-seeker"
    assert type(example["make"](ControllerOptions())).__name__ == "GoalSeeker"


class Broken(PDController):
    """The PD baseline with one part of the contract broken at a time."""

    def __init__(self, fault: str) -> None:
        super().__init__()
        self.fault = fault
        if fault == "name":
            self.name = ""
        if fault == "zero period":
            self.control_period = 0.0
        if fault == "odd period":
            self.control_period = 0.015

    def reset(self, problem, *, rng, simulator=None):
        setup = super().reset(problem, rng=rng, simulator=simulator)
        if self.fault == "no running cost":
            return None
        return setup

    def act(self, observation):
        inputs = super().act(observation)
        if self.fault == "shape":
            return inputs[:1]
        if self.fault == "nan":
            return inputs * np.nan
        if self.fault == "bound":
            return 2.0 * np.sign(inputs + 1e-9)
        if self.fault == "random":
            return inputs * np.random.default_rng().uniform(0.5, 1.0)
        return inputs

    def summary(self):
        if self.fault == "summary":
            return ControllerReport(mode="none", details={"weights": np.ones(3)})
        if self.fault == "dict summary":
            return {"mode": "none"}
        return super().summary()


@pytest.mark.parametrize(
    ("fault", "check", "says"),
    [
        ("name", "interface", "non-empty string"),
        ("zero period", "interface", "positive number of seconds"),
        ("no running cost", "reset", "not a mtepp.interface.EpisodeSetup"),
        ("odd period", "period", "does not divide the control period 0.015"),
        ("shape", "inputs", "shape (1, 2)"),
        ("nan", "inputs", "non-finite inputs"),
        ("bound", "inputs", "above its bound U_M = 1"),
        ("random", "determinism", "same seed"),
        ("summary", "summary", "not JSON"),
        ("dict summary", "summary", "not a mtepp.interface.ControllerReport"),
    ],
)
def test_each_broken_part_of_the_contract_is_caught(fault, check, says):
    assert check in CHECKS
    with pytest.raises(ControllerCheckError, match=re.escape(says)) as info:
        check_controller(lambda: Broken(fault), PAPER, duration=1.0)
    assert info.value.check == check


def test_a_controller_registered_by_an_installed_package_runs_by_name(tmp_path):
    """An entry point in 'mtepp.controllers' gives the name to run and the suites."""
    (tmp_path / "my_controllers.py").write_text(
        "from mtepp.pd import PDController\n\n"
        "def make(options):\n    controller = PDController()\n"
        "    controller.name = 'registered-pd'\n    return controller\n"
    )
    info = tmp_path / "my_controllers-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: my-controllers\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[mtepp.controllers]\nmine = my_controllers:make\n")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "run",
            "models/paper_three_robots.xml",
            "--controller",
            "mine",
            "--duration",
            "2",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(tmp_path)},
    )
    assert done.returncode == 0, done.stderr
    assert "controller registered-pd" in done.stdout
    unknown = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "run",
            "models/paper_three_robots.xml",
            "--controller",
            "nosuch",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(tmp_path)},
    )
    assert unknown.returncode == 2 and "known: cbf, irl, orca, pd, mine" in unknown.stderr
