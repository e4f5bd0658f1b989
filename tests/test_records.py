"""The paper scenario gives the stored records, field by field: a refactor that changes a result
fails here. A deliberate change of behaviour regenerates them (the command is in the docstring of
``_run``) and says so in its commit."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from harness.cli import main

RECORDS = Path(__file__).resolve().parent / "data" / "records"
RELATIVE = 1e-7  # the same machine gives the same bits; other BLAS builds differ in the last digits


def _run(controller: str, out: Path) -> dict:
    """``mtepp run models/paper_three_robots.xml --controller C --seed 0 --json OUT``."""
    argv = ["run", "models/paper_three_robots.xml", "--controller", controller, "--seed", "0"]
    assert main([*argv, "--json", str(out)]) == 0
    return json.loads(out.read_text())


def _differences(stored: object, got: object, where: str = "") -> list[str]:
    if isinstance(stored, dict) and isinstance(got, dict):
        out = [f"{where}.{k}: missing" for k in stored if k not in got]
        new = [k for k in got if k not in stored and not k.endswith("wall_time_s")]
        out += [f"{where}.{k}: new" for k in new]
        for key in stored:
            if key in got and not key.endswith("wall_time_s"):
                out += _differences(stored[key], got[key], f"{where}.{key}")
        return out
    if isinstance(stored, list) and isinstance(got, list):
        if len(stored) != len(got):
            return [f"{where}: {len(got)} items, stored {len(stored)}"]
        pairs = enumerate(zip(stored, got))
        return [d for k, (a, b) in pairs for d in _differences(a, b, f"{where}[{k}]")]
    if isinstance(stored, float) and isinstance(got, (int, float)) and not isinstance(got, bool):
        same = math.isclose(stored, got, rel_tol=RELATIVE, abs_tol=1e-12)
        return [] if same else [f"{where}: {got!r}, stored {stored!r}"]
    return [] if stored == got else [f"{where}: {got!r}, stored {stored!r}"]


@pytest.mark.parametrize("controller", ["irl", "pd"])
def test_the_paper_scenario_gives_the_stored_record(controller, tmp_path):
    stored = json.loads((RECORDS / f"paper_three_robots_{controller}.json").read_text())
    got = _run(controller, tmp_path / "run.json")
    differences = _differences(stored, got)
    assert not differences, "\n".join(differences[:20])


def test_the_comparison_sees_a_changed_number():
    assert _differences({"J": 1.0, "a": [1, 2]}, {"J": 1.0 + 1e-6, "a": [1, 2]}) == [
        ".J: 1.000001, stored 1.0"
    ]
    assert _differences({"a": {"b": 2}}, {"a": {"b": 3}}) == [".a.b: 3, stored 2"]
