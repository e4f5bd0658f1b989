"""JUnit XML and Markdown renderings of gate verdicts."""

import xml.etree.ElementTree as ElementTree

from harness.suite.ci_report import junit_xml, summary_markdown
from harness.suite.gates import Gate

SUMMARY = {
    "suite": {"scenario": "paper_three_robots", "controller": "pd", "disturbance": "none"},
    "runs": 4,
    "finished": 4,
    "completed": 4,
    "errors": 0,
    "collisions": 1,
    "worst_margin": -2.5,
    "collision_bound": {"statement": "1 collision in 4 runs: rate below 75.1% ..."},
    "worst_run": {"run": 2, "reproduce": "mtepp run models/x.xml --seed 7"},
}
GATES = [
    Gate("errors", "<= 0", "0", True),
    Gate("worst margin (m)", ">= 0", "-2.500", False),
    Gate("collision rate, 95% upper bound", "<= 1.00%", "75.14% (1/4 runs)", False),
]


def test_junit_has_one_case_per_gate_and_marks_exactly_the_failed_ones():
    root = ElementTree.fromstring(junit_xml(GATES, SUMMARY))
    suite = root.find("testsuite")
    assert root.tag == "testsuites" and suite is not None
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("3", "2", "0")
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == [g.name for g in GATES]
    failed = [c.get("name") for c in cases if c.find("failure") is not None]
    assert failed == ["worst margin (m)", "collision rate, 95% upper bound"]
    failure = cases[1].find("failure")
    assert failure.get("message") == "measured -2.500, threshold >= 0"
    assert "mtepp run models/x.xml --seed 7" in failure.text
    assert cases[0].get("classname") == "paper_three_robots / pd / none"


def test_junit_of_passing_gates_has_no_failure():
    root = ElementTree.fromstring(junit_xml(GATES[:1], {"runs": 1}))
    assert root.find("testsuite").get("failures") == "0"
    assert root.find(".//failure") is None


def test_markdown_names_the_verdict_the_failed_gates_and_the_worst_run():
    text = summary_markdown(GATES, SUMMARY)
    assert text.splitlines()[0] == "### ❌ mtepp check: 2 gate(s) failed"
    assert "| worst margin (m) | >= 0 | -2.500 | **FAIL** |" in text
    assert "| errors | <= 0 | 0 | pass |" in text
    assert "mtepp run models/x.xml --seed 7" in text
    assert "worst margin: -2.500 m" in text
    assert summary_markdown(GATES[:1], SUMMARY).startswith("### ✅ mtepp check: all gates hold")
