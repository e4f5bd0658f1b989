"""Faults: sensor noise and bias, latency, dropped observations, weak motors, robots that stop.

:mod:`harness.faults.spec` parses a spec (``noise:position=0.5,velocity=0.1``, ``latency:2``,
``degrade:strength=0.7``, ``stop:start=10,end=40``, ...) and checks its ranges;
:func:`draw_faults` draws a run's faults from its generator and :class:`RunFaults` applies them:
the controller only sees corrupted observations and never learns that its inputs were scaled.
"""

from harness.faults.inject import DrawnFault, RunFaults, draw_faults
from harness.faults.spec import (
    FAULT_HELP,
    MAX_LATENCY,
    MAX_POSITION_SIGMA,
    MAX_STOP_TIME,
    MAX_VELOCITY_SIGMA,
    STOP_MODES,
    FaultError,
    FaultSpec,
    check_fault_robots,
    parse_fault,
    parse_faults,
)

__all__ = [
    "FAULT_HELP",
    "MAX_LATENCY",
    "MAX_POSITION_SIGMA",
    "MAX_STOP_TIME",
    "MAX_VELOCITY_SIGMA",
    "STOP_MODES",
    "DrawnFault",
    "FaultError",
    "FaultSpec",
    "RunFaults",
    "check_fault_robots",
    "draw_faults",
    "parse_fault",
    "parse_faults",
]
