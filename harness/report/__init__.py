"""What a suite shows a person: its chosen runs done again with a video, plots and an MCAP log
(:mod:`harness.report.rerun`), and a report to read at a glance (:mod:`harness.report.pages`).
"""
