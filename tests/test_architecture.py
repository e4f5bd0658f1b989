"""The layering contract: the learner (mtepp) never imports the world."""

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
    assert "1 kept, 0 broken" in result.stdout


def test_mtepp_imports_without_the_world():
    code = (
        "import sys, mtepp, mtepp.cost, mtepp.pd, mtepp.interface; "
        "bad = [m for m in ('mujoco', 'fcl', 'mcap', 'harness') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
