"""Offscreen MuJoCo rendering: one GL context, MjrContext and MjvScene for a model, rendering
viewports of an image from a (read only) MjData and reading the pixels back."""

from __future__ import annotations

import threading
from collections.abc import Callable

import mujoco
import numpy as np

from heli_mj._gl import NoGLContext, open_context
from heli_mj.errors import SinkError
from heli_mj.io.video import gl as _gl
from heli_mj.io.video.cameras import CameraPose


class Offscreen:
    """One GL context + MjrContext + MjvScene for a model; must be used in its own thread.

    The GL backends of `heli_mj.io.video.gl.context_classes` are tried in order; when none
    works, a one-line SinkError lists why each failed.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, max_geom: int = 2000,
                 antialias: bool = False):
        self.model = model
        self.width, self.height = width, height
        self.thread = threading.get_ident()
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise SinkError(
                f"video size {width}x{height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} "
                "(<visual><global offwidth offheight> in assets/scene.xml)"
            )
        try:
            self.backend, self.gl, self.con = open_context(
                width, height, lambda: _mjr_context(model, 4 if antialias else 0),
                _gl.context_classes())
        except NoGLContext as e:
            raise SinkError("no OpenGL backend for offscreen rendering works ("
                            + "; ".join(e.errors) + f"); {_gl.render_fix()}") from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
        self.scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[3] = 1  # the skids are collision geoms (group 3): show them
        self._buf = np.empty((height, width, 3), dtype=np.uint8)
        self._full = mujoco.MjrRect(0, 0, width, height)

    def set_flags(self, shadows: bool, reflections: bool) -> None:
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(reflections)

    def check_thread(self) -> None:
        if threading.get_ident() != self.thread:
            raise SinkError(
                "a MuJoCo renderer must be used in the thread that created it "
                "(start the VideoSink in the simulation's thread)"
            )

    def render_view(self, data: mujoco.MjData, cam: mujoco.MjvCamera,
                    rect: tuple[int, int, int, int], t: float, view: str,
                    decorate: Callable[[mujoco.MjvScene], None] | None = None) -> CameraPose:
        """Render into rect = (left, top, w, h) of the image; return the camera used.
        `decorate(scene)` may change the scene's geoms before they are drawn."""
        left, top, w, h = rect
        mujoco.mjv_updateScene(
            self.model, data, self.option, None, cam, mujoco.mjtCatBit.mjCAT_ALL, self.scene
        )
        if decorate is not None:
            decorate(self.scene)
        mujoco.mjr_render(mujoco.MjrRect(left, self.height - top - h, w, h), self.scene, self.con)
        c = self.scene.camera[0]
        tan_half = float(c.frustum_top) / float(c.frustum_near)
        aspect = (float(c.frustum_width) / float(c.frustum_top)) if c.frustum_width else w / h
        return CameraPose(
            t=t, view=view, pos=np.array(c.pos, dtype=float),
            forward=np.array(c.forward, dtype=float), up=np.array(c.up, dtype=float),
            tan_half_fovy=tan_half, aspect=aspect, viewport=(left, top, w, h),
        )

    def read(self) -> np.ndarray:
        """The whole buffer, top row first (a fresh array)."""
        mujoco.mjr_readPixels(self._buf, None, self._full, self.con)
        return np.flipud(self._buf).copy()

    def close(self) -> None:
        if self.con is not None:
            try:
                self.gl.make_current()
                self.con.free()
            except Exception:  # noqa: BLE001
                pass
            self.con = None
        if self.gl is not None:
            try:
                self.gl.free()
            except Exception:  # noqa: BLE001
                pass
            self.gl = None


def _mjr_context(model: mujoco.MjModel, samples: int) -> mujoco.MjrContext:
    """An MjrContext with `samples` multisampling; the model's own setting is restored (the
    context copies it), so rendering changes nothing in the simulated model."""
    q = model.vis.quality
    saved = int(q.offsamples)
    q.offsamples = samples
    try:
        return mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
    finally:
        q.offsamples = saved
