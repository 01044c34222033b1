"""The default OpenGL backend for offscreen rendering, set before mujoco is imported, and the
checks of the GL environment a user can set, and the choice of a GL context for offscreen
rendering (shared by the video renderer and the rendered camera).

mujoco reads MUJOCO_GL once, when it is first imported; heli_mj/__init__.py calls
`use_default_backend` before any heli_mj module imports mujoco, so mujoco picks EGL (headless,
on the CPU through Mesa if need be) unless the user chose a backend. This is the one place
heli_mj sets MUJOCO_GL. Only `os` is imported here; `load_mujoco` imports mujoco when a
command needs it and turns a backend that cannot load into one line. If mujoco was imported
earlier with another choice, `context_classes` still offers EGL and OSMesa contexts directly;
`open_context` tries them in order.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable

from heli_mj.errors import ConfigError

DEFAULT_BACKEND = "egl"
# the values mujoco accepts on Linux (mujoco/rendering/classic/gl_context.py); "disable" and
# its synonyms load no GL at all (no video)
BACKENDS = ("egl", "osmesa", "glx", "glfw", "disable")
_SYNONYMS = {"": "glfw", "enable": "glfw", "enabled": "glfw", "on": "glfw", "true": "glfw",
             "1": "glfw", "disabled": "disable", "off": "disable", "false": "disable",
             "0": "disable"}


def use_default_backend() -> None:
    """Set MUJOCO_GL to EGL unless the user set it; effective only before mujoco's import."""
    os.environ.setdefault("MUJOCO_GL", DEFAULT_BACKEND)


def chosen_backend() -> str:
    """The backend MUJOCO_GL names (synonyms folded), or a ConfigError naming the allowed
    values."""
    raw = os.environ.get("MUJOCO_GL", DEFAULT_BACKEND)
    v = raw.strip().lower()
    v = _SYNONYMS.get(v, v)
    if v not in BACKENDS:
        raise ConfigError(f"MUJOCO_GL={raw!r} is not one of {', '.join(BACKENDS)} (unset, "
                          f"heli_mj uses {DEFAULT_BACKEND})")
    return v


def pyopengl_conflict(backend: str | None = None) -> str | None:
    """Why PYOPENGL_PLATFORM stops the chosen backend from loading, or None."""
    backend = chosen_backend() if backend is None else backend
    plat = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if backend in ("egl", "osmesa") and plat and plat != backend:
        return (f"PYOPENGL_PLATFORM={plat!r} contradicts MUJOCO_GL={backend!r}: unset "
                f"PYOPENGL_PLATFORM (or set it to {backend!r})")
    return None


def load_mujoco():
    """Import mujoco (its import loads the GL backend MUJOCO_GL names) and return it; a bad
    value or a backend that cannot load is a one-line ConfigError with the fix."""
    if "mujoco" in sys.modules:
        return sys.modules["mujoco"]
    backend = chosen_backend()
    why = pyopengl_conflict(backend)
    try:
        import mujoco
    except Exception as e:  # noqa: BLE001 - mujoco's GL import fails with many types
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        fix = why or (f"unset MUJOCO_GL (heli_mj then uses {DEFAULT_BACKEND}) or set "
                      "MUJOCO_GL=disable for runs without video")
        raise ConfigError(f"mujoco cannot load its {backend} OpenGL backend "
                          f"(MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: {type(e).__name__}: "
                          f"{first}); {fix}") from None
    return mujoco


# MUJOCO_GL values that leave the choice to mujoco (GLFW on Linux)
_UNCHOSEN = ("", "glfw", "enable", "enabled", "on", "true", "1")


def mujoco_gl_choice() -> str:
    """The MUJOCO_GL value mujoco saw when it was imported ('' = unset: GLFW)."""
    try:
        from mujoco.rendering.classic import gl_context

        return str(getattr(gl_context, "_MUJOCO_GL", "")).lower()
    except ImportError:
        return os.environ.get("MUJOCO_GL", "").lower()


def render_fix() -> str:
    """What to do when no backend renders: the fix for the environment as it is."""
    try:
        why = pyopengl_conflict()
    except Exception:  # noqa: BLE001 - a bad MUJOCO_GL is reported elsewhere
        why = None
    if why:
        return why
    if mujoco_gl_choice() in ("egl", ""):
        return "install Mesa EGL (libegl1 libgl1-mesa-dri), or pass --no-video"
    return f"unset MUJOCO_GL (heli_mj then uses {DEFAULT_BACKEND}), or pass --no-video"


def context_classes(choice: str | None = None) -> list[tuple[str, type]]:
    """(name, GL context class) candidates, in the order to try them. A backend the user
    asked for through MUJOCO_GL (`choice`, default `mujoco_gl_choice()`) comes first;
    otherwise EGL, then OSMesa. GLFW only with a display: a failed GLFW attempt leaves GLX
    loaded and breaks the EGL attempt after it."""
    import mujoco

    out: list[tuple[str, type]] = []
    chosen = getattr(mujoco, "GLContext", None)
    choice = mujoco_gl_choice() if choice is None else choice
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if chosen is not None and (choice not in _UNCHOSEN or has_display):
        out.append((choice or "glfw", chosen))
    for name in ("egl", "osmesa"):
        try:
            if name == "egl":
                from mujoco.egl import GLContext as cls
            else:
                from mujoco.osmesa import GLContext as cls
        except Exception:  # noqa: BLE001 - a missing backend is just not a candidate
            continue
        if all(cls is not c for _, c in out):
            out.append((name, cls))
    if chosen is not None and not out:
        out.append((choice or "glfw", chosen))
    return out


def _quiet_failed_init(cls: type) -> None:
    """Give a GL context class a class-level `_context = None` where it has none: mujoco's
    OSMesa context (4.0.1) reads `self._context` in `free()`, which its `__del__` calls, and
    an `__init__` that failed before setting it (no OSMesa library on the machine) printed an
    "Exception ignored ... AttributeError" traceback under the one-line error. The instances
    that do initialise set their own."""
    if not hasattr(cls, "_context"):
        try:
            cls._context = None  # type: ignore[attr-defined]
        except (AttributeError, TypeError):  # pragma: no cover - a class that refuses it
            pass


class NoGLContext(Exception):
    """No candidate GL context could be made current and set up; `errors` says why, one
    "name: first line of the error" per candidate."""

    def __init__(self, errors: list[str]):
        super().__init__("; ".join(errors))
        self.errors = errors


def open_context(width: int, height: int, setup: Callable[[], object],
                 candidates: list[tuple[str, type]] | None = None) -> tuple[str, object, object]:
    """The first of `candidates` (default `context_classes()`) whose GL context of
    width x height can be made current and runs `setup()` (e.g. making an MjrContext):
    (backend name, GL context, what setup returned). Raises NoGLContext when none works."""
    errors = []
    for name, cls in context_classes() if candidates is None else candidates:
        gl = None
        _quiet_failed_init(cls)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gl = cls(width, height)
                gl.make_current()
                return name, gl, setup()
        except Exception as e:  # noqa: BLE001 - try the next backend, report all
            text = str(e).splitlines()[0] if str(e) else type(e).__name__
            errors.append(f"{name}: {text}".replace("{!r}", "?"))  # mujoco's unfilled format
            try:
                if gl is not None:
                    gl.free()
            except Exception:  # noqa: BLE001
                pass
    raise NoGLContext(errors)
