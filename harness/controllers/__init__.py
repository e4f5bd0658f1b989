"""Controllers by name: the registry, and the peer planners (ORCA, CBF-QP).

The public API of :mod:`harness.controllers.registry`, re-exported.
"""

from harness.controllers.registry import (
    CONTROLLER_ATTRIBUTES,
    CONTROLLERS,
    ControllerOptions,
    UnknownControllerError,
    controller_name,
    make_controller,
)

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_ATTRIBUTES",
    "ControllerOptions",
    "UnknownControllerError",
    "controller_name",
    "make_controller",
]
