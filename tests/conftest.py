"""Tests run from the repository root, so relative paths like ``models/...`` resolve.

Tests that need the world (the harness, MuJoCo, FCL, MCAP) are marked ``world`` here, from what
they use: names bound to the world's modules, imports and command lines naming them, and the
fixtures they request (followed through the fixtures' own code). ``pytest -m "not world"``
runs the learner's tests alone.
"""

import re
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WORLD = ("harness", "mujoco", "fcl", "mcap", "bench")
WORLD_TEXT = re.compile(r"\b(harness|mujoco|fcl|mcap|bench)\b|models/|docs/|\.xml\b|\.mcap\b")
WORLD_FIXTURES = {"mtepp_suite", "diverging_scenario"}


def _from_world(value: object) -> bool:
    if isinstance(value, types.ModuleType):
        name = value.__name__
    else:
        name = getattr(value, "__module__", None) or ""
    return name.split(".")[0] in WORLD


def _code_uses_world(code: types.CodeType, module_globals: dict, module: str, seen: set) -> bool:
    if code in seen:
        return False
    seen.add(code)
    names = set(code.co_names)
    strings = [c for c in code.co_consts if isinstance(c, str)]
    if any(n.split(".")[0] in WORLD for n in names):  # an import inside the function
        return True
    if any(WORLD_TEXT.search(s) for s in strings):
        return True
    for nested in (c for c in code.co_consts if isinstance(c, types.CodeType)):
        if _code_uses_world(nested, module_globals, module, seen):
            return True
    for name in names:
        value = module_globals.get(name)
        if value is None:
            continue
        if _from_world(value):
            return True
        helper = getattr(getattr(value, "__wrapped__", value), "__code__", None)
        if helper is not None and getattr(value, "__module__", None) == module:
            if _code_uses_world(helper, module_globals, module, seen):  # a helper of the module
                return True
    return False


def _function_uses_world(function, seen: set) -> bool:
    inner = getattr(getattr(function, "hypothesis", None), "inner_test", None)  # @given tests
    function = getattr(inner or function, "__wrapped__", inner or function)
    code = getattr(function, "__code__", None)
    if code is None:
        return False
    return _code_uses_world(code, function.__globals__, function.__module__, seen)


def _needs_world(item: pytest.Item) -> bool:
    if WORLD_FIXTURES & set(item.fixturenames):
        return True
    seen: set = set()
    if _function_uses_world(item.function, seen):
        return True
    definitions = item.session._fixturemanager
    for name in item.fixturenames:
        for fixture in definitions.getfixturedefs(name, item) or ():
            if _function_uses_world(fixture.func, seen):
                return True
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if getattr(item, "function", None) is not None and _needs_world(item):
            item.add_marker(pytest.mark.world)


@pytest.fixture(autouse=True)
def _repository_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


DIVERGING_DECORATION = """  <body name="flag" pos="300 300 1">
      <joint name="flag_hinge" type="hinge" stiffness="1e9" springref="1"/>
      <geom group="2" type="capsule" fromto="0 0 0 0.5 0 0" size="0.05" mass="1e-6" contype="0"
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
