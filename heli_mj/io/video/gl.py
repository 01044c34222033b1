"""The OpenGL backend for offscreen rendering (the video's view of `heli_mj._gl`).

mujoco reads MUJOCO_GL once, when it is first imported; `heli_mj._gl.use_default_backend` (run
by heli_mj/__init__.py) makes EGL the default. If mujoco was imported earlier with another
choice, `context_classes` still offers EGL and OSMesa contexts directly; the renderer tries them
in order. The choice of context lives in `heli_mj._gl`, shared with the rendered camera of
`heli_mj.sensing.vision_render`.

Nothing here imports mujoco at import time.
"""

from __future__ import annotations

from heli_mj import _gl
from heli_mj._gl import (
    DEFAULT_BACKEND,
    mujoco_gl_choice,
    pyopengl_conflict,  # noqa: F401 - part of the video's view
    render_fix,
    use_default_backend,
)

__all__ = ["DEFAULT_BACKEND", "context_classes", "mujoco_gl_choice", "render_fix",
           "use_default_backend"]


def context_classes() -> list[tuple[str, type]]:
    """(name, GL context class) candidates, in the order to try them (`heli_mj._gl`), for
    the backend `mujoco_gl_choice` reports."""
    return _gl.context_classes(mujoco_gl_choice())
