"""Monte Carlo suites: one scenario, many disturbance draws, statistics a CI job can trust.

``mtepp montecarlo FILE --runs N --disturbance SPEC`` runs ``N`` episodes (:func:`run_episode`),
each under its own draw of ``SPEC``, in local processes or on a Dask cluster, in lockstep
batches of ``--batch B`` runs (:func:`harness.runner.batch.run_batch`: the same records as each
run alone, but for the timings), and keeps

``DIR/suite.json``
    What the suite is (the hash of the scenario's files, included and asset files too, and
    each included file's hash; disturbance, coupling, controller, seed, duration, learning);
    a rerun into the same ``DIR`` resumes only if it describes the same suite, and a refusal
    says what differs (e.g. ``included file parts/goals.xml changed since the suite started``).
``DIR/.lock``
    Held (``flock``) by the one ``mtepp montecarlo`` writing ``DIR``: a second one on the same
    folder is refused, naming the holder's pid. The lock goes with the process, so a lock file
    left behind by a killed suite does not block a resume.
``DIR/results.jsonl``
    One JSON line per finished run, appended, flushed and fsync'd by the driver as each run
    (each batch of runs) finishes: the ``mtepp run --json`` fields plus ``run``, ``status``
    (``"ok"``/``"error"``),
    ``seed`` (the run's own seed), ``disturbance`` (the drawn parameters) and ``cpu_time_s``
    (the CPU time of the process that ran it; a batch's over its runs). A run that raised
    is an ``"error"`` line with its message. When the suite completes the file is rewritten
    in run order, so a finished suite is the same file whatever the number of workers.
``DIR/summary.json``
    :func:`summarise` of the results so far, replaced atomically as the suite progresses.
``DIR/plots/suite_*.png``
    With ``--plots``: :func:`harness.view.suite_plots.write_suite_plots` of the results.

Reproducibility: run ``k`` of seed ``S`` uses the seed :func:`run_seed` ``(S, k)``; every line
carries the ``mtepp run`` command that replays it alone. The same command gives the same
files, byte for byte, apart from the timing fields :data:`TIMING_KEYS`.

The collision bound is the exact one-sided Clopper-Pearson upper bound at 95 %: with ``k``
collisions in ``n`` runs, the true collision rate ``p`` satisfies
``P(Binomial(n, p) <= k) >= 0.05`` only for ``p`` below it. With 0 collisions it is
``1 - 0.05^(1/n)``: about ``3 / n`` (299 runs bound the rate below 1 %).

Exit status of ``mtepp montecarlo``: 0 the suite ran (gate it with ``mtepp check``), 1 every
run raised an error, 2 bad input, a folder that holds another suite, or a folder in use.

The code, one module per concept: :mod:`harness.suite.config` (:class:`SuiteConfig`),
:mod:`harness.suite.source` (the scenario's files and their hash),
:mod:`harness.suite.runs` (one run: its seed, its drawn disturbance, its execution; a batch of
runs),
:mod:`harness.suite.executors` (in-process, spawn pool, Dask),
:mod:`harness.suite.results` (``results.jsonl``, safe JSON writes, the folder lock),
:mod:`harness.suite.progress` (a bar on a terminal, lines in a CI log),
:mod:`harness.suite.learning` (learn once, cache the policy),
:mod:`harness.suite.run_suite` (:func:`run_suite`); this package exports their public names
(the command is :mod:`harness.cli.montecarlo`). The statistics and the report are in
:mod:`harness.suite.statistics` (:func:`~harness.suite.statistics.summarise`,
:func:`~harness.suite.statistics.format_summary`), the CI gates in :mod:`harness.suite.gates`.
"""

from harness.suite.config import DEFAULT_BATCH, DEFAULT_CONTROLLER, SuiteConfig, SuiteError
from harness.suite.results import TIMING_KEYS, read_results, strip_timings
from harness.suite.run_suite import run_suite, suite_tasks
from harness.suite.runs import run_seed

__all__ = [
    "DEFAULT_BATCH",
    "DEFAULT_CONTROLLER",
    "TIMING_KEYS",
    "SuiteConfig",
    "SuiteError",
    "read_results",
    "run_seed",
    "run_suite",
    "strip_timings",
    "suite_tasks",
]
