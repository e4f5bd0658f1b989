"""Offscreen renders of a run: a top-down MuJoCo view as a video (``.mp4``, ``.gif``) or PNGs.

:func:`render_run` replays the recorded trajectory (it sets ``qpos`` per frame; no physics) in
a copy of the scenario's model (which draws the obstacles, the scenario's own geoms, and
frames them in the view) and draws, on top of MuJoCo's scene, each robot's ``r_s / 2``
circle (the circles of a pair touch when it is exactly ``r_s`` apart; red while a pair is
closer), fading trails, the wind at each robot as an arrow, and the goals. A caption with the
time and the current minimum separation is drawn on each frame with Pillow (MuJoCo's overlay
text needs a window).

The view is :class:`harness.view.camera.TopDownView`, the drawn lines, discs and arrows
:mod:`harness.view.scene_geoms`. The OpenGL backend is chosen by
:func:`harness.view.backend.gl_backend`; its :class:`~harness.view.backend.RenderError` says
what to install when none works.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from harness.view.backend import RenderError, gl_backend, use_backend
from harness.view.camera import TopDownView
from harness.view.colors import robot_color
from harness.view.scene_geoms import add_arrow, add_disc, add_polyline, add_slab, rgba

if TYPE_CHECKING:
    from harness.runner import EpisodeResult, Trajectory
    from harness.scenario import Scenario

__all__ = ["VIDEO_SUFFIXES", "Frames", "render_run"]

VIDEO_SUFFIXES = (".mp4", ".gif")
BACKGROUND = (0.90, 0.90, 0.88)
"""The map's colour where the scenario has no floor."""
TRAIL_SECONDS = 20.0
"""How far back the fading trails reach (simulated seconds)."""
_TRAIL_SEGMENTS = 60
_CIRCLE_SEGMENTS = 48


# --- scene ------------------------------------------------------------------------------------


class Frames:
    """Frames of a recorded trajectory rendered top-down with ``mujoco.Renderer``.

    Parameters
    ----------
    scenario : Scenario
    trajectory : Trajectory-like
        ``times (K + 1,)``, ``positions, wind (K + 1, n_robots, 2)``, ``separations``.
    width, height : int
        Pixels.
    title : str
        Shown in the caption.

    Notes
    -----
    Use as a context manager (it owns an OpenGL context); :meth:`frame` renders the state at
    any time, interpolating between samples.
    """

    def __init__(
        self,
        scenario: Scenario,
        trajectory: Trajectory,
        *,
        width: int,
        height: int,
        title: str = "",
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if not (isinstance(value, (int, np.integer)) and 16 <= value <= 8192):
                raise RenderError(
                    f"{name} must be a whole number of pixels in 16..8192; got {value!r}"
                )
        self.scenario = scenario
        self.problem = scenario.problem
        self.trajectory = trajectory
        self.width, self.height = int(width), int(height)
        self.title = title
        model = copy.deepcopy(scenario.model)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        model.vis.quality.offsamples = 0  # multisampling costs 3-4x in software GL
        model.vis.quality.shadowsize = 0  # shadows are off (a flat map); skip their buffer
        model.vis.headlight.ambient[:] = 0.55
        model.vis.headlight.diffuse[:] = 0.45
        model.vis.headlight.specular[:] = 0.0
        self._robot_geoms = []
        for k, robot in enumerate(scenario.robots):
            geoms = np.flatnonzero(model.geom_bodyid == robot.body)
            model.geom_rgba[geoms] = rgba(robot_color(k))
            self._robot_geoms.append(geoms)
        problem = self.problem
        points = np.concatenate(
            [
                problem.starts,
                problem.goals,
                np.asarray(trajectory.positions).reshape(-1, 2),
                *(obstacle.outline(16) for obstacle in problem.obstacles),
            ]
        )
        pad = 0.5 * problem.safety_distance + float(np.max(problem.robot_radius)) + 5.0
        self.view = TopDownView(points, pad, model, width=self.width, height=self.height)
        self.model = model
        self.data = mujoco.MjData(model)
        self._qpos = np.array([r.qpos for r in scenario.robots])
        self._origins = np.array([scenario.model.body_pos[r.body][:2] for r in scenario.robots])
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # goals are drawn here, in the robots' colours
        rbound = [float(np.max(model.geom_rbound[g], initial=0.0)) for g in self._robot_geoms]
        self._marker = np.maximum(rbound, 0.012 * self.view.extent)
        self._font = ImageFont.load_default(size=max(10, round(self.height / 32)))
        self._renderer: mujoco.Renderer | None = None
        self._backend = gl_backend()

    def __enter__(self) -> Frames:
        with use_backend(self._backend):
            self._renderer = mujoco.Renderer(
                self.model, self.height, self.width, max_geom=self._max_geom()
            )
        return self

    def __exit__(self, *exc: object) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _max_geom(self) -> int:
        n = self.problem.n_robots
        per_robot = 2 * _CIRCLE_SEGMENTS + _TRAIL_SEGMENTS + 8  # circle, goal ring, trail, discs
        return self.model.ngeom + self.model.nsite + n * per_robot + 1  # + the background

    def world_to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """Pixel ``(column, row)`` of world points ``(..., 2)`` in metres."""
        return self.view.world_to_pixel(xy)

    # --- one frame ----------------------------------------------------------------------
    def _interpolate(self, values: np.ndarray, time: float) -> np.ndarray:
        t = np.asarray(self.trajectory.times)
        flat = np.asarray(values, dtype=float).reshape(len(t), -1)
        out = np.array([np.interp(time, t, flat[:, c]) for c in range(flat.shape[1])])
        return out.reshape(np.shape(values)[1:])

    def frame(self, time: float) -> np.ndarray:
        """The image at simulated ``time``, ``(height, width, 3)`` uint8."""
        if self._renderer is None:
            raise RuntimeError("Frames.frame() outside `with Frames(...) as frames:`")
        trajectory = self.trajectory
        positions = self._interpolate(trajectory.positions, time)
        wind = self._interpolate(trajectory.wind, time)
        separations = np.asarray(trajectory.separations)
        gaps = self._interpolate(separations, time) if separations.size else np.zeros(0)
        self.data.qpos[self._qpos] = positions - self._origins
        mujoco.mj_kinematics(self.model, self.data)
        renderer = self._renderer
        renderer.update_scene(self.data, camera=self.view.camera, scene_option=self._option)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            renderer.scene.flags[flag] = 0  # a flat map; shadows cost more than they show
        self.view.place(renderer.scene)
        violating = self._violating(gaps)
        # a map-coloured slab under everything: past the edge of the scenario's floor (or in a
        # scenario without one) the view is not black
        view = self.view
        half = 0.5 * view.extent
        add_slab(
            renderer.scene,
            (view.centre[0], view.centre[1], -5.0),
            (half * self.width / self.height + 1.0, half + 1.0, 0.05),
            rgba(BACKGROUND),
        )
        self._add_overlays(renderer.scene, positions, wind, time, violating)
        image = renderer.render()
        return self._caption(image, time, gaps, wind)

    def _violating(self, gaps: np.ndarray) -> set[int]:
        robots: set[int] = set()
        for column in np.flatnonzero(gaps < self.problem.safety_distance):
            robots.update(int(k) for k in self.problem.pairs[column])
        return robots

    def _add_overlays(self, scene, positions, wind, time, violating) -> None:
        problem = self.problem
        times = np.asarray(self.trajectory.times)
        recorded = np.asarray(self.trajectory.positions)
        window = np.flatnonzero((times > time - TRAIL_SECONDS) & (times < time))
        stride = max(1, -(-window.size // _TRAIL_SEGMENTS))
        window = window[(window - (window[0] if window.size else 0)) % stride == 0]
        angles = np.linspace(0.0, 2 * np.pi, _CIRCLE_SEGMENTS + 1)
        for k in range(problem.n_robots):
            rgb = robot_color(k)
            x, y = positions[k]
            gx, gy = problem.goals[k]
            marker = float(self._marker[k])
            # goal: a disc and a ring
            add_disc(scene, (gx, gy, -0.3), 1.4 * marker, rgba(rgb, 0.35))
            add_polyline(
                scene,
                np.stack(
                    [
                        gx + 1.4 * marker * np.cos(angles[::2]),
                        gy + 1.4 * marker * np.sin(angles[::2]),
                    ],
                    axis=1,
                ),
                -0.1,
                2.0,
                [rgba(rgb, 0.9)],
            )
            # trail, fading out with age
            trail = np.concatenate([recorded[window, k], positions[k][None]])
            if len(trail) > 1:
                fade = np.linspace(0.1, 0.9, len(trail) - 1)
                add_polyline(scene, trail, -0.2, 2.0, [rgba(rgb, a) for a in fade])
            # r_s / 2 circle, red while this robot is in a pair closer than r_s
            radius = 0.5 * problem.safety_distance + float(problem.robot_radius[k])
            ring = np.stack([x + radius * np.cos(angles), y + radius * np.sin(angles)], axis=1)
            if k in violating:
                add_polyline(scene, ring, 0.0, 3.0, [rgba((0.9, 0.05, 0.05), 1.0)])
            else:
                add_polyline(scene, ring, 0.0, 2.0, [rgba(rgb, 0.8)])
            # the robot, at least a few pixels wide
            add_disc(scene, (x, y, 0.5), marker, rgba(rgb, 1.0))
            # the wind at the robot
            speed = float(np.hypot(*wind[k]))
            if speed > 1e-9:
                length = 0.08 * self.view.extent * min(1.0, speed / 3.0) + marker
                tip = positions[k] + wind[k] / speed * length
                add_arrow(scene, (x, y, 1.0), (*tip, 1.0), 1.6 * self.view.metres_per_pixel)

    def _caption(self, image: np.ndarray, time: float, gaps: np.ndarray, wind) -> np.ndarray:
        picture = Image.fromarray(image)
        draw = ImageDraw.Draw(picture, "RGBA")
        bar = round(1.6 * self._font.size)
        draw.rectangle([0, 0, self.width, bar], fill=(20, 20, 28, 190))
        r_s = self.problem.safety_distance
        if gaps.size:
            smallest = float(gaps.min())
            text = f"t = {time:.1f} s   min separation {smallest:.1f} m (r_s {r_s:g} m)"
            color = (255, 90, 90) if smallest < r_s else (255, 255, 255)
        else:
            text, color = f"t = {time:.1f} s", (255, 255, 255)
        mean = np.mean(wind, axis=0)
        text += f"   wind {np.hypot(*mean):.1f} m/s"
        if self.title:
            text = f"{self.title}   {text}"
        draw.text((0.4 * self._font.size, 0.3 * self._font.size), text, fill=color, font=self._font)
        return np.asarray(picture)


# --- the entry point ------------------------------------------------------------------------


def _frame_times(times: np.ndarray, fps: float) -> np.ndarray:
    start, end = float(times[0]), float(times[-1])
    frames = np.arange(start, end + 1e-9, 1.0 / fps)
    if frames.size == 0 or frames[-1] < end - 1e-9:
        frames = np.append(frames, end)
    return frames


def render_run(
    scenario: Scenario,
    result: EpisodeResult,
    *,
    video: str | None,
    frames_dir: str | None,
    width: int = 960,
    height: int = 720,
    fps: int = 30,
    speed: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """Render a finished run offscreen, as a video and/or PNG frames.

    Parameters
    ----------
    scenario : Scenario
    result : EpisodeResult
        Its trajectory is replayed (one frame every ``speed / fps`` simulated seconds,
        positions interpolated between control periods).
    video : str or None
        ``.mp4`` (H.264 via imageio-ffmpeg) or ``.gif``.
    frames_dir : str or None
        Folder for ``frame_00000.png`` ... (created if missing).
    width, height : int
        Pixels (even numbers for ``.mp4``).
    fps : int
        Frames per second of video.
    speed : float
        Simulated seconds per second of video (1: real time; a frame costs about 0.2 s at
        960 x 720 in software GL, so an 80 s run at 30 fps takes minutes; raise ``speed`` or
        lower ``fps`` for a quick look).
    progress : callable or None
        Called as ``progress(done, total)`` with the number of frames rendered: once with
        ``done = 0`` before the first, then after about every tenth of them and after the last
        (``mtepp run`` prints these on stderr).

    Raises
    ------
    RenderError
        No headless OpenGL backend, an unknown video extension, or bad sizes.
    """
    if video is None and frames_dir is None:
        raise RenderError("render_run: give video=OUT.mp4|OUT.gif and/or frames_dir=DIR")
    if not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
        raise RenderError(f"fps must be a positive number; got {fps!r}")
    if not (isinstance(speed, (int, float)) and np.isfinite(speed) and speed > 0):
        raise RenderError(f"speed must be a positive number; got {speed!r}")
    suffix = Path(video).suffix.lower() if video else None
    if video is not None and suffix not in VIDEO_SUFFIXES:
        raise RenderError(
            f"video {video}: unknown extension {suffix or '(none)'!r}; "
            f"use one of {', '.join(VIDEO_SUFFIXES)}"
        )
    if suffix == ".mp4" and (width % 2 or height % 2):
        raise RenderError(f"an .mp4 needs even width and height; got {width} x {height}")
    folder = Path(frames_dir) if frames_dir is not None else None
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    times = _frame_times(np.asarray(result.trajectory.times), float(fps) / float(speed))
    writer = _video_writer(video, suffix, fps) if video is not None else None
    total = len(times)
    every = max(1, -(-total // 10))  # about a tenth of the frames, rounded up
    try:
        with Frames(
            scenario, result.trajectory, width=width, height=height, title=result.controller
        ) as frames:
            if progress is not None:
                progress(0, total)
            for index, time in enumerate(times):
                image = frames.frame(float(time))
                if writer is not None:
                    writer.append_data(image)
                if folder is not None:
                    Image.fromarray(image).save(folder / f"frame_{index:05d}.png")
                done = index + 1
                if progress is not None and (done % every == 0 or done == total):
                    progress(done, total)
    finally:
        if writer is not None:
            writer.close()


def _video_writer(video: str, suffix: str | None, fps: float):
    import imageio.v2 as imageio

    if suffix == ".mp4":
        return imageio.get_writer(
            video,
            format="FFMPEG",
            mode="I",
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            quality=7,
            macro_block_size=2,
        )
    return imageio.get_writer(video, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
