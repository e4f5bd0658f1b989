"""The command line: outputs and one-line errors (exit 2, no traceback)."""

import argparse
import importlib.metadata
import io
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from harness.cli import COMMANDS, build_parser, main
from harness.cli.progress import SimulationProgress, render_progress
from harness.cli.run import COUPLING_CHOICES

ROOT = Path(__file__).resolve().parents[1]


def test_run_prints_a_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "out.json"
    assert main(["run", "models/single_robot.xml", "--duration", "80", "--json", str(out)]) == 0
    printed, err = capsys.readouterr()
    assert err == ""  # a short run reports no progress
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
    from harness.controllers.peers import PeerUnavailable

    def missing(options):
        raise PeerUnavailable("the orca controller needs pyrvo: pip install 'mtepp[peers]'")

    monkeypatch.setitem(controllers.CONTROLLERS, "orca", missing)
    assert main(["run", "models/single_robot.xml", "--controller", "orca"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'mtepp[peers]'" in err and "Traceback" not in err


# --- start-up: lazy imports, --version ------------------------------------------------------

HEAVY = ("matplotlib", "scipy.stats", "dask", "distributed", "pyrvo", "casadi", "mujoco")


def _python(code: str, *, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env or _environment(),
        timeout=120,
    )


def _environment(*extra: Path) -> dict:
    paths = [str(ROOT), *map(str, extra)]
    if os.environ.get("PYTHONPATH"):
        paths.append(os.environ["PYTHONPATH"])
    return {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}


def _mtepp(*argv: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "harness.cli", *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env or _environment(),
        timeout=300,
    )


@pytest.mark.parametrize("argv", [[], ["--help"], ["run", "--help"], ["--version"]])
def test_start_up_imports_no_heavy_module(argv):
    code = textwrap.dedent(
        f"""
        import sys
        import harness.cli
        if {argv!r}:
            try:
                harness.cli.main({argv!r})
            except SystemExit as exc:
                assert exc.code == 0, exc.code
        print("loaded:", *(m for m in {HEAVY!r} if m in sys.modules))
        """
    )
    done = _python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "loaded:", f"mtepp {' '.join(argv)}: {done.stdout}"


def test_version_is_the_installed_package_version():
    done = _mtepp("--version")
    assert done.returncode == 0
    assert done.stdout.strip() == f"mtepp {importlib.metadata.version('mtepp')}"
    assert "Traceback" not in done.stderr


UNUSED_BY_A_RUN = ("glfw", "mujoco.glfw", "matplotlib", "scipy.stats", "dask", "pyrvo", "mcap")


@pytest.mark.parametrize(("user_gl", "glfw_loaded"), [(None, False), ("glfw", True)])
def test_a_run_imports_only_what_it_uses(tmp_path, user_gl, glfw_loaded):
    """No OpenGL binding (MuJoCo's GLFW) unless MUJOCO_GL asks for one, no plots, suites,
    peers or logs; MUJOCO_GL is the user's afterwards."""
    out = tmp_path / "run.json"
    argv = ["run", "models/single_robot.xml", "--controller", "pd", "--duration", "1"]
    code = textwrap.dedent(
        f"""
        import os, sys
        import harness.cli
        status = harness.cli.main({[*argv, "--json", str(out)]!r})
        print("status", status, "gl", os.environ.get("MUJOCO_GL"))
        print("loaded:", *(m for m in {UNUSED_BY_A_RUN!r} if m in sys.modules))
        """
    )
    env = {k: v for k, v in _environment().items() if k != "MUJOCO_GL"}
    if user_gl:
        env["MUJOCO_GL"] = user_gl
    done = _python(code, env=env)
    assert done.returncode == 0, done.stderr
    status, loaded = done.stdout.splitlines()[-2:]
    assert status == f"status 0 gl {user_gl}"
    expected = ["glfw", "mujoco.glfw"] if glfw_loaded else []
    assert sorted(loaded.split()[1:]) == expected, loaded
    assert out.exists() and "Traceback" not in done.stderr


def test_a_suite_worker_imports_no_statistics_nor_plots():
    """A spawned worker imports ``harness.suite.runs`` (and the package): not SciPy's
    statistics, which only the summary needs, nor plots, Dask or the peers."""
    unused = ("scipy.stats", "matplotlib", "dask", "distributed", "pyrvo", "mcap")
    code = textwrap.dedent(
        f"""
        import sys
        import harness.suite.runs
        from harness.suite.statistics import collision_upper_bound
        print("loaded:", *(m for m in {unused!r} if m in sys.modules))
        print(round(collision_upper_bound(0, 20), 4), "scipy.stats" in sys.modules)
        """
    )
    done = _python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-2:] == ["loaded:", "0.1391 True"]


def test_the_lazy_command_table_matches_the_full_parser():
    parser = build_parser()
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert list(subparsers.choices) == [command.name for command in COMMANDS]


def test_coupling_choices_are_the_worlds():
    from harness.world import COUPLINGS

    assert COUPLING_CHOICES == COUPLINGS


def test_the_readme_commands_table_lists_every_command():
    readme = (ROOT / "README.md").read_text()
    table = readme.split("## Commands", 1)[1].split("\n## ", 1)[0]
    for command in COMMANDS:
        assert f"| `mtepp {command.name} " in table, command.name
    assert "`mtepp --version`" in table


# --- numeric arguments ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--seed", "-1", "expected a seed in [0, 2**63 - 1], got -1"),
        ("--seed", str(2**63), "expected a seed in [0, 2**63 - 1]"),
        ("--seed", "1.5", "expected a whole number >= 0 as seed, got '1.5'"),
        ("--duration", "1e9", "expected a duration in (0, 3600] seconds, got 1e9"),
        ("--duration", "0", "expected a duration in (0, 3600] seconds, got 0"),
        ("--duration", "inf", "expected a finite number, got inf"),
        ("--duration", "nan", "expected a finite number, got nan"),
        ("--duration", "soon", "expected a number of seconds, got 'soon'"),
    ],
)
def test_numeric_arguments_are_checked_when_parsed(flag, value, message, capsys, no_simulation):
    with pytest.raises(SystemExit) as exc:
        main(["run", "models/single_robot.xml", flag, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}: {message}" in err and "Traceback" not in err


def test_a_bad_seed_is_one_line_from_the_console_script():
    done = _mtepp("run", "models/single_robot.xml", "--seed", "-1")
    assert done.returncode == 2
    assert "argument --seed: expected a seed in [0, 2**63 - 1], got -1" in done.stderr
    assert "Traceback" not in done.stderr + done.stdout


def test_the_largest_seed_is_accepted():
    from harness.cli.arguments import MAX_SEED, seed

    assert seed(str(MAX_SEED)) == 2**63 - 1
    assert seed("0") == 0


# --- outputs are checked before the run -------------------------------------------------------


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if anything is simulated."""
    import harness.runner

    def simulated(*args, **kwargs):
        raise AssertionError("the scenario was simulated before the output error")

    monkeypatch.setattr(harness.runner, "run_episode", simulated)


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "scenario.xml"
    path.write_text((ROOT / "models/single_robot.xml").read_text())
    return path


def _bad_outputs(tmp_path, scenario):
    folder = tmp_path / "folder"
    folder.mkdir()
    a_file = tmp_path / "a_file.txt"
    a_file.write_text("x")
    return [
        (["--json", str(folder)], f"--json {folder}: is a folder; give a file name"),
        (["--mcap", str(folder)], f"--mcap {folder}: is a folder; give a file name"),
        (["--video", str(tmp_path / "run.avi")], "unknown extension '.avi'; use one of .mp4, .gif"),
        (["--video", str(tmp_path / "run")], "unknown extension '(none)'"),
        (
            ["--plots", str(a_file / "plots")],
            f"{a_file} is a file, so the folder cannot be created",
        ),
        (["--frames", str(a_file)], f"--frames {a_file}: is a file, not a folder"),
        (["--json", str(a_file / "x.json")], f"{a_file} is a file, not a folder"),
        (["--trajectory", str(tmp_path / "no" / "t.npz")], "does not exist (create it first)"),
        (["--trajectory", "-"], "--trajectory -: cannot write to standard output"),
        (["--mcap", str(scenario)], "is the scenario FILE; writing would overwrite it"),
        (
            ["--json", str(tmp_path / "folder" / ".." / scenario.name)],
            "is the scenario FILE; writing would overwrite it",
        ),
        (
            ["--json", str(tmp_path / "out"), "--mcap", str(tmp_path / "out")],
            "are the same path; give each its own name",
        ),
        (
            ["--trajectory", str(tmp_path / "t"), "--json", str(tmp_path / "t.npz")],
            "are the same path",  # numpy writes t.npz
        ),
        (
            ["--frames", str(tmp_path / "f"), "--video", str(tmp_path / "f")],
            "unknown extension",
        ),
        (
            ["--frames", str(tmp_path / "f"), "--video", str(tmp_path / "f.gif")],
            None,  # distinct: no error from the paths (the test stops at the render backend)
        ),
        (
            ["--video", str(tmp_path / "v.gif"), "--video-speed", "1e-6"],
            "frames (at most 108000); raise --video-speed",
        ),
    ]


def test_every_bad_output_is_refused_before_the_run(tmp_path, scenario, capsys, no_simulation):
    original = scenario.read_text()
    for flags, message in _bad_outputs(tmp_path, scenario):
        if message is None:
            continue
        status = main(["run", str(scenario), "--controller", "pd", *flags])
        out, err = capsys.readouterr()
        assert status == 2, flags
        assert message in err, (flags, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert out == "", flags  # no table: nothing ran
    assert scenario.read_text() == original


def test_an_unwritable_folder_is_refused_before_the_run(
    tmp_path, scenario, monkeypatch, capsys, no_simulation
):
    import harness.cli.outputs

    real = harness.cli.outputs.tempfile.TemporaryFile
    locked = tmp_path / "locked"
    locked.mkdir()

    def temporary_file(*, dir):
        if Path(dir) == locked:
            raise PermissionError(13, "Permission denied")
        return real(dir=dir)

    monkeypatch.setattr(harness.cli.outputs.tempfile, "TemporaryFile", temporary_file)
    for flag in ("--json", "--plots", "--mcap"):
        assert main(["run", str(scenario), flag, str(locked / "out")]) == 2
        err = capsys.readouterr().err
        assert f"cannot write in folder {locked} (Permission denied)" in err, err
        assert "Traceback" not in err


def test_no_render_backend_is_one_line_before_the_run(tmp_path, monkeypatch, capsys, no_simulation):
    import harness.view.backend

    def no_backend():
        raise harness.view.backend.RenderError("no headless OpenGL backend works here; install one")

    monkeypatch.setattr(harness.view.backend, "gl_backend", no_backend)
    assert main(["run", "models/single_robot.xml", "--video", str(tmp_path / "v.gif")]) == 2
    err = capsys.readouterr().err
    assert "mtepp: error: no headless OpenGL backend works here" in err and "Traceback" not in err


def test_plots_without_matplotlib_is_one_line_before_the_run(
    tmp_path, monkeypatch, capsys, no_simulation
):
    monkeypatch.setitem(sys.modules, "harness.view.plots", None)  # import fails as if not installed
    assert main(["run", "models/single_robot.xml", "--plots", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "--plots needs matplotlib (pip install matplotlib)" in err and "Traceback" not in err


def test_an_existing_writable_file_outside_a_writable_folder_is_fine():
    from harness.cli.outputs import Output, check_outputs

    check_outputs([Output("--json", os.devnull)])  # /dev/null: its folder may be read-only


def test_json_to_standard_output_keeps_stdout_pure_json(capsys):
    argv = ["run", "models/single_robot.xml", "--controller", "pd", "--duration", "5"]
    assert main([*argv, "--json", "-"]) == 0
    out, err = capsys.readouterr()
    data = json.loads(out)  # the whole of stdout is one JSON document
    assert data["controller"] == "pd"
    assert "min separation" in err and "min separation" not in out  # the table: stderr


def test_a_write_failing_after_the_run_keeps_the_other_outputs(tmp_path, monkeypatch, capsys):
    import harness.cli.run

    def broken(path, payload):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(harness.cli.run, "write_json", broken)
    trajectory = tmp_path / "t.npz"
    argv = ["run", "models/single_robot.xml", "--controller", "pd", "--duration", "5"]
    status = main([*argv, "--json", str(tmp_path / "r.json"), "--trajectory", str(trajectory)])
    out, err = capsys.readouterr()
    assert status == 1
    assert f"mtepp: error: could not write --json {tmp_path / 'r.json'}" in err
    assert "No space left on device" in err and "Traceback" not in err
    assert "J_team" in out and trajectory.exists()


def test_reference_outputs_are_checked_before_solving(tmp_path, monkeypatch, capsys):
    import harness.cli.reference  # imported by main anyway; patched before it runs

    def solved(*args, **kwargs):
        raise AssertionError("solved before the output error")

    monkeypatch.setattr(harness.cli.reference, "solve_reference", solved)
    for flags, message in [
        (["--json", str(tmp_path)], "is a folder; give a file name"),
        (["--trajectory", "-"], "cannot write to standard output"),
        (["--json", "models/single_robot.xml"], "is the scenario FILE"),
    ]:
        assert main(["reference", "models/single_robot.xml", *flags]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err


def test_reference_json_to_standard_output(capsys):
    pytest.importorskip("casadi")
    argv = ["reference", "models/single_robot.xml", "--nodes", "40", "--starts", "2"]
    assert main([*argv, "--json", "-"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["converged"] is True
    assert "offline optimum" in err


def test_replay_plots_are_checked_before_reading_the_log(tmp_path, capsys):
    a_file = tmp_path / "plots"
    a_file.write_text("x")
    log = tmp_path / "missing.mcap"  # never read: the output error comes first
    assert main(["replay", str(log), "--plots", str(a_file)]) == 2
    err = capsys.readouterr().err
    assert f"--plots {a_file}: is a file, not a folder" in err and "Traceback" not in err


# --- --controller package.module:factory ------------------------------------------------------

FACTORY = """
from mtepp.pd import PDController


def make(options):
    return PDController()


def broken(options):
    raise RuntimeError("no licence for the planner")


def nothing(options):
    return object()


not_callable = 3
"""


@pytest.fixture
def factory_folder(tmp_path, monkeypatch):
    (tmp_path / "my_controllers.py").write_text(FACTORY)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_run_accepts_a_module_factory(factory_folder, tmp_path):
    out = tmp_path / "out.json"
    done = _mtepp(
        "run",
        "models/single_robot.xml",
        "--controller",
        "my_controllers:make",
        "--duration",
        "5",
        "--json",
        str(out),
        env=_environment(factory_folder),
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(out.read_text())["controller"] == "pd"


def test_make_controller_is_the_one_resolver(factory_folder):
    from harness.controllers import make_controller

    assert make_controller("my_controllers:make").name == "pd"
    assert make_controller("pd").name == "pd"


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("no_such_module:make", "cannot import module 'no_such_module'"),
        ("my_controllers:absent", "module 'my_controllers' ("),
        ("my_controllers:not_callable", "'not_callable' is a int, not a callable"),
        ("my_controllers:broken", "the factory raised RuntimeError: no licence for the planner"),
        ("my_controllers:nothing", "the factory returned a object without name, control_period"),
    ],
)
def test_a_bad_factory_is_one_line_before_the_run(
    name, message, factory_folder, capsys, no_simulation
):
    assert main(["run", "models/single_robot.xml", "--controller", name]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("name", ["magic", "my-module:make", "module:", ":make", "a:b:c"])
def test_a_malformed_controller_name_is_refused_when_parsed(name, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "models/single_robot.xml", "--controller", name])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --controller:" in err and "Traceback" not in err


# --- progress -------------------------------------------------------------------------------


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_short_simulation_is_silent_and_a_long_one_reports():
    from types import SimpleNamespace

    stream, clock = io.StringIO(), _Clock()
    progress = SimulationProgress("s.xml with pd", 80.0, stream=stream, clock=clock, after=5.0)
    for k in range(0, 81):
        progress(SimpleNamespace(time=float(k)))
    progress.finish()
    assert stream.getvalue() == ""  # the clock never moved: a fast run says nothing

    stream, clock = io.StringIO(), _Clock()
    progress = SimulationProgress("s.xml with pd", 80.0, stream=stream, clock=clock, after=5.0)
    for k in range(0, 81):
        clock.now += 0.5  # 40 s of wall clock in all
        progress(SimpleNamespace(time=float(k)))
    progress.finish()
    lines = stream.getvalue().splitlines()
    first = "mtepp: simulating s.xml with pd: 9 of 80 s (11%) after 5 s, about 39 s left"
    assert lines[0] == first
    assert 8 <= len(lines) <= 11  # about every tenth of the run, then the last line
    assert lines[-1] == "mtepp: simulated 80 s in 40 s"


def test_render_progress_lines():
    stream, clock = io.StringIO(), _Clock()
    report = render_progress("run.mp4", stream=stream, clock=clock)
    report(0, 600)
    clock.now += 30
    report(60, 600)
    clock.now += 270
    report(600, 600)
    assert stream.getvalue().splitlines() == [
        "mtepp: rendering 600 frames to run.mp4",
        "mtepp: rendered 60/600 frames (10%) in 30 s, about 4.5 min left",
        "mtepp: rendered 600/600 frames (100%) in 5.0 min",
    ]


def test_render_run_reports_about_every_tenth_of_the_frames(tmp_path, monkeypatch):
    import numpy as np

    import harness.view.render
    from harness.controllers import make_controller
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario

    class FakeFrames:  # no OpenGL: only the progress reporting is under test
        def __init__(self, *args, **kwargs):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def frame(self, time):
            return np.zeros((4, 4, 3), dtype=np.uint8)

    monkeypatch.setattr(harness.view.render, "Frames", FakeFrames)
    scenario = load_scenario("models/single_robot.xml")
    result = run_episode(scenario, make_controller("pd"), settings=RunSettings(duration=4.0))
    calls = []
    harness.view.render.render_run(
        scenario,
        result,
        video=None,
        frames_dir=str(tmp_path / "frames"),
        fps=30,
        speed=1.0,
        progress=lambda done, total: calls.append((done, total)),
    )
    total = len(list((tmp_path / "frames").iterdir()))
    assert total == 121
    assert calls[0] == (0, total) and calls[-1] == (total, total)
    assert [done for done, _ in calls[1:-1]] == list(range(13, total, 13))


# --- errors are one table -------------------------------------------------------------------


def test_errors_are_mapped_by_the_table_and_unknown_ones_propagate(capsys):
    from harness.cli import ERRORS, report_error
    from harness.runner import ControllerError

    assert report_error(ControllerError("act returned NaN")) == 1
    assert "mtepp: controller failed: act returned NaN" in capsys.readouterr().err
    assert report_error(KeyError("a bug")) is None
    assert all(kind.status in (1, 2) for kind in ERRORS)


def test_episodic_learning_says_so_when_it_starts_and_ends(capsys):
    argv = ["run", "models/single_robot.xml", "--episodes", "1", "--duration", "5"]
    assert main(argv) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == (
        "mtepp: learning over 1 episode(s), then simulating 5 s of single_robot.xml with irl"
    )
    assert err[-1].startswith("mtepp: simulated 5 s in ")


def test_a_video_reports_render_progress_on_stderr(tmp_path, capsys):
    from harness.view.backend import RenderError, gl_backend

    try:
        gl_backend()
    except RenderError as exc:
        pytest.skip(f"no headless OpenGL backend: {exc}")
    video = tmp_path / "run.gif"
    argv = ["run", "models/single_robot.xml", "--controller", "pd", "--duration", "2"]
    assert main([*argv, "--video", str(video)]) == 0  # 2 s at 4 s per second, 30 fps: 16 frames
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert lines[0] == f"mtepp: rendering 16 frames to {video}"
    assert [line.split(" frames")[0] for line in lines[1:]] == [
        f"mtepp: rendered {done}/16" for done in (2, 4, 6, 8, 10, 12, 14, 16)
    ]
    assert f"wrote {video}" in out and video.stat().st_size > 0
