"""A suite's report, for a person: ``DIR/report.md`` and a self-contained ``DIR/report.html``.

Both hold the same content: the gates and their verdicts (when ``mtepp check --report`` wrote
it), the summary, the suite plots (``DIR/plots/suite_*.png``, when made), and each rendered run
(``DIR/runs/run-<k>/``) with its still at the closest approach, why it was chosen, its margin
and cost, links to its video, MCAP log and plots, and the command that reproduces it. The HTML
embeds its pictures, so the one file can be passed around or uploaded as a CI artifact; the
video and log links are relative to ``DIR``.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from harness.suite.gates import Gate
from harness.suite.statistics import format_summary

__all__ = ["write_report"]


def _rendered(out: Path) -> list[dict]:
    runs = []
    for path in sorted((out / "runs").glob("run-*/run.json"), key=lambda p: int(p.parent.name[4:])):
        try:
            runs.append({**json.loads(path.read_text()), "_folder": path.parent})
        except (OSError, ValueError):
            continue  # a folder being written: its run.json comes last
    return runs


def _title(summary: Mapping[str, object]) -> str:
    suite = summary.get("suite") if isinstance(summary.get("suite"), Mapping) else {}
    parts = [str(suite.get(k)) for k in ("scenario", "controller", "disturbance") if suite.get(k)]
    if suite.get("scenario"):
        parts[0] = Path(str(suite["scenario"])).stem
    return " / ".join(parts) or "suite"


def _number(value: object, fmt: str) -> str:
    return "-" if value is None else format(float(value), fmt)


def _run_facts(run: Mapping[str, object]) -> list[str]:
    if run.get("status") != "ok":
        return [f"error: {run.get('error')}"]
    arrived = run.get("arrived") or []
    return [
        f"worst margin {_number(run.get('worst_margin'), '.2f')} m "
        f"(min separation {_number(run.get('min_separation'), '.2f')} m at "
        f"t = {_number(run.get('worst_time'), '.1f')} s, pair {run.get('worst_pair')})",
        f"violations {run.get('violations')}, robots home {sum(map(bool, arrived))}/{len(arrived)}",
        f"J_per_robot {_number(run.get('J_per_robot'), '.2f')}, "
        f"J_team {_number(run.get('J_team'), '.2f')}",
    ]


def _markdown(out: Path, summary, gates, plots, runs) -> str:
    lines = [f"# Suite report: {_title(summary)}", ""]
    if gates is not None:
        failed = [g for g in gates if not g.passed]
        verdict = "all gates hold" if not failed else f"{len(failed)} gate(s) failed"
        lines += [
            f"## Gates: {verdict}",
            "",
            "| gate | threshold | measured | verdict |",
            "|---|---|---|---|",
        ]
        lines += [
            f"| {g.name} | {g.threshold} | {g.measured} | {'pass' if g.passed else '**FAIL**'} |"
            for g in gates
        ]
        lines.append("")
    lines += ["## Summary", "", "```", format_summary(summary), "```", ""]
    if plots:
        lines += ["## Suite plots", ""]
        lines += [f"![{p.stem}]({p.relative_to(out).as_posix()})" for p in plots]
        lines.append("")
    if runs:
        lines += ["## Runs to look at", ""]
    for run in runs:
        folder = run["_folder"].relative_to(out).as_posix()
        reasons = ", ".join(run.get("render_reasons") or [])
        lines += [f"### Run {run['run']}: {reasons}", ""]
        if (run["_folder"] / "still.png").is_file():
            lines += [f"![run {run['run']} at its closest approach]({folder}/still.png)", ""]
        lines += [f"- {fact}" for fact in _run_facts(run)]
        links = [
            f"[{label}]({folder}/{name})"
            for label, name in (
                ("video", "video.mp4"),
                ("MCAP log", "run.mcap"),
                ("plots", "plots/"),
            )
            if (run["_folder"] / name).exists()
        ]
        if links:
            lines.append("- " + " · ".join(links))
        lines += ["- reproduce:", "", "  ```", f"  {run.get('reproduce')}", "  ```", ""]
    return "\n".join(lines).rstrip() + "\n"


def _image(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _html(out: Path, summary, gates, plots, runs) -> str:
    e = html.escape
    body = [f"<h1>Suite report: {e(_title(summary))}</h1>"]
    if gates is not None:
        failed = [g for g in gates if not g.passed]
        verdict = "all gates hold" if not failed else f"{len(failed)} gate(s) failed"
        rows = "".join(
            f"<tr class='{'pass' if g.passed else 'fail'}'><td>{e(g.name)}</td>"
            f"<td>{e(g.threshold)}</td><td>{e(g.measured)}</td>"
            f"<td>{'pass' if g.passed else 'FAIL'}</td></tr>"
            for g in gates
        )
        body += [
            f"<h2>Gates: {e(verdict)}</h2>",
            "<table><tr><th>gate</th><th>threshold</th><th>measured</th><th>verdict</th></tr>"
            f"{rows}</table>",
        ]
    body += ["<h2>Summary</h2>", f"<pre>{e(format_summary(summary))}</pre>"]
    if plots:
        body += ["<h2>Suite plots</h2>"] + [_image(p, p.stem) for p in plots]
    if runs:
        body.append("<h2>Runs to look at</h2>")
    for run in runs:
        folder = run["_folder"].relative_to(out).as_posix()
        reasons = ", ".join(run.get("render_reasons") or [])
        body.append(f"<h3>Run {run['run']}: {e(reasons)}</h3>")
        still = run["_folder"] / "still.png"
        if still.is_file():
            body.append(_image(still, f"run {run['run']} at its closest approach"))
        facts = "".join(f"<li>{e(fact)}</li>" for fact in _run_facts(run))
        links = " · ".join(
            f'<a href="{e(folder)}/{name}">{label}</a>'
            for label, name in (
                ("video", "video.mp4"),
                ("MCAP log", "run.mcap"),
                ("plots", "plots/"),
            )
            if (run["_folder"] / name).exists()
        )
        body.append(f"<ul>{facts}{f'<li>{links}</li>' if links else ''}</ul>")
        body.append(f"<pre>{e(str(run.get('reproduce')))}</pre>")
    style = (
        "body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em}"
        "img{max-width:100%}pre{background:#f4f4f4;padding:.5em;overflow-x:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.2em .6em}"
        "tr.fail td{background:#fdd}"
    )
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        f"<title>Suite report: {e(_title(summary))}</title><style>{style}</style></head>"
        f"<body>{''.join(body)}</body></html>\n"
    )


def write_report(
    out: str | Path, summary: Mapping[str, object], *, gates: Sequence[Gate] | None = None
) -> tuple[Path, Path]:
    """Write ``DIR/report.md`` and ``DIR/report.html`` (module docstring); return their paths.

    Parameters
    ----------
    out : path
        The suite's folder.
    summary : mapping
        Its ``summary.json``.
    gates : sequence of Gate or None
        The verdicts of ``mtepp check``, when it writes the report.
    """
    out = Path(out)
    plots = sorted((out / "plots").glob("suite_*.png"))
    runs = _rendered(out)
    markdown, page = out / "report.md", out / "report.html"
    markdown.write_text(_markdown(out, summary, gates, plots, runs))
    page.write_text(_html(out, summary, gates, plots, runs))
    return markdown, page
