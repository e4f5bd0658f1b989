"""The GitHub Actions example in docs/montecarlo.md is a workflow that parses, with the keys a
runner needs, and its mtepp commands parse with this version's command line."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from harness.cli import build_parser

DOC = Path(__file__).resolve().parents[1] / "docs" / "montecarlo.md"


def _workflow() -> dict:
    yaml = pytest.importorskip("yaml")
    text = DOC.read_text()
    block = re.search(r"## GitHub Actions.*?```yaml\n(.*?)```", text, re.S)
    assert block, "docs/montecarlo.md has no yaml block under '## GitHub Actions'"
    return yaml.safe_load(block.group(1))


def test_the_example_workflow_has_the_keys_a_runner_needs():
    workflow = _workflow()
    job = workflow["jobs"]["montecarlo"]
    assert {"runs-on", "steps", "timeout-minutes"} <= set(job)
    steps = job["steps"]
    assert all(("uses" in step) != ("run" in step) for step in steps)
    uses = [step["uses"].split("@")[0] for step in steps if "uses" in step]
    assert {"actions/checkout", "actions/cache", "actions/upload-artifact"} <= set(uses)
    runs = " ".join(step.get("run", "") for step in steps)
    assert "pip install -e" not in runs  # installed as a dependency, as downstream projects do


def test_the_example_mtepp_commands_parse():
    parser = build_parser()
    commands = [
        step["run"].replace('"$GITHUB_STEP_SUMMARY"', "step_summary.md")
        for step in _workflow()["jobs"]["montecarlo"]["steps"]
        if step.get("run", "").startswith("mtepp ")
    ]
    assert len(commands) == 2
    for command in commands:
        words = shlex.split(command)
        parser.parse_args(words[1:])  # SystemExit (a test failure) if an option is unknown
