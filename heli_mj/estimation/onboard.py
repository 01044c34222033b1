"""The onboard sensing and estimation of one flight, as the loop's optional `perception`.

`SensingConfig` says what the pilot knows: `mode` "perfect" (the thesis: the pilot reads the
exact state; nothing here runs) or "realistic" (the pilot reads the estimate of an error-state
EKF fed by the sensors of `heli_mj.sensing`). `Onboard` is the realistic one, plugged into
`heli_mj.sim.loop.Simulation(perception=...)`:

- `observe_block(sim, block)`, after each tick's physics: every physics step's row of MuJoCo's
  sensors (`heli_mj.sim.scene.add_flight_sensors`) feeds the IMU (gyro and accelerometer at the
  `imu` site, FLU turned into FRD by `heli_mj.sim.frames.body_to_frd`; at 1 kHz, one sample
  per physics step, stamped at the middle of the step whose turn and change of velocity it
  describes: a step's gyro with the step before's accelerometer turned into the body frame
  there), the laser altimeter (MuJoCo's `rangefinder`) and the weight-on-skids switches (the
  skid `contact` sensors' normal forces).
- `perceive(sim, t, x_true, deck)`, at each tick's start: the sensors MuJoCo has no model of
  sample the truth the loop knows (GNSS, RTK baseline to the ship's antenna, dual-antenna
  heading from the true pose; the tag camera through its pinhole model, `vision` "model",
  or by rendering the scene's image of the tag and detecting it, "render"; the ship's data
  link from the deck motion), every measurement that has arrived goes to `Ekf.step`
  (`observe`, which sees no truth), and the pilot gets an
  `heli_mj.sim.observation.Observation`: the estimate's 12-state and covariance, the
  altimeter's skid clearance, the weight-on-skids switches, the latest tag pose and ship
  message, and every sensor's latest reading.

The pilot never reads the true deck. The EKF's deck reference (RTK's ship antenna, the
altimeter's deck plane, the tag's pose) is a `ShipReference`: a smoothed fit of the ship data
link's messages as they arrive (the one link the pilot's deck predictor is fed, when `ship_link`
is the feed's tap), whose pad-position error is a state of the filter and whose other
uncertainty the filter adds to those readings' noise; the observation's `deck` (and the
altimeter's skid clearance) is that reference at t with the filter's estimate of its pad
error added; with a measured deck predictor, its pad position is also fused with the
predictor's nowcast, and its velocity is the mean of the predictor's forecasts over the last
second less the drift the RTK baseline and the altimeter measure
(`heli_mj.estimation.relative_velocity`). The filter starts from the flight's start state
plus a seeded draw from its stated initial spreads (`SensingConfig.init_*_std`), not from the
start state itself.
`errors` keeps the estimation error (truth minus estimate) at every tick, and `rel_errors` the
error of the helicopter's position and velocity relative to the pad (the truth's relative to
the true deck, the estimate's relative to the observation's deck), for `summary`; the truth
the loop hands `perceive` goes only into the truth-fed sensors and into these two records.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from scipy.spatial.transform import Rotation

from heli_mj.errors import ConfigError
from heli_mj.estimation import _kernels
from heli_mj.estimation.ekf import DB, DECK_KINDS, Ekf, EkfConfig, Estimate, quat_from_euler
from heli_mj.estimation.relative_velocity import AveragedForecast, RelativeVelocityFilter
from heli_mj.estimation.ship_reference import ShipReference
from heli_mj.model.dynamics import rotation
from heli_mj.model.state import EUL, POS, RATE, VEL
from heli_mj.sensing import gnss as G
from heli_mj.sensing.altimeter import AltimeterConfig, LaserAltimeter, skid_clearance_from_range
from heli_mj.sensing.base import Measurement, Sensor
from heli_mj.sensing.imu import Imu, ImuConfig
from heli_mj.sensing.ship_link import ShipLink, ShipLinkConfig
from heli_mj.sensing.skids import SkidsConfig, WeightOnSkids
from heli_mj.sensing.vision import TagCamera, VisionConfig
from heli_mj.settings import check_settings, setting
from heli_mj.sim.observation import Observation
from heli_mj.world.deck import DeckState, computed_once, deck_state

SENSING_MODES = ("perfect", "realistic")
SHIP_LINK = ShipLinkConfig()  # the ship's data link of a realistic flight (its defaults)
# s of ship data-link messages before the flight's start the onboard reference takes (the link
# is received before the run: at the start the reference has a full fit window)
REFERENCE_LEAD_S = 1.0
VISION_MODES = ("off", "model", "render")
# the columns of the IMU rows `observe_block` hands to `Imu.sample_block`: gyro, then the
# step-corrected accelerometer (FLU)
_GYRO_COLS = np.arange(0, 3, dtype=np.int64)
_ACCEL_COLS = np.arange(3, 6, dtype=np.int64)


@dataclass(frozen=True)
class SensingConfig:
    """What the pilot knows of the state. "perfect": the exact state (the thesis). "realistic":
    the EKF's estimate from the IMU, GNSS, RTK, heading, laser altimeter, weight-on-skids and
    (unless `vision` is "off") the tag camera, each with its own config and all seeded from
    the landing's seed plus `seed`."""

    mode: str = setting("perfect", "what the pilot knows: the exact state (the thesis) or an "
                        "EKF's estimate from noisy sensors", flag="--sensing",
                        choices=SENSING_MODES)
    vision: str = setting("model", "tag camera: off, a pinhole model with pixel noise, or a "
                          "rendered image", flag="--vision", choices=VISION_MODES)
    seed: int = setting(0, "added to the landing's seed for the sensors' noise", lo=0)
    gnss_enabled: bool = True  # standalone GNSS beside the RTK baseline
    init_position_std: float = 0.02  # m: the filter's initial spreads (an aligned start)
    init_velocity_std: float = 0.02  # m/s
    init_attitude_std_deg: float = 0.3  # deg
    imu: ImuConfig = field(default_factory=ImuConfig)
    gnss: G.GnssConfig = field(default_factory=G.GnssConfig)
    rtk: G.RtkConfig = field(default_factory=G.RtkConfig)
    heading: G.HeadingConfig = field(default_factory=G.HeadingConfig)
    altimeter: AltimeterConfig = field(default_factory=AltimeterConfig)
    # a short debounce: the pilot cuts the collective on its switches, and a bounce must not
    # keep them open
    skids: SkidsConfig = field(default_factory=lambda: SkidsConfig(debounce_s=0.004))
    camera: VisionConfig = field(default_factory=VisionConfig)

    def __post_init__(self) -> None:
        check_settings(self)

    @property
    def realistic(self) -> bool:
        return self.mode == "realistic"

    def ekf_config(self) -> EkfConfig:
        """A filter matched to these sensors (their IMU noise and their geometry), started
        aligned: the flight starts from a known state to within these spreads (`Onboard`
        starts the filter at a draw from them about it), those of a ground alignment, not of
        a cold start (whose first corrections would swing the attitude by degrees under the
        pilot)."""
        return EkfConfig.matched(self.imu, gnss=self.gnss, rtk=self.rtk,
                                 altimeter=self.altimeter, vision=self.camera,
                                 init_position_std=self.init_position_std,
                                 init_velocity_std=self.init_velocity_std,
                                 init_attitude_std=math.radians(self.init_attitude_std_deg))


class Onboard:
    """The sensors and the EKF of one flight (see the module docstring). `scene` must have
    been built with `SceneConfig(flight_sensors=True)`. `ship_link`: the ship's data link
    (its seed is replaced by the sensors'; sampled from `REFERENCE_LEAD_S` before t0), or a
    link already made (anything with `poll(t)` and the link's `config`, e.g. the deck feed's
    `DeckFeed.tap(t0 - REFERENCE_LEAD_S)`: one link for the pilot and its predictor). `deck`
    (the truth) feeds only the ship's own link when one is made here; the pilot's filter reads
    the link's messages (`reference`). `predicted`: the deck predictor the pilot flies on
    (`heli_mj.estimation.deck.PredictedDeck`), handed on as the observation's
    `deck_prediction`; a measured one (not the oracle) also gives the observation's deck its
    rates and accelerations, the velocity corrected (`observe`)."""

    def __init__(self, cfg: SensingConfig, scene, deck, x0: np.ndarray, t0: float = 0.0,
                 seed: int = 0, listeners=(), keep: bool = False,
                 ship_link: ShipLinkConfig | None = SHIP_LINK, predicted=None):
        from heli_mj.sim import frames  # MuJoCo's site frame -> FRD (the one boundary)

        self._to_frd = frames.body_to_frd
        self.cfg = cfg
        self.deck = deck
        s = int(seed) + int(cfg.seed)
        self.imu = Imu(cfg.imu, s)
        self.altimeter = LaserAltimeter(cfg.altimeter, s)
        self.skids = WeightOnSkids(cfg.skids, s)
        self.truth_sensors = {"rtk": G.RtkBaseline(cfg.rtk, s),
                              "heading": G.DualAntennaHeading(cfg.heading, s)}
        if cfg.gnss_enabled:
            self.truth_sensors["gnss"] = G.Gnss(cfg.gnss, s)
        if cfg.vision == "model":
            self.truth_sensors["vision"] = TagCamera(cfg.camera, s)
        elif cfg.vision == "render":  # the scene's own image of the tag, a real detector
            from heli_mj.sensing.vision_render import RenderedTagCamera

            self.truth_sensors["vision"] = RenderedTagCamera(cfg.camera, scene, s)
        # the ship's motion reference unit, radioed over the data link (read by the pilot and
        # the deck predictors, not by the helicopter's filter)
        if ship_link is None:
            raise ConfigError("Onboard needs the ship data link (ship_link=None): the filter's "
                              "deck reference is built from its messages; pass a "
                              "ShipLinkConfig or a link with poll(t)")
        self.ship_link = (ShipLink(deck, dataclasses.replace(ship_link, seed=s),
                                   t0 - REFERENCE_LEAD_S)
                          if isinstance(ship_link, ShipLinkConfig) else ship_link)
        self.t0 = float(t0)
        self.latest_ship = None
        # the deck predictor the pilot flies on (a `PredictedDeck`, or None): the
        # observation's `deck_prediction`, and, a measured one (not the oracle), the source of
        # the observation's deck rates (see `observe`)
        self.predicted = predicted
        self._nowcast = predicted is not None and not getattr(predicted, "is_oracle", False)
        # the deck as the helicopter knows it: the link's messages, fitted
        self.reference = ShipReference(getattr(self.ship_link, "config", None))
        # with a measured predictor the observation's deck velocity is the mean of its forecasts
        # over the last second, corrected by the RTK baseline and the altimeter (`observe`)
        self.forecasts = AveragedForecast()
        self.relative = RelativeVelocityFilter(
            ship_antenna_deck=cfg.rtk.ship_antenna_deck, antenna_body=cfg.rtk.antenna_body,
            altimeter_body=cfg.altimeter.position_body,
            altimeter_std=float(np.max(cfg.altimeter.noise.white_std)),
            rtk_std=cfg.rtk.noise.white_std)
        # taps(t, measurements, ship messages, observation, x_true) after each tick's
        # perception, e.g. a log writer; they must not change what they are given
        self.taps: list = []
        m = scene.model
        self._scene = scene
        self._gyro = _cols(m, "imu_gyro")
        self._accel = _cols(m, "imu_accel")
        self._range = _cols(m, "altimeter_range").start
        self._altimeter_body = np.asarray(cfg.altimeter.position_body, dtype=float)
        # the IMU's samples of a tick at once, unless a subclass measures its own way
        self._imu_block = type(self.imu)._measure is Imu._measure
        js = scene.sensors
        cols = ({g: (int(fc), nc) for g, fc, nc in zip(js.geom_names, js.found.tolist(),
                                                         js.normal.tolist(), strict=True)}
                if js is not None else {})
        self._skid_cols = [cols.get(name, (None, ())) for name in cfg.skids.names]
        self.x0 = np.array(x0, dtype=float)  # the flight's start state (the truth)
        # the filter's start: x0 plus a draw from its own initial spreads
        self.x_init = initial_estimate(cfg, self.x0, s)
        deck_kinds = tuple(k for k in DECK_KINDS if k in self.truth_sensors or k == "altimeter")
        # the reference's pad error a state of the filter: its steady-state sigma and
        # correlation time (RTK, altimeter and vision share it)
        ekf_cfg = dataclasses.replace(
            cfg.ekf_config(), deck_error_std=float(np.max(self.reference.nominal_std()[:3])),
            deck_error_tau_s=self.reference.correlation_s)
        self.ekf = Ekf(ekf_cfg, t0, self.x_init.copy(), deck=self.reference,
                       deck_kinds=deck_kinds)
        self.estimate: Estimate | None = None
        self.latest: dict[str, Measurement] = {}  # the latest reading of every sensor
        self._arrived: list[Measurement] = []
        # the last physics step's accelerometer (FLU), once there is one
        self._accel_prev = np.zeros(3)
        self._have_accel_prev = False
        self.errors: list[tuple[float, np.ndarray]] = []  # (t, (dp, dv, dTheta (rad)))
        # (t, (dp, dv)) of the position and velocity relative to the pad
        self.rel_errors: list[tuple[float, np.ndarray]] = []
        self.listeners = tuple(listeners)  # told `on_touchdown(t)` by the skid switches
        self.t_weight_on_skids: float | None = None
        self.keep = keep  # keep (t, estimate, true 12-state) of every tick in `history`
        self.history: list[tuple[float, Estimate, np.ndarray]] = []

    # -- after a tick's physics: the per-step MuJoCo sensors ------------------------------
    def observe_block(self, sim, block) -> None:
        n = block.n
        if n == 0:
            return
        imu, alt, sk = self.imu, self.altimeter, self.skids
        sd = block.sensordata
        times = [block.t0 + j * block.dt for j in range(n)]
        out = self._arrived
        # MuJoCo's semi-implicit Euler step: the rate of row j turned the body over
        # [t - h, t] (q_j = q_{j-1} Exp(omega_j h)) and the acceleration of row j - 1
        # changed its velocity over the same step (v_j = v_{j-1} + h R(q_{j-1}) f_{j-1}):
        # the IMU samples the step at its middle, t - h / 2, with the rate omega_j and
        # f_{j-1} in the body frame there, q_{j-1} Exp(omega_j h / 2):
        # Exp(-omega_j h / 2) f_{j-1} = f_{j-1} - (omega_j h / 2) x f_{j-1}. (Taken as
        # instantaneous samples at t, the filter's trapezoid of consecutive samples left
        # the attitude 26 mdeg rms and the velocity 13 mm/s off MuJoCo's motion over 3 s
        # of the approach, far more than the sensors' noise; with the midpoint stamp but
        # the frame left out, the velocity still wandered by 1 mm/s in 2 s.) Computed in
        # MuJoCo's FLU body axes: FLU -> FRD flips two axes, which commutes with the cross
        # product bit for bit.
        h = block.dt
        rows = np.empty((n, 6))  # gyro, then the step-corrected accelerometer (FLU)
        _kernels.imu_step_rows(sd, self._gyro.start, self._accel.start, self._accel_prev,
                               self._have_accel_prev, h, rows)
        self._have_accel_prev = True
        t_imu = [t - 0.5 * h for t in times]
        # each sensor over the tick's steps in turn: the same readings, in the same order per
        # kind, as sampling every sensor at every step (the filter orders them by time)
        if self._imu_block:
            out += imu.sample_block(t_imu, rows, _GYRO_COLS, _ACCEL_COLS)
        else:
            for j, t in enumerate(t_imu):
                if imu.due(t):
                    out += imu.sample(t, self._to_frd(rows[j, 3:6]), self._to_frd(rows[j, 0:3]))
                else:
                    out += imu.sample(t)
        # the steps at which the altimeter and the switches sample (their clocks advanced
        # as `sample` at every step would), each sample then what has arrived by then
        # (at their due steps only, unless one samples its own way)
        if type(alt).sample is Sensor.sample and type(sk).sample is Sensor.sample:
            due_alt, due_sk = alt.due_indices(times), sk.due_indices(times)
            for j in (sorted(set(due_alt).union(due_sk)) if due_alt else due_sk):
                t = times[j]
                if due_alt and j in due_alt:
                    r = float(sd[j, self._range])
                    alt.take(t, r if r >= 0.0 else math.inf)  # -1: nothing hit
                    out += alt.arrived(t)
                if j in due_sk:
                    sk.take(t, self._skid_forces(sd[j]))
                    out += sk.arrived(t)
        else:
            for j, t in enumerate(times):
                if alt.due(t):
                    r = float(sd[j, self._range])
                    out += alt.sample(t, r if r >= 0.0 else math.inf)
                if sk.due(t):
                    out += sk.sample(t, self._skid_forces(sd[j]))
        out += alt.arrived(times[-1])
        out += sk.arrived(times[-1])

    def _skid_forces(self, row: np.ndarray) -> list[float]:
        """The normal force on each weight-on-skids switch's geom (N) from one sensordata row,
        as `Scene.contact_forces(row)` gives it (0 for a geom not touching the deck)."""
        return [float(sum(row[c] for c in cols)) if fc is not None and row[fc] > 0 else 0.0
                for fc, cols in self._skid_cols]

    # -- at a tick's start: the truth-fed sensors and the filter --------------------------
    def perceive(self, sim, t: float, x_true: np.ndarray, deck) -> Observation:
        """The tick's `Observation`: the sensors MuJoCo has no model of sample the truth
        (x_true and the deck, as real antennas, cameras and the ship's MRU would see them),
        then `observe` fuses what has arrived. x_true reaches the observation only through
        those sensors (and is kept beside the estimate in `errors` and `history`)."""
        ms = self._arrived
        R = None  # the true attitude, computed once a sensor needs it
        for kind, s in self.truth_sensors.items():
            if not s.due(t):
                ms += s.sample(t)
                continue
            if R is None:
                p, v, R, w = x_true[POS], x_true[VEL], rotation(x_true[EUL]), x_true[RATE]
            if kind == "gnss":
                ms += s.sample(t, *G.antenna_state(p, v, R, w, s.config.antenna_body))
            elif kind == "rtk":
                ant, _ = G.antenna_state(p, v, R, w, s.config.antenna_body)
                ms += s.sample(t, ant, G.ship_antenna_position(deck, s.config.ship_antenna_deck))
            elif kind == "heading":
                ms += s.sample(t, x_true[EUL][2])
            elif kind == "vision":
                ms += s.sample(t, p, R, deck)
        self._arrived = []
        ship = self.ship_link.poll(t)
        obs = self.observe(t, ms, deck, ship)
        x = obs.x
        if self.keep:
            self.history.append((t, self.estimate, np.array(x_true)))
        # truth minus estimate in floats (nine of them: numpy's per-call cost would dominate)
        xt, xe = x_true[0:9].tolist(), x[0:9].tolist()
        wrap = G.wrap_angle
        self.errors.append((t, np.array(
            [xt[0] - xe[0], xt[1] - xe[1], xt[2] - xe[2], xt[3] - xe[3], xt[4] - xe[4],
             xt[5] - xe[5], wrap(xt[6] - xe[6]), wrap(xt[7] - xe[7]), wrap(xt[8] - xe[8])])))
        od = obs.deck
        if od is not None:  # relative to the pad: (truth - true deck) - (estimate - reference)
            dp, dv = np.asarray(deck.position).tolist(), np.asarray(deck.velocity).tolist()
            op, ov = np.asarray(od.position).tolist(), np.asarray(od.velocity).tolist()
            self.rel_errors.append((t, np.array(
                [(xt[0] - dp[0]) - (xe[0] - op[0]), (xt[1] - dp[1]) - (xe[1] - op[1]),
                 (xt[2] - dp[2]) - (xe[2] - op[2]), (xt[3] - dv[0]) - (xe[3] - ov[0]),
                 (xt[4] - dv[1]) - (xe[4] - ov[1]), (xt[5] - dv[2]) - (xe[5] - ov[2])])))
        if ship and ship[0].t_valid < self.t0:  # the messages before the flight: the reference's
            ship = [m for m in ship if m.t_valid >= self.t0]
        for tap in self.taps:
            tap(t, ms, ship, obs, x_true)
        return obs

    def observe(self, t: float, ms: list[Measurement], deck=None, ship=()) -> Observation:
        """The observation from the measurements `ms` and ship-link messages `ship` that
        arrived by t: the messages into the deck reference, the filter's step (`fuse`), then
        the latest reading of every sensor and the deck at t: the reference's pose with the
        filter's estimate of its pad error, and, with a measured deck predictor, its pad fused
        with the predictor's nowcast (`_with_nowcast`), the nowcast's rates and accelerations
        at t, the velocity the mean of the predictor's recent forecasts less the drift the
        relative readings measure (`_deck_velocity`) (`deck`, the truth, is not read: kept
        for the callers' signature). No truth enters here."""
        for msg in ship:
            self.reference.add(msg)
            self.latest_ship = msg
        x = self.fuse(t, ms)
        est = self.estimate
        ref = self.reference
        if ref.ready:  # the reference, its pad moved by the filter's estimate of its error
            deck = ref.state(t)
            # (any() of the floats: ndarray.any's per-call cost dominates a 3-vector)
            if est.deck_error is not None and any(est.deck_error.tolist()):
                # dataclasses.replace's state, the other fields as they are
                deck = deck_state(deck.t, deck.position + est.deck_error, deck.euler,
                                  deck.velocity, deck.euler_rate, deck.acceleration,
                                  deck.euler_acc)
            pred = self.predicted
            if self._nowcast and pred.ready:
                now = pred.predict(np.array([t]))
                deck = self._with_nowcast(deck, now, est)
                v = self._deck_velocity(t, x, est, deck, now, ms)
                deck = deck_state(deck.t, deck.position, deck.euler, v, deck.euler_rate,
                                  deck.acceleration, deck.euler_acc)
        elif self.latest_ship is not None:  # fewer messages than a fit: the newest as it is
            msg = self.latest_ship
            z = np.zeros(3)
            deck = DeckState(t=t, position=msg.position, euler=msg.euler,
                             velocity=msg.velocity, euler_rate=msg.euler_rate,
                             acceleration=z, euler_acc=z)
        else:
            deck = None  # no message yet: no deck known
        latest = self.latest
        alt = latest.get("altimeter")
        if alt is None or deck is None:
            h = math.nan
        else:
            h = skid_clearance_from_range(float(alt.value[0]), est.R, deck.normal_up,
                                          self._altimeter_body)
        sk = latest.get("skids")
        obs = object.__new__(_EstimatedObservation)  # its P computed when first read
        obs.__dict__.update(
            t=t, x=x, deck=deck, deck_prediction=self.predicted, height_above_deck=h,
            weight_on_skids=sk is not None and any(sk.value.tolist()),
            tag=latest.get("vision"), ship=self.latest_ship, sensing="realistic",
            readings=MappingProxyType(dict(latest)), _estimate=est)
        return obs

    @staticmethod
    def _with_nowcast(deck: DeckState, pred, est: Estimate) -> DeckState:
        """The filter's deck at t with the deck predictor's nowcast `pred` (a one-time
        `DeckPrediction`) fused in. The rates and accelerations are the nowcast's: its motion
        model over minutes of the link gives the pad's velocity 2-3x better than the
        reference's 0.4 s fit (default landing's last 2 s: 1.8-3.2 cm/s per axis against
        6.1-8.0). The pad position is the two estimates' inverse-variance mean per axis,
        weighted by the variances of the helicopter's position relative to each (the filter's
        var(dp - dd_b), and var(dp) plus the nowcast's sigma^2; their correlation through the
        link's shared messages left out): the helicopter-relative position 2.5-2.6 cm rms
        where the filter's alone was 2.4-3.0 and the predictor's 2.3-3.1 (rows 0, 2.0, 5.5
        of Table 7.1). The attitude stays the filter's reference (0.03 deg)."""
        # per axis: v_filter = var(dp - dd_b), v_pred = var(dp) + sigma^2, the predictor's
        # weight v_filter / (v_filter + v_pred) (one compiled call)
        position = np.empty(3)
        _kernels.nowcast_position(est.P_error, DB.start, pred.position_std[0],
                                  pred.position[0], deck.position, position)
        now = pred.state(0)
        return deck_state(t=deck.t, position=position, euler=deck.euler,
                          velocity=now.velocity, euler_rate=now.euler_rate,
                          acceleration=now.acceleration, euler_acc=now.euler_acc)

    def _deck_velocity(self, t: float, x: np.ndarray, est: Estimate, deck: DeckState, now,
                       ms) -> np.ndarray:
        """The pad's velocity at t for the observation's deck: the mean of the deck
        predictor's forecasts of it made over the last second (`AveragedForecast`, a new one
        with each link message), less the drift of the helicopter's velocity relative to it
        that the RTK baseline and the altimeter measure (`RelativeVelocityFilter`)."""
        fc = self.forecasts
        latest = getattr(self.predicted, "latest", None)
        key = now.t_valid if latest is None else latest.t_valid
        if key != fc.key:
            f = self.predicted.predict(t + fc.grid)
            fc.add(t, f.velocity, f.acceleration, key)
        v = fc.velocity(t)
        b = self.relative.step(t, x[VEL] - v, x[POS] - deck.position, est, deck, ms)
        return v - b

    def fuse(self, t: float, ms: list[Measurement]) -> np.ndarray:
        """The filter's step on the measurements `ms` that arrived by t; the 12-state for the
        pilot. The first weight-on-skids reading with a skid down tells the listeners
        `on_touchdown` (the pilot's touchdown signal is its own switches, not the judge)."""
        for m in ms:
            self.latest[m.kind] = m
            if (m.kind == "skids" and self.t_weight_on_skids is None
                    and any(m.value.tolist())):
                self.t_weight_on_skids = t
                for li in self.listeners:
                    li.on_touchdown(t)
        est = self.ekf.step(t, ms)
        self.estimate = est
        return est.x.copy()

    def summary(self, t_end: float, window_s: float = 2.0) -> dict:
        """RMS estimation errors over the `window_s` seconds before `t_end`: the position and
        velocity of the helicopter relative to the pad (`rel_errors`: the estimate's relative
        to the deck reference against the truth's relative to the true deck) and the attitude
        (deg)."""
        rows = [e for t, e in self.errors if t_end - window_s <= t <= t_end]
        rel = [e for t, e in self.rel_errors if t_end - window_s <= t <= t_end]
        if not rows or not rel:
            return {"rel_pos_rms_m": None, "rel_vel_rms_m_s": None, "att_rms_deg": None}
        e, r = np.array(rows), np.array(rel)

        def rms(a):
            return math.sqrt(float(np.mean(np.sum(a * a, axis=1))))

        return {"rel_pos_rms_m": rms(r[:, 0:3]), "rel_vel_rms_m_s": rms(r[:, 3:6]),
                "att_rms_deg": math.degrees(rms(e[:, 6:9]))}


def initial_estimate(cfg: SensingConfig, x0: np.ndarray, seed: int) -> np.ndarray:
    """The filter's initial 12-state: the start state x0 with position, velocity and attitude
    each moved by a draw from the filter's stated initial spreads (`init_position_std`,
    `init_velocity_std`, `init_attitude_std_deg`; the attitude as R_true = R_est Exp(dtheta),
    the filter's error convention), seeded by `seed` on a stream of its own."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(b"ekf_init")]))
    d = rng.standard_normal(9)
    x = np.array(x0, dtype=float)
    x[POS] += cfg.init_position_std * d[0:3]
    x[VEL] += cfg.init_velocity_std * d[3:6]
    q = quat_from_euler(x[EUL])
    R_est = Rotation.from_quat([q[1], q[2], q[3], q[0]]) * Rotation.from_rotvec(
        -math.radians(cfg.init_attitude_std_deg) * d[6:9])
    psi, theta, phi = R_est.as_euler("ZYX")
    x[EUL] = (phi, theta, psi)
    return x


class _EstimatedObservation(Observation):
    """`Onboard.observe`'s: the same frozen fields, the covariance P (the estimate's, which
    is computed from the filter's error-state covariance) computed when first read (a pilot
    that never reads it costs the loop nothing for it)."""

    @computed_once  # functools.cached_property's, without its lock
    def P(self) -> np.ndarray:  # noqa: D102 - Observation's field
        return self._estimate.P


def _cols(m, name: str) -> slice:
    sid = m.sensor(name).id
    a = int(m.sensor_adr[sid])
    return slice(a, a + int(m.sensor_dim[sid]))
