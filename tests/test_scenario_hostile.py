"""Hostile scenarios: files MuJoCo loads that the checker must refuse (or, if harmless, accept).

Each refused file gives ``mtepp validate`` exit 2 and one line naming the element and the fix,
never a traceback; a representative few go through ``mtepp run`` too. The files of
``tests/data/hostile/`` each say in a comment what they attack; the others are generated here
from the two-robot reference scenario of ``tests/test_scenario.py``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import harness.scenario.markup as markup
import harness.scenario.robots as scenario_robots
from harness.cli import main
from harness.scenario import RANGES, check_scenario, load_scenario
from harness.scenario.findings import Findings

ROOT = Path(__file__).resolve().parents[1]
HOSTILE = ROOT / "tests" / "data" / "hostile"
BASE = re.search(
    r'BASE = """(.*?)"""', (ROOT / "tests" / "test_scenario.py").read_text(), flags=re.S
).group(1)
OPTION = '<option timestep="0.01" integrator="RK4" gravity="0 0 0"/>'
GEOM_1 = '<geom name="robot_1"/>'
MOTOR_1X = '<motor name="robot_1_ux" joint="robot_1_x"/>'
END_WORLD = "  </worldbody>"
END_ACTUATOR = "  </actuator>"


def edit(*replacements: tuple[str, str], text: str = BASE) -> str:
    """``text`` with each ``(old, new)`` replaced once; ``old`` must occur."""
    for old, new in replacements:
        assert old in text, f"test bug: {old!r} not in the scenario"
        text = text.replace(old, new, 1)
    return text


def cli_run(capsys, *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()
    status = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return status, out, err


def refused(result: tuple[int, str, str], *fragments: str) -> str:
    """Exit 2 and exactly one error line, holding every fragment; returns it."""
    status, out, err = result
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert status == 2, out + err
    assert len(errors) == 1, err
    for fragment in fragments:
        assert fragment in errors[0], errors[0]
    return errors[0]


@pytest.fixture
def validate(tmp_path, capsys):
    """Write a scenario into ``tmp_path``, run ``mtepp validate`` on it."""

    def run(text: str | bytes, name: str = "scenario.xml") -> tuple[int, str, str]:
        path = tmp_path / name
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        return cli_run(capsys, "validate", str(path))

    return run


def accepted(result: tuple[int, str, str]) -> None:
    status, _out, err = result
    assert status == 0 and err == "", err


# --------------------------------------------------------------------------------------------
# the files of tests/data/hostile: validate, and run for a representative few

HOSTILE_FILES = {
    "option_wind.xml": (
        "option:",
        'wind="3 0 0"',
        "MuJoCo's own wind",
        "remove wind=...; choose the wind with mtepp_wind or --wind",
    ),
    "option_density.xml": None,  # two lines, see test_density_and_viscosity
    "equality_weld.xml": (
        "equality 'pin'",
        "welds or connects robot_1 to the world",
        "remove the constraint",
    ),
    "equality_joint.xml": ("equality 'couple'", "constrains robot_", "remove the constraint"),
    "tendon_spring.xml": (
        "tendon 'spring'",
        "has stiffness",
        "pulls on robot_1",
        "remove stiffness=...",
    ),
    "tendon_actuator.xml": (
        "actuator 'pull'",
        "drives robot_1 through a tendon",
        "only robot_1_ux and robot_1_uy may (remove it)",
    ),
    "site_actuator.xml": ("actuator 'thrust'", "drives robot_1 through a site", "remove it"),
    "flag_actuation.xml": (
        'option/flag actuation="disable"',
        "the robots never move",
        "remove actuation=...",
    ),
    "child_hinge.xml": ("robot_1:", "extra joints ['swing' in child body 'arm']", "remove them"),
    "contact_pair.xml": ("contact pair 'bump'", "collide physically", "remove the <pair>"),
    "misnamed_robot.xml": (
        "body 'robt_3'",
        "is driven by ['robt_3_ux', 'robt_3_uy']",
        "neither drive nor monitor",
        "rename it robot_3",
    ),
    "orphan_goal.xml": (
        "site 'goal_3'",
        "goal without its robot",
        "no body 'robot_3'",
        "add the robot, or rename or remove the site",
    ),
    "model_outside.xml": (
        "model '/elsewhere/robot.xml'",
        "line 5",
        "leaves the scenario's folder",
        "keep model files beside the scenario",
    ),
    "latin1.xml": (
        "latin1.xml",
        'declares encoding="latin-1"',
        "MuJoCo reads every file as UTF-8",
        'save it as UTF-8 and write encoding="UTF-8"',
    ),
    "huge_rho.xml": ("numeric 'mtepp_rho'", "value 1e+308", "allowed range [1e-06, 1e+06]"),
    "huge_input_bound.xml": (
        "actuator 'robot_1_ux'",
        "U_M = 1e+300",
        "allowed range [1e-06, 1e+06]",
    ),
    "timestep_0.03.xml": (
        "option:",
        "timestep 0.03 s does not divide the control period 0.05 s",
        "default (irl) controller",
        'e.g. timestep="0.01"',
    ),
}


def test_every_hostile_file_is_listed():
    assert sorted(p.name for p in HOSTILE.glob("*.xml")) == sorted(HOSTILE_FILES)


@pytest.mark.parametrize("name", [n for n, f in HOSTILE_FILES.items() if f is not None])
def test_hostile_file_is_refused_by_validate(capsys, name):
    refused(cli_run(capsys, "validate", str(HOSTILE / name)), *HOSTILE_FILES[name])


@pytest.mark.parametrize(
    "name",
    [
        "option_wind.xml",
        "flag_actuation.xml",
        "misnamed_robot.xml",
        "latin1.xml",
        "timestep_0.03.xml",
        "huge_input_bound.xml",
    ],
)
def test_hostile_file_is_refused_by_run(capsys, tmp_path, name):
    out = tmp_path / "out.json"
    line = refused(
        cli_run(
            capsys,
            "run",
            str(HOSTILE / name),
            "--controller",
            "pd",
            "--duration",
            "1",
            "--json",
            str(out),
        ),
        *HOSTILE_FILES[name],
    )
    assert line.startswith(str(HOSTILE / name))
    assert not out.exists()


def test_density_and_viscosity(capsys):
    status, _, err = cli_run(capsys, "validate", str(HOSTILE / "option_density.xml"))
    lines = err.splitlines()
    assert status == 2 and len(lines) == 2, err
    for line, attribute in zip(lines, ("density", "viscosity")):
        assert "option:" in line and f'{attribute}="' in line
        assert f"remove {attribute}=...; choose the wind with mtepp_wind or --wind" in line


def test_the_latin1_file_really_is_latin1():
    raw = (HOSTILE / "latin1.xml").read_bytes()
    assert b'encoding="latin-1"' in raw and b"d\xe9j\xe0" in raw


# --------------------------------------------------------------------------------------------
# option flags and the robots' motors


@pytest.mark.parametrize(
    ("flag", "fragment"),
    [('clampctrl="disable"', "clamping the inputs"), ('sleep="enable"', "put resting robots")],
)
def test_option_flags_that_change_the_robots(validate, flag, fragment):
    text = edit((OPTION, OPTION[:-2] + f"><flag {flag}/></option>"))
    refused(validate(text), f"option/flag {flag}", fragment, f"remove {flag.split('=')[0]}=...")


@pytest.mark.parametrize("flag", ['contact="disable"', 'gravity="disable"', 'energy="enable"'])
def test_harmless_option_flags_are_allowed(validate, flag):
    accepted(validate(edit((OPTION, OPTION[:-2] + f"><flag {flag}/></option>"))))


def test_a_disabled_actuator_group_holding_a_motor(validate):
    text = edit(
        (OPTION, OPTION[:-2] + ' actuatorgroupdisable="2"/>'),
        (MOTOR_1X, '<motor name="robot_1_ux" joint="robot_1_x" group="2"/>'),
    )
    refused(
        validate(text), "actuator 'robot_1_ux'", "actuator group 2", "remove actuatorgroupdisable"
    )


def test_a_disabled_actuator_group_without_motors_is_allowed(validate):
    accepted(validate(edit((OPTION, OPTION[:-2] + ' actuatorgroupdisable="3"/>'))))


@pytest.mark.parametrize("attribute", ['delay="0.02" nsample="3"', 'damping="0.5"'])
def test_a_motor_with_delay_or_damping(validate, attribute):
    name = attribute.split("=")[0]
    text = edit((MOTOR_1X, f'<motor name="robot_1_ux" joint="robot_1_x" {attribute}/>'))
    refused(validate(text), "actuator 'robot_1_ux'", f"has {name}=", f'remove {name}="..."')


def test_motor_armature_is_part_of_the_input_gain(tmp_path):
    path = tmp_path / "armature.xml"
    path.write_text(edit((MOTOR_1X, '<motor name="robot_1_ux" joint="robot_1_x" armature="3"/>')))
    assert load_scenario(path).problem.input_gain[0].tolist() == [0.25, 1.0]


def test_actuatorfrcrange_on_a_robot_joint(validate):
    text = edit(
        (
            '<joint name="robot_1_x" axis="1 0 0"/>',
            '<joint name="robot_1_x" axis="1 0 0" actuatorfrcrange="-0.5 0.5"/>',
        )
    )
    refused(validate(text), "robot_1:", "actuatorfrcrange", "remove actuatorfrcrange")


def test_an_actuator_on_a_decoration_is_not_a_robot(validate):
    text = edit(
        (
            END_WORLD,
            '    <body name="fan" pos="0 -300 0"><joint name="spin" type="hinge"/>'
            '<geom size="1 1 1" type="box"/></body>\n' + END_WORLD,
        ),
        (END_ACTUATOR, '    <motor name="fan_motor" joint="spin"/>\n' + END_ACTUATOR),
    )
    refused(
        validate(text),
        "body 'fan'",
        "is driven by ['fan_motor']",
        "not named robot_k",
        "rename it robot_<k>",
    )


@pytest.mark.parametrize("name", ["Robot_3", "robot-3", "robot3", "robt_3", "rbot_3"])
def test_a_misnamed_robot_without_motors(validate, name):
    text = edit(
        (
            END_WORLD,
            f'    <body name="{name}" pos="0 300 0">'
            '<joint name="r3x" axis="1 0 0"/><geom/></body>\n' + END_WORLD,
        )
    )
    refused(
        validate(text),
        f"body '{name}'",
        "has joints like a robot",
        "rename it robot_3",
        "or remove its joints",
    )


@pytest.mark.parametrize("name", ["rotor_1", "root", "robotic_arm", "boat_3"])
def test_moving_decorations_with_other_names_are_allowed(validate, name):
    accepted(
        validate(
            edit(
                (
                    END_WORLD,
                    f'    <body name="{name}" pos="0 300 0">'
                    '<joint name="spin" type="hinge"/><geom group="2"/></body>\n' + END_WORLD,
                )
            )
        )
    )


def test_a_static_body_named_like_a_robot_is_allowed(validate):
    accepted(
        validate(
            edit(
                (
                    END_WORLD,
                    '    <body name="robot-statue" pos="0 300 0"><geom/></body>\n' + END_WORLD,
                )
            )
        )
    )


def test_a_moving_decoration_is_allowed(validate):
    accepted(
        validate(
            edit(
                (
                    END_WORLD,
                    '    <body name="balloon" pos="0 300 5"><freejoint/>'
                    '<geom group="2"/></body>\n' + END_WORLD,
                )
            )
        )
    )


@pytest.mark.parametrize("mover", ["<freejoint/>", '<joint type="hinge"/>', ""])
def test_a_moving_obstacle_is_refused(validate, mover):
    """A geom on a moving body that is not marked decoration would be an obstacle that moves."""
    mocap = ' mocap="true"' if not mover else ""
    text = edit(
        (
            END_WORLD,
            f'    <body name="cart" pos="0 300 0"{mocap}>{mover}<geom name="crate"/></body>\n'
            + END_WORLD,
        )
    )
    refused(validate(text), "geom 'crate'", "obstacle on body 'cart', which moves", 'group="2"')


def test_a_ball_joint_on_a_child_body(validate):
    text = edit(
        (
            GEOM_1,
            GEOM_1 + '<body name="pod" pos="0 0 3"><joint name="loose" type="ball"/><geom/></body>',
        )
    )
    refused(validate(text), "robot_1:", "extra joints ['loose' in child body 'pod']")


def test_a_rigid_child_body_adds_its_mass(tmp_path):
    path = tmp_path / "child.xml"
    path.write_text(edit((GEOM_1, GEOM_1 + '<body name="pod" pos="2 0 0"><geom/></body>')))
    assert load_scenario(path).problem.input_gain[0].tolist() == [0.5, 0.5]


# --------------------------------------------------------------------------------------------
# tendons, equalities, pairs, flexes, plugins


@pytest.mark.parametrize(
    "attribute", ['damping="1"', 'frictionloss="1"', 'limited="true" range="0 5"', 'armature="1"']
)
def test_tendon_forces_on_a_robot(validate, attribute):
    name = attribute.split("=")[0]
    text = edit(
        (
            END_ACTUATOR,
            END_ACTUATOR + f'\n  <tendon><fixed name="rope" {attribute}>'
            '<joint joint="robot_1_x" coef="1"/></fixed></tendon>',
        )
    )
    refused(validate(text), "tendon 'rope'", f"has {name}", "pulls on robot_1")


def test_a_spatial_tendon_to_a_robot_site(validate):
    text = edit(
        (GEOM_1, GEOM_1 + '<site name="hook"/>'),
        (END_WORLD, '    <site name="post" pos="0 -50 0"/>\n' + END_WORLD),
        (
            END_ACTUATOR,
            END_ACTUATOR + '\n  <tendon><spatial name="leash" stiffness="3">'
            '<site site="hook"/><site site="post"/></spatial></tendon>',
        ),
    )
    refused(validate(text), "tendon 'leash'", "has stiffness", "pulls on robot_1")


def test_a_plain_tendon_on_a_robot_is_allowed(validate):
    accepted(
        validate(
            edit(
                (
                    END_ACTUATOR,
                    END_ACTUATOR + '\n  <tendon><fixed name="gauge">'
                    '<joint joint="robot_1_x" coef="1"/></fixed></tendon>',
                )
            )
        )
    )


def test_a_spring_between_decorations_is_allowed(validate):
    text = edit(
        (
            END_WORLD,
            '    <body name="d1" pos="0 300 0"><joint name="d1x" axis="1 0 0"/><geom group="2"/>'
            "</body>\n" + END_WORLD,
        ),
        (
            END_ACTUATOR,
            END_ACTUATOR + '\n  <tendon><fixed name="spring" stiffness="1">'
            '<joint joint="d1x" coef="1"/></fixed></tendon>',
        ),
    )
    accepted(validate(text))


def test_a_weld_to_another_robot(validate):
    text = edit(
        (
            END_ACTUATOR,
            END_ACTUATOR + '\n  <equality><weld name="tow" body1="robot_2" '
            'body2="robot_1"/></equality>',
        )
    )
    refused(validate(text), "equality 'tow'", "constrains robot_2", "remove the constraint")


def test_an_equality_between_decorations_is_allowed(validate):
    text = edit(
        (
            END_WORLD,
            '    <body name="d1" pos="0 300 0"><freejoint/><geom group="2"/></body>\n' + END_WORLD,
        ),
        (END_ACTUATOR, END_ACTUATOR + '\n  <equality><weld body1="d1"/></equality>'),
    )
    accepted(validate(text))


def test_a_contact_pair_between_decorations_is_allowed(validate):
    text = edit(
        (
            END_WORLD,
            '    <geom name="rock" pos="0 300 0" size="1"/>\n'
            '    <geom name="stone" pos="0 300 1" size="1"/>\n' + END_WORLD,
        ),
        (END_ACTUATOR, END_ACTUATOR + '\n  <contact><pair geom1="rock" geom2="stone"/></contact>'),
    )
    accepted(validate(text))


def test_a_flex_on_a_robot(validate):
    text = edit(
        (
            END_ACTUATOR,
            END_ACTUATOR + '\n  <deformable><flex name="net" dim="1" '
            'body="robot_1 robot_2" vertex="0 0 0 0 0 0" element="0 1"/>'
            "</deformable>",
        )
    )
    refused(validate(text), "flex 'net'", "has a vertex on robot_1", "remove the flex")


def test_a_plugin_is_refused(validate):
    text = edit(
        (
            OPTION,
            OPTION + '\n  <extension><plugin plugin="mujoco.pid"><instance name="pid1">'
            '<config key="kp" value="4"/></instance></plugin></extension>',
        ),
        (
            END_WORLD,
            '    <body name="d1" pos="0 300 0"><joint name="d1x" axis="1 0 0"/><geom group="2"/>'
            "</body>\n" + END_WORLD,
        ),
        (
            END_ACTUATOR,
            '    <plugin joint="d1x" plugin="mujoco.pid" instance="pid1"/>\n' + END_ACTUATOR,
        ),
    )
    status, _, err = validate(text)
    assert status == 2
    lines = [line for line in err.splitlines() if "plugin 'pid1'" in line]
    assert len(lines) == 1 and "may apply any force" in lines[0]
    assert "remove the <plugin>" in lines[0]


def test_the_probe_catches_what_the_named_checks_miss(validate, monkeypatch):
    """With the joint-stiffness check switched off, the dynamic probe still refuses the file."""
    monkeypatch.setattr(scenario_robots, "_check_passive", lambda *args: None)
    text = edit(
        (
            '<joint name="robot_1_x" axis="1 0 0"/>',
            '<joint name="robot_1_x" axis="1 0 0" stiffness="2"/>',
        )
    )
    refused(
        validate(text),
        "robot_1:",
        "something other than its motors accelerates it",
        "eq. 1 gives B u = [0.6, -0.4]",
    )


# --------------------------------------------------------------------------------------------
# files the scenario pulls in


def test_a_model_file_inside_the_folder_is_checked_like_the_scenario(validate, tmp_path):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "arm.xml").write_text(
        '<mujoco><worldbody><body name="arm"><joint name="swing" type="hinge"/>'
        '<geom size="0.5" mass="nan"/></body></worldbody></mujoco>'
    )
    text = edit(
        (OPTION, OPTION + '\n  <asset><model name="arm" file="parts/arm.xml"/></asset>'),
        (GEOM_1, GEOM_1 + '<attach model="arm" body="arm" prefix="a_"/>'),
    )
    refused(validate(text), "parts/arm.xml line 1", "non-finite number 'nan'")


def test_a_hinge_attached_from_a_model_file_under_a_robot(validate, tmp_path):
    (tmp_path / "arm.xml").write_text(
        '<mujoco><worldbody><body name="arm"><joint name="swing" type="hinge"/>'
        '<geom size="0.5" mass="1"/></body></worldbody></mujoco>'
    )
    text = edit(
        (OPTION, OPTION + '\n  <asset><model name="arm" file="arm.xml"/></asset>'),
        (GEOM_1, GEOM_1 + '<attach model="arm" body="arm" prefix="a_"/>'),
    )
    refused(validate(text), "robot_1:", "extra joints ['a_swing' in child body 'a_arm']")


def test_a_nested_model_file_is_resolved_from_its_own_folder(validate, tmp_path):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "mid.xml").write_text(
        '<mujoco><asset><model name="leaf" file="../../leaf.xml"/></asset>'
        '<worldbody><body name="m"/></worldbody></mujoco>'
    )
    text = edit((OPTION, OPTION + '\n  <asset><model name="mid" file="parts/mid.xml"/></asset>'))
    refused(
        validate(text),
        "model '../../leaf.xml' (parts/mid.xml line 1)",
        "leaves the scenario's folder",
    )


def test_a_non_utf8_file_without_a_declaration(validate):
    raw = edit(('<site name="goal_1"', '<site name="goal_1" user="1"')).encode()
    raw = raw.replace(b'model="two"', b'model="caf\xe9"')
    refused(validate(raw), "scenario.xml is not UTF-8", "byte 0xe9 at line 1", "save it as UTF-8")


def test_a_latin1_declaration_with_ascii_only_is_fine(validate):
    accepted(validate('<?xml version="1.0" encoding="latin-1"?>\n' + BASE))


def test_utf8_names_are_fine(validate):
    accepted(validate(edit(('model="two"', 'model="déjà vu"'))))


# --------------------------------------------------------------------------------------------
# ranges and the control period


@pytest.mark.parametrize(
    ("name", "data"),
    [
        ("mtepp_rho", "1e7"),
        ("mtepp_beta", "1e300"),
        ("mtepp_safety_distance", "1e-4"),
        ("mtepp_repulsor_delta", "1e9"),
        ("mtepp_energy_weight", "1 1e-9"),
        ("mtepp_robot_radius", "2e6"),
    ],
)
def test_parameters_outside_their_range(validate, name, data):
    low, high = RANGES[name]
    text = BASE.replace('    <numeric name="mtepp_safety_distance" data="30"/>\n', "")
    text = edit(
        ("  </custom>", f'    <numeric name="{name}" data="{data}"/>\n  </custom>'), text=text
    )
    line = refused(validate(text), f"numeric '{name}'", f"allowed range [{low:g}, {high:g}]")
    assert "value " in line


@pytest.mark.parametrize(("old", "new"), [("mtepp_rho", "1e6"), ("mtepp_rho", "1e-6")])
def test_parameters_at_the_ends_of_their_range(validate, old, new):
    accepted(
        validate(edit(("  </custom>", f'    <numeric name="{old}" data="{new}"/>\n  </custom>')))
    )


@pytest.mark.parametrize(("kappa", "delta"), [("0.5 0.4999999", "1"), ("0.5 0.4999999999", "1e6")])
def test_a_degenerate_repulsor(validate, kappa, delta):
    text = edit(
        (
            "  </custom>",
            f'    <numeric name="mtepp_repulsor_kappa" data="{kappa}"/>\n'
            f'    <numeric name="mtepp_repulsor_delta" data="{delta}"/>\n'
            "  </custom>",
        )
    )
    refused(
        validate(text),
        "custom:",
        "mtepp_repulsor_kappa (0.5, 0.49999",
        "sigma = 0 m",
        "move kappa_1 and kappa_2 apart",
    )


def test_input_gain_outside_its_range(validate):
    text = edit((MOTOR_1X, '<motor name="robot_1_ux" joint="robot_1_x" gear="1e9"/>'))
    refused(
        validate(text),
        "actuator 'robot_1_ux'",
        "input gain B",
        "allowed range",
        "rescale gear or the mass",
    )


@pytest.mark.parametrize("timestep", ["0.00001", "0.1"])
def test_timestep_outside_its_range(validate, timestep):
    refused(
        validate(edit(('timestep="0.01"', f'timestep="{timestep}"'))),
        "option:",
        f"timestep {float(timestep):g} s is outside the allowed range",
    )


@pytest.mark.parametrize("timestep", ["0.05", "0.025", "0.001", "0.0005"])
def test_timesteps_that_divide_the_control_period(validate, timestep):
    accepted(validate(edit(('timestep="0.01"', f'timestep="{timestep}"'))))


def test_run_checks_the_chosen_controllers_period(capsys, monkeypatch, tmp_path):
    """A controller whose period the timestep does not divide: exit 2, one line, no run."""
    import harness.controllers
    from mtepp.pd import PDController

    monkeypatch.setattr(
        harness.controllers,
        "make_controller",
        lambda name, options: PDController(control_period=0.075),
    )
    path = tmp_path / "two.xml"
    path.write_text(BASE)
    refused(
        cli_run(capsys, "run", str(path), "--controller", "pd", "--duration", "1"),
        "option:",
        "timestep 0.01 s does not divide the control period 0.075 s",
        "the pd controller",
    )


# --------------------------------------------------------------------------------------------
# size: linear reading, and a limit before MuJoCo's quadratic parser


def _many_sites(count: int) -> str:
    sites = "".join(f'<site name="s{i}" pos="{i} 500 0"/>' for i in range(count))
    return edit((END_WORLD, sites + "\n" + END_WORLD))


def test_a_scenario_with_20000_elements_is_refused_before_mujoco(validate, monkeypatch):
    def no_mujoco(*args):
        raise AssertionError("MuJoCo should not see an oversized scenario")

    monkeypatch.setattr("mujoco.MjSpec.from_file", no_mujoco)
    refused(
        validate(_many_sites(20_000)),
        "xml:",
        "20,0",
        "more than the 10,000 elements",
        "split the scenario",
    )


def test_the_limit_counts_included_files(validate, tmp_path):
    (tmp_path / "sites.xml").write_text(
        "<mujoco>" + "".join(f'<site name="s{i}"/>' for i in range(6000)) + "</mujoco>"
    )
    (tmp_path / "more.xml").write_text(
        "<mujoco>" + "".join(f'<site name="t{i}"/>' for i in range(6000)) + "</mujoco>"
    )
    text = edit((END_WORLD, '<include file="sites.xml"/><include file="more.xml"/>\n' + END_WORLD))
    refused(validate(text), "the scenario with its files", "more than the 10,000 elements")


@pytest.mark.parametrize(
    "generator",
    [
        '<replicate count="200" offset="1 0 0"><replicate count="100" offset="0 1 0">'
        '<geom size="1" pos="0 500 0"/></replicate></replicate>',
        '<flexcomp name="sheet" type="grid" count="120 100 1" spacing="1 1 1" dim="2"/>',
    ],
)
def test_generated_elements_count_towards_the_limit(validate, monkeypatch, generator):
    """<replicate> and <flexcomp> make many elements from a few lines: they count as many."""
    monkeypatch.setattr("mujoco.MjSpec.from_file", lambda *args: pytest.fail("MuJoCo ran"))
    refused(
        validate(edit((END_WORLD, generator + "\n" + END_WORLD))),
        "xml:",
        "more than the 10,000 elements",
    )


def test_a_mujoco_memory_error_is_a_finding(validate):
    bodies = "".join(f'<body pos="{i} 500 0"><geom size="1"/></body>' for i in range(4900))
    refused(
        validate(edit((END_WORLD, bodies + "\n" + END_WORLD))),
        "mujoco:",
        "MuJoCo cannot simulate the model",
        "increase <size memory=",
    )


def test_a_scenario_just_under_the_limit_is_checked(validate):
    count = markup.MAX_ELEMENTS - BASE.count("<") + BASE.count("</") - 1
    accepted(validate(_many_sites(count)))


def test_the_byte_limit(validate, monkeypatch):
    monkeypatch.setattr(markup, "MAX_BYTES", 2000)
    refused(validate(BASE + " " * 2000), "xml:", "bytes, more than the 2,000 bytes")


def test_reading_the_markup_is_linear(tmp_path, monkeypatch):
    """Each element is taken off the queue once, in O(1): the queue is a deque, not a list
    popped from the front (which made 600,000 elements take hours)."""
    taken = []
    real_deque = markup.deque

    class CountingDeque(real_deque):
        def popleft(self):
            taken.append(1)
            return super().popleft()

        def pop(self, *args):  # pragma: no cover - a regression would land here
            raise AssertionError("the queue is consumed from the front only")

    monkeypatch.setattr(markup, "deque", CountingDeque)
    (tmp_path / "part.xml").write_text("<mujoco>" + "<site/>" * 3000 + "</mujoco>")
    path = tmp_path / "main.xml"
    path.write_text(
        edit((END_WORLD, '<include file="part.xml"/>' + "<site/>" * 3000 + "\n" + END_WORLD))
    )
    found = Findings()
    elements = markup.read_markup(path, found)
    assert not found.has_errors
    assert len(taken) == len(elements)  # one O(1) step per element, nothing re-read


def test_no_findings_for_the_base_scenario(tmp_path):
    """The reference file passes every new check (no false positives on plain scenarios)."""
    path = tmp_path / "base.xml"
    path.write_text(BASE)
    assert check_scenario(path) == []


@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_hostile_file_in_a_fresh_process(command):
    """The console script itself: exit 2, one line on stderr, no traceback."""
    import os
    import subprocess
    import sys

    environment = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "harness.cli", command, str(HOSTILE / "option_wind.xml")],
        capture_output=True,
        text=True,
        env=environment,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stdout + done.stderr
    assert done.stderr.splitlines() == [
        f'{HOSTILE / "option_wind.xml"}: error: option: wind="3 0 0" is MuJoCo\'s own wind, '
        "which the run does not report (remove wind=...; choose the wind with mtepp_wind or "
        "--wind)"
    ]


@pytest.mark.parametrize(
    ("path", "says"),
    [("/dev/null", "is not a regular file"), (".", "is a folder, not a file")],
)
def test_a_path_that_is_not_a_scenario_file_says_what_it_is(capsys, path, says):
    assert main(["validate", path]) == 2
    err = capsys.readouterr().err
    assert says in err and "give the path of an MJCF .xml scenario" in err
