"""The format of an mtepp MCAP log: JSON schemas of its channels and the JSON of its records.

Shared by the writer (:mod:`harness.log.writer`), the 3D scene (:mod:`harness.log.scene`) and
the reader (:mod:`harness.log.reader`); the topics themselves are listed in
:mod:`harness.log.writer`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
from foxglove import Schema
from foxglove.messages import Timestamp

from harness.jsondata import jsonable
from mtepp.problem import TeamProblem

__all__ = [
    "COST_SCHEMA",
    "INPUT_SCHEMA",
    "LEARNER_SCHEMA",
    "SEPARATION_SCHEMA",
    "STATE_SCHEMA",
    "nanoseconds",
    "pair_key",
    "problem_from_json",
    "problem_to_json",
    "timestamp",
    "xy",
]

_PROBLEM_FIELDS = (
    "starts",
    "goals",
    "input_bound",
    "input_gain",
    "rho",
    "beta",
    "energy_weight",
    "safety_distance",
    "repulsor_kappa",
    "repulsor_delta",
    "robot_radius",
    "robot_names",
)


# --- JSON schemas ---------------------------------------------------------------------------


def _vector(description: str) -> dict:
    return {
        "type": "object",
        "description": description,
        "properties": {"x": {"type": "number"}, "y": {"type": "number"}},
    }


def _schema(name: str, description: str, properties: dict) -> Schema:
    document = {
        "title": name,
        "description": description,
        "type": "object",
        "properties": {
            "time": {"type": "number", "description": "simulated time (s)"},
            **properties,
        },
    }
    return Schema(name=name, encoding="jsonschema", data=json.dumps(document).encode())


STATE_SCHEMA = _schema(
    "mtepp.RobotState",
    "One robot's state at the end of a control period",
    {
        "position": _vector("L, m"),
        "velocity": _vector("V, own velocity relative to the medium as sensed, m/s"),
        "ground_velocity": _vector("dL/dt, velocity over ground, m/s"),
        "wind": _vector("W at the robot (harness truth, hidden from the controller), m/s"),
        "speed": {"type": "number", "description": "|dL/dt|, m/s"},
        "distance_to_goal": {"type": "number", "description": "|L - L_f|, m"},
    },
)
"""Schema of ``/robots/<name>/state``."""
INPUT_SCHEMA = _schema(
    "mtepp.RobotInput",
    "Input held over [time, until)",
    {
        "until": {"type": "number", "description": "end of the period (s)"},
        "u": _vector("U, actuator units"),
        "norm": {"type": "number", "description": "|U|"},
        "bound": {"type": "number", "description": "U_M, the bound on each component"},
    },
)
"""Schema of ``/robots/<name>/input``."""
SEPARATION_SCHEMA = _schema(
    "mtepp.Separations",
    "Surface distances of every pair",
    {
        "pairs": {
            "type": "object",
            "description": "one number per pair 'a__b', m",
            "additionalProperties": {"type": "number"},
        },
        "min": {"type": ["number", "null"], "description": "smallest separation, m"},
        "margin": {"type": ["number", "null"], "description": "min - r_s, m"},
        "safety_distance": {"type": "number", "description": "r_s, m"},
        "violation": {"type": "boolean", "description": "some pair closer than r_s"},
    },
)
"""Schema of ``/team/separations``."""
COST_SCHEMA = _schema(
    "mtepp.CostTerms",
    "Cumulative integrals of eq. 4's terms (paper form)",
    {
        "time_term": {"type": "number"},
        "energy": {"type": "number"},
        "collision": {"type": "number"},
        "total": {"type": "number", "description": "V so far"},
    },
)
"""Schema of ``/team/cost``."""
LEARNER_SCHEMA = _schema(
    "mtepp.LearnerIteration",
    "One iteration of the learner",
    {
        "iteration": {"type": "integer"},
        "weight_change": {"type": ["number", "null"]},
        "accepted": {"type": ["boolean", "null"]},
        "cost": {"type": ["number", "null"]},
    },
)
"""Schema of ``/learner/iterations``."""


# --- values ---------------------------------------------------------------------------------


def nanoseconds(seconds: float) -> int:
    """``seconds`` as integer nanoseconds (an MCAP ``log_time``)."""
    return int(round(seconds * 1e9))


def timestamp(seconds: float) -> Timestamp:
    """``seconds`` as a Foxglove :class:`~foxglove.messages.Timestamp`."""
    total = nanoseconds(seconds)
    return Timestamp(total // 1_000_000_000, total % 1_000_000_000)


def xy(vector: np.ndarray) -> dict[str, float]:
    """A ``(2,)`` vector as the JSON ``{"x": ..., "y": ...}`` of the schemas."""
    return {"x": float(vector[0]), "y": float(vector[1])}


def pair_key(problem: TeamProblem, pair: Sequence[int]) -> str:
    """The name of a pair in ``/team/separations`` (``robot_1__robot_2``)."""
    names = problem.robot_names
    return f"{names[pair[0]]}__{names[pair[1]]}"


def problem_to_json(problem: TeamProblem) -> str:
    """The fields of a :class:`TeamProblem` as JSON (``mtepp.problem`` metadata)."""
    return json.dumps(jsonable({name: getattr(problem, name) for name in _PROBLEM_FIELDS}))


def problem_from_json(text: str) -> TeamProblem:
    """Inverse of :func:`problem_to_json`."""
    fields = json.loads(text)
    fields["robot_names"] = tuple(fields["robot_names"])
    fields["repulsor_kappa"] = tuple(fields["repulsor_kappa"])
    return TeamProblem(**fields)
