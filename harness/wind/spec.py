"""Environmental disturbances: the wind ``W`` of eq. 1, which the learner never sees.

A disturbance is written as text, ``kind[:args]``, with comma-separated arguments given by position
or as ``key=value`` (positional ones first), all finite numbers:

====================  ===============================  ============================================
kind                  arguments (defaults)             wind ``W`` at robot position ``(x, y)``, m/s
====================  ===============================  ============================================
``none``                                               ``(0, 0)``
``constant``          ``wx, wy``                       ``(wx, wy)``
``random-constant``   ``max_speed, min_speed=0``       constant; direction uniform in ``[0, 2 pi)``,
                                                       speed uniform in ``[min_speed, max_speed]``,
                                                       drawn once per run
``gust``              ``sigma, tau, wx=0, wy=0``       Ornstein-Uhlenbeck process per axis around
                                                       ``(wx, wy)``: stationary std ``sigma``,
                                                       correlation time ``tau``; uniform in space
``shear``             ``rate, wx=0, wy=0, y0=0``       ``(wx + rate (y - y0), wy)``
``vortex``            ``cx, cy, strength, core,``      Lamb-Oseen vortex of circulation
                      ``wx=0, wy=0``                   ``strength`` (m^2/s, counter-clockwise if
                                                       positive) and core radius ``core`` centred
                                                       at ``(cx, cy)``, plus ``(wx, wy)``
====================  ===============================  ============================================

Examples: ``constant:2,2``, ``constant:wx=2,wy=2``, ``random-constant:max_speed=3``,
``gust:sigma=0.5,tau=5,wx=2,wy=2``, ``shear:rate=0.02,wx=1``, ``vortex:90,80,strength=600,core=20``.

Ranges, checked when a spec is parsed, so that every wind is finite wherever a robot can be and a
run never starts with a wind that would overflow the physics:

* wind speeds (``wx``, ``wy``, ``max_speed``, ``min_speed``, ``sigma``) within
  :data:`MAX_WIND_SPEED` = 200 m/s in magnitude, faster than any wind measured at the Earth's
  surface (about 113 m/s);
* the vortex's peak speed ``0.638 |strength| / (2 pi core)`` within 200 m/s too, and
  ``core >= 1e-3`` m (a smaller core is a point vortex whose centre no physics step resolves);
* the shear ``|rate| <= 10`` 1/s (:data:`MAX_SHEAR_RATE`): the wind changes by ``rate`` m/s per
  metre, so 10 1/s already gives 200 m/s 20 m from ``y0``;
* positions (``cx``, ``cy``, ``y0``) within :data:`MAX_POSITION` = 1e6 m (1000 km).

The gust's ``tau`` must be positive here, and at least the scenario's physics timestep when a
run starts (:class:`~harness.world.World` checks it): a shorter correlation time would be
uncorrelated noise redrawn every step, whose effect depends on the timestep.

:func:`parse_disturbance` turns text into a :class:`DisturbanceSpec`; ``spec.draw(rng)`` draws the
random parts and returns a :class:`Wind`, which the world queries every physics step.

Notes
-----
``random-constant`` draws the *speed* uniformly, not the point uniformly in the disc (which would
favour fast winds); ``min_speed=max_speed=S`` gives a fixed speed in a random direction.

The fields' mathematics (the gust's exact discretisation, the vortex's profile) is in
:mod:`harness.wind.fields`. A gust's noise comes from a generator seeded by one draw from the
``rng`` given to :meth:`DisturbanceSpec.draw`, so the same ``rng`` state gives the same gust
sequence.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from harness.wind.fields import (
    ConstantWind,
    DisturbanceError,
    GustWind,
    ShearWind,
    VortexWind,
    Wind,
)

__all__ = [
    "DISTURBANCE_HELP",
    "MAX_POSITION",
    "MAX_SHEAR_RATE",
    "MAX_WIND_SPEED",
    "MIN_VORTEX_CORE",
    "DisturbanceSpec",
    "parse_disturbance",
    "spec_arguments",
]


MAX_WIND_SPEED = 200.0
"""m/s: the largest wind speed a spec may give (faster than any surface wind measured)."""
MAX_SHEAR_RATE = 10.0
"""1/s: the largest ``|rate|`` of ``shear``."""
MAX_POSITION = 1e6
"""m: the largest ``|cx|``, ``|cy|``, ``|y0|``."""
MIN_VORTEX_CORE = 1e-3
"""m: the smallest vortex ``core``."""
_VORTEX_PEAK = 0.6381726863389515
"""``max_q (1 - exp(-q^2)) / q``: the Lamb-Oseen peak speed is this times ``Gamma / (2 pi r_c)``."""


@dataclass(frozen=True)
class _Kind:
    """The grammar of one disturbance kind."""

    name: str
    keys: tuple[str, ...]  # in positional order
    defaults: Mapping[str, float]
    example: str
    non_negative: tuple[str, ...] = ()
    positive: tuple[str, ...] = ()

    @property
    def signature(self) -> str:
        if not self.keys:
            return "no arguments"
        parts = [
            key if key not in self.defaults else f"{key}={self.defaults[key]:g}"
            for key in self.keys
        ]
        return ", ".join(parts)


_KINDS: Mapping[str, _Kind] = MappingProxyType(
    {
        kind.name: kind
        for kind in (
            _Kind("none", (), MappingProxyType({}), "none"),
            _Kind("constant", ("wx", "wy"), MappingProxyType({}), "constant:2,2"),
            _Kind(
                "random-constant",
                ("max_speed", "min_speed"),
                MappingProxyType({"min_speed": 0.0}),
                "random-constant:max_speed=3",
                non_negative=("max_speed", "min_speed"),
            ),
            _Kind(
                "gust",
                ("sigma", "tau", "wx", "wy"),
                MappingProxyType({"wx": 0.0, "wy": 0.0}),
                "gust:sigma=0.5,tau=5,wx=2,wy=2",
                non_negative=("sigma",),
                positive=("tau",),
            ),
            _Kind(
                "shear",
                ("rate", "wx", "wy", "y0"),
                MappingProxyType({"wx": 0.0, "wy": 0.0, "y0": 0.0}),
                "shear:rate=0.02,wx=1",
            ),
            _Kind(
                "vortex",
                ("cx", "cy", "strength", "core", "wx", "wy"),
                MappingProxyType({"wx": 0.0, "wy": 0.0}),
                "vortex:cx=90,cy=80,strength=600,core=20",
                positive=("core",),
            ),
        )
    }
)

_KNOWN = ", ".join(_KINDS)

DISTURBANCE_HELP = (
    "wind spec 'kind[:args]', args comma-separated, by position or key=value: "
    + "; ".join(
        kind.name + (f":{kind.signature.replace(' ', '')}" if kind.keys else "")
        for kind in _KINDS.values()
    )
    + ". e.g. 'constant:2,2', 'random-constant:max_speed=3', 'gust:sigma=0.5,tau=5,wx=2,wy=2'"
)


@dataclass(frozen=True)
class DisturbanceSpec:
    """A parsed disturbance spec, its random parts not yet drawn.

    Parameters
    ----------
    text : str
        The text it was parsed from (not compared: ``constant:2,2`` equals ``constant:wx=2,wy=2``).
    kind : str
        One of ``none, constant, random-constant, gust, shear, vortex``.
    params : dict of str to float
        Every argument of the kind in positional order, defaults filled in; treat as read-only
        (a plain dict so that specs pickle for process pools).
    """

    text: str = field(compare=False)
    kind: str
    params: dict[str, float]

    def __hash__(self) -> int:
        return hash((self.kind, tuple(sorted(self.params.items()))))

    @property
    def canonical(self) -> str:
        """The spec with every argument as ``key=value``; parses back to an equal spec."""
        if not self.params:
            return self.kind
        return self.kind + ":" + ",".join(f"{key}={value!r}" for key, value in self.params.items())

    def draw(self, rng: np.random.Generator) -> Wind:
        """Draw the random parts and return the wind for one run.

        ``random-constant`` draws its direction then its speed; ``gust`` draws one integer seed for
        its own generator; the other kinds draw nothing from ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator
            The run's generator (``numpy.random.default_rng(seed)``).

        Returns
        -------
        Wind
        """
        if not isinstance(rng, np.random.Generator):
            raise DisturbanceError(
                f"disturbance '{self.text}': draw needs a numpy.random.Generator; got "
                f"{type(rng).__name__} (pass numpy.random.default_rng(seed))"
            )
        p = self.params
        if self.kind == "none":
            return ConstantWind(0.0, 0.0, {"kind": "none"})
        if self.kind == "constant":
            return ConstantWind(p["wx"], p["wy"])
        if self.kind == "random-constant":
            direction = float(rng.uniform(0.0, 2 * math.pi))
            speed = float(rng.uniform(p["min_speed"], p["max_speed"]))
            return ConstantWind(
                speed * math.cos(direction),
                speed * math.sin(direction),
                {
                    "kind": "random-constant",
                    "max_speed": p["max_speed"],
                    "min_speed": p["min_speed"],
                    "speed": speed,
                    "direction": direction,
                },
            )
        if self.kind == "gust":
            seed = int(rng.integers(0, 2**63 - 1))
            return GustWind(sigma=p["sigma"], tau=p["tau"], wx=p["wx"], wy=p["wy"], seed=seed)
        if self.kind == "shear":
            return ShearWind(**p)
        return VortexWind(**p)


def _error(text: str, problem: str, kind: _Kind | None = None) -> DisturbanceError:
    if kind is None:
        hint = f"known: {_KNOWN}; e.g. 'constant:2,2'"
    else:
        hint = f"{kind.name} takes {kind.signature}; e.g. '{kind.example}'"
    return DisturbanceError(f"disturbance '{text}': {problem} ({hint})")


_SPEEDS = ("wx", "wy", "max_speed", "min_speed", "sigma")
_POSITIONS = ("cx", "cy", "y0")


def _check_ranges(text: str, kind: _Kind, params: Mapping[str, float]) -> None:
    """The ranges of the module notes: a parsed wind is finite everywhere a robot can be."""
    for key in kind.keys:
        value = params[key]
        if key in _SPEEDS and abs(value) > MAX_WIND_SPEED:
            raise _error(
                text,
                f"{key} = {value:g} m/s is out of range: |{key}| <= {MAX_WIND_SPEED:g} m/s, "
                "faster than any surface wind measured (the physics would overflow)",
                kind,
            )
        if key in _POSITIONS and abs(value) > MAX_POSITION:
            raise _error(
                text,
                f"{key} = {value:g} m is out of range: |{key}| <= {MAX_POSITION:g} m",
                kind,
            )
    if kind.name == "shear" and abs(params["rate"]) > MAX_SHEAR_RATE:
        raise _error(
            text,
            f"rate = {params['rate']:g} 1/s is out of range: |rate| <= {MAX_SHEAR_RATE:g} 1/s "
            f"(the wind changes by rate m/s per metre; {MAX_SHEAR_RATE:g} 1/s is already "
            f"{MAX_SHEAR_RATE * 20:g} m/s 20 m from y0)",
            kind,
        )
    if kind.name == "vortex":
        core, strength = params["core"], params["strength"]
        if core < MIN_VORTEX_CORE:
            raise _error(
                text,
                f"core = {core:g} m is out of range: core >= {MIN_VORTEX_CORE:g} m (a smaller "
                "core is a point vortex whose centre no physics step resolves)",
                kind,
            )
        peak = _VORTEX_PEAK * abs(strength) / (2 * math.pi * core)
        if peak > MAX_WIND_SPEED:
            raise _error(
                text,
                f"strength = {strength:g} m^2/s with core = {core:g} m gives a peak speed "
                f"0.638 |strength| / (2 pi core) = {peak:.3g} m/s, above {MAX_WIND_SPEED:g} m/s "
                f"(use |strength| <= {MAX_WIND_SPEED * 2 * math.pi * core / _VORTEX_PEAK:.3g} "
                "or a larger core)",
                kind,
            )


def spec_arguments(
    arguments: str,
    keys: Sequence[str],
    defaults: Mapping[str, object],
    fail: Callable[[str], Exception],
) -> dict[str, str]:
    """The arguments of a spec ``kind:args`` by key, as text (the grammar of the module
    docstring, shared by the fault specs of :mod:`harness.faults`).

    ``arguments`` is the text after the colon: comma-separated values by position (in the order
    of ``keys``) and then ``key=value`` pairs; keys are case-insensitive. ``fail(problem)``
    builds the exception raised for an empty, unknown, repeated or missing argument (not in
    ``defaults``), a positional one after a keyword one, or too many.
    """
    raw: dict[str, str] = {}
    seen_keyword = False
    items = [item.strip() for item in arguments.split(",")] if arguments.strip() else []
    for position, item in enumerate(items):
        if not item:
            raise fail(f"argument {position + 1} is empty")
        key, equals, value = item.partition("=")
        if equals:
            key, value = key.strip().lower(), value.strip()
            if key not in keys:
                raise fail(f"unknown argument '{key}'")
            if key in raw:
                raise fail(f"argument '{key}' given twice")
            seen_keyword = True
        else:
            value = key
            if seen_keyword:
                raise fail(f"positional argument '{value}' after a key=value one")
            if position >= len(keys):
                raise fail(f"too many arguments: {len(items)} given, at most {len(keys)}")
            key = keys[position]
        raw[key] = value
    missing = [key for key in keys if key not in raw and key not in defaults]
    if missing:
        raise fail(f"missing {', '.join(missing)}")
    return raw


def parse_disturbance(text: str) -> DisturbanceSpec:
    """Parse a disturbance spec ``kind[:args]`` (grammar in the module docstring).

    Parameters
    ----------
    text : str
        For example ``"constant:2,2"`` or ``"gust:sigma=0.5,tau=5,wx=2,wy=2"``.

    Returns
    -------
    DisturbanceSpec

    Raises
    ------
    DisturbanceError
        On an unknown kind; a missing, extra, duplicate, empty, non-numeric or non-finite argument;
        a positional argument after a keyword one; a negative ``sigma``, ``max_speed`` or
        ``min_speed``; ``min_speed > max_speed``; a ``tau`` or ``core`` that is not positive;
        a value outside the ranges of the module notes.
    """
    if not isinstance(text, str):
        raise DisturbanceError(
            f"disturbance must be text like 'constant:2,2'; got {type(text).__name__} {text!r}"
        )
    name, _, arguments = text.strip().partition(":")
    name = name.strip().lower()
    if name not in _KINDS:
        where = f" in '{text}'" if arguments.strip() else ""
        raise DisturbanceError(
            f"unknown disturbance '{name or '(empty)'}'{where} "
            f"(known: {_KNOWN}; e.g. 'constant:2,2')"
        )
    kind = _KINDS[name]
    raw = spec_arguments(
        arguments, kind.keys, kind.defaults, lambda problem: _error(text, problem, kind)
    )
    values: dict[str, float] = {}
    for key, item in raw.items():
        try:
            value = float(item)
        except ValueError:
            raise _error(text, f"{key} must be a number; got '{item}'", kind) from None
        if not math.isfinite(value):
            raise _error(text, f"{key} must be finite; got '{item}'", kind)
        values[key] = value
    params = {key: values.get(key, kind.defaults.get(key)) for key in kind.keys}
    for key in kind.non_negative:
        if params[key] < 0:
            raise _error(text, f"{key} must be >= 0; got {params[key]:g}", kind)
    for key in kind.positive:
        if params[key] <= 0:
            raise _error(text, f"{key} must be > 0; got {params[key]:g}", kind)
    _check_ranges(text, kind, params)
    if name == "random-constant" and params["min_speed"] > params["max_speed"]:
        raise _error(
            text,
            f"min_speed {params['min_speed']:g} exceeds max_speed {params['max_speed']:g}",
            kind,
        )
    return DisturbanceSpec(text=text, kind=name, params=params)
