"""Disturbance specs: parsing, every error, draws, gust statistics and field values."""

from __future__ import annotations

import json
import math
import pickle
import re

import numpy as np
import pytest

import harness.wind.spec as disturbance
from harness.wind import (
    DISTURBANCE_HELP,
    ConstantWind,
    DisturbanceError,
    DisturbanceSpec,
    GustWind,
    ShearWind,
    VortexWind,
    Wind,
    parse_disturbance,
)

KINDS = ["none", "constant", "random-constant", "gust", "shear", "vortex"]
EXAMPLES = [
    "none",
    "constant:2,2",
    "random-constant:max_speed=3",
    "random-constant:3,min_speed=1",
    "gust:sigma=0.5,tau=5,wx=2,wy=2",
    "shear:rate=0.02,wx=1",
    "vortex:90,80,strength=600,core=20",
]
POSITIONS = np.array([[0.0, 0.0], [90.0, 100.0], [185.0, 160.0]])


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


# --- parsing ------------------------------------------------------------------------------------


@pytest.mark.parametrize("text", EXAMPLES)
def test_canonical_text_round_trips(text: str) -> None:
    spec = parse_disturbance(text)
    again = parse_disturbance(spec.canonical)
    assert again == spec
    assert hash(again) == hash(spec)
    assert again.canonical == spec.canonical
    assert spec.text == text


def test_positional_and_keyword_forms_are_equal() -> None:
    assert parse_disturbance("constant:2,2") == parse_disturbance("constant:wx=2,wy=2")
    assert parse_disturbance("constant:2,wy=2") == parse_disturbance("constant:wy=2,wx=2")
    assert parse_disturbance(" Constant : 2 , 2 ") == parse_disturbance("constant:2,2")
    assert parse_disturbance("none:") == parse_disturbance("none")


def test_defaults_are_filled_in_positional_order() -> None:
    assert parse_disturbance("gust:0.5,5").params == {
        "sigma": 0.5,
        "tau": 5.0,
        "wx": 0.0,
        "wy": 0.0,
    }
    assert parse_disturbance("vortex:1,2,3,4").params == {
        "cx": 1.0,
        "cy": 2.0,
        "strength": 3.0,
        "core": 4.0,
        "wx": 0.0,
        "wy": 0.0,
    }
    assert parse_disturbance("constant:2e0,-1.5").params == {"wx": 2.0, "wy": -1.5}
    assert list(parse_disturbance("shear:wx=1,rate=0.1").params) == ["rate", "wx", "wy", "y0"]


KNOWN = "known: none, constant, random-constant, gust, shear, vortex; e.g. 'constant:2,2'"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("gusty", f"unknown disturbance 'gusty' ({KNOWN})"),
        ("gusty:1,2", f"unknown disturbance 'gusty' in 'gusty:1,2' ({KNOWN})"),
        ("", f"unknown disturbance '(empty)' ({KNOWN})"),
        (
            "constant",
            "disturbance 'constant': missing wx, wy (constant takes wx, wy; e.g. 'constant:2,2')",
        ),
        ("constant:2", "disturbance 'constant:2': missing wy"),
        ("constant:2,2,3", "too many arguments: 3 given, at most 2"),
        ("none:1", "too many arguments: 1 given, at most 0 (none takes no arguments"),
        ("constant:wx=2,wx=2", "argument 'wx' given twice"),
        ("constant:2,wx=2", "argument 'wx' given twice"),
        ("constant:wz=1,wy=2", "unknown argument 'wz'"),
        ("constant:a,2", "wx must be a number; got 'a'"),
        ("constant:2,=3", "unknown argument ''"),
        ("constant:nan,2", "wx must be finite; got 'nan'"),
        ("constant:2,-inf", "wy must be finite; got '-inf'"),
        ("constant:2,,2", "argument 2 is empty"),
        ("constant:2,2,", "argument 3 is empty"),
        ("constant:wx=1,2", "positional argument '2' after a key=value one"),
        ("random-constant", "missing max_speed"),
        ("random-constant:max_speed=-1", "max_speed must be >= 0; got -1"),
        ("random-constant:3,min_speed=4", "min_speed 4 exceeds max_speed 3"),
        ("gust:sigma=-0.1,tau=1", "sigma must be >= 0; got -0.1"),
        ("gust:sigma=0.1,tau=-1", "tau must be > 0; got -1"),
        ("gust:sigma=0.1,tau=0", "tau must be > 0; got 0"),
        ("gust:sigma=0.1", "missing tau (gust takes sigma, tau, wx=0, wy=0"),
        ("vortex:0,0,1,0", "core must be > 0; got 0"),
        ("shear", "missing rate"),
    ],
)
def test_every_error_names_the_spec_the_problem_and_the_fix(text: str, message: str) -> None:
    with pytest.raises(DisturbanceError) as error:
        parse_disturbance(text)
    assert message in str(error.value)
    assert "\n" not in str(error.value)
    assert "e.g. '" in str(error.value)
    assert isinstance(error.value, ValueError)


def test_non_text_is_rejected() -> None:
    with pytest.raises(DisturbanceError, match="must be text like 'constant:2,2'; got float"):
        parse_disturbance(2.0)  # type: ignore[arg-type]


def test_help_and_docs_list_every_kind_with_its_defaults() -> None:
    for kind in KINDS:
        assert kind in DISTURBANCE_HELP
        if kind == "none":
            continue
        signature = disturbance._KINDS[kind].signature
        assert f"{kind}:{signature.replace(' ', '')}" in DISTURBANCE_HELP
        for part in signature.split(", "):
            assert re.search(rf"\b{re.escape(part)}\b", disturbance.__doc__), (kind, part)
    assert tuple(disturbance._KINDS) == tuple(KINDS)


def test_draw_needs_a_generator() -> None:
    with pytest.raises(DisturbanceError, match=re.escape("pass numpy.random.default_rng")):
        parse_disturbance("constant:2,2").draw(42)  # type: ignore[arg-type]


# --- drawn winds ------------------------------------------------------------------------------


@pytest.mark.parametrize("text", EXAMPLES)
def test_every_wind_is_json_describable_picklable_and_shaped(text: str) -> None:
    wind = parse_disturbance(text).draw(rng())
    assert isinstance(wind, Wind)
    description = wind.describe()
    assert json.loads(json.dumps(description, allow_nan=False)) == description
    assert description["kind"] == parse_disturbance(text).kind
    velocity = wind.velocity(0.0, POSITIONS)
    assert velocity.shape == (3, 2) and np.all(np.isfinite(velocity))
    wind.advance(0.0, 0.01)
    assert wind.velocity(0.01, POSITIONS[:1]).shape == (1, 2)
    assert wind.velocity(0.01, np.empty((0, 2))).shape == (0, 2)
    restored = pickle.loads(pickle.dumps(wind))
    np.testing.assert_array_equal(
        restored.velocity(0.01, POSITIONS), wind.velocity(0.01, POSITIONS)
    )
    with pytest.raises(DisturbanceError, match=r"shape \(n_robots, 2\); got shape \(3,\)"):
        wind.velocity(0.0, np.zeros(3))


def test_returned_velocity_is_a_fresh_array() -> None:
    wind = parse_disturbance("constant:2,2").draw(rng())
    wind.velocity(0.0, POSITIONS)[:] = 99.0
    np.testing.assert_array_equal(wind.velocity(0.0, POSITIONS), np.full((3, 2), 2.0))


def test_none_and_constant() -> None:
    assert parse_disturbance("none").draw(rng()).describe() == {
        "kind": "none",
        "wx": 0.0,
        "wy": 0.0,
    }
    wind = parse_disturbance("constant:2,-1").draw(rng())
    assert wind == ConstantWind(2.0, -1.0)
    assert wind.describe() == {"kind": "constant", "wx": 2.0, "wy": -1.0}
    np.testing.assert_array_equal(wind.velocity(5.0, POSITIONS), [[2.0, -1.0]] * 3)


def test_deterministic_kinds_draw_nothing_from_rng() -> None:
    generator = rng(3)
    for text in ["none", "constant:1,2", "shear:0.1", "vortex:0,0,1,1"]:
        parse_disturbance(text).draw(generator)
    assert generator.random() == rng(3).random()


def test_random_constant_statistics() -> None:
    spec = parse_disturbance("random-constant:max_speed=3")
    generator = rng(11)
    described = [spec.draw(generator).describe() for _ in range(4000)]
    speeds = np.array([d["speed"] for d in described])
    directions = np.array([d["direction"] for d in described])
    vectors = np.array([[d["wx"], d["wy"]] for d in described])
    assert np.all((speeds >= 0) & (speeds <= 3.0))
    np.testing.assert_allclose(np.hypot(vectors[:, 0], vectors[:, 1]), speeds, atol=1e-12)
    assert np.all((directions >= 0) & (directions < 2 * math.pi))
    # speed uniform on [0, 3]: mean 1.5, std 3 / sqrt(12)
    assert speeds.mean() == pytest.approx(1.5, abs=0.05)
    assert speeds.std() == pytest.approx(3 / math.sqrt(12), abs=0.05)
    # direction uniform: every octant about 1/8, mean resultant length about 0
    counts = np.histogram(directions, bins=8, range=(0, 2 * math.pi))[0]
    assert np.all(np.abs(counts / len(directions) - 1 / 8) < 0.025)
    assert abs(np.exp(1j * directions).mean()) < 0.05
    assert described[0]["max_speed"] == 3.0 and described[0]["kind"] == "random-constant"


def test_random_constant_with_a_fixed_speed() -> None:
    spec = parse_disturbance("random-constant:max_speed=2,min_speed=2")
    for seed in range(20):
        wind = spec.draw(rng(seed))
        assert math.hypot(wind.wx, wind.wy) == pytest.approx(2.0)


@pytest.mark.parametrize("text", ["random-constant:max_speed=3", "gust:0.5,2,wx=1"])
def test_same_rng_gives_the_same_draws(text: str) -> None:
    spec = parse_disturbance(text)
    first, second, other = spec.draw(rng(5)), spec.draw(rng(5)), spec.draw(rng(6))
    assert first.describe() == second.describe() != other.describe()
    sequences = []
    for wind in (first, second, other):
        sequence = []
        for step in range(50):
            wind.advance(step * 0.1, 0.1)
            sequence.append(wind.velocity(0.0, POSITIONS[:1])[0].tolist())
        sequences.append(sequence)
    assert sequences[0] == sequences[1]
    if spec.kind == "gust":
        assert sequences[0] != sequences[2]


def test_gust_seed_reproduces_the_sequence() -> None:
    wind = parse_disturbance("gust:0.5,2").draw(rng(1))
    twin = GustWind(sigma=0.5, tau=2.0, wx=0.0, wy=0.0, seed=wind.describe()["seed"])
    for step in range(20):
        wind.advance(step * 0.05, 0.05)
        twin.advance(step * 0.05, 0.05)
    np.testing.assert_array_equal(wind.velocity(1.0, POSITIONS), twin.velocity(1.0, POSITIONS))
    assert wind.time == pytest.approx(1.0)


def gust_series(sigma: float, tau: float, dt: float, steps: int, seed: int) -> np.ndarray:
    wind = GustWind(sigma=sigma, tau=tau, wx=2.0, wy=-1.0, seed=seed)
    series = np.empty((steps, 2))
    time = 0.0
    for step in range(steps):
        series[step] = wind.velocity(time, POSITIONS[:1])[0]
        wind.advance(time, dt)
        time += dt
    return series


@pytest.mark.parametrize("dt", [0.05, 0.5])
def test_gust_is_a_stationary_ou_process(dt: float) -> None:
    sigma, tau = 0.5, 2.0
    steps = int(4000 / dt) if dt >= 0.5 else 80_000  # 4000 s = 2000 tau
    series = gust_series(sigma, tau, dt, steps, seed=123)
    # mean: standard error about sigma * sqrt(2 tau / T) = 0.016
    np.testing.assert_allclose(series.mean(axis=0), [2.0, -1.0], atol=0.06)
    np.testing.assert_allclose(series.std(axis=0), sigma, rtol=0.06)
    centred = series - series.mean(axis=0)
    for lag_time in (tau / 2, tau, 2 * tau):
        lag = round(lag_time / dt)
        correlation = (centred[:-lag] * centred[lag:]).mean(axis=0) / centred.var(axis=0)
        np.testing.assert_allclose(correlation, math.exp(-lag * dt / tau), atol=0.05)
    # the two axes are independent
    assert abs(np.corrcoef(series[:, 0], series[:, 1])[0, 1]) < 0.06


def test_gust_starts_from_its_stationary_distribution() -> None:
    starts = np.array(
        [
            GustWind(sigma=0.5, tau=2.0, wx=2.0, wy=-1.0, seed=seed).velocity(0.0, POSITIONS[:1])[0]
            for seed in range(3000)
        ]
    )
    np.testing.assert_allclose(starts.mean(axis=0), [2.0, -1.0], atol=0.04)
    np.testing.assert_allclose(starts.std(axis=0), 0.5, rtol=0.06)


def test_gust_exact_step() -> None:
    # with sigma = 0 the state is the mean; dt = 0 changes nothing
    calm = GustWind(sigma=0.0, tau=1.0, wx=2.0, wy=2.0, seed=0)
    calm.advance(0.0, 0.3)
    np.testing.assert_array_equal(calm.velocity(0.3, POSITIONS[:1]), [[2.0, 2.0]])
    wind = GustWind(sigma=1.0, tau=1.0, wx=0.0, wy=0.0, seed=9)
    before = wind.velocity(0.0, POSITIONS[:1])
    wind.advance(0.0, 0.0)
    np.testing.assert_array_equal(wind.velocity(0.0, POSITIONS[:1]), before)
    # the one-step conditional mean is state * exp(-dt / tau)
    dt, tau = 0.7, 2.0
    ends = []
    for seed in range(4000):
        gust = GustWind(sigma=0.5, tau=tau, wx=0.0, wy=0.0, seed=seed)
        gust._state[:] = [1.0, -1.0]
        gust.advance(0.0, dt)
        ends.append(gust.velocity(dt, POSITIONS[:1])[0])
    ends = np.array(ends)
    np.testing.assert_allclose(
        ends.mean(axis=0), np.array([1.0, -1.0]) * math.exp(-dt / tau), atol=0.02
    )
    np.testing.assert_allclose(
        ends.std(axis=0), 0.5 * math.sqrt(1 - math.exp(-2 * dt / tau)), rtol=0.06
    )


def test_gust_refuses_to_skip_or_repeat_time() -> None:
    wind = GustWind(sigma=0.5, tau=2.0, wx=0.0, wy=0.0, seed=0)
    wind.advance(0.0, 0.1)
    message = "time 0.0 does not continue the process at 0.1"
    with pytest.raises(DisturbanceError, match=re.escape(message)):
        wind.advance(0.0, 0.1)
    with pytest.raises(DisturbanceError, match=re.escape("dt must be finite and >= 0; got -0.1")):
        wind.advance(0.1, -0.1)


def test_shear_values_at_known_points() -> None:
    wind = parse_disturbance("shear:rate=0.02,wx=1,wy=0.5,y0=10").draw(rng())
    assert wind == ShearWind(rate=0.02, wx=1.0, wy=0.5, y0=10.0)
    np.testing.assert_allclose(
        wind.velocity(0.0, np.array([[0.0, 10.0], [50.0, 110.0], [-3.0, -40.0]])),
        [[1.0, 0.5], [3.0, 0.5], [0.0, 0.5]],
    )


def test_vortex_values_at_known_points() -> None:
    strength, core = 600.0, 20.0
    wind = parse_disturbance(f"vortex:90,80,strength={strength},core={core},wx=1").draw(rng())
    assert wind == VortexWind(90.0, 80.0, strength, core, wx=1.0)
    centre = np.array([90.0, 80.0])
    # the centre moves with the base wind only
    np.testing.assert_allclose(wind.velocity(0.0, centre[None]), [[1.0, 0.0]], atol=1e-12)
    # at r = core, above the centre: tangential speed Gamma / (2 pi r_c) (1 - 1/e), towards -x
    speed = strength / (2 * math.pi * core) * (1 - math.exp(-1))
    np.testing.assert_allclose(
        wind.velocity(0.0, (centre + [0.0, core])[None]), [[1.0 - speed, 0.0]], rtol=1e-12
    )
    # to the right of the centre it turns towards +y (counter-clockwise)
    np.testing.assert_allclose(
        wind.velocity(0.0, (centre + [core, 0.0])[None]), [[1.0, speed]], rtol=1e-12
    )
    # far away it is a point vortex Gamma / (2 pi r)
    far = wind.velocity(0.0, (centre + [0.0, 2000.0])[None])[0]
    assert far[0] - 1.0 == pytest.approx(-strength / (2 * math.pi * 2000.0), rel=1e-12)
    # the flow is tangential: no radial component
    offsets = np.random.default_rng(0).normal(0, 30, (50, 2))
    velocity = wind.velocity(0.0, centre + offsets) - [1.0, 0.0]
    np.testing.assert_allclose(np.sum(velocity * offsets, axis=1), 0.0, atol=1e-9)


def test_vortex_is_smooth_through_its_centre() -> None:
    wind = VortexWind(0.0, 0.0, strength=100.0, core=1.0)
    radii = np.geomspace(1e-10, 1e-2, 200)
    speeds = wind.velocity(0.0, np.column_stack([radii, np.zeros_like(radii)]))[:, 1]
    # v_theta(r) ~ Gamma r / (2 pi r_c^2) near the centre
    np.testing.assert_allclose(speeds, 100.0 * radii / (2 * math.pi), rtol=1e-4)
    assert np.all(np.diff(speeds) > 0)


def test_spec_fields() -> None:
    spec = parse_disturbance("constant:2,2")
    assert isinstance(spec, DisturbanceSpec)
    assert (spec.text, spec.kind, spec.params) == (
        "constant:2,2",
        "constant",
        {"wx": 2.0, "wy": 2.0},
    )
    assert pickle.loads(pickle.dumps(spec)) == spec


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("vortex:90,80,600,1e-200", "core = 1e-200 m is out of range: core >= 0.001 m"),
        ("vortex:90,80,0,1e-200", "core = 1e-200 m is out of range"),
        ("vortex:90,80,1e6,20", "peak speed 0.638 |strength| / (2 pi core) = 5.08e+03 m/s"),
        ("vortex:1e300,80,600,20", "cx = 1e+300 m is out of range: |cx| <= 1e+06 m"),
        ("shear:rate=1e300", "rate = 1e+300 1/s is out of range: |rate| <= 10 1/s"),
        ("shear:rate=-11", "rate = -11 1/s is out of range"),
        ("shear:0.1,y0=-2e6", "y0 = -2e+06 m is out of range"),
        ("constant:1e300,0", "wx = 1e+300 m/s is out of range: |wx| <= 200 m/s"),
        ("constant:0,-201", "wy = -201 m/s is out of range"),
        ("random-constant:max_speed=1e9", "max_speed = 1e+09 m/s is out of range"),
        ("gust:1e300,5", "sigma = 1e+300 m/s is out of range"),
        ("gust:0.5,5,wx=1e3", "wx = 1000 m/s is out of range"),
    ],
)
def test_values_that_would_overflow_the_physics_are_refused_with_their_range(
    text: str, message: str
) -> None:
    with pytest.raises(DisturbanceError) as error:
        parse_disturbance(text)
    assert message in str(error.value)
    assert "\n" not in str(error.value) and "e.g. '" in str(error.value)


@pytest.mark.parametrize(
    "text",
    [
        "constant:200,-200",
        "shear:rate=10,wx=1,y0=1e6",
        "shear:-10",
        "vortex:90,80,strength=1e4,core=20",  # peak 50.8 m/s
        "vortex:0,0,0,0.001",
        "gust:200,1e-300",  # tau is checked against the scenario's timestep when a run starts
    ],
)
def test_the_edges_of_the_ranges_parse_and_give_finite_wind(text: str) -> None:
    wind = parse_disturbance(text).draw(rng())
    far = np.array([[0.0, 0.0], [185.0, 160.0], [-1e7, 1e7], [1e9, -1e9]])
    for step in range(3):
        assert np.all(np.isfinite(wind.velocity(0.01 * step, far)))
        wind.advance(0.01 * step, 0.01)


@pytest.mark.parametrize(
    ("wind", "message"),
    [
        ("vortex:90,80,600,1e-200", "core = 1e-200 m is out of range: core >= 0.001 m"),
        ("shear:rate=1e300", "rate = 1e+300 1/s is out of range: |rate| <= 10 1/s"),
        ("gust:0.5,1e-9", "gust tau = 1e-09 s is out of range for scenario 'paper_three_robots'"),
        ("gust:0.5,0.005,wx=2", "tau >= its physics timestep 0.01 s"),
    ],
)
def test_mtepp_run_refuses_such_winds_before_running(wind: str, message: str, capsys) -> None:
    from harness.cli import main

    status = main(["run", "models/paper_three_robots.xml", "--wind", wind, "--duration", "1"])
    captured = capsys.readouterr()
    assert status == 2
    assert message in captured.err and captured.err.startswith("mtepp: error: ")
    assert captured.err.count("\n") == 1
    assert "Traceback" not in captured.out + captured.err and "J_team" not in captured.out
