"""Offscreen renders of a run: a top-down MuJoCo view as a video (``.mp4``, ``.gif``) or PNGs.

:func:`render_run` replays the recorded trajectory (it sets ``qpos`` per frame; no physics) in
a copy of the scenario's model (which draws the obstacles, the scenario's own geoms, and
frames them in the view) and draws, on top of MuJoCo's scene, each robot's ``r_s / 2``
circle (the circles of a pair touch when it is exactly ``r_s`` apart; red while a pair is
closer), fading trails, the wind at each robot as an arrow, and the goals. A caption with the
time and the current minimum separation is drawn on each frame with Pillow (MuJoCo's overlay
text needs a window).

The OpenGL backend is chosen by :func:`harness.view.backend.gl_backend`; its
:class:`~harness.view.backend.RenderError` says what to install when none works.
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
from harness.view.colors import robot_color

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


def _rgba(rgb: tuple[float, float, float], alpha: float = 1.0) -> np.ndarray:
    return np.array([*rgb, alpha], dtype=np.float32)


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
            model.geom_rgba[geoms] = _rgba(robot_color(k))
            self._robot_geoms.append(geoms)
        self._frame_view(model)
        self.model = model
        self.data = mujoco.MjData(model)
        self._qpos = np.array([r.qpos for r in scenario.robots])
        self._origins = np.array([scenario.model.body_pos[r.body][:2] for r in scenario.robots])
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # goals are drawn here, in the robots' colours
        rbound = [float(np.max(model.geom_rbound[g], initial=0.0)) for g in self._robot_geoms]
        self._marker = np.maximum(rbound, 0.012 * self._extent)
        self._pixel = self._extent / self.height  # metres per pixel
        self._font = ImageFont.load_default(size=max(10, round(self.height / 32)))
        self._renderer: mujoco.Renderer | None = None
        self._backend = gl_backend()

    def _frame_view(self, model: mujoco.MjModel) -> None:
        """An orthographic view looking straight down at all starts, goals and paths.

        The view is set on the OpenGL cameras of the scene itself (:meth:`_place_camera`), not
        through ``mjvCamera`` and ``global/fovy``: MuJoCo 4.1 changed how an orthographic *free*
        camera derives its view height (from the distance and ``fovy`` as an angle; before, ``fovy``
        was the height in metres) and where it puts the eye, so a free camera cannot give the same
        picture on every supported version. An explicit frustum can.
        """
        problem = self.problem
        points = np.concatenate(
            [
                problem.starts,
                problem.goals,
                np.asarray(self.trajectory.positions).reshape(-1, 2),
                *(obstacle.outline(16) for obstacle in problem.obstacles),
            ]
        )
        pad = 0.5 * problem.safety_distance + float(np.max(problem.robot_radius)) + 5.0
        low, high = points.min(axis=0) - pad, points.max(axis=0) + pad
        span = high - low
        aspect = self.width / self.height
        extent = 1.04 * max(span[1], span[0] / aspect) / 0.92  # room for the caption bar
        centre = 0.5 * (low + high)
        centre[1] += 0.04 * extent
        self._extent = float(extent)  # the vertical view in metres
        self._centre = centre
        # The eye sits above everything the model and the overlays draw, looking down -z.
        top = float(np.max(model.geom_pos[:, 2] + model.geom_rbound, initial=0.0))
        self._eye_height = max(top, 0.0) + 10.0
        self._depth = self._eye_height + max(float(model.stat.extent), 10.0) + 10.0
        # mjv_updateScene still needs a camera; its frustum is replaced before every render.
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = [centre[0], centre[1], 0.0]
        camera.distance = self._eye_height
        camera.azimuth = 90.0
        camera.elevation = -90.0
        self.camera = camera

    def _place_camera(self, scene: mujoco.MjvScene) -> None:
        """Make both OpenGL cameras of ``scene`` the top-down orthographic view.

        World ``+x`` is to the right of the image and ``+y`` up; the image spans ``_extent``
        metres vertically around ``_centre``.
        """
        half = 0.5 * self._extent
        for gl_camera in scene.camera:
            gl_camera.pos[:] = [self._centre[0], self._centre[1], self._eye_height]
            gl_camera.forward[:] = [0.0, 0.0, -1.0]
            gl_camera.up[:] = [0.0, 1.0, 0.0]
            gl_camera.orthographic = 1
            if hasattr(gl_camera, "projection"):  # MuJoCo >= 4.1 reads the projection kind
                gl_camera.projection = mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC
            gl_camera.frustum_center = 0.0
            gl_camera.frustum_width = 0.0  # left and right follow the viewport aspect
            gl_camera.frustum_bottom = -half
            gl_camera.frustum_top = half
            gl_camera.frustum_near = 1.0
            gl_camera.frustum_far = self._depth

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
        centre = self._centre
        scale = self.height / self._extent
        xy = np.asarray(xy, dtype=float)
        column = 0.5 * self.width + (xy[..., 0] - centre[0]) * scale
        row = 0.5 * self.height - (xy[..., 1] - centre[1]) * scale
        return np.stack([column, row], axis=-1)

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
        renderer.update_scene(self.data, camera=self.camera, scene_option=self._option)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            renderer.scene.flags[flag] = 0  # a flat map; shadows cost more than they show
        self._place_camera(renderer.scene)
        violating = self._violating(gaps)
        self._background(renderer.scene)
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
            self._disc(scene, (gx, gy, -0.3), 1.4 * marker, _rgba(rgb, 0.35))
            self._polyline(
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
                [_rgba(rgb, 0.9)],
            )
            # trail, fading out with age
            trail = np.concatenate([recorded[window, k], positions[k][None]])
            if len(trail) > 1:
                fade = np.linspace(0.1, 0.9, len(trail) - 1)
                self._polyline(scene, trail, -0.2, 2.0, [_rgba(rgb, a) for a in fade])
            # r_s / 2 circle, red while this robot is in a pair closer than r_s
            radius = 0.5 * problem.safety_distance + float(problem.robot_radius[k])
            ring = np.stack([x + radius * np.cos(angles), y + radius * np.sin(angles)], axis=1)
            if k in violating:
                self._polyline(scene, ring, 0.0, 3.0, [_rgba((0.9, 0.05, 0.05), 1.0)])
            else:
                self._polyline(scene, ring, 0.0, 2.0, [_rgba(rgb, 0.8)])
            # the robot, at least a few pixels wide
            self._disc(scene, (x, y, 0.5), marker, _rgba(rgb, 1.0))
            # the wind at the robot
            speed = float(np.hypot(*wind[k]))
            if speed > 1e-9:
                length = 0.08 * self._extent * min(1.0, speed / 3.0) + marker
                tip = positions[k] + wind[k] / speed * length
                self._arrow(scene, (x, y, 1.0), (*tip, 1.0), 1.6 * self._pixel)

    def _polyline(self, scene, points: np.ndarray, z: float, width: float, colors) -> None:
        """Line segments through ``points (n, 2)``, ``width`` in pixels; one colour or one
        per segment.
        """
        for s in range(len(points) - 1):
            geom = self._add(scene)
            if geom is None:
                return
            rgba = colors[s] if len(colors) > 1 else colors[0]
            mujoco.mjv_initGeom(
                geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
            )
            mujoco.mjv_connector(
                geom,
                mujoco.mjtGeom.mjGEOM_LINE,
                width,
                np.array([points[s, 0], points[s, 1], z]),
                np.array([points[s + 1, 0], points[s + 1, 1], z]),
            )

    def _add(self, scene) -> mujoco.MjvGeom | None:
        if scene.ngeom >= scene.maxgeom:
            return None
        geom = scene.geoms[scene.ngeom]
        scene.ngeom += 1
        return geom

    def _arrow(self, scene, a, b, width) -> None:
        geom = self._add(scene)
        if geom is None:
            return
        mujoco.mjv_initGeom(
            geom,
            mujoco.mjtGeom.mjGEOM_ARROW,
            np.zeros(3),
            np.zeros(3),
            np.eye(3).ravel(),
            _rgba((0.25, 0.25, 0.3), 0.9),
        )
        mujoco.mjv_connector(
            geom,
            mujoco.mjtGeom.mjGEOM_ARROW,
            width,
            np.asarray(a, dtype=float),
            np.asarray(b, dtype=float),
        )

    def _background(self, scene) -> None:
        """A map-coloured slab under everything, so that the view past the edge of the
        scenario's floor (or a scenario without one) is not black.
        """
        geom = self._add(scene)
        if geom is None:
            return
        half = 0.5 * self._extent
        mujoco.mjv_initGeom(
            geom,
            mujoco.mjtGeom.mjGEOM_BOX,
            np.array([half * self.width / self.height + 1.0, half + 1.0, 0.05]),
            np.array([self._centre[0], self._centre[1], -5.0]),
            np.eye(3).ravel(),
            _rgba(BACKGROUND),
        )

    def _disc(self, scene, centre, radius, rgba) -> None:
        geom = self._add(scene)
        if geom is None:
            return
        mujoco.mjv_initGeom(
            geom,
            mujoco.mjtGeom.mjGEOM_CYLINDER,
            np.array([radius, radius, 0.1]),
            np.asarray(centre, dtype=float),
            np.eye(3).ravel(),
            rgba,
        )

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
