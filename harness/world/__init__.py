"""The world: MuJoCo physics with the wind applied, sensors, and the FCL safety monitor.

The public API of :mod:`harness.world.physics` and :mod:`harness.world.safety`, re-exported.
"""

from harness.world.physics import (
    COUPLINGS,
    CouplingError,
    SimulationError,
    World,
)
from harness.world.safety import SafetyError, SafetyMonitor, SafetyReport, Violation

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
