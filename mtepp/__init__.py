"""mtepp: minimum time-energy path planning for robot teams by integral reinforcement learning.

The math only (numpy/scipy): the problem (eqs. 1-3), the approximate cost (eq. 4), policies and
learners. The world (MuJoCo, wind, safety, files) lives in the separate ``harness`` package.
"""

from mtepp.cost import RunningCost, arrival_cost
from mtepp.problem import ProblemError, TeamProblem

__all__ = ["ProblemError", "RunningCost", "TeamProblem", "arrival_cost"]
__version__ = "0.1.0"
