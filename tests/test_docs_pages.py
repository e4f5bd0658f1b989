"""The user docs carry no history: no machine paths, issue numbers, commit hashes or sessions
(those belong in commit messages)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md", ROOT / "models" / "README.md"]
HISTORY = re.compile(
    r"/work/|/tmp/|\b[Ii]ssue [0-9]+|\bcommit [0-9a-f]{7}|\b[Ss]ession [0-9]+|\bfirst session"
)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_a_page_has_no_history(page):
    hits = [
        f"{page.name}:{n}: {line.strip()}"
        for n, line in enumerate(page.read_text().splitlines(), start=1)
        if HISTORY.search(line)
    ]
    assert not hits, "\n".join(hits)


def test_the_pattern_finds_history():
    assert HISTORY.search("as issue 4 asked") and HISTORY.search("see commit 4538abd")
    assert not HISTORY.search("an issue of scale, commit to it")
