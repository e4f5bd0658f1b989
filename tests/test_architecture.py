"""The layering contracts: the learner (mtepp) never imports the world, and the harness's
sub-packages import only downwards (``pyproject.toml``, ``[tool.importlinter]``)."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_linter_contract_holds():
    command = shutil.which("lint-imports")
    assert command, "import-linter is missing: pip install '.[test]'"
    result = subprocess.run([command], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 kept, 0 broken" in result.stdout


def test_mtepp_imports_without_the_world():
    code = (
        "import sys, mtepp, mtepp.cost, mtepp.pd, mtepp.interface; "
        "bad = [m for m in ('mujoco', 'fcl', 'mcap', 'harness') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def _import_edges(package: str, units: dict[str, list[Path]]) -> dict[str, set[str]]:
    """Which unit imports which (``from package.unit`` anywhere in a unit's files, lazy
    imports inside functions included)."""
    import re

    pattern = re.compile(rf"^\s*(?:from|import) {package}\.(\w+)", re.M)
    edges: dict[str, set[str]] = {}
    for name, files in units.items():
        targets = {t for f in files for t in pattern.findall(f.read_text())}
        edges[name] = {t for t in targets if t != name and t in units}
    return edges


def _cycles(edges: dict[str, set[str]]) -> list[str]:
    def reaches(start: str, goal: str, seen: frozenset[str]) -> bool:
        return any(
            nxt == goal or (nxt not in seen and reaches(nxt, goal, seen | {nxt}))
            for nxt in edges[start]
        )

    return [name for name in edges if reaches(name, name, frozenset({name}))]


def test_no_import_cycle_between_the_harness_sub_packages():
    harness = ROOT / "harness"
    packages = [p for p in harness.iterdir() if (p / "__init__.py").is_file()]
    units = {p.name: list(p.rglob("*.py")) for p in packages}
    units |= {p.stem: [p] for p in harness.glob("*.py") if p.stem != "__init__"}
    edges = _import_edges("harness", units)
    assert edges["world"] and edges["cli"]  # the scan sees imports
    assert not _cycles(edges), edges


def test_no_import_cycle_between_the_learner_modules():
    units = {p.stem: [p] for p in (ROOT / "mtepp").glob("*.py") if p.stem != "__init__"}
    edges = _import_edges("mtepp", units)
    assert edges["cost"] and edges["problem"]
    assert not _cycles(edges), edges


def test_the_world_marker_separates_the_learner_s_tests():
    """``pytest -m "not world"`` keeps the learner's tests and drops the ones that need MuJoCo."""
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "--collect-only",
            "-q",
            "-m",
            "not world",
            "-p",
            "no:cacheprovider",
            "tests/test_cost.py",
            "tests/test_world.py",
            "tests/test_learner.py",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    kept = {line.split("::")[0] for line in result.stdout.splitlines() if "::" in line}
    assert "tests/test_cost.py" in kept and "tests/test_learner.py" in kept
    assert "tests/test_world.py" not in kept, result.stdout
    # a learner test that runs the harness's world is marked too
    assert "test_single_robot_arrives_in_the_mujoco_harness" not in result.stdout
