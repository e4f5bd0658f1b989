"""Progress lines on stderr for long simulations and renders (``mtepp run``)."""

from __future__ import annotations

import time as wallclock
from collections.abc import Callable
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from harness.runner import PeriodSample

__all__ = ["LONG_SIMULATION_S", "SimulationProgress", "render_progress"]

LONG_SIMULATION_S = 5.0
"""Wall-clock seconds after which a running simulation starts reporting progress on stderr."""


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


class SimulationProgress:
    """An observer of :func:`harness.runner.run_episode` that reports a long run on stderr.

    Silent for runs shorter than ``after`` wall-clock seconds; then one line at about every
    tenth of the simulated duration, and :meth:`finish` says how long it took.

    Parameters
    ----------
    label : str
        What runs (``"paper_three_robots.xml with irl"``).
    duration : float
        Simulated seconds of the run.
    stream : text file
    clock : callable
        Wall-clock seconds (``time.monotonic``; tests pass a fake).
    after : float
        Wall-clock seconds before the first line.
    """

    def __init__(
        self,
        label: str,
        duration: float,
        *,
        stream: TextIO,
        clock: Callable[[], float] = wallclock.monotonic,
        after: float = LONG_SIMULATION_S,
    ) -> None:
        self.label = label
        self.duration = float(duration)
        self.stream = stream
        self.clock = clock
        self.after = after
        self.started = clock()
        self.reported = False
        self._next_time = 0.0

    def say(self, text: str) -> None:
        """Print one progress line on the stream."""
        print(f"mtepp: {text}", file=self.stream, flush=True)

    def __call__(self, sample: PeriodSample) -> None:
        """Observe one control period's sample; print a line when one is due."""
        elapsed = self.clock() - self.started
        if elapsed < self.after or sample.time < self._next_time:
            return
        self.reported = True
        share = sample.time / self.duration if self.duration else 1.0
        left = elapsed * (1 - share) / share if share > 0 else None
        estimate = f", about {_minutes(left)} left" if left is not None else ""
        self.say(
            f"simulating {self.label}: {sample.time:.0f} of {self.duration:g} s "
            f"({share:.0%}) after {_minutes(elapsed)}{estimate}"
        )
        self._next_time = sample.time + self.duration / 10

    def finish(self) -> None:
        """The closing line, if the run was long enough to report."""
        if self.reported:
            elapsed = self.clock() - self.started
            self.say(f"simulated {self.duration:g} s in {_minutes(elapsed)}")


def render_progress(
    target: str, *, stream: TextIO, clock: Callable[[], float] = wallclock.monotonic
) -> Callable[[int, int], None]:
    """A ``progress`` callback for :func:`harness.view.render.render_run` printing on ``stream``."""
    started = clock()

    def report(done: int, total: int) -> None:
        if done == 0:
            print(f"mtepp: rendering {total} frames to {target}", file=stream, flush=True)
            return
        elapsed = clock() - started
        left = elapsed * (total - done) / done
        tail = f", about {_minutes(left)} left" if done < total else ""
        print(
            f"mtepp: rendered {done}/{total} frames ({done / total:.0%}) in "
            f"{_minutes(elapsed)}{tail}",
            file=stream,
            flush=True,
        )

    return report
