"""The headless OpenGL context, and the model's cameras and offscreen buffer size.

``import mujoco`` reads ``MUJOCO_GL`` once and picks its backend then (glfw
when unset, which needs a display), and this package imports mujoco long
before a video is asked for.  So the context is made here, from
``mujoco.egl`` or ``mujoco.osmesa`` directly (``gl_backend``), probed once a
process and never by writing the environment.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable

import mujoco

from mj_teleop.errors import RenderError

__all__ = ["BACKENDS", "INSTALL_HINT", "gl_backend", "gl_max_size", "model_limits"]

#: Headless GL backends tried in order when ``MUJOCO_GL`` is unset, and how to install each.
BACKENDS: tuple[str, ...] = ("egl", "osmesa")
INSTALL_HINT = {
    "egl": "apt-get install libegl1 libgl1-mesa-dri",
    "osmesa": "apt-get install libosmesa6",
}

#: The probed backend, once found (``gl_backend``).
_backend: tuple[str, Callable[..., object]] | None = None
#: The backend's largest offscreen buffer side (GL_MAX_RENDERBUFFER_SIZE), read by
#: ``gl_backend``'s probe; None when it could not be read.
_max_size: int | None = None


def gl_backend() -> tuple[str, Callable[..., object]]:
    """The headless GL backend: ``(name, GLContext class)``, probed once per process.

    ``MUJOCO_GL`` set: that backend only (``egl``, ``osmesa``, or mujoco's own
    choice for any other value).  Unset: ``egl``, then ``osmesa``.  The
    environment is never written (no process-wide side effects).

    Raises:
      RenderError: no backend could make a context; the message has the fix.
    """
    global _backend, _max_size
    if _backend is not None:
        return _backend
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    names = (requested,) if requested else BACKENDS
    failures = []
    for name in names:
        try:
            if name in INSTALL_HINT:
                cls = importlib.import_module(f"mujoco.{name}").GLContext
            else:
                cls = mujoco.GLContext
            ctx = cls(16, 16)
            ctx.make_current()
            _max_size = _read_max_size(name)
            ctx.free()
        except Exception as exc:  # noqa: BLE001 - any failure means "not this backend"
            failures.append(f"{name}: {type(exc).__name__}: {exc}")
            continue
        _backend = (name, cls)
        return _backend
    fixes = "; ".join(f"for {n}: {INSTALL_HINT[n]}" for n in names if n in INSTALL_HINT)
    raise RenderError(
        "no working headless OpenGL backend for the video "
        f"(MUJOCO_GL={requested or 'unset'}; tried {', '.join(names)}). "
        f"Install one ({fixes or 'or set MUJOCO_GL=egl or osmesa'}), "
        "or leave out --video. Details: " + " | ".join(failures))


#: GL_MAX_RENDERBUFFER_SIZE, and the library each backend's GL functions are in.
_GL_MAX_RENDERBUFFER_SIZE = 0x84E8
_GL_LIBRARIES = {"egl": ("OpenGL", "GL"), "osmesa": ("OSMesa",)}


def _read_max_size(name: str) -> int | None:
    """GL_MAX_RENDERBUFFER_SIZE of the current context (backend ``name``): MuJoCo's
    offscreen buffer is renderbuffers, and a side beyond it is "Offscreen framebuffer is
    not complete".  Asked through ctypes (the GL library the backend uses), None if no
    library answers."""
    import ctypes
    import ctypes.util

    for lib in _GL_LIBRARIES.get(name, ("GL",)):
        found = ctypes.util.find_library(lib)
        if not found:
            continue
        try:
            get = ctypes.CDLL(found).glGetIntegerv
        except (OSError, AttributeError):
            continue
        value = ctypes.c_int(0)
        get(_GL_MAX_RENDERBUFFER_SIZE, ctypes.byref(value))
        return value.value if value.value > 0 else None
    return None


def gl_max_size() -> int | None:
    """The headless backend's largest offscreen buffer side in pixels (probing the
    backend as ``gl_backend`` does), or None if the backend does not say."""
    gl_backend()
    return _max_size


def model_limits(model: mujoco.MjModel | None = None) -> tuple[list[str], int, int]:
    """The model's camera names and offscreen buffer size (offwidth, offheight)."""
    if model is None:
        from mj_teleop._resources import model_path

        model = mujoco.MjModel.from_xml_path(str(model_path()))
    cams = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    g = model.vis.global_
    return cams, int(g.offwidth), int(g.offheight)
