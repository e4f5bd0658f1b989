"""The headless OpenGL backend renders use: EGL, else OSMesa.

``MUJOCO_GL`` when set (``egl`` or ``osmesa``); otherwise EGL if it works on this machine (probed
once in a subprocess, since PyOpenGL's platform cannot change once chosen), else OSMesa.
:class:`RenderError` says what to install when neither works.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["BACKENDS", "RenderError", "gl_backend", "use_backend"]

BACKENDS = ("egl", "osmesa")
"""Headless OpenGL backends, in the order tried when ``MUJOCO_GL`` is not set."""
_INSTALL = {
    "egl": "apt-get install libegl1 (plus a GPU driver, or Mesa's libegl-mesa0 for software)",
    "osmesa": "apt-get install libosmesa6",
}
_PROBE = (
    "from mujoco.{0} import GLContext\n"
    "context = GLContext(8, 8)\n"
    "context.make_current()\n"
    "context.free()\n"
)


class RenderError(RuntimeError):
    """Rendering is impossible here (no OpenGL backend) or was asked for a bad output."""


def _probe(backend: str) -> str | None:
    """Try a backend in a fresh interpreter; ``None`` if it works, else the reason."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE.format(backend)],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return str(exc)
    if done.returncode == 0:
        return None
    lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit status {done.returncode}"


def gl_backend() -> str:
    """The OpenGL backend renders use in this process.

    ``MUJOCO_GL`` if set; else the platform PyOpenGL was already given (``PYOPENGL_PLATFORM``);
    else ``egl`` if a probe in a subprocess can create a context, else ``osmesa``.

    Raises
    ------
    RenderError
        If no headless backend works, naming the package to install.
    """
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if requested:
        if requested not in BACKENDS:
            raise RenderError(
                f"MUJOCO_GL={requested!r} cannot render offscreen without a display; "
                f"use MUJOCO_GL=egl or MUJOCO_GL=osmesa"
            )
        return requested
    if platform:
        if platform not in BACKENDS:
            raise RenderError(
                f"PYOPENGL_PLATFORM={platform!r} is set, so PyOpenGL cannot use a headless "
                "backend in this process; unset it or set it and MUJOCO_GL to egl or osmesa"
            )
        return platform
    reasons = {}
    for backend in BACKENDS:
        reason = _probe(backend)
        if reason is None:
            return backend
        reasons[backend] = reason
    raise RenderError(_no_backend_message(reasons))


def _no_backend_message(reasons: dict[str, str]) -> str:
    tried = "; ".join(f"{name}: {reason}" for name, reason in reasons.items())
    install = " or ".join(f"`{_INSTALL[name]}`" for name in reasons)
    return (
        f"no headless OpenGL backend works here ({tried}). Install one: {install}, "
        "then retry (or set MUJOCO_GL=egl / MUJOCO_GL=osmesa)"
    )


@contextmanager
def use_backend(backend: str) -> Iterator[None]:
    """Make ``mujoco.Renderer`` create a ``backend`` context while it is constructed.

    MuJoCo binds its context class when ``mujoco`` is first imported (from ``MUJOCO_GL``); the
    harness imports it long before a render is asked for, so the class is swapped for the
    duration of the constructor only.
    """
    from mujoco.rendering.classic import gl_context

    try:
        chosen = importlib.import_module(f"mujoco.{backend}").GLContext
    except Exception as exc:  # ImportError, OSError, or PyOpenGL's errors for a missing lib
        raise RenderError(_no_backend_message({backend: str(exc)})) from exc
    previous = getattr(gl_context, "GLContext", None)
    gl_context.GLContext = chosen
    try:
        yield
    finally:
        gl_context.GLContext = previous
