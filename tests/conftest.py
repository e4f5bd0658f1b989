"""Tests run from the repository root, so relative paths like ``models/...`` resolve."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _repository_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


DIVERGING_DECORATION = """  <body name="flag" pos="300 300 1">
      <joint name="flag_hinge" type="hinge" stiffness="1e9" springref="1"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.05" mass="1e-6" contype="0"
            conaffinity="0"/>
    </body>
  """


@pytest.fixture
def diverging_scenario(tmp_path):
    """A scenario that validates but whose physics diverges at once: a decoration (allowed, it
    touches no robot) on a hinge far too stiff for its inertia and the timestep. MuJoCo resets
    the whole state when it diverges, the robots' too."""
    text = open("models/paper_three_robots.xml").read()
    end = text.index("</worldbody>")
    path = tmp_path / "blowup.xml"
    path.write_text(text[:end] + DIVERGING_DECORATION + text[end:])
    return path
