"""Scenario markup checks, before MuJoCo sees the file (:mod:`harness.scenario`).

Well-formed XML, a ``<mujoco>`` root, ``<include>`` files inside the scenario's folder, and
finite numbers: MuJoCo accepts ``nan`` and ``inf`` in any number silently, so the checker
rejects them here. No public names: :func:`~harness.scenario.check_scenario` runs these checks.
"""

from __future__ import annotations

import math
import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path

from harness.scenario_findings import _Findings

__all__: list[str] = []

# attributes that hold names or paths, never numbers (a joint may be called "inf")
_NAME_ATTRIBUTES = frozenset({
    "name", "class", "childclass", "file", "model", "prefix", "joint", "joint1", "joint2",
    "site", "body", "body1", "body2", "geom", "geom1", "geom2", "tendon", "target", "mesh",
    "material", "texture", "hfield", "actuator", "objname", "refname", "content_type",
})


@dataclass(frozen=True)
class _Element:
    file: str
    line: int
    tag: str
    attributes: dict[str, str]

    def label(self) -> str:
        name = self.attributes.get("name")
        named = f' name="{name}"' if name is not None else ""
        return f"<{self.tag}{named}> ({self.file} line {self.line})"


def _parse_elements(path: Path, label: str, found: _Findings) -> list[_Element] | None:
    elements: list[_Element] = []
    parser = xml.parsers.expat.ParserCreate()

    def start(tag: str, attributes: dict[str, str]) -> None:
        elements.append(_Element(label, parser.CurrentLineNumber, tag, attributes))

    parser.StartElementHandler = start
    try:
        parser.Parse(path.read_bytes(), True)
    except xml.parsers.expat.ExpatError as exc:
        reason = xml.parsers.expat.ErrorString(exc.code)
        found.error(
            "xml",
            f"unparsable XML in {label} at line {exc.lineno}, column {exc.offset + 1}: {reason} "
            "(fix the markup there)",
        )
        return None
    except OSError as exc:
        found.error("xml", f"cannot read {label}: {exc}")
        return None
    return elements


def _read_markup(path: Path, found: _Findings) -> list[_Element]:
    """Every element of the scenario and of the files it includes (recursively)."""
    elements = _parse_elements(path, path.name, found)
    if elements is None:
        return []
    if not elements or elements[0].tag != "mujoco":
        tag = elements[0].tag if elements else "(none)"
        found.error("xml", f"the root element is <{tag}>, expected <mujoco> (an MJCF file)")
        return []
    folder = path.resolve().parent
    everything, pending, seen = list(elements), list(elements), {path.resolve()}
    while pending:
        element = pending.pop(0)
        if element.tag != "include":
            continue
        target = element.attributes.get("file")
        if target is None:
            found.error(element.label(), '<include> without a file attribute (add file="...")')
            continue
        resolved = (folder / target).resolve()  # MuJoCo resolves every include from this folder
        where = f"include '{target}' ({element.file} line {element.line})"
        if not resolved.is_relative_to(folder):
            found.error(
                where,
                f"leaves the scenario's folder {folder} (keep included files beside the "
                "scenario, or in a folder below it)",
            )
        elif not resolved.is_file():
            found.error(where, f"no such file {resolved} (paths are relative to {folder})")
        elif resolved not in seen:  # a repeated include is MuJoCo's to report
            seen.add(resolved)
            included = _parse_elements(resolved, str(resolved.relative_to(folder)), found)
            everything += included or []
            pending += included or []
    return everything


def _check_finite(elements: list[_Element], found: _Findings) -> None:
    """MuJoCo reads ``nan``, ``inf`` and ``infinity`` without an error: reject them here."""
    for element in elements:
        if element.tag == "text":
            continue
        for attribute, value in element.attributes.items():
            if attribute in _NAME_ATTRIBUTES:
                continue
            for token in value.split():
                try:
                    number = float(token)
                except ValueError:
                    continue
                if not math.isfinite(number):
                    found.error(
                        element.label(),
                        f'{attribute}="{value}" holds the non-finite number {token!r}; MuJoCo '
                        "would accept it silently and the simulation would be meaningless "
                        "(write a finite number)",
                    )
                    break
