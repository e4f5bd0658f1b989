"""docs/learner.md's settings tables list every field of the learner's dataclasses with the
code's default, and nothing else."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from mtepp.irl.config import IRLConfig, TeamConfig
from mtepp.irl.pair_term import PairTerm
from mtepp.irl.stop_barrier import StopBarrier

DOC = Path(__file__).resolve().parents[1] / "docs" / "learner.md"


def _table(heading: str) -> dict[str, str]:
    """``field -> default`` (as written, without backticks) of the table under ``heading``."""
    text = DOC.read_text()
    start = text.index(heading)
    rows = {}
    for line in text[start:].splitlines()[1:]:
        if line.startswith("#"):
            break
        match = re.match(r"\| `(\w+)` \| `([^`]*)` \|", line)
        if match:
            rows[match.group(1)] = match.group(2)
    return rows


def _default(cls: type, name: str) -> object:
    field = cls.__dataclass_fields__[name]
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return field.default


def _written(value: object) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, PairTerm):
        return "PairTerm()"
    return repr(value)


@pytest.mark.parametrize(
    ("heading", "cls"),
    [
        ("### `IRLConfig`", IRLConfig),
        ("### `TeamConfig`", TeamConfig),
        ("### `PairTerm`", PairTerm),
        ("### `StopBarrier`", StopBarrier),
    ],
)
def test_the_settings_tables_match_the_code(heading: str, cls: type) -> None:
    rows = _table(heading)
    fields = [f.name for f in dataclasses.fields(cls) if f.init]
    assert sorted(rows) == sorted(fields), f"{heading}: the table and the dataclass differ"
    wrong = {
        name: (rows[name], _written(_default(cls, name)))
        for name in fields
        if rows[name] != _written(_default(cls, name))
    }
    assert not wrong, f"{heading}: documented vs code defaults {wrong}"


def test_the_table_reader_sees_a_wrong_default() -> None:
    assert _written(1e-06) == "1e-06" and _written("online") == '"online"'
    assert _table("### `IRLConfig`")["mode"] == '"online"'
    assert _written((1.0, 0.5, 0.25)) != "(1.0, 0.5)"
