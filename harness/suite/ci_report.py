"""Gate verdicts in the forms CI systems display: JUnit XML and a Markdown summary.

``mtepp check --junit FILE`` writes one JUnit test case per gate (a failed gate is a
``<failure>`` with the measured value, the threshold and the worst run's reproducing command);
CI systems (GitHub Actions' test reporters, GitLab, Jenkins) show them as tests.
``--summary-markdown FILE`` writes a short Markdown page (the verdicts, the suite's key numbers,
the worst run's command), ready for ``$GITHUB_STEP_SUMMARY``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping, Sequence
from typing import Protocol

__all__ = ["GateVerdict", "junit_xml", "summary_markdown"]

SUITE_NAME = "mtepp check"


class GateVerdict(Protocol):
    """What a gate's verdict carries (:class:`harness.suite.gates.Gate`)."""

    name: str
    threshold: str
    measured: str
    passed: bool


def _suite_label(summary: Mapping[str, object]) -> str:
    suite = summary.get("suite")
    if not isinstance(suite, Mapping):
        return "suite"
    parts = [str(suite[key]) for key in ("scenario", "controller", "disturbance") if suite.get(key)]
    return " / ".join(parts) if parts else "suite"


def _worst_command(summary: Mapping[str, object]) -> str | None:
    worst = summary.get("worst_run")
    if isinstance(worst, Mapping) and worst.get("reproduce"):
        return str(worst["reproduce"])
    return None


def junit_xml(gates: Sequence[GateVerdict], summary: Mapping[str, object]) -> str:
    """A JUnit XML document with one ``<testcase>`` per gate.

    Parameters
    ----------
    gates : sequence of Gate
        The verdicts, in the order ``mtepp check`` prints them.
    summary : mapping
        The suite's ``summary.json`` (for the suite's name and the worst run).

    Returns
    -------
    str
        ``<testsuites>`` with one ``<testsuite name="mtepp check">``; each failed gate has a
        ``<failure message="measured M, threshold T">`` whose text adds the worst run's command.
    """
    failed = [g for g in gates if not g.passed]
    root = ElementTree.Element(
        "testsuites", name=SUITE_NAME, tests=str(len(gates)), failures=str(len(failed))
    )
    suite = ElementTree.SubElement(
        root,
        "testsuite",
        name=SUITE_NAME,
        tests=str(len(gates)),
        failures=str(len(failed)),
        errors="0",
        skipped="0",
    )
    properties = ElementTree.SubElement(suite, "properties")
    for key in ("runs", "completed", "errors", "collisions", "worst_margin"):
        if key in summary:
            ElementTree.SubElement(properties, "property", name=key, value=str(summary[key]))
    label, command = _suite_label(summary), _worst_command(summary)
    for gate in gates:
        case = ElementTree.SubElement(suite, "testcase", name=gate.name, classname=label)
        if not gate.passed:
            failure = ElementTree.SubElement(
                case,
                "failure",
                message=f"measured {gate.measured}, threshold {gate.threshold}",
                type="GateFailed",
            )
            text = f"gate '{gate.name}': measured {gate.measured}, threshold {gate.threshold}"
            if command:
                text += f"\nworst run: {command}"
            failure.text = text
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def summary_markdown(gates: Sequence[GateVerdict], summary: Mapping[str, object]) -> str:
    """A Markdown page: the verdict, a table of gates, the key numbers, the worst run."""
    failed = [g for g in gates if not g.passed]
    verdict = "all gates hold" if not failed else f"{len(failed)} gate(s) failed"
    mark = "✅" if not failed else "❌"
    lines = [f"### {mark} mtepp check: {verdict}", "", f"Suite: {_cell(_suite_label(summary))}", ""]
    lines += ["| gate | threshold | measured | verdict |", "|---|---|---|---|"]
    for gate in gates:
        lines.append(
            f"| {_cell(gate.name)} | {_cell(gate.threshold)} | {_cell(gate.measured)} | "
            f"{'pass' if gate.passed else '**FAIL**'} |"
        )
    lines.append("")
    numbers = [
        ("runs finished", f"{summary.get('finished')} of {summary.get('runs')}"),
        ("errors", summary.get("errors")),
        ("collisions", summary.get("collisions")),
    ]
    bound = summary.get("collision_bound")
    if isinstance(bound, Mapping) and bound.get("statement"):
        numbers.append(("collision bound", bound["statement"]))
    if summary.get("worst_margin") is not None:
        numbers.append(("worst margin", f"{float(summary['worst_margin']):.3f} m"))
    lines += [f"- {name}: {_cell(value)}" for name, value in numbers]
    command = _worst_command(summary)
    if command:
        lines += ["", "Worst run (smallest margin), to reproduce:", "", "```", command, "```"]
    return "\n".join(lines) + "\n"
