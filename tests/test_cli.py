"""The command line: outputs and one-line errors (exit 2, no traceback)."""

import json

import pytest

from harness.cli import main


def test_run_prints_a_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "out.json"
    assert main(["run", "models/single_robot.xml", "--duration", "80", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "robot_1" in printed and "J_team" in printed and "min separation" in printed
    data = json.loads(out.read_text())
    assert data["arrived"] == [True] and data["min_separation"] is None  # one robot: no pairs
    assert data["disturbance"]["spec"] == "constant:2,2"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "nope.xml"], "no such file"),
        (["run", "models/single_robot.xml", "--wind", "gusty:1"], "unknown disturbance 'gusty'"),
        (["run", "models/single_robot.xml", "--json", "/no/such/dir/x.json"], "does not exist"),
    ],
)
def test_bad_input_is_one_clear_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "models/single_robot.xml", "--duration", "-3"],
        ["run", "models/single_robot.xml", "--controller", "magic"],
        ["run", "models/single_robot.xml", "--coupling", "drag"],
    ],
)
def test_argument_errors_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2


def test_learner_options_are_refused_for_other_controllers(capsys):
    for flag in (["--safety-filter"], ["--episodes", "2"], ["--time-cost", "team"]):
        assert main(["run", "models/single_robot.xml", "--controller", "pd", *flag]) == 2
        err = capsys.readouterr().err
        assert "applies to the learning controller only" in err and "Traceback" not in err


def test_irl_reports_which_time_cost_it_optimised(tmp_path):
    out = tmp_path / "irl.json"
    argv = ["run", "models/single_robot.xml", "--controller", "irl", "--duration", "60"]
    assert main([*argv, "--time-cost", "team", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["learner"]["mode"] == "online"
    assert data["learner"]["time_cost"] == "team"
    assert data["arrived"] == [True]


def test_a_missing_peer_package_is_one_line(monkeypatch, capsys):
    import harness.controllers as controllers
    from harness.baselines import PeerUnavailable

    def missing(options):
        raise PeerUnavailable("the orca controller needs pyrvo: pip install 'mtepp[peers]'")

    monkeypatch.setitem(controllers.CONTROLLERS, "orca", missing)
    assert main(["run", "models/single_robot.xml", "--controller", "orca"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'mtepp[peers]'" in err and "Traceback" not in err
