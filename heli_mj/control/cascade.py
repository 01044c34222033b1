"""The cascade of 4.3.6: translational LQR -> (T_M, Theta_ref) -> attitude pole placement,
with reference rates from the approximate differentiator s / (1 + 0.01 s)^2."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.signal import cont2discrete, tf2ss

from heli_mj.control import _kernels
from heli_mj.control.attitude import THESIS_POLES, AttitudeController, FlapModel, wrap_angle
from heli_mj.control.thrust_observer import ThrustObserver
from heli_mj.control.translational import THESIS_QU, THESIS_QX, TranslationalController
from heli_mj.errors import ConfigError
from heli_mj.model.actuators import ActuatorConfig
from heli_mj.model.params import HeliParams


@dataclass(frozen=True)
class CascadeConfig:
    attitude_poles: tuple = THESIS_POLES
    attitude_feedforward: bool = False  # eq. 4.27 (the thesis dropped it)
    schedule_trim: bool = True
    Qx: tuple = THESIS_QX
    Qu: tuple = THESIS_QU
    diff_time_constant: float = 0.01  # s, D(s) = s / (1 + K_d s)^2 (4.3.6)
    T_M_limits: tuple = (0.0, 250.0)  # N, physical collective range
    integral_limit: float = 5.0  # m s, anti-windup clamp on the integral of e
    rate_reference: bool = True  # False: p_ref = q_ref = r_ref = 0 (the eq. 5.7 loop)
    # Beyond the thesis: divide the collective by cos(phi) cos(theta) (relative to trim) so a
    # tilted rotor keeps its vertical force; the linear model misses this second-order loss
    tilt_compensation: bool = True
    # Beyond the thesis: the tip-path plane's lag behind the cyclic the attitude law is designed
    # for (s; 0: none, the thesis's six poles; > 0: eight poles, see AttitudeController)
    flap_lag: float = 0.0
    # Beyond the thesis, for a touchdown on a rotating deck: over the last
    # `terminal_attitude_s` before the landing moment t_m and `terminal_hold_s` after it, the
    # attitude loop's reference (Theta_ref and its rate) blends from the translational loop's
    # to one handed in by the pilot (`CascadeController.set_attitude_target`; the landing
    # pilot hands the plan's attitude, which eq. 6.13 ends on the deck's attitude and angular
    # velocity), sampled `terminal_lead_s` ahead to make up for the lagging rotor; then back
    # to the translational loop's over terminal_attitude_s / 2 (a helicopter that keeps
    # following a deck tilting away from level is driven across it) (0: off, the thesis's)
    terminal_attitude_s: float = 0.0
    terminal_lead_s: float = 0.0
    terminal_hold_s: float = 0.0
    # Beyond the thesis: a disturbance observer on the collective (`thrust_observer`), the
    # accelerometer's thrust against the commanded one, low-passed at this bandwidth (Hz; 0:
    # off, the thesis's), and the most it may correct (N)
    thrust_observer_hz: float = 0.0
    thrust_observer_limit: float = 60.0

    def __post_init__(self) -> None:
        for name, hi in (("terminal_attitude_s", 10.0), ("terminal_lead_s", 1.0),
                         ("terminal_hold_s", 10.0), ("thrust_observer_hz", 50.0),
                         ("thrust_observer_limit", 250.0)):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 <= v <= hi):
                raise ConfigError(f"CascadeConfig.{name}={v!r}: must be a number in "
                                  f"[0, {hi:g}]")


# The thesis's cascade (4.3): no tilt compensation. The free flights of ch. 4-5 use it; the
# landing uses the default (tilt-compensated) cascade.
THESIS_CASCADE = CascadeConfig(tilt_compensation=False)

# The cascade redesigned for realistic actuators (beyond the thesis, within its structure):
# - the attitude law placed (scipy place_poles) on the attitude model with the tip-path plane's
#   lag tau = 16 / (gamma Omega) = 0.12 s included: eight poles, the thesis's six (4.2.2) and
#   the two lag states at -6, -6.5 1/s (the open lag pole is -8.3), with eq. 4.27's
#   feedforward (the thesis dropped it; here it makes up for the lag in following Theta_ref);
# - the translational LQR (eq. 4.37-4.39, the thesis's Q_x) with the attitude references
#   weighted 10 x in Q_u, so the outer loop stays slower than the lagged inner loop, and the
#   collective 20 x cheaper (Q_u 0.05), so the height loop rejects the thrust changes of the
#   rotor in gusty air.
# Linear loop-break figures (heli_mj.control.margins, plant with the 0.12 s lag): common
# delay margin 67 ms (the thesis cascade: unstable with the lag at any delay).
REALISTIC_FLAP_LAG = 16.0 / (0.8 * 167.0)  # s: Lock number 0.8, 167 rad/s (model.rotor_inflow)
REALISTIC_CASCADE = CascadeConfig(
    attitude_poles=THESIS_POLES + (-6.0, -6.5),
    attitude_feedforward=True,
    Qu=(0.05, 10.0, 10.0, 10.0),
    flap_lag=REALISTIC_FLAP_LAG,
)

# realistic_air's cascade (issue 14): REALISTIC_CASCADE with the terminal attitude on. In
# moderate turbulence through the lagging rotor the helicopter reached eq. 6.1's deck (level
# at t_m but pitching at up to 28 deg/s) rotating against it: the skids closed at up to 0.54
# m/s while the centre of gravity closed at 0.1-0.25 m/s. Following the plan's attitude over
# the last 0.5 s (full weight from 0.25 s before t_m to 0.35 s after, none from 0.6 s
# after: in the sweep the skids met the deck from 0.19 s before t_m to 0.35 s after), 0.1 s
# ahead (about the lag plus the 16 ms delay), the skids close about as fast as the centre of
# gravity
# and with the thrust observer (`thrust_observer`) at 3 Hz: the rotor in the wind, the wake
# and ground effect delivered 40-50 N more than commanded near the landing moment, and the
# height loop alone left the skids 10-13 cm above the deck at t_m. Sweeps at seeds 0-5 with the
# deck lock (`GearConfig.deck_lock`): 79 / 84 safe at 3 and 4 Hz, 73 / 84 at 2 Hz; the MuJoCo
# delay margin (tools/delay_margin_mujoco.py, the observer's copy of the servos at the nominal
# 16 ms): 60 ms at 3 Hz (64 ms diverges), 56 ms at 4 Hz, 64 ms at 2 Hz and without it
REALISTIC_AIR_CASCADE = dataclasses.replace(
    REALISTIC_CASCADE, terminal_attitude_s=0.5, terminal_lead_s=0.1, terminal_hold_s=0.35,
    thrust_observer_hz=3.0)


def terminal_weight(t: float, t_m: float, window_s: float, hold_s: float = 0.0) -> float:
    """The weight (0..1) of the pilot's attitude target at time t for a landing moment t_m:
    0 until t_m - window_s, a smooth cubic ramp to 1 at t_m - window_s / 2, 1 until
    t_m + hold_s, the same ramp back to 0 at t_m + hold_s + window_s / 2, then 0; 0 with
    window_s <= 0."""
    if window_s <= 0.0:
        return 0.0
    half = 0.5 * window_s
    s = min((t - (t_m - window_s)) / half, (t_m + hold_s + half - t) / half)
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * (3.0 - 2.0 * s)


def cascade_for(realistic_actuators: bool) -> CascadeConfig:
    """The cascade flown unless one is chosen: the landing's default with ideal actuators, the
    one redesigned for the flapping lag with realistic ones (the thesis's gains are unstable
    with the lag, and the redesign needs it: heli_mj.control.margins)."""
    return REALISTIC_CASCADE if realistic_actuators else CascadeConfig()


@lru_cache(maxsize=16)
def _differentiator(dt: float, T: float):
    """s / (1 + T s)^2 in state space, continuous and bilinear-discretized at dt (cached:
    every landing builds a cascade; the arrays are read-only and shared):
    (A, B, C, A_d, B_d, C_d, D_d)."""
    A, B, C, D = tf2ss([1.0, 0.0], [T * T, 2 * T, 1.0])
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), dt, method="bilinear")
    out = (A, B, C, Ad, Bd[:, 0], Cd[0])
    for a in out:
        a.setflags(write=False)
    return (*out, float(Dd[0, 0]))


class Differentiator:
    """s / (1 + T s)^2 per channel, discretized with scipy (bilinear) at the control rate."""

    def __init__(self, dt: float, T: float, n: int = 3):
        (self.A_c, self.B_c, self.C_c,  # continuous form (for the eq. 5.10 analysis)
         self.Ad, self.Bd, self.Cd, self.Dd) = _differentiator(float(dt), float(T))
        self.z = np.zeros((n, self.A_c.shape[0]))
        self.started = False

    def reset(self, y0: np.ndarray) -> None:
        """Start at steady state for a constant input y0 (zero derivative)."""
        # steady state of x' = A x + B y: x = -A^-1 B y, output C x + D y = 0 for s/(...)
        Ainv_B = np.linalg.solve(np.eye(len(self.Bd)) - self.Ad, self.Bd)
        self.z = np.outer(np.asarray(y0), Ainv_B)
        self.started = True

    def __call__(self, y: np.ndarray) -> np.ndarray:
        if not self.started:
            self.reset(y)
        out = self.z @ self.Cd + self.Dd * y
        self.z = self.z @ self.Ad.T + np.outer(y, self.Bd)
        return out


class CascadeController:
    """Pure-numpy cascade. `command(x, pos, vel, acc)` -> rotor inputs (a, b, T_M, T_T)."""

    def __init__(self, params: HeliParams, dt: float, config: CascadeConfig | None = None,
                 actuators: ActuatorConfig | None = None):
        """`actuators`: the servos' configuration, for the thrust observer's copy of them
        (`CascadeConfig.thrust_observer_hz`; None: ideal servos)."""
        self.params = params
        self.config = config or CascadeConfig()
        c = self.config
        self.dt = float(dt)
        self.thrust_observer = (
            ThrustObserver(params, self.dt, c.thrust_observer_hz, actuators,
                           c.thrust_observer_limit, c.T_M_limits)
            if c.thrust_observer_hz > 0.0 else None)
        self.attitude = AttitudeController(
            params, c.attitude_poles, c.attitude_feedforward, c.schedule_trim, c.flap_lag
        )
        self.flap = FlapModel(c.flap_lag, self.dt) if c.flap_lag > 0 else None
        self.translational = TranslationalController(params, c.Qx, c.Qu, c.integral_limit)
        self.diff = Differentiator(self.dt, c.diff_time_constant)
        self.diff2 = (
            Differentiator(self.dt, c.diff_time_constant) if c.attitude_feedforward else None
        )
        u0 = self.translational.u0
        self._cos_trim = float(np.cos(u0[1]) * np.cos(u0[2]))
        tr = self.translational
        self._K_tr = np.hstack([-tr.L, tr.L_ff])  # eq. 4.40 on (xi, e, e_dot, s_ddot_ref)
        self._dAd = tuple(map(tuple, self.diff.Ad.tolist()))
        self._dBd = tuple(self.diff.Bd.tolist())
        self._dCd = tuple(self.diff.Cd.tolist())
        self._u0_tr = tuple(tr.u0.tolist())
        self._L_att = np.ascontiguousarray(self.attitude.L)
        att = self.attitude
        self._u0_mg = tuple(att.u0_mg.tolist())
        self._u0_rows = None
        if att.schedule_trim:
            g = att._tm_grid
            self._u0_rows = (float(g[0]), float(g[1] - g[0]),
                             [tuple(r) for r in att._u0_grid.tolist()])
        # the compiled tick (`_kernels.cascade_tick`): its constants, once
        sched = self._u0_rows is not None
        g0, dg = (self._u0_rows[0], self._u0_rows[1]) if self._u0_rows else (0.0, 1.0)
        self._kc = _kernels.pack_constants(
            self.dt, tr.integral_limit, c.tilt_compensation, self._cos_trim, c.T_M_limits,
            tr.u0, self.diff.Ad, self.diff.Bd, self.diff.Cd, self.diff.Dd, sched, g0, dg,
            att.u0_mg)
        self._k_grid = np.ascontiguousarray(att._u0_grid if sched else np.zeros((2, 3)))
        self._k_Ktr = np.ascontiguousarray(self._K_tr)
        # Differentiator.reset's steady state per unit input, for a start inside the tick
        d = self.diff
        self._k_zss = np.linalg.solve(np.eye(len(d.Bd)) - d.Ad, d.Bd)
        # the last tick: rotor inputs, Theta_ref, Theta_dot_ref (`_kernels.OUT_*`)
        self._out = np.zeros(_kernels.N_OUT)
        self._out[2] = params.m * params.g
        self._att_target: tuple | None = None  # (Theta, Theta_dot, weight), the next step's
        # `command_on_table`'s compiled case, as far as the configuration decides it
        self._table_ok = (self.thrust_observer is None and self.diff2 is None
                          and self.flap is None and bool(c.rate_reference))

    def set_attitude_target(self, euler: np.ndarray, euler_rate: np.ndarray,
                            weight: float) -> None:
        """For the next `command` only: blend the attitude loop's reference (Theta_ref, its
        rate) from the translational loop's towards `euler`, `euler_rate` (rad, rad/s) by
        `weight` in [0, 1] (`CascadeConfig.terminal_attitude_s`). The differentiator keeps
        following the translational loop's Theta_ref, so the blend can end without a jump."""
        self._att_target = (np.asarray(euler, dtype=float),
                            np.asarray(euler_rate, dtype=float),
                            min(max(float(weight), 0.0), 1.0))

    def reset(self) -> None:
        self.translational.reset()
        self._att_target = None
        if self.thrust_observer is not None:
            self.thrust_observer.reset()
        if self.flap is not None:
            self.flap.reset()
        self.diff.started = False
        if self.diff2 is not None:
            self.diff2.started = False

    def command(
        self,
        x: np.ndarray,
        pos_ref: np.ndarray,
        vel_ref: np.ndarray,
        acc_ref: np.ndarray,
    ) -> np.ndarray:
        """One control step: the equations of `command_reference` (which composes the
        controller classes' own calls) in one compiled call (`_kernels.cascade_tick`); a test
        checks that both agree. With the thrust observer on, its correction of the collective
        on top (`observe_thrust` feeds it)."""
        if self.thrust_observer is not None:
            u = self.thrust_observer.command(self._command(x, pos_ref, vel_ref, acc_ref))
            self._out[2] = u[2]
            return u
        return self._command(x, pos_ref, vel_ref, acc_ref)

    def command_on_table(self, x: np.ndarray, table: np.ndarray, t0: float, dt: float,
                         t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """`command(x, pos, vel, acc)` on the reference row t of `table` (a uniform grid
        t0 + k dt, rows linearly interpolated and held at the ends, position, velocity and
        acceleration in its first nine columns: a plan's continuous reference), sampled and
        commanded in one compiled call (`_kernels.cascade_tick_on_table`): (rotor inputs,
        the row). Only for `_command`'s compiled tick once started (no thrust observer, no
        attitude target); None otherwise (nothing done: the caller samples and calls
        `command`, whose numpy form is not indifferent to its inputs' memory layout)."""
        if not self._table_ok or self._att_target is not None or not self.diff.started:
            return None
        row = np.empty(table.shape[1])
        tr = self.translational
        _kernels.cascade_tick_on_table(x, table, t0, dt, t, row, tr.integral,
                                       tr.freeze_integral, self.diff.z, self._k_Ktr,
                                       self._L_att, self._k_grid, self._kc, self._out)
        return self._out[0:4].copy(), row

    def observe_thrust(self, specific_force_z: float | None, hold: bool = False) -> None:
        """The newest accelerometer reading along the body's z axis (m/s^2, FRD; None: none
        this tick) for the thrust observer, `hold` while the skids carry weight; nothing
        without the observer."""
        if self.thrust_observer is not None:
            self.thrust_observer.update(specific_force_z, hold)

    def _command(self, x, pos_ref, vel_ref, acc_ref) -> np.ndarray:
        if (self.diff2 is not None or not self.config.rate_reference or self.flap is not None
                or self._att_target is not None):
            return self.command_reference(x, pos_ref, vel_ref, acc_ref)
        tr, df = self.translational, self.diff
        out = self._out
        if not df.started:  # start the differentiator at rest on the first Theta_ref
            _kernels.cascade_tick(x, pos_ref, vel_ref, acc_ref, tr.integral.copy(),
                                  tr.freeze_integral, df.z.copy(), self._k_Ktr,
                                  self._L_att, self._k_grid, self._kc, out)
            df.z = np.outer(out[_kernels.OUT_EULER_REF:_kernels.OUT_EULER_REF + 3],
                            self._k_zss)
            df.started = True
        _kernels.cascade_tick(x, pos_ref, vel_ref, acc_ref, tr.integral, tr.freeze_integral,
                              df.z, self._k_Ktr, self._L_att, self._k_grid, self._kc, out)
        return out[0:4].copy()

    def _equilibrium(self, T_M: float) -> tuple[float, float, float]:
        """`AttitudeController.equilibrium` (eq. 4.9 on its T_M grid) in floats."""
        if self._u0_rows is None:
            return self._u0_mg
        g0, dg, rows = self._u0_rows
        s = min(max((T_M - g0) / dg, 0.0), len(rows) - 1.0)
        i = min(int(s), len(rows) - 2)
        f = s - i
        (r0, r1, r2), (q0, q1, q2) = rows[i], rows[i + 1]
        g = 1.0 - f  # the same operations as the array form, so the same bits
        return r0 * g + q0 * f, r1 * g + q1 * f, r2 * g + q2 * f

    @property
    def last_euler_ref(self) -> np.ndarray:
        """Theta_ref of the last step (rad)."""
        return self._out[_kernels.OUT_EULER_REF:_kernels.OUT_EULER_REF + 3].copy()

    @property
    def last_euler_rate_ref(self) -> np.ndarray:
        """The differentiated Theta_ref of the last step (rad/s)."""
        return self._out[_kernels.OUT_RATE_REF:_kernels.OUT_RATE_REF + 3].copy()

    @property
    def last_T_M(self) -> float:
        """The collective of the last step (N)."""
        return float(self._out[2])

    def command_reference(self, x, pos_ref, vel_ref, acc_ref) -> np.ndarray:
        """The cascade composed from the controller classes (readable reference)."""
        u_tr = self.translational(x, pos_ref, vel_ref, acc_ref, self.dt)
        T_M = u_tr[0]
        if self.config.tilt_compensation:
            c = np.cos(x[6]) * np.cos(x[7])
            T_M = T_M * self._cos_trim / max(c, 0.5)
        lo, hi = self.config.T_M_limits
        T_M = min(max(float(T_M), lo), hi)
        euler_ref = u_tr[1:4].copy()
        euler_rate_ref = self.diff(euler_ref)  # 4.3.6
        if not self.config.rate_reference:
            euler_rate_ref = np.zeros(3)
        target, self._att_target = self._att_target, None
        if target is not None and target[2] > 0.0:  # the pilot's terminal attitude
            e_t, r_t, w = target
            euler_ref = euler_ref + w * wrap_angle(e_t - euler_ref)
            euler_rate_ref = (1.0 - w) * euler_rate_ref + w * r_t
        euler_acc_ref = self.diff2(euler_rate_ref) if self.diff2 is not None else None
        fm = self.flap
        if fm is not None and fm.state is None:  # the tip-path plane at rest at equilibrium
            fm.state = self.attitude.equilibrium(T_M)[0:2].copy()
        u_att = self.attitude(x, euler_ref, euler_rate_ref, T_M, euler_acc_ref,
                              None if fm is None else fm.state)
        if fm is not None:
            fm.advance(u_att[0:2])
        out = self._out
        out[_kernels.OUT_EULER_REF:_kernels.OUT_EULER_REF + 3] = euler_ref
        out[_kernels.OUT_RATE_REF:_kernels.OUT_RATE_REF + 3] = euler_rate_ref
        out[2] = T_M
        return np.array([u_att[0], u_att[1], T_M, u_att[2]])
