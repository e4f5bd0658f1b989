"""Progress of a Monte Carlo suite on stderr: a tqdm bar on a terminal, lines in a CI log.

``make_progress`` picks one. On a terminal it is a tqdm bar with the failures so far. When stderr
is not a terminal (a CI log, a file), a bar would be a wall of carriage returns, so a line is
printed instead every :data:`LINE_FRACTION` of the suite or every :data:`LINE_INTERVAL`
seconds, whichever comes first, and when the suite ends::

    montecarlo: 45/100 runs (45%), 2 failed, 0 errors, 0 collisions: rate below 6.4% (95%)
"""

from __future__ import annotations

import sys
import time as wallclock
from collections.abc import Mapping, Sequence
from typing import TextIO

from harness.suite.statistics import collision_upper_bound

__all__ = [
    "LINE_FRACTION",
    "LINE_INTERVAL",
    "make_progress",
]

LINE_FRACTION = 0.05
"""A progress line at least every 5 % of the runs (when stderr is not a terminal)."""

LINE_INTERVAL = 30.0
"""... and at least every 30 s of wall time."""


class _Counts:
    """Runs done, failures, errors and collisions so far."""

    def __init__(self, records: Sequence[Mapping[str, object]], total: int) -> None:
        self.total = total
        self.done = self.failures = self.errors = self.completed = self.collisions = 0
        for record in records:
            if 0 <= int(record["run"]) < total:
                self.add(record)

    def add(self, record: Mapping[str, object]) -> None:
        self.done += 1
        self.failures += not record.get("success")
        if record.get("status") != "ok":
            self.errors += 1
            return
        self.completed += 1
        self.collisions += int(record.get("violations") or 0) > 0

    def line(self) -> str:
        percent = self.done / self.total if self.total else 1.0
        noun = "collision" if self.collisions == 1 else "collisions"
        bound = (
            f"rate below {collision_upper_bound(self.collisions, self.completed):.1%} (95%)"
            if self.completed
            else "no completed run yet"
        )
        return (
            f"montecarlo: {self.done}/{self.total} runs ({percent:.0%}), {self.failures} failed, "
            f"{self.errors} errors, {self.collisions} {noun}: {bound}"
        )


class _Lines:
    """Progress lines for a log (stderr is not a terminal)."""

    def __init__(self, counts: _Counts, stream: TextIO) -> None:
        self.counts, self.stream = counts, stream
        self.step = max(1, round(LINE_FRACTION * counts.total))
        self.last_done, self.last_time = counts.done, 0.0
        self._print()

    def _print(self) -> None:
        print(self.counts.line(), file=self.stream, flush=True)
        self.last_done, self.last_time = self.counts.done, wallclock.monotonic()

    def update(self, record: Mapping[str, object]) -> None:
        self.counts.add(record)
        if (
            self.counts.done - self.last_done >= self.step
            or wallclock.monotonic() - self.last_time >= LINE_INTERVAL
        ):
            self._print()

    def close(self) -> None:
        if self.counts.done != self.last_done:
            self._print()


class _Bar:
    """A tqdm bar (stderr is a terminal)."""

    def __init__(self, counts: _Counts, stream: TextIO) -> None:
        from tqdm import tqdm

        self.counts = counts
        self.bar = tqdm(
            total=counts.total,
            initial=counts.done,
            unit="run",
            desc="montecarlo",
            file=stream,
            dynamic_ncols=True,
        )
        self.bar.set_postfix_str(f"failed {counts.failures}")

    def update(self, record: Mapping[str, object]) -> None:
        self.counts.add(record)
        self.bar.set_postfix_str(f"failed {self.counts.failures}", refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def make_progress(
    records: Sequence[Mapping[str, object]], total: int, enabled: bool
) -> _Bar | _Lines | None:
    """The suite's progress display on stderr, or ``None`` when disabled."""
    if not enabled:
        return None
    counts = _Counts(records, total)
    stream = sys.stderr
    return _Bar(counts, stream) if stream.isatty() else _Lines(counts, stream)
