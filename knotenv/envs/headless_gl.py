"""Pick a headless OpenGL backend for MuJoCo's offscreen renderer: EGL, else OSMesa.

MuJoCo chooses its GL backend from ``MUJOCO_GL`` when it is first imported, and
PyOpenGL fixes its platform (``PYOPENGL_PLATFORM``) on its first import, so the
choice can only be changed before OpenGL is loaded. :func:`ensure_backend`:

* ``MUJOCO_GL=egl`` (recommended) or unset: EGL when ``libEGL`` is found, else
  OSMesa when ``libOSMesa`` is found;
* ``MUJOCO_GL=osmesa`` / ``glfw`` / ``glx``: that backend, as MuJoCo set it up;
* otherwise :class:`PixelsUnavailableError`, naming what is missing.

It patches ``mujoco.rendering.classic.gl_context.GLContext``, which
``mujoco.Renderer`` reads when it is constructed. It also sets
``LP_NUM_THREADS=0`` unless already set: Mesa's software rasterizer (llvmpipe)
then draws in the calling thread. With its worker threads, each small frame
waits for them to get a core, which on a loaded machine cost more than the
drawing (measured with ``python -m knotenv.bench.pixels``, 1 × 84², load ~5 on
2 cores: +55 % env step wall time with threads vs +18 % without). GPU drivers
ignore the variable. Mesa reads it when the first GL context is created.
"""

from __future__ import annotations

import ctypes.util
import functools
import os
import sys

import numpy as np

HEADLESS = ("egl", "osmesa")
_chosen: str | None = None


class PixelsUnavailableError(RuntimeError):
    """No OpenGL backend for offscreen rendering; the message names what is missing."""


def _have(lib: str) -> bool:
    return ctypes.util.find_library(lib) is not None


def _gl_module():
    from mujoco.rendering.classic import gl_context

    return gl_context


def _load(name: str):
    platform = os.environ.get("PYOPENGL_PLATFORM", "").lower()
    if "OpenGL" in sys.modules and platform != name:
        raise PixelsUnavailableError(
            f"cannot switch MuJoCo to the {name} GL backend: PyOpenGL is already loaded for "
            f"PYOPENGL_PLATFORM={platform!r}; set MUJOCO_GL={name} before Python starts"
        )
    if name == "egl":
        from mujoco.egl import GLContext
    else:
        from mujoco.osmesa import GLContext
    return GLContext


def ensure_backend() -> str:
    """Make ``mujoco.Renderer`` use a working headless backend; returns its name (cached per process)."""
    global _chosen
    if _chosen is not None:
        return _chosen
    os.environ.setdefault("LP_NUM_THREADS", "0")
    requested = os.environ.get("MUJOCO_GL", "").lower().strip()
    gl = _gl_module()
    if requested in ("disable", "disabled", "off", "false", "0"):
        raise PixelsUnavailableError(f"MUJOCO_GL={requested!r} disables rendering; set MUJOCO_GL=egl (or osmesa)")
    if requested in ("osmesa", "glfw", "glx"):
        if not hasattr(gl, "GLContext"):
            raise PixelsUnavailableError(f"MUJOCO_GL={requested}: MuJoCo found no usable GL backend")
        _chosen = requested
        return _chosen
    if requested not in ("", "egl"):
        raise PixelsUnavailableError(f"MUJOCO_GL={requested!r} is not a headless backend; use egl or osmesa")
    missing = []
    for name, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if not _have(lib):
            missing.append(f"lib{lib} (for {name})")
            continue
        try:
            gl.GLContext = _load(name)
        except ImportError as e:
            missing.append(f"{name} backend ({e})")
            continue
        _chosen = name
        return name
    raise PixelsUnavailableError(
        "no headless OpenGL for pixel observations: missing "
        + " and ".join(missing)
        + "; install libegl1 (Mesa or a GPU driver) or libosmesa6, and set MUJOCO_GL=egl"
    )


def make_renderer(model, height: int, width: int, max_geom: int = 10000):
    """A ``mujoco.Renderer`` (with ``render_rgb``); a failed GL context becomes :class:`PixelsUnavailableError`
    naming the backend."""
    import mujoco

    backend = ensure_backend()
    try:
        r = _renderer_class()(model, height, width, max_geom=max_geom)
        r._rgb_buffer = np.empty((height, width, 3), np.uint8)
        return r
    except (RuntimeError, ImportError, OSError, mujoco.FatalError) as e:  # not ValueError: a bad size is a bug
        msg = f"could not create an offscreen OpenGL context with MUJOCO_GL={backend}: {e}"
        raise PixelsUnavailableError(msg) from e


@functools.cache
def _renderer_class():
    """``mujoco.Renderer`` with ``render_rgb`` (built on first use: mujoco is imported once the backend is chosen)."""
    import mujoco

    class Renderer(mujoco.Renderer):
        def render_rgb(self) -> np.ndarray:
            """``render()`` of an RGB image without its per-call bookkeeping, the same pixels (tested).

            ``Renderer.render`` saves and restores the scene's flags (for its depth and segmentation modes), checks
            the output's shape and flips the image in place through a temporary; per 84 x 84 frame that was about
            4 % of the render, which pixel observations pay every env step (issue #16's 30 % budget).
            """
            if self._gl_context:
                self._gl_context.make_current()
            buf = self._rgb_buffer
            mujoco.mjr_render(self._rect, self._scene, self._mjr_context)
            mujoco.mjr_readPixels(buf, None, self._rect, self._mjr_context)
            return buf[::-1].copy() if self._gl_context else buf.copy()  # EGL and OSMesa read bottom row first

    return Renderer


__all__ = ["PixelsUnavailableError", "ensure_backend", "make_renderer"]
