"""Findings: what the scenario checker reports (:mod:`harness.scenario`).

A :class:`Finding` is one problem of a scenario file, an error or a warning;
:class:`ScenarioError` is raised by :func:`~harness.scenario.load_scenario` with every error.
The checker's stages (:mod:`harness.scenario.markup`, :mod:`harness.scenario.parameters`,
:mod:`harness.scenario.robots`, :mod:`harness.scenario.physics`) record them in a ``Findings``
list.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "Finding",
    "Findings",
    "ScenarioError",
]


class ScenarioError(ValueError):
    """A scenario file has errors; ``findings`` lists them all."""

    def __init__(self, path: Path, findings: list[Finding]) -> None:
        self.path = path
        self.findings = findings
        errors = [f for f in findings if f.severity == "error"]
        lines = "\n".join(f"  {f}" for f in errors)
        super().__init__(f"scenario '{path}' has {len(errors)} error(s):\n{lines}")


@dataclass(frozen=True)
class Finding:
    """One problem of a scenario: ``severity`` is ``"error"`` or ``"warning"``."""

    severity: str
    element: str
    message: str

    def __str__(self) -> str:
        return f"{self.severity}: {self.element}: {self.message}"


class Findings(list):
    """The findings of one check so far (a list of :class:`Finding`), and how to add one."""

    def error(self, element: str, message: str) -> None:
        """Add an error about ``element``."""
        self.append(Finding("error", element, message))

    def warning(self, element: str, message: str) -> None:
        """Add a warning about ``element``."""
        self.append(Finding("warning", element, message))

    @property
    def has_errors(self) -> bool:
        """At least one finding is an error."""
        return any(f.severity == "error" for f in self)

    @property
    def n_errors(self) -> int:
        """The number of errors."""
        return sum(f.severity == "error" for f in self)
