"""Frames of `DeckLanding-v0` (`render_mode="rgb_array"`): the landing video's offscreen EGL
renderer (`heli_mj.io.video.renderer.Offscreen`) and its chase camera, which keeps the
helicopter and the pad in view."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from heli_mj.io.video.cameras import camera_for, tan_half_fov_min
from heli_mj.io.video.renderer import Offscreen
from heli_mj.sim import frames
from heli_mj.sim.scene import Scene


class ChaseRenderer:
    """RGB frames (height, width, 3) of a scene from the chase camera. The GL context is made
    at the first frame, in the calling thread, and remade when an episode brings a new scene's
    model; `close` frees it."""

    def __init__(self, width: int, height: int):
        self.size = (int(width), int(height))
        self._gl: Offscreen | None = None
        self._model: mujoco.MjModel | None = None
        self._cam = None

    def frame(self, scene: Scene, t: float, deck_normal_up: np.ndarray) -> np.ndarray:
        """The frame of the scene's MjData now; `deck_normal_up` is N_pf (NED)."""
        w, h = self.size
        if self._model is not scene.model:
            self.close()
            self._gl = Offscreen(scene.model, w, h)
            self._gl.set_flags(shadows=False, reflections=False)
            self._model = scene.model
            self._cam = camera_for("chase")
        gl = self._gl
        gl.check_thread()
        d = scene.data
        heli = d.qpos[scene.heli_qadr:scene.heli_qadr + 3]
        deck = d.qpos[scene.deck_qadr:scene.deck_qadr + 3]
        n_up = frames.vec_to_mj(deck_normal_up)
        fovy = math.radians(float(scene.model.vis.global_.fovy))
        self._cam.update(t, heli, deck, tan_half_fov_min(fovy, w, h), n_up)
        gl.render_view(d, self._cam.cam, (0, 0, w, h), t, "chase")
        return gl.read()

    def close(self) -> None:
        if self._gl is not None:
            self._gl.close()
            self._gl = None
        self._model = None
