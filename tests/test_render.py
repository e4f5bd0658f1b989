"""Offscreen renders: frames are not blank and robots are drawn where they are."""

import numpy as np
import pytest
from PIL import Image

from harness.colors import robot_color
from harness.controllers import ControllerOptions, make_controller
from harness.render import Frames, RenderError, gl_backend, render_run
from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario

SCENARIO = "models/paper_three_robots.xml"
WIDTH, HEIGHT = 160, 120


@pytest.fixture(scope="module")
def backend():
    try:
        return gl_backend()
    except RenderError as exc:
        print(f"render tests skipped: {exc}")
        pytest.skip(f"no headless OpenGL backend: {exc}")


@pytest.fixture(scope="module")
def run():
    scenario = load_scenario(SCENARIO)
    result = run_episode(
        scenario, make_controller("pd", ControllerOptions()), settings=RunSettings(duration=2.0)
    )
    return scenario, result


def test_robots_are_drawn_in_their_colours_where_they_are(backend, run):
    scenario, result = run
    with Frames(scenario, result.trajectory, width=WIDTH, height=HEIGHT) as frames:
        image = frames.frame(0.0).astype(int)
        pixels = frames.world_to_pixel(result.trajectory.positions[0])
    assert image.shape == (HEIGHT, WIDTH, 3)
    assert image.std() > 10  # not blank
    for k, (column, row) in enumerate(pixels):
        expected = np.array(robot_color(k)) * 255
        c, r = int(round(column)), int(round(row))
        patch = image[max(r - 2, 0) : r + 3, max(c - 2, 0) : c + 3].reshape(-1, 3)
        closest = np.min(np.abs(patch - expected).sum(axis=1))
        assert closest < 90, f"robot {k}: no pixel near {expected} around ({c}, {r})"


def test_frames_and_video(backend, run, tmp_path):
    scenario, result = run
    video = tmp_path / "run.gif"
    render_run(
        scenario,
        result,
        video=str(video),
        frames_dir=str(tmp_path / "frames"),
        width=WIDTH,
        height=HEIGHT,
        fps=4,
    )
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert len(frames) == 9  # 0, 0.25, ..., 2.0 s
    first = np.asarray(Image.open(frames[0]))
    last = np.asarray(Image.open(frames[-1]))
    assert first.shape == (HEIGHT, WIDTH, 3) and np.abs(first.astype(int) - last).sum() > 0
    assert video.stat().st_size > 1000


def test_mp4(backend, run, tmp_path):
    scenario, result = run
    video = tmp_path / "run.mp4"
    render_run(
        scenario, result, video=str(video), frames_dir=None, width=WIDTH, height=HEIGHT, fps=2
    )
    assert video.stat().st_size > 1000


def test_bad_outputs_are_clear_errors(run, tmp_path):
    scenario, result = run
    with pytest.raises(RenderError, match="unknown extension '.avi'"):
        render_run(scenario, result, video=str(tmp_path / "x.avi"), frames_dir=None)
    with pytest.raises(RenderError, match="even width and height"):
        render_run(
            scenario, result, video=str(tmp_path / "x.mp4"), frames_dir=None, width=161, height=120
        )
    with pytest.raises(RenderError, match="video=OUT.mp4"):
        render_run(scenario, result, video=None, frames_dir=None)


def test_unusable_backend_names_the_fix(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    with pytest.raises(RenderError, match="MUJOCO_GL=egl or MUJOCO_GL=osmesa"):
        gl_backend()
