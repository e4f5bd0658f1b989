"""The top-down orthographic view of a render: where it looks, how far it spans, and the
pixel of a world point.

The view is set on the OpenGL cameras of the scene itself (:meth:`TopDownView.place`), not
through ``mjvCamera`` and ``global/fovy``: MuJoCo 4.1 changed how an orthographic *free*
camera derives its view height (from the distance and ``fovy`` as an angle; before, ``fovy``
was the height in metres) and where it puts the eye, so a free camera cannot give the same
picture on every supported version. An explicit frustum can.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["TopDownView"]

CAPTION_SHARE = 0.92
"""The share of the image height left to the map below the caption bar."""


class TopDownView:
    """An orthographic view looking straight down at ``points`` (all starts, goals, paths and
    obstacle outlines), with room for the caption bar.

    Parameters
    ----------
    points : (n, 2) array
        World points, m, that must be in view.
    pad : float
        Metres of margin around them.
    model : mujoco.MjModel
        The model drawn (the eye sits above its highest geom).
    width, height : int
        Pixels.

    Attributes
    ----------
    extent : float
        The vertical span of the image, m.
    centre : (2,) array
        The world point at the image centre, m.
    camera : mujoco.MjvCamera
        The camera ``mjv_updateScene`` needs; its frustum is replaced by :meth:`place`.
    """

    def __init__(
        self, points: np.ndarray, pad: float, model: mujoco.MjModel, *, width: int, height: int
    ) -> None:
        self.width, self.height = int(width), int(height)
        low, high = points.min(axis=0) - pad, points.max(axis=0) + pad
        span = high - low
        aspect = self.width / self.height
        extent = 1.04 * max(span[1], span[0] / aspect) / CAPTION_SHARE
        centre = 0.5 * (low + high)
        centre[1] += 0.04 * extent
        self.extent = float(extent)
        self.centre = centre
        # The eye sits above everything the model and the overlays draw, looking down -z.
        top = float(np.max(model.geom_pos[:, 2] + model.geom_rbound, initial=0.0))
        self.eye_height = max(top, 0.0) + 10.0
        self.depth = self.eye_height + max(float(model.stat.extent), 10.0) + 10.0
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = [centre[0], centre[1], 0.0]
        camera.distance = self.eye_height
        camera.azimuth = 90.0
        camera.elevation = -90.0
        self.camera = camera

    @property
    def metres_per_pixel(self) -> float:
        """The image's scale, m per pixel."""
        return self.extent / self.height

    def place(self, scene: mujoco.MjvScene) -> None:
        """Make both OpenGL cameras of ``scene`` this view.

        World ``+x`` is to the right of the image and ``+y`` up; the image spans ``extent``
        metres vertically around ``centre``.
        """
        half = 0.5 * self.extent
        for gl_camera in scene.camera:
            gl_camera.pos[:] = [self.centre[0], self.centre[1], self.eye_height]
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
            gl_camera.frustum_far = self.depth

    def world_to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """Pixel ``(column, row)`` of world points ``(..., 2)`` in metres."""
        scale = self.height / self.extent
        xy = np.asarray(xy, dtype=float)
        column = 0.5 * self.width + (xy[..., 0] - self.centre[0]) * scale
        row = 0.5 * self.height - (xy[..., 1] - self.centre[1]) * scale
        return np.stack([column, row], axis=-1)
