"""The scenario checker: one test per error and warning of ``mtepp validate``, the shipped models,
the paper's problem, and the parameter table of ``models/README.md`` against the code."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import harness.scenario.loader as scenario_module
import harness.scenario.markup as markup
from harness.cli import main
from harness.scenario import (
    CONTROL_PERIOD,
    NUMERICS,
    RANGES,
    ScenarioError,
    check_scenario,
    load_scenario,
)

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").glob("*.xml"))

# Two robots, every convention followed: no findings at all.
BASE = """<mujoco model="two">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>
  <custom>
    <numeric name="mtepp_safety_distance" data="30"/>
    <text name="mtepp_wind" data="constant:1,0"/>
  </custom>
  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="1" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
  </default>
  <worldbody>
    <site name="goal_1" pos="100 0 0"/>
    <site name="goal_2" pos="100 100 0"/>
    <body name="robot_1" pos="0 0 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1"/>
    </body>
    <body name="robot_2" pos="0 100 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="robot_1_ux" joint="robot_1_x"/>
    <motor name="robot_1_uy" joint="robot_1_y"/>
    <motor name="robot_2_ux" joint="robot_2_x"/>
    <motor name="robot_2_uy" joint="robot_2_y"/>
  </actuator>
</mujoco>
"""

ROBOT_2_BODY = """    <body name="robot_2" pos="0 100 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2"/>
    </body>
"""


def edit(*replacements: tuple[str, str], text: str = BASE) -> str:
    """``text`` with each ``(old, new)`` replaced once; ``old`` must occur."""
    for old, new in replacements:
        assert old in text, f"test bug: {old!r} not in the scenario"
        text = text.replace(old, new, 1)
    return text


def custom(*lines: str) -> tuple[str, str]:
    """A replacement that adds ``lines`` to ``<custom>``."""
    return ("  </custom>", "".join(f"    {line}\n" for line in lines) + "  </custom>")


@pytest.fixture
def validate(tmp_path, capsys):
    """Write a scenario, run ``mtepp validate`` on it: ``(status, stdout, stderr)``."""

    def run(text: str, name: str = "scenario.xml") -> tuple[int, str, str]:
        path = tmp_path / name
        path.write_text(text)
        capsys.readouterr()
        status = main(["validate", str(path)])
        out, err = capsys.readouterr()
        assert "Traceback" not in out + err
        return status, out, err

    return run


def assert_error(result: tuple[int, str, str], *fragments: str) -> str:
    """Exit status 2 and one stderr line holding every fragment; returns that line."""
    status, _, err = result
    assert status == 2, err
    lines = [line for line in err.splitlines() if all(f in line for f in fragments)]
    assert lines, f"no error line with {fragments} in:\n{err}"
    assert "error:" in lines[0]
    return lines[0]


def assert_warning(result: tuple[int, str, str], *fragments: str) -> str:
    """Exit status 0 and one warning line holding every fragment."""
    status, out, err = result
    assert status == 0, err
    lines = [line for line in out.splitlines() if all(f in line for f in fragments)]
    assert lines, f"no warning line with {fragments} in:\n{out}"
    assert "warning:" in lines[0]
    return lines[0]


# --------------------------------------------------------------------------------------------
# the reference file


def test_base_scenario_has_no_findings(tmp_path):
    path = tmp_path / "base.xml"
    path.write_text(BASE)
    assert check_scenario(path) == []
    loaded = load_scenario(path)
    np.testing.assert_array_equal(loaded.problem.starts, [[0, 0], [0, 100]])
    np.testing.assert_array_equal(loaded.problem.goals, [[100, 0], [100, 100]])
    assert loaded.wind == "constant:1,0"


def test_missing_file_is_an_error(validate, tmp_path, capsys):
    status = main(["validate", str(tmp_path / "nowhere.xml")])
    err = capsys.readouterr().err
    assert status == 2
    assert "nowhere.xml" in err and "no such file" in err


# --------------------------------------------------------------------------------------------
# markup


def test_unparsable_xml_names_line_and_column(validate):
    text = edit(('<body name="robot_2" pos="0 100 0">', '<body name="robot_2" pos="0 100 0" &>'))
    line = assert_error(validate(text), "unparsable XML", "line 20, column 40")
    assert "not well-formed" in line and "fix the markup" in line


def test_unclosed_element_is_unparsable(validate):
    text = edit(('<site name="goal_2" pos="100 100 0"/>', '<site name="goal_2" pos="100 100 0">'))
    assert_error(validate(text), "unparsable XML", "line 25", "mismatched tag")


def test_truncated_xml_is_unparsable(validate):
    assert_error(validate(BASE[: len(BASE) // 2]), "unparsable XML", "line")


def test_root_must_be_mujoco(validate):
    text = BASE.replace("<mujoco ", "<robot ", 1).replace("</mujoco>", "</robot>")
    assert_error(validate(text), "root element is <robot>", "expected <mujoco>")


def test_mujoco_errors_become_findings(validate):
    text = edit(('<site name="goal_2"', '<site name="goal_1"'))
    assert_error(validate(text), "mujoco:", "repeated name 'goal_1'", "line")


def test_unknown_mujoco_attribute_is_reported(validate):
    assert_error(
        validate(edit(('<geom name="robot_1"/>', '<geom name="robot_1" junk="1"/>'))),
        "mujoco:",
        "junk",
    )


# --------------------------------------------------------------------------------------------
# robots


def test_no_robots(validate):
    text = edit(
        ('<body name="robot_1"', '<body name="rover_1"'),
        ('<body name="robot_2"', '<body name="rover_2"'),
    )
    assert_error(validate(text), "worldbody", "no robots", "robot_1, robot_2")


def test_robot_without_goal_site(validate):
    line = assert_error(
        validate(edit(('<site name="goal_2" pos="100 100 0"/>', ""))),
        "robot_2",
        "no goal site 'goal_2'",
    )
    assert '<site name="goal_2" pos="x y 0"/>' in line


def test_goal_site_on_a_moving_body(validate):
    text = edit(
        ('<site name="goal_2" pos="100 100 0"/>', ""),
        ('<geom name="robot_1"/>', '<geom name="robot_1"/><site name="goal_2" pos="1 0 0"/>'),
    )
    assert_error(validate(text), "site 'goal_2'", "moving body", "worldbody")


@pytest.mark.parametrize("axis", ["x", "y"])
def test_robot_without_joint(validate, axis):
    axis_text = "1 0 0" if axis == "x" else "0 1 0"
    text = edit(
        (f'<joint name="robot_2_{axis}" axis="{axis_text}"/>', ""),
        (f'<motor name="robot_2_u{axis}" joint="robot_2_{axis}"/>', ""),
    )
    line = assert_error(validate(text), "robot_2:", f"no joint 'robot_2_{axis}'")
    assert 'type="slide"' in line
    _status, _, err = validate(text)
    assert "extra joints" not in err


def test_a_bad_joint_is_not_also_an_extra_joint(validate):
    text = edit(
        (
            '<joint name="robot_1_x" axis="1 0 0"/>',
            '<joint name="robot_1_x" type="hinge" axis="1 0 0"/>',
        )
    )
    status, _, err = validate(text)
    assert status == 2 and "extra joints" not in err


def test_robot_without_actuator(validate):
    text = edit(('<motor name="robot_1_uy" joint="robot_1_y"/>', ""))
    line = assert_error(validate(text), "robot_1:", "no actuator 'robot_1_uy'")
    assert '<motor name="robot_1_uy" joint="robot_1_y"' in line


def test_joint_must_be_slide(validate):
    text = edit(
        (
            '<joint name="robot_1_x" axis="1 0 0"/>',
            '<joint name="robot_1_x" type="hinge" axis="1 0 0"/>',
        )
    )
    assert_error(validate(text), "joint 'robot_1_x'", 'type="slide"')


@pytest.mark.parametrize("axis", ["0 1 0", "-1 0 0", "1 1 0"])
def test_joint_on_the_wrong_axis(validate, axis):
    text = edit(
        ('<joint name="robot_1_x" axis="1 0 0"/>', f'<joint name="robot_1_x" axis="{axis}"/>')
    )
    assert_error(validate(text), "joint 'robot_1_x'", "expected the world x axis", 'axis="1 0 0"')


def test_joint_axis_is_checked_in_the_world_frame(validate):
    # a body turned by 90 degrees about z: its local x axis is the world y axis
    text = edit(
        ('<body name="robot_1" pos="0 0 0">', '<body name="robot_1" pos="0 0 0" euler="0 0 90">')
    )
    assert_error(validate(text), "joint 'robot_1_x'", "in the world", "x axis")


def test_joint_with_a_ref_is_an_error(validate):
    text = edit(
        ('<joint name="robot_1_x" axis="1 0 0"/>', '<joint name="robot_1_x" axis="1 0 0" ref="5"/>')
    )
    assert_error(validate(text), "joint 'robot_1_x'", "ref", "remove ref")


def test_joint_not_in_the_robot_body(validate):
    text = edit(
        ('<joint name="robot_1_y" axis="0 1 0"/>', ""),
        (
            "  </worldbody>",
            '    <body name="cart" pos="0 -50 0"><joint name="robot_1_y" axis="0 1 0"/>'
            "<geom/></body>\n  </worldbody>",
        ),
    )
    assert_error(validate(text), "joint 'robot_1_y'", "not in body 'robot_1'", "move it there")


def test_extra_joint(validate):
    text = edit(
        (
            '<joint name="robot_1_y" axis="0 1 0"/>',
            '<joint name="robot_1_y" axis="0 1 0"/><joint name="robot_1_z" axis="0 0 1"/>',
        )
    )
    assert_error(validate(text), "robot_1:", "extra joints ['robot_1_z']", "exactly the two")


def test_nested_robot_body(validate):
    text = edit(
        (ROBOT_2_BODY, ""),
        ('<geom name="robot_1"/>', '<geom name="robot_1"/>\n' + ROBOT_2_BODY),
    )
    assert_error(validate(text), "robot_2:", "direct child of <worldbody>")


def test_actuator_on_the_wrong_joint(validate):
    text = edit(
        (
            '<motor name="robot_1_ux" joint="robot_1_x"/>',
            '<motor name="robot_1_ux" joint="robot_1_y"/>',
        )
    )
    assert_error(
        validate(text),
        "actuator 'robot_1_ux'",
        "must act on joint 'robot_1_x'",
        'joint="robot_1_x"',
    )


def test_foreign_actuator_on_a_robot_joint(validate):
    text = edit(("  </actuator>", '    <motor name="boost" joint="robot_2_x"/>\n  </actuator>'))
    assert_error(validate(text), "actuator 'boost'", "drives a joint of robot_2", "remove it")


@pytest.mark.parametrize(
    "element",
    [
        '<position name="robot_1_ux" joint="robot_1_x" kp="10" ctrlrange="-1 1"/>',
        '<velocity name="robot_1_ux" joint="robot_1_x" kv="10" ctrlrange="-1 1"/>',
        '<general name="robot_1_ux" joint="robot_1_x" gainprm="2" ctrlrange="-1 1"/>',
    ],
)
def test_actuator_must_be_a_plain_motor(validate, element):
    text = edit(('<motor name="robot_1_ux" joint="robot_1_x"/>', element))
    assert_error(validate(text), "actuator 'robot_1_ux'", "plain <motor>")


@pytest.mark.parametrize("ctrlrange", ['ctrlrange="0 0"', 'ctrllimited="false"'])
def test_missing_ctrlrange(validate, ctrlrange):
    text = edit(
        (
            '<motor name="robot_1_ux" joint="robot_1_x"/>',
            f'<motor name="robot_1_ux" joint="robot_1_x" {ctrlrange}/>',
        )
    )
    assert_error(validate(text), "actuator 'robot_1_ux'", "no valid ctrlrange", 'ctrlrange="-1 1"')


def test_reversed_ctrlrange_is_not_silently_ignored(validate):
    text = edit(
        (
            '<motor name="robot_1_ux" joint="robot_1_x"/>',
            '<motor name="robot_1_ux" joint="robot_1_x" ctrlrange="1 -1"/>',
        )
    )
    assert_error(validate(text), "actuator 'robot_1_ux'", 'MuJoCo ignores ctrlrange="1 -1"')


@pytest.mark.parametrize(
    ("ctrlrange", "fix"), [("-1 2", "-2 2"), ("0 1", "-1 1"), ("-1 0", "-1 1")]
)
def test_asymmetric_ctrlrange(validate, ctrlrange, fix):
    text = edit(
        (
            '<motor name="robot_1_ux" joint="robot_1_x"/>',
            f'<motor name="robot_1_ux" joint="robot_1_x" ctrlrange="{ctrlrange}"/>',
        )
    )
    assert_error(validate(text), "actuator 'robot_1_ux'", "not symmetric", f'ctrlrange="{fix}"')


@pytest.mark.parametrize("gear", ["0", "-1"])
def test_non_positive_gear(validate, gear):
    text = edit(('<motor ctrlrange="-1 1" gear="1"/>', f'<motor ctrlrange="-1 1" gear="{gear}"/>'))
    assert_error(validate(text), "actuator 'robot_1_ux'", "gear must be positive", 'gear="1"')


def test_input_bound_and_gain_come_from_ctrlrange_gear_and_mass(tmp_path):
    """U_M is the ctrlrange, B_s = gear / (mass + armature), per robot and axis."""
    text = edit(
        (
            '<motor name="robot_1_ux" joint="robot_1_x"/>',
            '<motor name="robot_1_ux" joint="robot_1_x" ctrlrange="-2.5 2.5" gear="3"/>',
        ),
        (
            '<joint name="robot_2_y" axis="0 1 0"/>',
            '<joint name="robot_2_y" axis="0 1 0" armature="1"/>',
        ),
    )
    path = tmp_path / "bounds.xml"
    path.write_text(text)
    problem = load_scenario(path).problem
    np.testing.assert_allclose(problem.input_bound, [[2.5, 1], [1, 1]])
    np.testing.assert_allclose(problem.input_gain, [[3, 1], [1, 0.5]])


def test_forcerange_that_clips_the_input_is_an_error(validate):
    text = edit(
        (
            '<motor name="robot_1_ux" joint="robot_1_x"/>',
            '<motor name="robot_1_ux" joint="robot_1_x" forcerange="-0.5 0.5"/>',
        )
    )
    assert_error(
        validate(text), "actuator 'robot_1_ux'", "forcerange", "clips", "remove forcerange"
    )


def test_forcerange_that_does_not_clip_is_fine(validate):
    text = edit(
        (
            '<motor name="robot_1_ux" joint="robot_1_x"/>',
            '<motor name="robot_1_ux" joint="robot_1_x" forcerange="-2 2"/>',
        )
    )
    status, out, err = validate(text)
    assert status == 0 and err == "" and "warning" not in out


def test_zero_mass_is_reported_by_mujoco(validate):
    text = edit(('<geom name="robot_1"/>', '<geom name="robot_1" mass="0"/>'))
    assert_error(validate(text), "mujoco:", "mass", "line")


# --------------------------------------------------------------------------------------------
# parameters


def test_unknown_mtepp_numeric_suggests_the_closest_name(validate):
    line = assert_error(
        validate(edit(custom('<numeric name="mtepp_rh0" data="1"/>'))),
        "numeric 'mtepp_rh0'",
        "unknown mtepp parameter",
    )
    assert "did you mean 'mtepp_rho'?" in line


def test_unknown_mtepp_numeric_lists_the_known_names(validate):
    line = assert_error(
        validate(edit(custom('<numeric name="mtepp_speed" data="1"/>'))),
        "numeric 'mtepp_speed'",
        "unknown mtepp parameter",
    )
    for name in NUMERICS:
        assert name in line


def test_unknown_mtepp_text_suggests_the_closest_name(validate):
    text = edit(('<text name="mtepp_wind"', '<text name="mtepp_wnd"'))
    assert_error(validate(text), "text 'mtepp_wnd'", "did you mean 'mtepp_wind'?")


def test_other_numerics_are_left_alone(validate):
    status, _, err = validate(edit(custom('<numeric name="my_own_data" data="1 2 3"/>')))
    assert status == 0, err


def test_parameter_of_the_wrong_element_type(validate):
    assert_error(
        validate(edit(custom('<text name="mtepp_rho" data="1"/>'))),
        "text 'mtepp_rho'",
        '<numeric name="mtepp_rho"',
    )
    assert_error(
        validate(
            edit(
                (
                    '<text name="mtepp_wind" data="constant:1,0"/>',
                    '<numeric name="mtepp_wind" data="1 0"/>',
                )
            )
        ),
        "numeric 'mtepp_wind'",
        '<text name="mtepp_wind"',
    )


@pytest.mark.parametrize(
    ("name", "data", "expected"),
    [
        ("mtepp_rho", "1 2", "expects 1 value(s); got 2"),
        ("mtepp_repulsor_kappa", "0.95", "expects 2 value(s); got 1"),
        ("mtepp_repulsor_kappa", "0.95 0.2 0.1", "expects 2 value(s); got 3"),
        ("mtepp_energy_weight", "1 1 1", "expects 1 or 2 or 2*N = 4 value(s); got 3"),
        ("mtepp_robot_radius", "1 1 1", "expects 1 or N = 2 value(s); got 3"),
    ],
)
def test_wrong_value_counts(validate, name, data, expected):
    line = assert_error(
        validate(edit(custom(f'<numeric name="{name}" data="{data}"/>'))),
        f"numeric '{name}'",
        expected,
    )
    assert 'data="..."' in line


def test_per_robot_values_are_accepted(tmp_path):
    text = edit(
        custom(
            '<numeric name="mtepp_energy_weight" data="1 2 3 4"/>',
            '<numeric name="mtepp_robot_radius" data="1 2"/>',
        )
    )
    path = tmp_path / "per_robot.xml"
    path.write_text(text)
    problem = load_scenario(path).problem
    np.testing.assert_array_equal(problem.energy_weight, [[1, 2], [3, 4]])
    np.testing.assert_array_equal(problem.robot_radius, [1, 2])


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "Infinity", "NaN"])
def test_non_finite_numeric(validate, value):
    line = assert_error(
        validate(edit(custom(f'<numeric name="mtepp_rho" data="{value}"/>'))),
        '<numeric name="mtepp_rho">',
        "non-finite",
        "write a finite number",
    )
    assert "MuJoCo would accept it silently" in line


@pytest.mark.parametrize(
    ("old", "new", "element"),
    [
        (
            '<body name="robot_1" pos="0 0 0">',
            '<body name="robot_1" pos="nan 0 0">',
            '<body name="robot_1">',
        ),
        (
            '<body name="robot_1" pos="0 0 0">',
            '<body name="robot_1" pos="0 inf 0">',
            '<body name="robot_1">',
        ),
        (
            '<site name="goal_2" pos="100 100 0"/>',
            '<site name="goal_2" pos="100 -inf 0"/>',
            '<site name="goal_2">',
        ),
        ('<motor ctrlrange="-1 1" gear="1"/>', '<motor ctrlrange="-inf inf" gear="1"/>', "<motor>"),
        (
            '<geom type="sphere" size="1" mass="1"',
            '<geom type="sphere" size="1" mass="nan"',
            "<geom>",
        ),
        ('timestep="0.01"', 'timestep="nan"', "<option>"),
    ],
)
def test_non_finite_numbers_anywhere(validate, old, new, element):
    """MuJoCo reads nan/inf silently (NaN with only a printed warning); the checker rejects them."""
    line = assert_error(validate(edit((old, new))), element, "non-finite", "line")
    assert "scenario.xml line" in line


def test_a_joint_named_inf_is_not_a_number(validate):
    text = BASE.replace("robot_1_x", "inf")
    status, _, err = validate(text)
    assert status == 2 and "no joint 'robot_1_x'" in err
    assert "non-finite" not in err


@pytest.mark.parametrize("kappa", ["0.2 0.95", "0.95 0.95", "1.2 0.2", "0.95 -0.1", "0.95 0"])
def test_kappa_out_of_order(validate, kappa):
    line = assert_error(
        validate(edit(custom(f'<numeric name="mtepp_repulsor_kappa" data="{kappa}"/>'))),
        "numeric 'mtepp_repulsor_kappa'",
        "0 < kappa_2 < kappa_1 < 1",
    )
    assert 'data="0.95 0.2"' in line


@pytest.mark.parametrize(
    ("name", "data"),
    [
        ("mtepp_rho", "0"),
        ("mtepp_beta", "-1"),
        ("mtepp_safety_distance", "0"),
        ("mtepp_repulsor_delta", "-1"),
        ("mtepp_energy_weight", "1 0"),
    ],
)
def test_non_positive_parameters(validate, name, data):
    line = f'<numeric name="{name}" data="{data}"/>'
    given = '<numeric name="mtepp_safety_distance" data="30"/>'
    text = edit((given, line) if name == "mtepp_safety_distance" else custom(line))
    assert_error(validate(text), f"numeric '{name}'", "must be positive")


def test_negative_robot_radius(validate):
    assert_error(
        validate(edit(custom('<numeric name="mtepp_robot_radius" data="-1"/>'))),
        "numeric 'mtepp_robot_radius'",
        ">= 0",
    )


@pytest.mark.parametrize(
    "spec", ["breeze:2,2", "constant:2", "constant:2,x", "constant:2,nan", "gust:sigma=-1,tau=5"]
)
def test_bad_wind_spec(validate, spec):
    text = edit(('data="constant:1,0"', f'data="{spec}"'))
    assert_error(validate(text), "text 'mtepp_wind'")


@pytest.mark.parametrize(
    "spec",
    [
        "none",
        "constant:wx=2,wy=-1",
        "random-constant:max_speed=3",
        "gust:sigma=0.5,tau=5,wx=2,wy=2",
    ],
)
def test_good_wind_specs(validate, spec):
    status, _, err = validate(edit(('data="constant:1,0"', f'data="{spec}"')))
    assert status == 0, err


# --------------------------------------------------------------------------------------------
# geometry


def test_starts_closer_than_the_safety_distance(validate):
    text = edit(('<body name="robot_2" pos="0 100 0">', '<body name="robot_2" pos="0 29 0">'))
    line = assert_error(
        validate(text), "robot_1, robot_2", "start 29.00 m apart", "safety distance 30 m"
    )
    assert "centres" in line and "mtepp_safety_distance" in line


def test_start_separation_is_between_surfaces_when_robots_have_a_radius(validate):
    text = edit(custom('<numeric name="mtepp_robot_radius" data="40"/>'))
    line = assert_error(validate(text), "robot_1, robot_2", "start 20.00 m apart")
    assert "surfaces" in line


def test_goals_closer_than_twice_the_safety_distance_warn(validate):
    text = edit(('<site name="goal_2" pos="100 100 0"/>', '<site name="goal_2" pos="100 50 0"/>'))
    line = assert_warning(
        validate(text), "goal of robot_1, goal of robot_2", "50.00 m apart", "2 r_s = 60 m"
    )
    assert "well-separated goals" in line


# --------------------------------------------------------------------------------------------
# includes


def test_include_inside_the_folder_works(validate, tmp_path):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "goals.xml").write_text(
        '<mujoco><worldbody><site name="goal_2" pos="100 100 0"/></worldbody></mujoco>'
    )
    text = edit(
        ('<site name="goal_2" pos="100 100 0"/>', ""),
        ("  <worldbody>", '  <include file="parts/goals.xml"/>\n  <worldbody>'),
    )
    status, _, err = validate(text)
    assert status == 0, err


def test_include_leaving_the_folder(validate, tmp_path):
    text = edit(("  <worldbody>", '  <include file="../elsewhere.xml"/>\n  <worldbody>'))
    assert_error(
        validate(text),
        "include '../elsewhere.xml'",
        "leaves the scenario's folder",
        "keep included files beside the scenario",
    )


def test_absolute_include_leaves_the_folder(validate):
    text = edit(("  <worldbody>", '  <include file="/etc/hostname"/>\n  <worldbody>'))
    assert_error(validate(text), "include '/etc/hostname'", "leaves the scenario's folder")


def test_include_inside_an_include_leaving_the_folder(validate, tmp_path):
    (tmp_path / "inner.xml").write_text('<mujoco><include file="../../outside.xml"/></mujoco>')
    text = edit(("  <worldbody>", '  <include file="inner.xml"/>\n  <worldbody>'))
    assert_error(validate(text), "include '../../outside.xml'", "inner.xml line 1", "leaves")


def test_missing_include_file(validate):
    text = edit(("  <worldbody>", '  <include file="missing.xml"/>\n  <worldbody>'))
    assert_error(validate(text), "include 'missing.xml'", "no such file")


def test_include_without_a_file(validate):
    text = edit(("  <worldbody>", "  <include/>\n  <worldbody>"))
    assert_error(validate(text), "<include>", 'file="..."')


def test_non_finite_number_in_an_included_file(validate, tmp_path):
    (tmp_path / "goals.xml").write_text(
        '<mujoco><worldbody><site name="goal_2" pos="nan 100 0"/></worldbody></mujoco>'
    )
    text = edit(
        ('<site name="goal_2" pos="100 100 0"/>', ""),
        ("  <worldbody>", '  <include file="goals.xml"/>\n  <worldbody>'),
    )
    assert_error(validate(text), '<site name="goal_2"> (goals.xml line 1)', "non-finite")


def test_unparsable_included_file(validate, tmp_path):
    (tmp_path / "broken.xml").write_text("<mujoco><worldbody>\n</mujoco>")
    text = edit(("  <worldbody>", '  <include file="broken.xml"/>\n  <worldbody>'))
    assert_error(validate(text), "unparsable XML in broken.xml at line 2")


# --------------------------------------------------------------------------------------------
# options, passive forces and warnings


def test_non_rk4_integrator_warns(validate):
    text = edit(('integrator="RK4"', 'integrator="Euler"'))
    assert_warning(validate(text), "option", "not RK4", 'integrator="RK4"')


@pytest.mark.parametrize("timestep", ["0", "-0.01"])
def test_non_positive_timestep(validate, timestep):
    text = edit(('timestep="0.01"', f'timestep="{timestep}"'))
    assert_error(validate(text), "option", "timestep must be positive")


def test_gravity_in_the_plane_is_an_error(validate):
    text = edit(('gravity="0 0 0"', 'gravity="0 -9.81 0"'))
    assert_error(validate(text), "option", "gravity", "in the plane", 'gravity="0 0 0"')


def test_gravity_along_z_is_allowed(validate):
    assert validate(edit(('gravity="0 0 0"', 'gravity="0 0 -9.81"')))[0] == 0


def test_colliding_geoms_warn(validate):
    text = edit(('<geom name="robot_1"/>', '<geom name="robot_1" contype="1" conaffinity="1"/>'))
    assert_warning(validate(text), "robot_1:", "collide physically", 'contype="0"')


@pytest.mark.parametrize("attribute", ["damping", "stiffness", "frictionloss"])
def test_passive_joint_forces_are_errors(validate, attribute):
    text = edit(
        (
            '<joint name="robot_1_x" axis="1 0 0"/>',
            f'<joint name="robot_1_x" axis="1 0 0" {attribute}="0.5"/>',
        )
    )
    assert_error(validate(text), "robot_1:", f"joint {attribute} is not zero", f'{attribute}="0"')


def test_limited_joint_is_an_error(validate):
    text = edit(
        (
            '<joint name="robot_1_x" axis="1 0 0"/>',
            '<joint name="robot_1_x" axis="1 0 0" limited="true" range="-10 10"/>',
        )
    )
    assert_error(validate(text), "robot_1:", "limited", 'limited="false"')


def test_mujoco_warnings_are_collected_not_logged(tmp_path, monkeypatch):
    """MuJoCo would print its warnings and write MUJOCO_LOG.TXT into the working folder."""
    import mujoco

    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string(BASE)
    data = mujoco.MjData(model)
    data.qpos[0] = np.nan
    previous = mujoco.get_mju_user_warning()
    with scenario_module._mujoco_warnings() as messages:
        mujoco.mj_step(model, data)
    assert mujoco.get_mju_user_warning() is previous
    assert any("QPOS" in m for m in messages)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_mujoco_compile_warnings_become_findings(validate):
    """An axis of 1e300 overflows when MuJoCo normalises it: MuJoCo warns, the checker reports."""
    text = edit(
        ('<joint name="robot_1_x" axis="1 0 0"/>', '<joint name="robot_1_x" axis="1e300 0 0"/>')
    )
    status, out, err = validate(text)
    assert status == 2
    assert "warning: mujoco: MuJoCo warns:" in out
    assert "joint 'robot_1_x'" in err


def test_far_away_positions_are_an_error(validate):
    text = edit(('<site name="goal_2" pos="100 100 0"/>', '<site name="goal_2" pos="1e12 100 0"/>'))
    assert_error(validate(text), "site 'goal_2'", "farther than 1e+09 m", "near the origin")


def test_a_bug_in_the_checker_is_not_swallowed(tmp_path, monkeypatch):
    """MuJoCo's errors become findings; the checker's own exceptions propagate."""

    def broken(problem, found):
        raise RuntimeError("checker bug")

    monkeypatch.setattr(scenario_module, "_check_geometry", broken)
    path = tmp_path / "s.xml"
    path.write_text(BASE)
    with pytest.raises(RuntimeError, match="checker bug"):
        check_scenario(path)


def test_load_scenario_raises_with_every_error(tmp_path):
    text = edit(
        ('<site name="goal_2" pos="100 100 0"/>', ""),
        ('<motor name="robot_1_uy" joint="robot_1_y"/>', ""),
    )
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "2 error(s)" in str(info.value)
    assert "goal_2" in str(info.value) and "robot_1_uy" in str(info.value)


# --------------------------------------------------------------------------------------------
# the shipped scenarios


@pytest.mark.parametrize("path", MODELS, ids=[p.name for p in MODELS])
def test_every_shipped_scenario_passes(path, capsys):
    assert main(["validate", str(path)]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "warning" not in out
    assert [f for f in check_scenario(path) if f.severity == "error"] == []


def test_every_shipped_scenario_has_a_header_comment():
    for path in MODELS:
        assert path.read_text().lstrip().startswith("<!--"), path.name


def test_paper_scenario_is_section_v():
    problem = load_scenario(ROOT / "models" / "paper_three_robots.xml").problem
    np.testing.assert_array_equal(problem.starts, [[185, 160], [0, 160], [90, 150]])
    np.testing.assert_array_equal(problem.goals, [[0, 0], [185, 0], [0, 60]])
    np.testing.assert_array_equal(problem.input_bound, np.ones((3, 2)))
    np.testing.assert_array_equal(problem.input_gain, np.ones((3, 2)))
    np.testing.assert_array_equal(problem.energy_weight, np.ones((3, 2)))
    np.testing.assert_array_equal(problem.robot_radius, np.zeros(3))
    assert problem.safety_distance == 30
    assert problem.rho == 1 and problem.beta == 1
    assert problem.repulsor_kappa == (0.95, 0.2) and problem.repulsor_delta == 1
    assert problem.robot_names == ("robot_1", "robot_2", "robot_3")
    assert load_scenario(ROOT / "models" / "paper_three_robots.xml").wind == "constant:2,2"


# --------------------------------------------------------------------------------------------
# models/README.md cannot drift from the code


def _readme_parameter_table() -> dict[str, tuple[str, str]]:
    """``name -> (default, count)`` from the README's parameter table."""
    text = (ROOT / "models" / "README.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0].startswith("`mtepp_"):
            rows[cells[0].strip("`")] = (cells[-2].strip("`"), cells[-1])
    return rows


def _count_text(counts: tuple[int, ...]) -> str:
    return " or ".join({0: "2N", -1: "N"}.get(c, str(c)) for c in counts)


def test_readme_parameter_table_matches_the_code():
    rows = _readme_parameter_table()
    numerics = {name: row for name, row in rows.items() if name != "mtepp_wind"}
    assert set(numerics) == set(NUMERICS)
    for name, (counts, default) in NUMERICS.items():
        documented_default, documented_count = numerics[name]
        assert [float(x) for x in documented_default.split()] == list(default), name
        assert documented_count == _count_text(counts), name
    assert "mtepp_wind" in rows


def test_readme_allowed_ranges_match_the_code():
    text = (ROOT / "models" / "README.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0].startswith("`mtepp_"):
            rows[cells[0].strip("`")] = cells[-3]
    for name, (low, high) in RANGES.items():
        if name.startswith("mtepp_"):
            assert rows[name] == f"{low:g} … {high:g}", name
    assert rows["mtepp_repulsor_kappa"] == "0 < κ₂ < κ₁ < 1"
    low, high = RANGES["input_bound"]
    assert RANGES["input_gain"] == (low, high)
    assert f"must each lie in {low:g} … {high:g}" in text
    low, high = RANGES["timestep"]
    assert f"lie in {low:.4f} … {high:g} s" in text
    assert f"divide {CONTROL_PERIOD:g} s" in text
    assert f"at most {markup.MAX_ELEMENTS:,} elements" in text
    assert f"{markup.MAX_BYTES // 1_000_000} MB" in text


def test_readme_example_is_a_valid_scenario(tmp_path):
    text = (ROOT / "models" / "README.md").read_text()
    blocks = re.findall(r"```xml\n(.*?)```", text, flags=re.S)
    complete = [b for b in blocks if b.lstrip().startswith(("<mujoco", "<!--"))]
    assert complete, "the README has no complete example"
    for index, block in enumerate(complete):
        path = tmp_path / f"example_{index}.xml"
        path.write_text(block)
        assert check_scenario(path) == [], block


def test_readme_lists_every_shipped_scenario():
    text = (ROOT / "models" / "README.md").read_text()
    for path in MODELS:
        assert f"`{path.name}`" in text, path.name


def test_readme_wind_examples_parse_and_cover_every_kind():
    from harness.wind import DISTURBANCE_HELP, parse_disturbance

    text = (ROOT / "models" / "README.md").read_text()
    section = text[text.index("### The wind") : text.index("## Options")]
    rows = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in section.splitlines()
        if line.startswith("| `")
    ]
    kinds = {row[0].strip("`") for row in rows}
    for row in rows:
        parse_disturbance(row[-1].strip("`"))
    grammar = DISTURBANCE_HELP.split("key=value:", 1)[1].split(". e.g.")[0]
    known = {part.strip().split(":")[0] for part in grammar.split(";")}
    assert kinds == known
