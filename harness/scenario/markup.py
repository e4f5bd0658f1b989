"""Scenario markup checks, before MuJoCo sees the file (:mod:`harness.scenario`).

Well-formed UTF-8 XML, a ``<mujoco>`` root, ``<include>`` files and ``<asset><model>`` files
inside the scenario's folder, a size MuJoCo parses quickly, and finite numbers: MuJoCo accepts
``nan`` and ``inf`` in any number silently, so the checker rejects them here. No public names:
:func:`~harness.scenario.check_scenario` runs these checks.

Every element is read once (a queue of files, each parsed once), so the time is linear in the
size of the scenario; MuJoCo's own parser is not (about 2 s for 20,000 geoms, 13 s for 40,000),
hence :data:`MAX_ELEMENTS`.
"""

from __future__ import annotations

import math
import xml.parsers.expat
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from harness.scenario.findings import Findings

__all__ = [
    "MAX_BYTES",
    "MAX_ELEMENTS",
    "check_finite",
    "read_markup",
]

MAX_ELEMENTS = 10_000
"""Most XML elements a scenario may have, over all its files (MuJoCo parses geoms in
quadratic time: 10,000 take about 0.4 s)."""
MAX_BYTES = 10_000_000
"""Most bytes a scenario may have, over all its files."""

_REPEATERS = frozenset({"replicate"})  # copies its children count times
_GENERATORS = frozenset({"composite", "flexcomp"})  # makes count[0] * count[1] * ... bodies
_UTF8 = frozenset({"utf-8", "utf8", "us-ascii", "ascii"})

# attributes that hold names or paths, never numbers (a joint may be called "inf")
_NAME_ATTRIBUTES = frozenset(
    {
        "name",
        "class",
        "childclass",
        "file",
        "model",
        "prefix",
        "joint",
        "joint1",
        "joint2",
        "site",
        "body",
        "body1",
        "body2",
        "geom",
        "geom1",
        "geom2",
        "tendon",
        "target",
        "mesh",
        "material",
        "texture",
        "hfield",
        "actuator",
        "objname",
        "refname",
        "content_type",
    }
)


@dataclass(frozen=True)
class _Element:
    file: str
    line: int
    tag: str
    attributes: dict[str, str]
    copies: int = 1  # how many elements MuJoCo makes of it (<replicate>, <flexcomp>, ...)

    def label(self) -> str:
        name = self.attributes.get("name")
        named = f' name="{name}"' if name is not None else ""
        return f"<{self.tag}{named}> ({self.file} line {self.line})"


@dataclass(frozen=True)
class _File:
    """One file of the scenario: where it is, how it is named in findings, and the folder its
    ``<include>`` and ``<model>`` paths are resolved from (MuJoCo's rule).
    """

    path: Path
    label: str
    base: Path


def _parse_elements(source: _File, found: Findings) -> list[_Element] | None:
    elements: list[_Element] = []
    declared: list[str] = []
    parser = xml.parsers.expat.ParserCreate()
    label = source.label

    repeats = [1]  # copies made of the current element's children

    def start(tag: str, attributes: dict[str, str]) -> None:
        outer = repeats[-1]
        copies = outer * (_count(attributes) if tag in _GENERATORS else 1)
        elements.append(_Element(label, parser.CurrentLineNumber, tag, attributes, copies))
        repeats.append(outer * (_count(attributes) if tag in _REPEATERS else 1))

    def end(tag: str) -> None:
        repeats.pop()

    def declaration(version: str, encoding: str | None, standalone: int) -> None:
        declared.append(encoding or "UTF-8")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.XmlDeclHandler = declaration
    try:
        raw = source.path.read_bytes()
    except OSError as exc:
        found.error("xml", f"cannot read {label}: {exc}")
        return None
    try:
        parser.Parse(raw, True)
    except xml.parsers.expat.ExpatError as exc:
        if not _readable_by_mujoco(raw, label, found):
            return None
        reason = xml.parsers.expat.ErrorString(exc.code)
        found.error(
            "xml",
            f"unparsable XML in {label} at line {exc.lineno}, column {exc.offset + 1}: {reason} "
            "(fix the markup there)",
        )
        return None
    if declared and declared[0].lower() not in _UTF8 and not raw.isascii():
        found.error(
            "xml",
            f'{label} declares encoding="{declared[0]}" and holds non-ASCII characters; MuJoCo '
            'reads every file as UTF-8 (save it as UTF-8 and write encoding="UTF-8")',
        )
        return None
    if not _readable_by_mujoco(raw, label, found):
        return None
    return elements


def _count(attributes: dict[str, str]) -> int:
    """The product of a ``count`` attribute's integers (1 if absent; MuJoCo reports junk)."""
    product = 1
    for token in attributes.get("count", "1").split():
        try:
            product *= max(int(token), 1)
        except ValueError:
            return 1
    return product


def _readable_by_mujoco(raw: bytes, label: str, found: Findings) -> bool:
    """MuJoCo reads bytes as UTF-8 whatever the file declares: anything else is refused."""
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        found.error(
            "xml",
            f"{label} is not UTF-8 (byte {raw[exc.start]:#04x} at line {line}); MuJoCo reads "
            'every file as UTF-8 (save it as UTF-8 and write encoding="UTF-8")',
        )
        return False
    return True


def read_markup(path: Path, found: Findings) -> list[_Element]:
    """Every element of the scenario and of the files it includes or attaches (recursively).

    MuJoCo resolves every ``<include>`` of the scenario, nested ones too, from the scenario's
    folder, and an ``<asset><model file>`` (and the includes inside that model) from the folder
    of the file that names it. Each file is parsed once; the size limits are checked as files
    are read, so an oversized scenario stops early.
    """
    folder = path.resolve().parent
    size = path.stat().st_size
    if size > MAX_BYTES:
        found.error("xml", _too_big(path.name, f"{size:,} bytes", f"{MAX_BYTES:,} bytes"))
        return []
    elements = _parse_elements(_File(path, path.name, folder), found)
    if elements is None:
        return []
    if not elements or elements[0].tag != "mujoco":
        tag = elements[0].tag if elements else "(none)"
        found.error("xml", f"the root element is <{tag}>, expected <mujoco> (an MJCF file)")
        return []
    everything: list[_Element] = list(elements)
    total = sum(e.copies for e in elements)
    if total > MAX_ELEMENTS:
        found.error("xml", _too_big(path.name, f"{total:,} elements", f"{MAX_ELEMENTS:,} elements"))
        return everything
    pending: deque[tuple[_Element, Path]] = deque((e, folder) for e in elements)
    seen = {path.resolve()}
    while pending:
        element, base = pending.popleft()
        if element.tag != "include" and not (
            element.tag == "model" and "file" in element.attributes  # MuJoCo reports the rest
        ):
            continue
        included = _follow(element, base, folder, seen, found)
        if included is None:
            continue
        size += included.path.stat().st_size
        if size > MAX_BYTES:
            found.error(
                "xml",
                _too_big("the scenario with its files", f"{size:,} bytes", f"{MAX_BYTES:,} bytes"),
            )
            return everything
        parsed = _parse_elements(included, found) or []
        everything += parsed
        total += sum(e.copies for e in parsed) * element.copies
        if total > MAX_ELEMENTS:
            found.error(
                "xml",
                _too_big(
                    "the scenario with its files",
                    f"{total:,} elements or more",
                    f"{MAX_ELEMENTS:,} elements",
                ),
            )
            return everything
        pending.extend((e, included.base) for e in parsed)
    return everything


def _too_big(what: str, size: str, limit: str) -> str:
    return (
        f"{what} has {size}, more than the {limit} the checker accepts (MuJoCo's parser slows "
        "down quadratically; merge decorations into meshes or height fields, or split the "
        "scenario)"
    )


def _follow(
    element: _Element, base: Path, folder: Path, seen: set[Path], found: Findings
) -> _File | None:
    """The file an ``<include>`` or ``<model>`` names, if it is one to read (else recorded)."""
    kind = element.tag
    target = element.attributes.get("file")
    if target is None:
        found.error(element.label(), '<include> without a file attribute (add file="...")')
        return None
    resolved = (base / target).resolve()
    where = f"{kind} '{target}' ({element.file} line {element.line})"
    if not resolved.is_relative_to(folder):
        files = "included" if kind == "include" else "model"
        found.error(
            where,
            f"leaves the scenario's folder {folder} (keep {files} files beside the scenario, or "
            "in a folder below it)",
        )
        return None
    if not resolved.is_file():
        found.error(where, f"no such file {resolved} (paths are relative to {base})")
        return None
    if resolved in seen:  # a repeated include is MuJoCo's to report
        return None
    seen.add(resolved)
    label = str(resolved.relative_to(folder))
    return _File(resolved, label, base if kind == "include" else resolved.parent)


def check_finite(elements: list[_Element], found: Findings) -> None:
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
