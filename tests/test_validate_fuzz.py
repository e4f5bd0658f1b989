"""``mtepp validate`` on mutated scenario files: exit 0 or 2, never a traceback, never a hang.

The mutations start from the shipped scenarios in ``models/`` and delete elements and attributes,
swap and perturb numbers (nan, inf, negative, huge, junk), add junk attributes and elements
(MuJoCo's own physics among them: equalities, tendons, contact pairs, flags, a medium), duplicate
names, add includes and model files that leave the folder, and truncate the text anywhere.
"""

from __future__ import annotations

import contextlib
import copy
import io
import signal
import xml.etree.ElementTree as ET
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness.cli import main

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [path.read_text() for path in sorted((ROOT / "models").glob("*.xml"))]
SECONDS_PER_EXAMPLE = 10  # a hard stop; the deadline below is the real bound

NUMBERS = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "Infinity",
    "1e999",
    "-1e999",
    "1e300",
    "-1e300",
    "1e-300",
    "0",
    "-0",
    "-1",
    "-30",
    "1e6",
    "0.5",
    "2",
    "3",
    "abc",
    "",
    "1 2 3 4 5 6 7",
    "0x10",
    "1,2",
]
TAGS = [
    "body",
    "geom",
    "joint",
    "site",
    "motor",
    "position",
    "general",
    "numeric",
    "text",
    "include",
    "option",
    "default",
    "custom",
    "worldbody",
    "actuator",
    "freejoint",
    "frame",
    "inertial",
    "junk",
    "mujoco",
    "equality",
    "weld",
    "connect",
    "tendon",
    "fixed",
    "spatial",
    "contact",
    "pair",
    "flag",
    "asset",
    "model",
    "attach",
    "replicate",
    "cylinder",
]
ATTRIBUTES = [
    "name",
    "pos",
    "size",
    "mass",
    "axis",
    "type",
    "joint",
    "ctrlrange",
    "gear",
    "data",
    "class",
    "file",
    "integrator",
    "timestep",
    "damping",
    "contype",
    "ref",
    "euler",
    "quat",
    "forcerange",
    "armature",
    "junk",
    "ctrllimited",
    "limited",
    "range",
    "childclass",
    "wind",
    "density",
    "viscosity",
    "actuation",
    "clampctrl",
    "sleep",
    "stiffness",
    "body1",
    "geom1",
    "tendon",
    "site",
    "delay",
    "nsample",
    "count",
    "actuatorgroupdisable",
    "group",
]
NAMES = [
    "robot_1",
    "robot_2",
    "robot_3",
    "robot_9",
    "robot_",
    "goal_1",
    "goal_2",
    "goal_3",
    "robt_1",
    "Robot_2",
    "disable",
    "enable",
    "robot_1_x",
    "robot_1_y",
    "robot_1_ux",
    "robot_1_uy",
    "mtepp_rho",
    "mtepp_rh0",
    "mtepp_wind",
    "mtepp_robot_radius",
    "mtepp_energy_weight",
    "mtepp_repulsor_kappa",
    "ground",
    "inf",
    "",
]
TEXTS = ["constant:2,2", "constant:nan,1", "breeze", "gust:sigma=-1,tau=0", "none", "", ":::"]
INCLUDES = ["../outside.xml", "/etc/hostname", "missing.xml", "self.xml", ".", "sub/../x.xml"]


def _elements(root: ET.Element) -> list[tuple[ET.Element, ET.Element]]:
    """``(parent, child)`` for every element below the root."""
    return [(parent, child) for parent in root.iter() for child in parent]


@st.composite
def _mutation(draw: st.DrawFn, root: ET.Element) -> None:
    """Apply one random mutation to ``root`` in place."""
    pairs = _elements(root)
    everything = list(root.iter())
    kind = draw(
        st.sampled_from(
            [
                "delete_element",
                "delete_attribute",
                "perturb_number",
                "swap_values",
                "junk_attribute",
                "junk_element",
                "duplicate_element",
                "duplicate_name",
                "rename",
                "include",
                "text_data",
            ]
        )
    )
    if kind == "delete_element" and pairs:
        parent, child = draw(st.sampled_from(pairs))
        parent.remove(child)
    elif kind == "delete_attribute":
        candidates = [(e, a) for e in everything for a in e.attrib]
        if candidates:
            element, attribute = draw(st.sampled_from(candidates))
            del element.attrib[attribute]
    elif kind == "perturb_number":
        candidates = [(e, a) for e in everything for a, v in e.attrib.items() if _numeric(v)]
        if candidates:
            element, attribute = draw(st.sampled_from(candidates))
            tokens = element.attrib[attribute].split()
            index = draw(st.integers(0, len(tokens) - 1))
            tokens[index] = draw(
                st.one_of(
                    st.sampled_from(NUMBERS),
                    st.floats(allow_nan=True, allow_infinity=True).map(repr),
                    st.integers(-(10**6), 10**6).map(str),
                )
            )
            element.attrib[attribute] = " ".join(tokens)
    elif kind == "swap_values":
        candidates = [(e, a) for e in everything for a in e.attrib]
        if len(candidates) >= 2:
            (e1, a1), (e2, a2) = draw(st.lists(st.sampled_from(candidates), min_size=2, max_size=2))
            e1.attrib[a1], e2.attrib[a2] = e2.attrib[a2], e1.attrib[a1]
    elif kind == "junk_attribute":
        element = draw(st.sampled_from(everything))
        element.set(
            draw(st.sampled_from(ATTRIBUTES)),
            draw(st.one_of(st.sampled_from(NUMBERS + NAMES), st.text(max_size=8))),
        )
    elif kind == "junk_element":
        parent = draw(st.sampled_from(everything))
        child = ET.SubElement(parent, draw(st.sampled_from(TAGS)))
        for _ in range(draw(st.integers(0, 3))):
            child.set(
                draw(st.sampled_from(ATTRIBUTES)), draw(st.sampled_from(NUMBERS + NAMES + TEXTS))
            )
    elif kind == "duplicate_element" and pairs:
        parent, child = draw(st.sampled_from(pairs))
        parent.append(copy.deepcopy(child))
    elif kind == "duplicate_name":
        named = [e for e in everything if "name" in e.attrib]
        if len(named) >= 2:
            first, second = draw(st.lists(st.sampled_from(named), min_size=2, max_size=2))
            second.set("name", first.get("name"))
    elif kind == "rename":
        named = [e for e in everything if "name" in e.attrib]
        if named:
            draw(st.sampled_from(named)).set("name", draw(st.sampled_from(NAMES)))
    elif kind == "include":
        parent = draw(st.sampled_from(everything))
        ET.SubElement(parent, "include", file=draw(st.sampled_from(INCLUDES)))
    elif kind == "text_data":
        texts = [e for e in everything if e.tag == "text"]
        if texts:
            draw(st.sampled_from(texts)).set("data", draw(st.sampled_from(TEXTS)))


def _numeric(value: str) -> bool:
    try:
        [float(token) for token in value.split()]
    except ValueError:
        return False
    return bool(value.split())


@st.composite
def mutated_scenarios(draw: st.DrawFn) -> str:
    """A shipped scenario after 1-4 mutations, sometimes truncated."""
    root = ET.fromstring(draw(st.sampled_from(SOURCES)))
    for _ in range(draw(st.integers(1, 4))):
        draw(_mutation(root))
    text = ET.tostring(root, encoding="unicode")
    if draw(st.integers(0, 5)) == 0:
        text = text[: draw(st.integers(0, len(text)))]
    return text


class _Hang(Exception):
    pass


@contextlib.contextmanager
def _time_limit(seconds: int):
    def stop(signum, frame):
        raise _Hang(f"mtepp validate ran longer than {seconds} s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fuzz") / "scenarios"
    path.mkdir()
    (path / "sub").mkdir()
    return path


def _validate(path: Path) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with (
        _time_limit(SECONDS_PER_EXAMPLE),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        status = main(["validate", str(path)])
    return status, out.getvalue(), err.getvalue()


@settings(
    max_examples=150,
    deadline=timedelta(seconds=3),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(text=mutated_scenarios())
def test_validate_survives_mutated_scenarios(folder, text):
    path = folder / "self.xml"  # so that <include file="self.xml"/> includes itself
    path.write_text(text)
    status, out, err = _validate(path)
    assert status in (0, 2)
    assert "Traceback" not in out + err
    if status == 0:
        assert err == ""
        assert out.rstrip().endswith(("ok", "warning(s))")), out
    else:
        assert err and all(": error: " in line for line in err.splitlines()), err


@pytest.mark.parametrize("index", range(len(SOURCES)))
def test_unmutated_sources_pass(folder, index):
    path = folder / "self.xml"
    path.write_text(SOURCES[index])
    assert _validate(path)[0] == 0
