"""Headless landing videos: the VideoSink renders the run offscreen and streams it to an MP4.

Frames are taken at simulated times k/fps (the loop hands the sink a record at the first
control tick at or after each, `rate_hz`), rendered from the simulation's MjData (read only;
it holds the end of that tick, one tick, 4 ms in a landing, after the record) by tracking
cameras (`cameras`, aimed with the record's poses), overlaid with time, phase, height above
the deck and the touchdown verdict (`overlay`, text from `heli_mj.io.verdict`), and piped to
ffmpeg
(`encoder`), which runs in its own session, so Ctrl-C reaches only Python and `close()` can
still finish a playable file. The GL backend is chosen by `gl`, the context kept by `renderer`.
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import mujoco
import numpy as np

from heli_mj.errors import ConfigError, SinkError
from heli_mj.io.verdict import verdict_lines
from heli_mj.io.video.cameras import VIEWS, CameraPose, camera_for, tan_half_fov_min
from heli_mj.io.video.encoder import Encoder
from heli_mj.io.video.overlay import draw_hud, sensing_label
from heli_mj.io.video.renderer import Offscreen
from heli_mj.io.wind_arrows import RGBA as WIND_RGBA
from heli_mj.io.wind_arrows import wind_arrows
from heli_mj.sim import frames


class VideoSink:
    """Render the run to an MP4 (H.264, yuv420p) at simulated times k/fps.

    Options (fps, size, view and shadows default to what `heli-mj land` passes):
      path         output file, ending in .mp4 (its folder must exist)
      fps          frames per simulated second (default 30)
      size         (width, height) in pixels, multiples of 16 (default 640x480); with
                   view="both" each of the two views is width/2 x height (e.g. 1280x480)
      view         "chase": tracking camera on helicopter and deck; "wide": a far side view
                   of ship and descent; "both": the two side by side
      shadows      shadow mapping (off by default: it costs 2-3x; on, the shadow on the deck
                   shows the height)
      reflections  the sea's reflection pass (off by default: it doubles the cost)
      antialias    4x multisampling (off by default: on llvmpipe it costs about 1.6x)
      overlay      time, phase, height above the deck, sensing mode, touchdown and verdict
                   text
      hold_s       after finish(result), the last frame is held this long with the verdict
      crf, preset  libx264 quality (lower crf = better) and speed
    """

    def __init__(
        self,
        path: str | os.PathLike,
        fps: float = 30.0,
        size: tuple[int, int] = (640, 480),
        view: str = "chase",
        shadows: bool = False,
        reflections: bool = False,
        antialias: bool = False,
        overlay: bool = True,
        hold_s: float = 1.5,
        crf: int = 23,
        preset: str = "veryfast",
        wind_arrows: bool = False,
    ):
        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise ConfigError(f"video path {self.path} must end in .mp4")
        if not self.path.parent.is_dir():
            raise ConfigError(f"video folder {self.path.parent} does not exist")
        if not (isinstance(fps, int | float) and math.isfinite(fps) and 0 < fps <= 240):
            raise ConfigError(f"video fps={fps!r} must be a number in (0, 240]")
        try:
            w, h = (int(size[0]), int(size[1]))
        except (TypeError, ValueError, IndexError):
            raise ConfigError(f"video size={size!r} must be (width, height)") from None
        if w <= 0 or h <= 0 or w % 16 or h % 16:
            raise ConfigError(f"video size {w}x{h} must be positive multiples of 16")
        if view not in VIEWS:
            raise ConfigError(f"video view={view!r} must be one of {', '.join(VIEWS)}")
        if hold_s < 0:
            raise ConfigError(f"video hold_s={hold_s!r} must be >= 0")
        self.fps = float(fps)
        self.size = (w, h)
        self.view = view
        self.shadows = bool(shadows)
        self.reflections = bool(reflections)
        self.antialias = bool(antialias)
        self.overlay = bool(overlay)
        self.hold_s = float(hold_s)
        self.crf = int(crf)
        self.preset = preset
        self.wind_arrows = bool(wind_arrows)  # the mean air round the spot (io.wind_arrows)
        self._arrows: list = []
        self.cameras: list[list[CameraPose]] = []  # per frame, one pose per viewport
        self.frame_times: list[float] = []
        self.frames_written = 0
        self.render_seconds = 0.0
        self._gl: Offscreen | None = None
        self._enc: Encoder | None = None
        self._sim = None
        self._views: list = []
        self._next_k = 0
        self._last_frame: np.ndarray | None = None
        self._last_text: dict = {}
        self._touchdown_t: float | None = None
        self._finished = False
        self.error: SinkError | None = None  # a failed write: no more frames, close() raises
        self.removed: str | None = None  # why the file was removed, if it was

    @property
    def rate_hz(self) -> float:
        """How often the loop hands this sink a record: once per frame (Sink protocol)."""
        return self.fps

    # -- Sink protocol -----------------------------------------------------------------------
    def start(self, sim) -> None:
        try:
            self._start(sim)
        except BaseException:
            self._abandon()
            raise

    def _start(self, sim) -> None:
        self._sim = sim
        w, h = self.size
        self._gl = Offscreen(sim.scene.model, w, h, antialias=self.antialias)
        self._gl.set_flags(self.shadows, self.reflections)
        if self.view == "both":
            half = w // 2
            self._views = [("chase", camera_for("chase"), (0, 0, half, h)),
                           ("wide", camera_for("wide"), (half, 0, w - half, h))]
        else:
            self._views = [(self.view, camera_for(self.view), (0, 0, w, h))]
        self._fovy = math.radians(float(sim.scene.model.vis.global_.fovy))
        self._blade = _geom_id(sim.scene.model, "blade_1")
        self._arrows = wind_arrows(sim) if self.wind_arrows else []
        self._enc = Encoder(self.path, w, h, self.fps, self.crf, self.preset)

    def step(self, rec) -> None:
        if "touchdown" in rec.events and self._touchdown_t is None:
            self._touchdown_t = rec.t
        # frames due at k/fps <= t (several if the physics step is longer than a frame)
        n_due = math.floor(rec.t * self.fps + 1e-6) + 1 - self._next_k
        if n_due <= 0 or self.error is not None:
            return
        self._next_k += n_due
        frame = self._render(rec)
        self._write(frame, n_due)

    def _write(self, frame: np.ndarray, n: int) -> None:
        """Write `frame` n times; a failed write is kept (the run goes on, close() raises)."""
        try:
            for _ in range(n):
                self._enc.write(frame)
                self.frames_written += 1
        except SinkError as e:
            self.error = e

    def finish(self, result: dict) -> None:
        self._finished = True
        if self._last_frame is None or self.hold_s <= 0 or self._enc is None or self.error:
            return
        frame = self._draw(self._last_frame, {**self._last_text,
                                              "verdict": verdict_lines(result)})
        self._write(frame, int(round(self.hold_s * self.fps)))

    def close(self) -> None:
        """Finish the MP4. A video without a single frame is not playable: it is removed
        (`removed` says why), as is one that could not be written, which raises a SinkError."""
        err = self.error
        try:
            if self._enc is not None:
                self._enc.close()
        except SinkError as e:
            err = err or e
        finally:
            self._enc = None
            self._release_gl()
        if err is not None or self.frames_written == 0:
            try:
                self.path.unlink(missing_ok=True)
            except OSError:
                pass
            self.removed = "no frame yet" if err is None else "writing it failed"
        if err is not None:
            raise SinkError(f"{err}; the unplayable file was removed",
                            files=[self.path]) from None

    def _abandon(self) -> None:
        """A start() that failed half way: stop ffmpeg, free GL, leave no file."""
        enc, self._enc = self._enc, None
        if enc is not None:
            try:
                enc.close()
            except SinkError:
                pass
            self.path.unlink(missing_ok=True)
        self._release_gl()

    def _release_gl(self) -> None:
        if self._gl is not None:
            # GL objects belong to their thread; elsewhere leave them to the process exit
            if threading.get_ident() == self._gl.thread:
                self._gl.close()
            self._gl = None

    # -- rendering -----------------------------------------------------------------------------
    def _render(self, rec) -> np.ndarray:
        t0 = time.perf_counter()
        gl = self._gl
        gl.check_thread()
        data = self._sim.scene.data
        spin = self._spinner(rec) if self._blade >= 0 else None
        if self._arrows:
            spin = self._with_arrows(spin)
        n_deck = frames.vec_to_mj(rec.deck.normal_up)
        poses = []
        for view, cam, rect in self._views:
            _, _, w, h = rect
            cam.update(rec.t, rec.heli_pos_mj, rec.deck_pos_mj,
                       tan_half_fov_min(self._fovy, w, h), n_deck)
            poses.append(gl.render_view(data, cam.cam, rect, rec.t, view, spin))
        raw = gl.read()
        self.cameras.append(poses)
        self.frame_times.append(rec.t)
        text = {
            "t": rec.t, "phase": rec.phase, "height": rec.height_above_deck,
            "sensing": sensing_label(self._sim), "touchdown": self._touchdown_t,
        }
        self._last_frame, self._last_text = raw, text
        out = self._draw(raw, text)
        self.render_seconds += time.perf_counter() - t0
        return out

    def _draw(self, raw: np.ndarray, text: dict) -> np.ndarray:
        if not self.overlay:
            return raw
        return draw_hud(raw, text, [(view, rect) for view, _, rect in self._views])

    def _with_arrows(self, decorate):
        """`decorate` (or nothing), then the wind arrows added to the scene's geoms."""
        arrows = self._arrows

        def draw(scn):
            if decorate is not None:
                decorate(scn)
            for a, b in arrows:
                if scn.ngeom >= scn.maxgeom:
                    break
                g = scn.geoms[scn.ngeom]
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                                    np.eye(3).ravel(), np.array(WIND_RGBA, dtype=np.float32))
                mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.04, a, b)
                scn.ngeom += 1

        return draw

    def _spinner(self, rec):
        """Turn the rotor blade about the mast while the rotor is on (decoration only)."""
        if not np.any(rec.u):
            return None
        angle = 2.3 * self._next_k  # rad per frame: reads as spinning at 30 fps
        blade = self._blade

        def decorate(scn):
            for i in range(scn.ngeom):
                g = scn.geoms[i]
                if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid == blade:
                    R = np.array(g.mat, dtype=float).reshape(3, 3)
                    c, s = math.cos(angle), math.sin(angle)
                    g.mat[:] = (R @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])).astype(
                        np.float32)
                    break

        return decorate


def _geom_id(model: mujoco.MjModel, name: str) -> int:
    try:
        return model.geom(name).id
    except KeyError:
        return -1
