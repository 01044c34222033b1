"""Flight scenarios of thesis ch. 4-5: attitude tracking, figure eight, wind gusts.

Each is a small composition of Scene + deck + pilot + Simulation; none copies the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heli_mj.control.attitude import AttitudeController, wrap_angle
from heli_mj.control.cascade import THESIS_CASCADE, CascadeConfig, CascadeController
from heli_mj.errors import ConfigError
from heli_mj.model.dynamics import rotation
from heli_mj.model.params import HeliParams
from heli_mj.model.state import EUL, POS, VEL
from heli_mj.model.trim import trim
from heli_mj.sim.loop import BasePilot, Reference, Simulation
from heli_mj.sim.scene import Scene, SceneConfig
from heli_mj.world.deck import SinusoidDeck
from heli_mj.world.wind import Gust

GUST_KINDS = ("impulse", "step")
# Free-flight scenarios fly far from the ship so that nothing touches the deck.
FREE_FLIGHT_ORIGIN = np.array([-80.0, -80.0, -60.0])  # NED, m


class TrajectoryPilot(BasePilot):
    """Cascade tracking a reference trajectory (t -> pos, vel, acc), every control step.

    `table` (optional): a callable returning, at each tick, a plan reference (anything with
    `grid`, e.g. `heli_mj.planning.reference.PlanReference`) whose scalar `__call__` is what
    `trajectory` returns now, or None; while it gives one, the tick samples it inside the
    cascade's compiled call (`CascadeController.command_on_table`, the same bits)."""

    phase = "track"

    def __init__(self, cascade: CascadeController, trajectory, table=None):
        self.cascade = cascade
        self.trajectory = trajectory
        self.table = table
        self._ref: Reference | None = None
        self._target: tuple | None = None
        self._target_row: np.ndarray | None = None  # or the sampled row (15,) of a table

    def command(self, obs):
        c = self.cascade
        if c.thrust_observer is not None:
            c.observe_thrust(self.specific_force_z(obs), hold=bool(obs.weight_on_skids))
        t = obs.t
        self._ref = None  # built when asked for (a sink's record), not at every tick
        ref = self.table() if self.table is not None else None
        if ref is not None and t.__class__ is float:
            tab, t0, dt = ref.grid
            done = c.command_on_table(obs.x, tab, t0, dt, t)
            if done is not None:
                self._target = None
                u, self._target_row = done
                return u
        pos, vel, acc = self.trajectory(t)
        self._target, self._target_row = (pos, vel, acc), None
        return self.cascade.command(obs.x, pos, vel, acc)

    def specific_force_z(self, obs) -> float | None:
        """The accelerometer's body-z specific force (m/s^2, FRD) for the cascade's thrust
        observer: the IMU reading of the observation (None without one)."""
        imu = obs.readings.get("imu")
        return None if imu is None else float(imu.value[5])

    def reference(self):
        if self._target is None and self._target_row is not None:
            row = self._target_row
            self._target = (row[0:3], row[3:6], row[6:9])
        if self._ref is None and self._target is not None:
            c = self.cascade
            self._ref = Reference(*self._target, c.last_euler_ref, c.last_euler_rate_ref)
        return self._ref


class AttitudePilot(BasePilot):
    """Attitude loop alone with fixed T_M (Fig. 4.2-4.6)."""

    phase = "attitude"

    def __init__(self, att: AttitudeController, T_M: float, amp: float = 0.5):
        self.att, self.T_M, self.amp = att, T_M, amp
        self._ref = None

    def command(self, obs):
        t, x = obs.t, obs.x
        ref = self.amp * np.sin(t) * np.ones(3)
        rate = self.amp * np.cos(t) * np.ones(3)
        acc = -self.amp * np.sin(t) * np.ones(3)
        u = self.att(x, ref, rate, self.T_M, acc)
        self._ref = Reference(x[POS], x[VEL], np.zeros(3), ref, rate)
        return np.array([u[0], u[1], self.T_M, u[2]])

    def reference(self):
        return self._ref


def make_scene(params: HeliParams, timestep: float | None = None) -> Scene:
    """The scene; `timestep` None keeps the scene's own (SceneConfig's default)."""
    return Scene(params, SceneConfig(timestep=timestep))


def _make_sim(scene, pilot, x0, control_every=1, wind=None, sinks=None, config=None):
    sim = Simulation(scene, SinusoidDeck(scale=0.0), pilot, wind=wind,
                     control_every=control_every, sinks=sinks, config=config)
    sim.init_state(x0)
    return sim


def attitude_tracking(
    thrust_scale: float = 1.0,
    duration: float = 10.0,
    feedforward: bool = False,
    params: HeliParams | None = None,
    timestep: float | None = None,
) -> dict:
    """Track 0.5 sin(t) rad on all three angles with T_M = S m g (sec. 4.2.4-4.2.5)."""
    params = params or HeliParams()
    scene = make_scene(params, timestep)
    timestep = float(scene.model.opt.timestep)
    att = AttitudeController(params, feedforward=feedforward)
    pilot = AttitudePilot(att, thrust_scale * params.m * params.g)
    x0 = np.zeros(12)
    x0[POS] = FREE_FLIGHT_ORIGIN + np.array([0, 0, -400.0])
    sim = _make_sim(scene, pilot, x0)
    errs = []
    n = int(round(duration / timestep))
    for _ in range(n):
        sim.step()  # one control tick; tick_x is the state the pilot saw
        errs.append(wrap_angle(sim.tick_x[EUL] - pilot._ref.euler))
    e = np.degrees(np.abs(np.array(errs)))
    mx = e.max(axis=0)
    return {
        "thrust_scale": thrust_scale,
        "feedforward": feedforward,
        "max_error_deg": {"phi": float(mx[0]), "theta": float(mx[1]), "psi": float(mx[2])},
        "rms_error_deg": dict(zip(("phi", "theta", "psi"),
                                  np.sqrt((e**2).mean(axis=0)).round(6).tolist(), strict=True)),
        "closed_loop_poles": sorted(np.linalg.eigvals(att.A - att.B @ att.L).real.tolist()),
        "duration": duration,
    }


# -- figure eight (sec. 5.1) --------------------------------------------------------
def bump(t: float) -> tuple[float, float, float]:
    """f_smooth of eq. 5.2 and its first two derivatives.

    As printed, f(5) = e^-1 but f = 1 for t > 5 (a jump). The reading that matches the text
    ('C1 around t = 5') is f = exp(1 - 1/(1 - (0.2 t - 1)^2)), which reaches 1 with zero slope.
    """
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= 5.0:
        return 1.0, 0.0, 0.0
    y = 0.2 * t - 1.0
    w = 1.0 - y * y
    f = np.exp(1.0 - 1.0 / w)
    g1 = -2.0 * y / w**2
    g2 = -2.0 / w**2 - 8.0 * y * y / w**3
    return f, f * g1 * 0.2, f * (g1 * g1 + g2) * 0.04


@dataclass(frozen=True)
class FigureEight:
    """Table 5.1: Gamma_8 = R(alpha, beta, gamma) [a sin wt, a sin wt cos wt, 0] * f_smooth."""

    a: float = 6.0
    omega: float = 0.7
    angles_deg: tuple = (45.0, 45.0, 45.0)
    origin: tuple = tuple(FREE_FLIGHT_ORIGIN)

    def __call__(self, t: float):
        a, w = self.a, self.omega
        R = rotation(np.radians(self.angles_deg))
        s, c = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(2 * w * t), np.cos(2 * w * t)
        g = np.array([a * s, 0.5 * a * s2, 0.0])
        g1 = np.array([a * w * c, a * w * c2, 0.0])
        g2 = np.array([-a * w * w * s, -2 * a * w * w * s2, 0.0])
        f, f1, f2 = bump(t)
        pos = f * g
        vel = f1 * g + f * g1
        acc = f2 * g + 2 * f1 * g1 + f * g2
        o = np.asarray(self.origin)
        return o + R @ pos, R @ vel, R @ acc


def _hover_x0(params: HeliParams, pos: np.ndarray) -> np.ndarray:
    x0 = trim(params).x0.copy()
    x0[POS] = pos
    return x0


def figure_eight(
    omega: float = 0.7,
    duration: float = 50.0,
    params: HeliParams | None = None,
    timestep: float | None = None,
    control_every: int = 1,
    cascade: CascadeConfig | None = None,
    diverge_m: float = 10.0,
) -> dict:
    """Fly the eight; `stable` = the position error stays below `diverge_m` and the error over
    the last 10 s is no larger than over the 10 s before (no growth)."""
    params = params or HeliParams()
    scene = make_scene(params, timestep)
    timestep = float(scene.model.opt.timestep)
    traj = FigureEight(omega=omega)
    cas = CascadeController(params, timestep * control_every, cascade or THESIS_CASCADE)
    pilot = TrajectoryPilot(cas, traj)
    sim = _make_sim(scene, pilot, _hover_x0(params, np.asarray(traj.origin)), control_every)
    n = int(round(duration / timestep))
    err = np.empty(n)
    ang = np.empty(n)
    diverged = False
    for k in range(n):
        sim.step()
        x = sim.tick_x
        pos, _, _ = traj(sim.tick_t)
        err[k] = np.linalg.norm(x[POS] - pos)
        ang[k] = np.degrees(np.max(np.abs(wrap_angle(x[EUL]))))
        if err[k] > diverge_m or not np.isfinite(err[k]):
            diverged = True
            err, ang = err[: k + 1], ang[: k + 1]
            break
    w10 = int(round(10.0 / timestep))
    grows = False
    if not diverged and len(err) >= 2 * w10:
        grows = err[-w10:].max() > 1.5 * err[-2 * w10:-w10].max() + 0.05
    stable = (not diverged) and (not grows)
    return {
        "omega": omega,
        "stable": bool(stable),
        "diverged": bool(diverged),
        "max_position_error": float(err.max()),
        "rms_position_error": float(np.sqrt(np.mean(err**2))),
        "max_angle_deg": float(ang.max()),
        "t_end": float(len(err) * timestep),
        "stability_test": f"position error < {diverge_m} m for {duration} s and the max error "
                          "of the last 10 s <= 1.5 x that of the 10 s before + 5 cm",
    }


def eight_boundary(lo: float = 0.5, hi: float = 1.5, tol: float = 0.01, progress=None,
                   **kw) -> dict:
    """Largest stable omega by bisection (stable at lo, unstable at hi)."""
    runs = {}
    n_expected = 2 + int(np.ceil(np.log2((hi - lo) / tol)))

    def stable(w):
        r = figure_eight(omega=w, **kw)
        runs[round(w, 4)] = r["stable"]
        if progress:
            progress(min(len(runs), n_expected), n_expected)
        return r["stable"]

    if not stable(lo):
        return {"omega_boundary": None, "reason": f"unstable already at omega={lo}", "runs": runs}
    while stable(hi):
        lo, hi = hi, hi * 1.5
        if hi > 10:
            return {"omega_boundary": None, "reason": "stable up to omega=10", "runs": runs}
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return {"omega_boundary": round(lo, 4), "first_unstable": round(hi, 4), "tolerance": tol,
            "runs": runs, "thesis_boundary": 0.75}


# -- wind gusts (sec. 5.3) ----------------------------------------------------------------
def gust_response(
    kind: str = "step",
    amplitude: float = 5.0,
    t0: float = 1.0,
    duration: float = 10.0,
    params: HeliParams | None = None,
    timestep: float | None = None,
    cascade: CascadeConfig | None = None,
) -> dict:
    if not 0.0 <= t0 < duration:  # a gust after the run would be reported as rejected
        raise ConfigError(f"gust onset t0={t0:g} s is outside the run (0 <= t0 < duration = "
                          f"{duration:g} s)")
    gust = Gust(kind=kind, amplitude=amplitude, t0=t0)
    params = params or HeliParams()
    scene = make_scene(params, timestep)
    timestep = float(scene.model.opt.timestep)
    origin = FREE_FLIGHT_ORIGIN
    cas = CascadeController(params, timestep, cascade or THESIS_CASCADE)

    def hold(t):
        return origin, np.zeros(3), np.zeros(3)

    pilot = TrajectoryPilot(cas, hold)
    sim = _make_sim(scene, pilot, _hover_x0(params, origin), wind=gust)
    n = int(round(duration / timestep))
    dev = np.empty(n)
    tt = np.empty(n)
    for k in range(n):
        sim.step()
        tt[k] = sim.tick_t
        dev[k] = np.linalg.norm(sim.tick_x[POS] - origin)
    after = tt >= t0
    def time_to(tol):  # time after the gust's start until the deviation stays below tol
        out = np.nonzero(after & (dev > tol))[0]
        return float(tt[out[-1]] - t0) if len(out) else 0.0

    return {
        "kind": kind,
        "amplitude": amplitude,
        "t_gust": t0,
        "max_deviation": float(dev.max()),
        "final_offset": float(dev[-1]),
        "time_to_5cm": time_to(0.05),
        "time_to_1cm": time_to(0.01),
        "time_to_1mm": time_to(0.001),
        "duration": duration,
    }
