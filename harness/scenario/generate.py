"""A random, valid team scenario (MJCF text) from a seed (the ``mtepp generate`` command).

:func:`generate_scenario` draws ``n_robots`` starts and goals uniformly in a square of side
``box`` metres, by rejection: starts at least ``safety_distance + margin`` apart (the checker
requires ``r_s``), goals at least ``2 safety_distance`` apart (the checker warns below that),
each robot's trip between ``min_trip`` and ``max_trip`` metres, and a constant wind of uniform
direction and uniform speed in ``[0, max_wind]`` written into the file (``mtepp_wind``). The
robots are the conventions of ``models/README.md`` (unit masses, ``gear="1"``,
``ctrlrange="-1 1"``, RK4, 10 ms steps), so ``mtepp validate`` accepts every generated file.
The same arguments give the same text, byte for byte.

:func:`circle_swap_scenario` writes the antipodal swap of any team size (robots evenly spaced on
a circle, each to the opposite point), the layout of ``models/circle_64_swap.xml`` and of
``bench/scale.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from harness.wind import MAX_WIND_SPEED

__all__ = ["GenerateError", "GeneratorSettings", "circle_swap_scenario", "generate_scenario"]

MAX_ATTEMPTS = 20_000
"""Rejection-sampling draws per layout before the generator gives up."""


class GenerateError(ValueError):
    """The generator's settings admit no layout (or one it cannot find)."""


@dataclass(frozen=True)
class GeneratorSettings:
    """The geometry a generated scenario obeys (all lengths in metres, speeds in m/s).

    Attributes
    ----------
    box : float
        Side of the square, with its lower-left corner at the origin, holding starts and goals.
    safety_distance : float
        ``r_s`` written into the file (``mtepp_safety_distance``).
    margin : float
        Starts are at least ``safety_distance + margin`` apart.
    min_trip, max_trip : float
        Bounds of each robot's start-goal distance.
    max_wind : float
        Largest wind speed; the wind is constant, its speed uniform in ``[0, max_wind]``.
    """

    box: float = 300.0
    safety_distance: float = 30.0
    margin: float = 10.0
    min_trip: float = 60.0
    max_trip: float = 300.0
    max_wind: float = 3.0

    def __post_init__(self) -> None:
        for name in ("box", "safety_distance", "min_trip", "max_trip"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise GenerateError(f"{name} must be a positive number of metres; got {value}")
        for name in ("margin", "max_wind"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise GenerateError(f"{name} must be a finite number >= 0; got {value}")
        if self.max_wind > MAX_WIND_SPEED:
            raise GenerateError(
                f"max_wind {self.max_wind:g} m/s is above {MAX_WIND_SPEED:g} m/s, the largest wind "
                "a scenario may declare (lower --max-wind)"
            )
        if self.min_trip > self.max_trip:
            raise GenerateError(
                f"min_trip {self.min_trip:g} m is above max_trip {self.max_trip:g} m "
                "(swap them or widen the range)"
            )
        if self.min_trip > self.box * math.sqrt(2):
            raise GenerateError(
                f"min_trip {self.min_trip:g} m does not fit in a {self.box:g} m box "
                f"(its diagonal is {self.box * math.sqrt(2):.0f} m; lower --min-trip or "
                "raise --box)"
            )


def _draw_layout(
    n_robots: int, settings: GeneratorSettings, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Starts and goals ``(n_robots, 2)`` by rejection, one robot at a time."""
    start_gap = settings.safety_distance + settings.margin
    goal_gap = 2.0 * settings.safety_distance
    starts: list[np.ndarray] = []
    goals: list[np.ndarray] = []
    for _ in range(MAX_ATTEMPTS):
        if len(starts) == n_robots:
            break
        start = rng.uniform(0.0, settings.box, size=2)
        goal = rng.uniform(0.0, settings.box, size=2)
        trip = float(np.linalg.norm(goal - start))
        if not settings.min_trip <= trip <= settings.max_trip:
            continue
        if any(np.linalg.norm(start - s) < start_gap for s in starts):
            continue
        if any(np.linalg.norm(goal - g) < goal_gap for g in goals):
            continue
        starts.append(start)
        goals.append(goal)
    if len(starts) < n_robots:
        raise GenerateError(
            f"could not place {n_robots} robots in a {settings.box:g} m box with starts "
            f"{start_gap:g} m and goals {goal_gap:g} m apart after {MAX_ATTEMPTS} draws "
            "(use fewer robots, a larger --box or a smaller --safety-distance)"
        )
    return np.round(np.array(starts), 1), np.round(np.array(goals), 1)


def _robot_xml(k: int, start: np.ndarray) -> str:
    return (
        f'    <body name="robot_{k}" pos="{start[0]:g} {start[1]:g} 0">\n'
        f'      <joint name="robot_{k}_x" axis="1 0 0"/>\n'
        f'      <joint name="robot_{k}_y" axis="0 1 0"/>\n'
        f'      <geom name="robot_{k}"/>\n'
        "    </body>\n"
    )


def generate_scenario(
    *,
    n_robots: int,
    seed: int,
    settings: GeneratorSettings | None = None,
) -> str:
    """A random team scenario as MJCF text (see the module docstring for the rules).

    Parameters
    ----------
    n_robots : int
        Number of robots, at least 1.
    seed : int
        Seeds ``numpy.random.default_rng``; the same seed and settings give the same text.
    settings : GeneratorSettings, optional
        The geometry and the wind range (defaults: a 300 m box, ``r_s = 30`` m, trips
        60-300 m, winds up to 3 m/s).

    Returns
    -------
    str
        A complete MJCF document that ``mtepp validate`` accepts.

    Raises
    ------
    GenerateError
        ``n_robots`` below 1, or no layout satisfies the settings.
    """
    if int(n_robots) != n_robots or n_robots < 1:
        raise GenerateError(f"n_robots must be a whole number >= 1; got {n_robots!r}")
    settings = settings or GeneratorSettings()
    rng = np.random.default_rng(seed)
    starts, goals = _draw_layout(int(n_robots), settings, rng)
    speed = rng.uniform(0.0, settings.max_wind)
    heading = rng.uniform(0.0, 2.0 * math.pi)
    wx, wy = round(speed * math.cos(heading), 2), round(speed * math.sin(heading), 2)
    wx, wy = wx + 0.0, wy + 0.0  # no "-0"
    trips = np.linalg.norm(goals - starts, axis=1)
    comment = (
        f"Generated by mtepp generate (robots {n_robots}, seed {seed}): {n_robots} "
        f"robots, starts and goals uniform in a {settings.box:g} m box (starts >= "
        f"{settings.safety_distance + settings.margin:g} m apart, goals >= "
        f"{2 * settings.safety_distance:g} m apart), trips {trips.min():.0f}-{trips.max():.0f} m, "
        f"constant wind ({wx:g}, {wy:g}) m/s. Conventions: models/README.md."
    )
    half = settings.box / 2
    return _scenario_xml(
        name=f"generated_n{n_robots}_s{seed}",
        comment=comment,
        starts=starts,
        goals=goals,
        safety_distance=settings.safety_distance,
        wind=(wx, wy),
        centre=(half, half),
        half_size=half + 20,
    )


def circle_swap_scenario(
    *,
    n_robots: int,
    radius: float,
    safety_distance: float,
    wind: tuple[float, float] = (2.0, 2.0),
) -> str:
    """The antipodal swap as MJCF text: ``n_robots`` robots evenly spaced on a circle of
    ``radius`` metres centred at the origin, each going to the opposite point.

    Robot ``k`` starts at angle ``2 pi (k - 1) / n_robots`` (positions rounded to 1 mm); every
    straight path crosses the centre, the symmetric case where reciprocal planners deadlock.
    The robots follow the conventions of ``models/README.md`` like :func:`generate_scenario`'s.

    Parameters
    ----------
    n_robots : int
        At least 2.
    radius : float
        Circle radius, m.
    safety_distance : float
        ``r_s``, m; adjacent starts (and goals) ``2 radius sin(pi / n_robots)`` apart must be
        at least ``2 r_s`` apart (the checker warns about goals closer than that).
    wind : (float, float)
        The constant wind written into the file (``mtepp_wind``), m/s.

    Returns
    -------
    str
        A complete MJCF document that ``mtepp validate`` accepts.

    Raises
    ------
    GenerateError
        Fewer than 2 robots, a radius or safety distance that is not a positive number, or
        neighbours closer than ``2 r_s``.
    """
    if int(n_robots) != n_robots or n_robots < 2:
        raise GenerateError(f"n_robots must be a whole number >= 2; got {n_robots!r}")
    for label, value in (("radius", radius), ("safety_distance", safety_distance)):
        if not (math.isfinite(value) and value > 0):
            raise GenerateError(f"{label} must be a positive number of metres; got {value}")
    if not all(math.isfinite(w) for w in wind) or math.hypot(*wind) > MAX_WIND_SPEED:
        raise GenerateError(
            f"wind {tuple(wind)} m/s must be finite and at most {MAX_WIND_SPEED:g} m/s in speed"
        )
    n_robots = int(n_robots)
    spacing = 2 * radius * math.sin(math.pi / n_robots)
    if spacing < 2 * safety_distance:
        raise GenerateError(
            f"{n_robots} robots on a {radius:g} m circle are {spacing:.1f} m apart, below "
            f"2 r_s = {2 * safety_distance:g} m (raise radius to at least "
            f"{safety_distance / math.sin(math.pi / n_robots):.0f} m or lower safety_distance)"
        )
    angles = 2 * math.pi * np.arange(n_robots) / n_robots
    starts = np.round(radius * np.column_stack([np.cos(angles), np.sin(angles)]), 3) + 0.0
    goals = -starts + 0.0  # no "-0"
    comment = (
        f"The antipodal swap: {n_robots} robots on a circle of radius {radius:g} m centred at "
        f"the origin, {360 / n_robots:g} degrees apart (adjacent starts {spacing:.1f} m apart), "
        "each going to the opposite point; every straight path crosses the centre. "
        f"Constant wind ({wind[0]:g}, {wind[1]:g}) m/s, r_s = {safety_distance:g} m. Written by "
        "harness.scenario.generate.circle_swap_scenario. Conventions: models/README.md."
    )
    return _scenario_xml(
        name=f"circle_{n_robots}_swap",
        comment=comment,
        starts=starts,
        goals=goals,
        safety_distance=safety_distance,
        wind=(float(wind[0]) + 0.0, float(wind[1]) + 0.0),
        centre=(0.0, 0.0),
        half_size=radius + 40,
    )


def _scenario_xml(
    *,
    name: str,
    comment: str,
    starts: np.ndarray,
    goals: np.ndarray,
    safety_distance: float,
    wind: tuple[float, float],
    centre: tuple[float, float],
    half_size: float,
) -> str:
    """The MJCF document of a team with unit-mass robots (``models/README.md``)."""
    n_robots = len(starts)
    goal_sites = "".join(
        f'    <site name="goal_{k}" pos="{g[0]:g} {g[1]:g} 0"/>\n'
        for k, g in enumerate(goals, start=1)
    )
    bodies = "".join(_robot_xml(k, s) for k, s in enumerate(starts, start=1))
    motors = "".join(
        f'    <motor name="robot_{k}_u{a}" joint="robot_{k}_{a}"/>\n'
        for k in range(1, n_robots + 1)
        for a in ("x", "y")
    )
    return (
        f"<!-- {comment} -->\n"
        f'<mujoco model="{name}">\n'
        '  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>\n'
        "\n"
        "  <custom>\n"
        f'    <numeric name="mtepp_safety_distance" data="{safety_distance:g}"/>\n'
        f'    <text name="mtepp_wind" data="constant:{wind[0]:g},{wind[1]:g}"/>\n'
        "  </custom>\n"
        "\n"
        "  <default>\n"
        '    <joint type="slide" limited="false"/>\n'
        '    <geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>\n'
        '    <motor ctrlrange="-1 1" gear="1"/>\n'
        '    <site type="cylinder" size="1.5 0.05" group="1"/>\n'
        "  </default>\n"
        "\n"
        "  <worldbody>\n"
        f'    <geom name="ground" type="plane" size="{half_size:g} {half_size:g} 0.1" '
        f'pos="{centre[0]:g} {centre[1]:g} -2"/>\n'
        f"{goal_sites}{bodies}"
        "  </worldbody>\n"
        "\n"
        "  <actuator>\n"
        f"{motors}"
        "  </actuator>\n"
        "</mujoco>\n"
    )
