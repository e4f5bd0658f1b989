"""The world: MuJoCo physics with the wind applied, sensors, and the FCL safety monitor.

The public API of :mod:`harness.world.physics`, :mod:`harness.world.safety` and
:mod:`harness.world.safety_report`, re-exported.
"""

from harness.world.physics import (
    COUPLINGS,
    CouplingError,
    SimulationError,
    World,
)
from harness.world.safety import SafetyError, SafetyMonitor
from harness.world.safety_report import SafetyReport, Violation

__all__ = [
    "COUPLINGS",
    "CouplingError",
    "SafetyError",
    "SafetyMonitor",
    "SafetyReport",
    "SimulationError",
    "Violation",
    "World",
]
