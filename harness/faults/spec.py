"""Fault specs: what can go wrong with the robots' sensors, links and motors, as text.

A fault is written like a disturbance, ``kind[:args]``, with comma-separated arguments given by
position or as ``key=value`` (positional ones first); a run takes several (``--fault`` again).

===============  ==========================================  ======================================
kind             arguments (defaults)                        what it does
===============  ==========================================  ======================================
``noise``        ``position=0, velocity=0``                  Gaussian sensor noise: every control
                                                             period, each robot's sensed position
                                                             (m) and velocity (m/s) get independent
                                                             ``N(0, sigma^2)`` errors per axis
``bias``         ``position=0, velocity=0``                  constant sensor bias per robot and
                                                             axis, drawn once per run from
                                                             ``N(0, sigma^2)``
``latency``      ``periods``                                 the controller gets the observation of
                                                             ``periods`` control periods ago (the
                                                             first one until then)
``drop``         ``probability``                             each observation is lost with this
                                                             probability; the controller gets the
                                                             last one that arrived again
``degrade``      ``strength, robot=random``                  the robot's motors deliver
                                                             ``strength`` times the command
``stop``         ``start=0, end=start, robot=random,``       the robot stops responding at a time
                 ``mode=drift``                              uniform in ``[start, end]`` s: its
                                                             inputs are zero (``drift``: it coasts
                                                             and the wind carries it) or it is
                                                             anchored where it stopped (``hold``)
===============  ==========================================  ======================================

Examples: ``noise:position=0.5,velocity=0.1``, ``latency:2``, ``drop:0.1``,
``degrade:strength=0.7,robot=2``, ``stop:start=10,end=40``, ``stop:start=10,end=40,mode=hold``.

``robot`` counts from 1 in the scenario's order (``robot_1`` is 1); left out, it is drawn
uniformly per run. Whether it names a robot of the scenario is checked when a run starts
(:func:`check_fault_robots`). ``mode`` takes a word, every other argument a finite number.

Ranges, checked when a spec is parsed: ``noise`` and ``bias`` sigmas ``>= 0``, positions within
:data:`MAX_POSITION_SIGMA` = 1000 m and velocities within :data:`MAX_VELOCITY_SIGMA` = 200 m/s;
``periods`` a whole number in ``[0, 1000]``; ``probability`` and ``strength`` in ``[0, 1]``;
``0 <= start <= end <= 3600`` s.

:func:`parse_fault` turns text into a :class:`FaultSpec`; :func:`harness.faults.draw_faults`
draws a run's faults from its generator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

from harness.wind.spec import spec_arguments

__all__ = [
    "FAULT_HELP",
    "MAX_LATENCY",
    "MAX_POSITION_SIGMA",
    "MAX_STOP_TIME",
    "MAX_VELOCITY_SIGMA",
    "STOP_MODES",
    "FaultError",
    "FaultSpec",
    "check_fault_robots",
    "parse_fault",
    "parse_faults",
]

MAX_POSITION_SIGMA = 1000.0
"""m: the largest position noise or bias sigma."""
MAX_VELOCITY_SIGMA = 200.0
"""m/s: the largest velocity noise or bias sigma."""
MAX_LATENCY = 1000
"""Control periods: the longest latency."""
MAX_STOP_TIME = 3600.0
"""s: the latest ``start``/``end`` of ``stop`` (the longest run)."""
STOP_MODES = ("drift", "hold")
"""What a stopped robot does: coast with zero input (``drift``) or stay where it stopped."""


class FaultError(ValueError):
    """A fault spec that cannot be parsed, or that does not fit the scenario."""


@dataclass(frozen=True)
class _Kind:
    name: str
    keys: tuple[str, ...]  # in positional order
    defaults: Mapping[str, object]
    example: str
    words: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def signature(self) -> str:
        def shown(value: object) -> str:
            return format(value, "g") if isinstance(value, float) else str(value)

        return ", ".join(
            key if key not in self.defaults else f"{key}={shown(self.defaults[key])}"
            for key in self.keys
        )


_KINDS: Mapping[str, _Kind] = MappingProxyType(
    {
        kind.name: kind
        for kind in (
            _Kind(
                "noise",
                ("position", "velocity"),
                MappingProxyType({"position": 0.0, "velocity": 0.0}),
                "noise:position=0.5,velocity=0.1",
            ),
            _Kind(
                "bias",
                ("position", "velocity"),
                MappingProxyType({"position": 0.0, "velocity": 0.0}),
                "bias:position=1,velocity=0.05",
            ),
            _Kind("latency", ("periods",), MappingProxyType({}), "latency:2"),
            _Kind("drop", ("probability",), MappingProxyType({}), "drop:0.1"),
            _Kind(
                "degrade",
                ("strength", "robot"),
                MappingProxyType({"robot": "random"}),
                "degrade:strength=0.7,robot=2",
            ),
            _Kind(
                "stop",
                ("start", "end", "robot", "mode"),
                MappingProxyType(
                    {"start": 0.0, "end": "start", "robot": "random", "mode": "drift"}
                ),
                "stop:start=10,end=40,mode=hold",
                words=MappingProxyType({"mode": STOP_MODES}),
            ),
        )
    }
)
_KNOWN = ", ".join(_KINDS)

FAULT_HELP = (
    "fault spec 'kind[:args]' (repeat --fault for several), args comma-separated, by position "
    "or key=value: "
    + "; ".join(f"{kind.name}:{kind.signature.replace(' ', '')}" for kind in _KINDS.values())
    + ". e.g. 'noise:position=0.5,velocity=0.1', 'latency:2', 'degrade:strength=0.7,robot=1', "
    "'stop:start=10,end=40,mode=hold'"
)


@dataclass(frozen=True)
class FaultSpec:
    """A parsed fault spec, its random parts not yet drawn.

    Parameters
    ----------
    text : str
        The text it was parsed from (not compared).
    kind : str
        One of ``noise, bias, latency, drop, degrade, stop``.
    params : dict of str to object
        Every argument in positional order, defaults filled in: floats, ``robot`` an ``int``
        (from 1) or ``None`` (drawn per run), ``periods`` an ``int``, ``mode`` a word.
    """

    text: str = field(compare=False)
    kind: str
    params: dict[str, object]

    def __hash__(self) -> int:
        return hash((self.kind, tuple(sorted(self.params.items()))))

    @property
    def canonical(self) -> str:
        """The spec with every argument as ``key=value`` (``robot=random`` when drawn); parses
        back to an equal spec.
        """
        parts = []
        for key, value in self.params.items():
            shown = "random" if value is None else value if isinstance(value, str) else repr(value)
            parts.append(f"{key}={shown}")
        return self.kind + ":" + ",".join(parts)

    @property
    def is_identity(self) -> bool:
        """The fault changes nothing (zero sigmas, no latency, ``probability=0``,
        ``strength=1``).
        """
        p = self.params
        if self.kind in ("noise", "bias"):
            return p["position"] == 0 and p["velocity"] == 0
        if self.kind == "latency":
            return p["periods"] == 0
        if self.kind == "drop":
            return p["probability"] == 0
        if self.kind == "degrade":
            return p["strength"] == 1
        return False


def _error(text: str, problem: str, kind: _Kind | None = None) -> FaultError:
    if kind is None:
        hint = f"known: {_KNOWN}; e.g. 'noise:position=0.5,velocity=0.1'"
    else:
        hint = f"{kind.name} takes {kind.signature}; e.g. '{kind.example}'"
    return FaultError(f"fault '{text}': {problem} ({hint})")


def _number(text: str, kind: _Kind, key: str, raw: str) -> float:
    try:
        value = float(raw)
    except ValueError:
        raise _error(text, f"{key} must be a number; got '{raw}'", kind) from None
    if not math.isfinite(value):
        raise _error(text, f"{key} must be finite; got '{raw}'", kind)
    return value


def _whole(text: str, kind: _Kind, key: str, value: float, low: int, high: int) -> int:
    if value != int(value) or not low <= value <= high:
        raise _error(text, f"{key} must be a whole number in [{low}, {high}]; got {value:g}", kind)
    return int(value)


def _within(text: str, kind: _Kind, key: str, value: float, low: float, high: float) -> None:
    if not low <= value <= high:
        raise _error(text, f"{key} = {value:g} is out of range: [{low:g}, {high:g}]", kind)


def parse_fault(text: str) -> FaultSpec:
    """Parse a fault spec ``kind[:args]`` (grammar and ranges in the module docstring).

    Parameters
    ----------
    text : str
        For example ``"noise:position=0.5,velocity=0.1"`` or ``"stop:start=10,end=40"``.

    Returns
    -------
    FaultSpec

    Raises
    ------
    FaultError
        On an unknown kind or argument; a missing, duplicate, empty, non-numeric or non-finite
        argument; an unknown ``mode``; a value out of its range; ``end < start``.
    """
    if not isinstance(text, str):
        raise FaultError(f"fault must be text like 'latency:2'; got {type(text).__name__} {text!r}")
    name, _, arguments = text.strip().partition(":")
    name = name.strip().lower()
    if name not in _KINDS:
        raise FaultError(
            f"unknown fault '{name or '(empty)'}' in '{text}' "
            f"(known: {_KNOWN}; e.g. 'noise:position=0.5,velocity=0.1')"
        )
    kind = _KINDS[name]
    raw = spec_arguments(
        arguments, kind.keys, kind.defaults, lambda problem: _error(text, problem, kind)
    )
    params: dict[str, object] = {}
    for key in kind.keys:
        value = raw.get(key)
        if key in kind.words:
            word = (value or str(kind.defaults[key])).lower()
            if word not in kind.words[key]:
                choices = " or ".join(kind.words[key])
                raise _error(text, f"{key} must be {choices}; got '{value}'", kind)
            params[key] = word
        elif key == "robot":
            if value is None or value.lower() == "random":
                params[key] = None
            else:
                params[key] = _whole(text, kind, key, _number(text, kind, key, value), 1, 10**6)
        elif value is None and kind.defaults.get(key) == "start":
            params[key] = params["start"]
        elif value is None:
            params[key] = float(kind.defaults[key])  # type: ignore[arg-type]
        else:
            params[key] = _number(text, kind, key, value)
    if name in ("noise", "bias"):
        _within(text, kind, "position", params["position"], 0.0, MAX_POSITION_SIGMA)
        _within(text, kind, "velocity", params["velocity"], 0.0, MAX_VELOCITY_SIGMA)
    elif name == "latency":
        params["periods"] = _whole(text, kind, "periods", params["periods"], 0, MAX_LATENCY)
    elif name == "drop":
        _within(text, kind, "probability", params["probability"], 0.0, 1.0)
    elif name == "degrade":
        _within(text, kind, "strength", params["strength"], 0.0, 1.0)
    elif name == "stop":
        _within(text, kind, "start", params["start"], 0.0, MAX_STOP_TIME)
        _within(text, kind, "end", params["end"], 0.0, MAX_STOP_TIME)
        if params["end"] < params["start"]:
            raise _error(
                text, f"end {params['end']:g} s is before start {params['start']:g} s", kind
            )
    return FaultSpec(text=text, kind=name, params=params)


def parse_faults(
    texts: Sequence[str | FaultSpec] | str | FaultSpec | None,
) -> tuple[FaultSpec, ...]:
    """Every spec of ``texts`` parsed (``None`` or ``()``: no fault; one text: one fault)."""
    if texts is None:
        return ()
    if isinstance(texts, (str, FaultSpec)):
        texts = [texts]
    return tuple(t if isinstance(t, FaultSpec) else parse_fault(t) for t in texts)


def check_fault_robots(
    specs: Sequence[FaultSpec], robot_names: Sequence[str], scenario: str
) -> None:
    """Raise :class:`FaultError` if a spec's ``robot`` is not one of the scenario's robots."""
    n = len(robot_names)
    for spec in specs:
        robot = spec.params.get("robot")
        if robot is not None and not 1 <= int(robot) <= n:  # type: ignore[call-overload]
            raise FaultError(
                f"fault '{spec.text}': robot {robot} is out of range: scenario '{scenario}' has "
                f"robots 1..{n} ({', '.join(robot_names)}); use robot=1..{n} or leave it out "
                "to draw one per run"
            )
