"""Suites that show what went wrong: the chosen runs done again with video, plots and a log, the
report, and the CI reports of their gates."""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ElementTree

import pytest

from harness.cli import main
from harness.report.rerun import choose_runs, same_record
from harness.suite import read_results
from harness.view.backend import RenderError, gl_backend

RECORDS = [
    {
        "run": 0,
        "status": "ok",
        "worst_margin": 5.0,
        "J_per_robot": 150.0,
        "violations": 0,
        "all_arrived": True,
    },
    {
        "run": 1,
        "status": "ok",
        "worst_margin": -2.0,
        "J_per_robot": 140.0,
        "violations": 1,
        "all_arrived": True,
    },
    {
        "run": 2,
        "status": "ok",
        "worst_margin": 9.0,
        "J_per_robot": 170.0,
        "violations": 0,
        "all_arrived": False,
    },
    {"run": 3, "status": "error", "error_type": "SimulationError"},
    {
        "run": 4,
        "status": "ok",
        "worst_margin": 3.0,
        "J_per_robot": 155.0,
        "violations": 0,
        "all_arrived": True,
    },
]


def test_worst_is_the_smallest_margin_and_the_highest_cost():
    chosen = choose_runs(RECORDS, "worst", limit=5)
    assert [(c.run, c.reasons) for c in chosen] == [
        (1, ("smallest margin",)),
        (2, ("highest J_per_robot",)),
    ]


def test_failures_are_every_failing_run_worst_margin_first_and_capped():
    chosen = choose_runs(RECORDS, "failures", limit=5)
    assert [c.run for c in chosen] == [3, 1, 2]  # the error has no margin: first
    assert chosen[1].reasons == ("crossed r_s",)
    assert chosen[2].reasons == ("not every robot home",)
    assert [c.run for c in choose_runs(RECORDS, "failures", limit=2)] == [3, 1]
    assert [c.run for c in choose_runs(RECORDS, "all", limit=3)] == [0, 1, 2]
    with pytest.raises(ValueError, match="--render must be one of worst, failures, all"):
        choose_runs(RECORDS, "best", limit=1)


@pytest.fixture(scope="module")
def rendered_suite(tmp_path_factory):
    try:
        gl_backend()
    except RenderError as exc:
        if os.environ.get("CI"):
            pytest.fail(f"CI must render offscreen: {exc}")
        pytest.skip(f"no headless OpenGL backend: {exc}")
    out = tmp_path_factory.mktemp("suite")
    argv = [
        "montecarlo",
        "models/paper_three_robots.xml",
        "--runs",
        "2",
        "--disturbance",
        "random-constant:max_speed=2",
        "--controller",
        "pd",
        "--duration",
        "6",
        "--out",
        str(out),
        "--render",
        "failures",
        "--render-limit",
        "1",
        "--quiet",
    ]
    assert main(argv) == 0
    return out, argv


@pytest.mark.slow
def test_a_failing_run_is_rendered_with_video_plots_and_log_and_the_same_record(rendered_suite):
    out, _ = rendered_suite
    records = read_results(out / "results.jsonl")
    assert all(not r["all_arrived"] for r in records)  # 6 s: nobody is home, every run fails
    folders = sorted((out / "runs").iterdir())
    assert [f.name for f in folders] == ["run-0"]  # capped at one, the worst first
    folder = folders[0]
    for name in ("video.mp4", "run.mcap", "still.png", "run.json"):
        assert (folder / name).stat().st_size > 0, name
    assert sorted(p.name for p in (folder / "plots").glob("*.png"))
    rendered = json.loads((folder / "run.json").read_text())
    assert rendered["render_reasons"] == ["not every robot home"]
    record = next(r for r in records if r["run"] == 0)
    assert same_record(rendered, record)  # the same run, bit for bit apart from timings
    report = (out / "report.md").read_text()
    assert "### Run 0: not every robot home" in report
    assert record["reproduce"] in report and "runs/run-0/video.mp4" in report
    page = (out / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and "data:image/png;base64," in page


@pytest.mark.slow
def test_check_marks_exactly_the_failed_gates_and_adds_them_to_the_report(rendered_suite):
    out, argv = rendered_suite
    junit = out / "gates.xml"
    status = main(
        [
            "check",
            str(out / "summary.json"),
            "--min-margin",
            "0",
            "--min-success-rate",
            "0.5",
            "--junit",
            str(junit),
            "--report",
        ]
    )
    assert status == 1
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    failed = [c.get("name") for c in suite.findall("testcase") if c.find("failure") is not None]
    assert failed == ["success rate, 95% lower bound"]
    report = (out / "report.md").read_text()
    assert "## Gates: 1 gate(s) failed" in report and "**FAIL**" in report
    assert "### Run 0" in report  # the rendered run stays in the report
    # the command again resumes: the rendered run is not done again
    before = (out / "runs" / "run-0" / "run.json").stat().st_mtime_ns
    assert main(argv) == 0
    assert (out / "runs" / "run-0" / "run.json").stat().st_mtime_ns == before


def test_render_without_a_gl_backend_is_refused_before_the_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    out = tmp_path / "suite"
    status = main(
        [
            "montecarlo",
            "models/paper_three_robots.xml",
            "--runs",
            "1",
            "--disturbance",
            "none",
            "--controller",
            "pd",
            "--duration",
            "1",
            "--out",
            str(out),
            "--render",
            "worst",
            "--quiet",
        ]
    )
    captured = capsys.readouterr()
    assert status == 2 and "MUJOCO_GL=egl or MUJOCO_GL=osmesa" in captured.err
    assert not (out / "results.jsonl").exists() and "Traceback" not in captured.err
