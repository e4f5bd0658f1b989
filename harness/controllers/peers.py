"""Peers a user would pick instead of the learned planner, behind the same controller interface.

Each peer sees only what :class:`mtepp.interface.Observation` carries (sensed positions, own
velocities relative to the medium, time, cost integral), never the wind; each estimates the
wind with the same :class:`mtepp.pd.WindEstimator` the learner may use.

* :class:`~harness.controllers.orca.ORCAController` (``orca``): reciprocal velocity obstacles
  (``pyrvo``) over ground plus a bounded velocity-tracking loop;
* :class:`~harness.controllers.cbf.CBFController` (``cbf``): a control-barrier-function QP
  safety filter (``qpsolvers`` with ``clarabel`` or ``osqp``) around the PD+APF baseline.

Their packages are the optional extra ``peers``; a missing one raises :class:`PeerUnavailable`
with the install command, when the controller is built.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["INSTALL_HINT", "PeerUnavailable", "import_peer"]

INSTALL_HINT = "pip install 'mtepp[peers]'"
"""How to install every peer's optional packages."""


class PeerUnavailable(RuntimeError):
    """A peer controller's optional package is not installed."""


def import_peer(module: str, *, controller: str, package: str | None = None) -> ModuleType:
    """Import ``module`` for ``controller`` or raise :class:`PeerUnavailable` saying how to
    install it.

    Parameters
    ----------
    module : str
        Module to import (``"pyrvo"``, ``"qpsolvers"``).
    controller : str
        Controller name for the message (``"orca"``).
    package : str, optional
        PyPI name when it differs from ``module``.

    Returns
    -------
    module
    """
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise PeerUnavailable(
            f"the {controller} controller needs {package or module}: {INSTALL_HINT}"
        ) from error
