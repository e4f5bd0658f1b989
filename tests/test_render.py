"""Offscreen renders: frames are not blank and robots are drawn where they are.

On CI (``CI`` set) a missing OpenGL backend fails these tests instead of skipping them: a render
test that skips everywhere guards nothing.
"""

import os
import re

import numpy as np
import pytest
from PIL import Image

from harness.controllers import ControllerOptions, make_controller
from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario
from harness.view.backend import RenderError, gl_backend
from harness.view.colors import robot_color
from harness.view.render import Frames, render_run

SCENARIO = "models/paper_three_robots.xml"
WIDTH, HEIGHT = 160, 120


@pytest.fixture(scope="module")
def backend():
    try:
        return gl_backend()
    except RenderError as exc:
        if os.environ.get("CI"):
            pytest.fail(f"CI must render offscreen: {exc}")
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


def test_the_map_fills_the_frame_upright_at_its_scale(backend, run):
    """The whole frame is the map, ``+y`` up and ``+x`` right, at ``world_to_pixel``'s scale.

    A free orthographic camera under MuJoCo 4.1 drew the scene as a small rotated patch on black;
    each assertion here fails for that picture, for a mirrored or rotated one, and for a wrong zoom.
    """
    scenario, result = run
    problem = scenario.problem
    with Frames(scenario, result.trajectory, width=WIDTH, height=HEIGHT) as frames:
        image = frames.frame(0.0).astype(int)
        goals = frames.world_to_pixel(problem.goals)
        starts = frames.world_to_pixel(result.trajectory.positions[0])
        scale = (
            frames.world_to_pixel(np.array([1.0, 0.0]))[0] - frames.world_to_pixel(np.zeros(2))[0]
        )
    below_caption = image[HEIGHT // 8 :]
    assert (below_caption.max(axis=2) < 40).mean() < 0.01, "black borders around the map"
    background = np.median(below_caption.reshape(-1, 3), axis=0)
    colours = np.array([robot_color(k) for k in range(problem.n_robots)]) * 255
    for k, (column, row) in enumerate(goals):
        # goals are translucent discs in their robot's colour: the tint points to that colour
        tint = image[int(round(row)), int(round(column))] - background
        toward = (colours - background) / np.linalg.norm(colours - background, axis=1)[:, None]
        assert np.linalg.norm(tint) > 20, f"goal {k}: nothing drawn at ({column:.0f}, {row:.0f})"
        assert int(np.argmax(toward @ tint)) == k, f"goal {k} is tinted like another robot"
    # each robot's r_s / 2 ring passes at its radius in pixels to the robot's right
    for k, (column, row) in enumerate(starts):
        radius = 0.5 * problem.safety_distance + float(problem.robot_radius[k])
        ring = int(round(column + radius * scale))
        r = int(round(row))
        patch = image[r - 1 : r + 2, ring - 2 : ring + 3].reshape(-1, 3)
        closest = np.min(np.abs(patch - colours[k]).sum(axis=1))
        assert closest < 150, f"robot {k}: its ring is not {radius:.1f} m to its right"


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
    with pytest.raises(RenderError, match=re.escape("unknown extension '.avi'")):
        render_run(scenario, result, video=str(tmp_path / "x.avi"), frames_dir=None)
    with pytest.raises(RenderError, match="even width and height"):
        render_run(
            scenario, result, video=str(tmp_path / "x.mp4"), frames_dir=None, width=161, height=120
        )
    with pytest.raises(RenderError, match=re.escape("video=OUT.mp4")):
        render_run(scenario, result, video=None, frames_dir=None)


def test_unusable_backend_names_the_fix(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    with pytest.raises(RenderError, match="MUJOCO_GL=egl or MUJOCO_GL=osmesa"):
        gl_backend()


def test_past_the_scenario_s_floor_the_map_is_not_black(backend):
    """The four-robot crossing's floor is narrower than the view: the map colour fills the rest."""
    scenario = load_scenario("models/four_robot_crossing.xml")
    result = run_episode(
        scenario, make_controller("pd", ControllerOptions()), settings=RunSettings(duration=1.0)
    )
    with Frames(scenario, result.trajectory, width=WIDTH, height=HEIGHT) as frames:
        image = frames.frame(0.0).astype(int)
    assert (image[HEIGHT // 8 :].max(axis=2) < 40).mean() < 0.01
