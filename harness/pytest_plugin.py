"""A pytest plugin: run a small Monte Carlo suite inside a test and assert on its statistics.

Enabled by the ``pytest11`` entry point ``mtepp`` (or ``pytest -p harness.pytest_plugin``)::

    def test_no_collisions(mtepp_suite):
        suite = mtepp_suite(
            "models/paper_three_robots.xml",
            runs=20,
            disturbance="random-constant:max_speed=2",
            controller="pd",
            seed=0,
            fault=["latency:2", "degrade:strength=0.7"],  # optional: harness.faults specs
        )
        assert suite.errors == 0
        assert suite.worst_margin > 0
        assert suite.collision_rate_upper95 < 0.2  # 0 collisions in 20 runs: below 13.9 %

Each call runs :func:`harness.suite.run_suite` into a fresh temporary folder (or ``out``);
keyword arguments are those of :class:`~harness.suite.SuiteConfig` plus ``workers``, with
``fault`` (one spec or a list, like ``mtepp montecarlo --fault``) for its ``faults``;
the controller defaults to ``mtepp montecarlo``'s (``irl``, the learning planner).
A collision-rate bound below ``P`` needs about ``3 / P`` collision-free runs
(:func:`harness.suite.gates.runs_needed`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from harness.suite import DEFAULT_CONTROLLER, SuiteConfig, read_results, run_suite

__all__ = ["SuiteOutcome", "mtepp_suite"]


@dataclass(frozen=True, eq=False)
class SuiteOutcome:
    """A finished suite: its ``summary`` (``summary.json``) and the folder it lives in.

    Attributes
    ----------
    summary : mapping
    out : Path
    """

    summary: Mapping[str, object] = field(repr=False)
    out: Path

    @property
    def collision_rate_upper95(self) -> float:
        """Exact one-sided Clopper-Pearson 95 % upper bound on the collision rate."""
        return float(self.summary["collision_rate_upper95"])

    @property
    def collision_rate(self) -> float | None:
        """Observed collision rate over completed runs (``None`` without one)."""
        return self.summary["collision_rate"]

    @property
    def success_rate(self) -> float | None:
        """Runs where every robot arrived and ``r_s`` was never crossed (errors fail)."""
        return self.summary["success_rate"]

    @property
    def success_rate_lower95(self) -> float:
        """Exact one-sided Clopper-Pearson 95 % lower bound on the success rate."""
        return float(self.summary["success_rate_lower95"])

    @property
    def worst_margin(self) -> float | None:
        """``min over runs of (min_separation - safety_distance)``, m."""
        return self.summary["worst_margin"]

    @property
    def errors(self) -> int:
        """Runs that raised."""
        return int(self.summary["errors"])

    @property
    def statement(self) -> str:
        """``"0 collisions in 20 runs: rate below 13.9% with 95% confidence"``."""
        return str(self.summary["collision_bound"]["statement"])

    @property
    def records(self) -> list[dict[str, object]]:
        """The lines of ``results.jsonl``."""
        return read_results(self.out / "results.jsonl")


@pytest.fixture
def mtepp_suite(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., SuiteOutcome]:
    """A factory ``mtepp_suite(scenario, *, runs, disturbance, controller="irl", seed=0,
    duration=80.0, coupling="current", episodes=None, fault=(), workers=None, out=None,
    render=None, render_limit=5)`` returning a :class:`SuiteOutcome`; the default controller is
    the CLI's, :data:`harness.suite.DEFAULT_CONTROLLER`. ``render="worst"|"failures"|"all"`` does as
    ``mtepp montecarlo --render`` (videos, plots and logs in ``out/runs/``, ``out/report.md``).
    """

    def run(
        scenario: str,
        *,
        runs: int,
        disturbance: str,
        controller: str = DEFAULT_CONTROLLER,
        seed: int = 0,
        duration: float = 80.0,
        coupling: str = "current",
        episodes: int | None = None,
        fault: str | Sequence[str] = (),
        workers: int | None = None,
        out: str | Path | None = None,
        render: str | None = None,
        render_limit: int = 5,
    ) -> SuiteOutcome:
        config = SuiteConfig(
            scenario=str(scenario),
            runs=runs,
            disturbance=disturbance,
            controller=controller,
            seed=seed,
            duration=duration,
            coupling=coupling,
            episodes=episodes,
            faults=(fault,) if isinstance(fault, str) else tuple(fault),
        )
        folder = Path(out) if out is not None else tmp_path_factory.mktemp("mtepp-suite")
        summary = run_suite(config, out=folder, workers=workers)
        if render is not None:
            from harness.report.pages import write_report
            from harness.report.rerun import choose_runs, render_runs

            chosen = choose_runs(read_results(folder / "results.jsonl"), render, limit=render_limit)
            render_runs(config, folder, chosen)
            write_report(folder, summary)
        return SuiteOutcome(summary=summary, out=folder)

    return run
