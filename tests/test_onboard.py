"""Sensing and estimation in the landing loop: the presets, the sensors fed from MuJoCo, the
EKF in the pilot's path (consistent, deterministic), the pilot's commands a function of the
sensor readings only, and a 2 s loss of vision near the deck."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.stats import chi2

from heli_mj.errors import ConfigError
from heli_mj.estimation.ekf import Ekf, EkfConfig, estimation_error, nees
from heli_mj.estimation.onboard import Onboard, SensingConfig, initial_estimate
from heli_mj.estimation.ship_reference import ShipReference
from heli_mj.missions import landing as landing_mod
from heli_mj.missions.landing import LandingConfig, fly_sim, make_deck_feed
from heli_mj.missions.landing_pilot import LandingPilot
from heli_mj.missions.presets import preset
from heli_mj.model.dynamics import rotation
from heli_mj.model.state import EUL, POS, VEL
from heli_mj.sensing.base import DropoutConfig
from heli_mj.sensing.imu import ImuConfig
from heli_mj.sensing.vision import VisionConfig
from heli_mj.sim.scene import FLIGHT_SENSORS, Scene, SceneConfig
from heli_mj.world.deck import SinusoidDeck


class _Recording(Onboard):
    """Onboard that keeps every tick's (t, arrived measurements, ship messages)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.fed: list = []

    def observe(self, t, ms, deck, ship=()):
        self.fed.append((t, list(ms), list(ship)))
        return super().observe(t, ms, deck, ship)


@pytest.fixture(scope="module")
def realistic_run():
    mp = pytest.MonkeyPatch()
    commands: list = []
    orig = LandingPilot.command

    def recording(self, obs):
        u = orig(self, obs)
        commands.append((obs.t, None if u is None else np.array(u, dtype=float)))
        return u

    mp.setattr(landing_mod, "Onboard", _Recording)
    mp.setattr(LandingPilot, "command", recording)
    try:
        r, pilot, sim = fly_sim(preset("realistic"), keep_history=True)
    finally:
        mp.undo()
    return r, pilot, sim, commands


def test_presets_and_switches():
    assert preset("thesis") == LandingConfig()
    real = preset("realistic")
    assert real.sensing.mode == "realistic" and real.sensing.vision == "model"
    assert preset("realistic", sensing_mode="perfect").sensing.mode == "perfect"
    assert preset("thesis", vision="off", seed=3).sensing.vision == "off"
    with pytest.raises(ConfigError):
        preset("heroic")
    with pytest.raises(ConfigError):
        SensingConfig(mode="psychic")


def test_cli_preset_flags():
    from heli_mj.cli.common import landing_config
    from heli_mj.cli.main import build_parser

    for cmd in ("land", "sweep", "campaign"):
        args = build_parser().parse_args([cmd, "--preset", "realistic", "--vision", "off"])
        cfg = landing_config(args)
        assert cfg.sensing.mode == "realistic" and cfg.sensing.vision == "off"
        args = build_parser().parse_args([cmd, "--preset", "realistic", "--sensing", "perfect"])
        assert landing_config(args).sensing.mode == "perfect"
        # no preset: land and campaign fly the realistic one, the sweep both (the thesis first)
        want = LandingConfig() if cmd == "sweep" else preset("realistic")
        assert landing_config(build_parser().parse_args([cmd])) == want, cmd
        thesis = build_parser().parse_args([cmd, "--preset", "thesis"])
        assert landing_config(thesis) == LandingConfig()


def test_thesis_scene_computes_no_flight_sensor():
    plain = Scene().model
    names = {plain.sensor(i).name for i in range(plain.nsensor)}
    assert not names & set(FLIGHT_SENSORS)
    sensed = Scene(config=SceneConfig(flight_sensors=True)).model
    assert sensed.nsensor == plain.nsensor + len(FLIGHT_SENSORS)


def test_realistic_landing_is_safe_and_accurate(realistic_run):
    r, pilot, sim, _ = realistic_run
    assert r["safe"], r
    est = r["estimation"]
    assert est["rel_pos_rms_m"] <= 0.03
    assert est["att_rms_deg"] <= 0.5
    ob = sim.perception
    stats = ob.ekf.stats
    for kind in ("gnss", "rtk", "heading", "altimeter", "vision"):
        assert stats[kind]["fused"] > 0, kind
    # the pilot's touchdown signal came from its weight-on-skids switches, after the judge's
    # first contact (the debounce)
    assert pilot.t_touchdown == ob.t_weight_on_skids >= r["t_touchdown"]
    assert ob.t_weight_on_skids - r["t_touchdown"] < 0.1


def test_relative_velocity_goal(realistic_run):
    """Issue #12's goal: the helicopter's velocity relative to the pad known to 0.05 m/s rms
    over the last 2 s before touchdown, on the default landing and on the sweep's worst row
    (dt_pf = 6.0: 0.045 m/s; 0.059 with the nowcast's velocity), its position to 0.03 m."""
    assert realistic_run[0]["estimation"]["rel_vel_rms_m_s"] <= 0.05
    r = fly_sim(preset("realistic", dt_pf=6.0))[0]
    assert r["safe"], r
    assert r["estimation"]["rel_vel_rms_m_s"] <= 0.05, r["estimation"]
    assert r["estimation"]["rel_pos_rms_m"] <= 0.03, r["estimation"]


def test_the_observed_deck_velocity_beats_the_references_and_the_nowcasts(realistic_run):
    """The observation's deck: the pose of the filter's reference (the ship link's fit with the
    filter's pad error, fused with the predictor's nowcast), the velocity the mean of the
    pilot's deck predictor's forecasts over the last second less the drift the RTK baseline and
    the altimeter measure, the predictor handed over as `deck_prediction`. Over the last 2 s
    before touchdown the helicopter's velocity relative to the pad is then known at least three
    times as well as with the reference's own velocity (its 0.4 s fit of the link; measured
    0.039 against 0.128 m/s rms; the nowcast's at the tick gave 0.058)."""
    r, pilot, sim, _ = realistic_run
    ob = sim.perception
    assert ob.predicted.predictor is pilot.deck.predictor and not ob.predicted.is_oracle
    assert len(ob.forecasts) > 10 and ob.relative.ready
    t_td = r["t_touchdown"]
    ref = ShipReference(ob.ship_link.config)
    est = {t: e for t, e, _ in ob.history}
    truth = {t: x for t, _, x in ob.history}
    rel = dict(ob.rel_errors)
    new, old = [], []
    for t, _, ship in ob.fed:
        for m in ship:
            ref.add(m)
        if not t_td - 2.0 <= t <= t_td:
            continue
        v_rel_true = truth[t][VEL] - sim.deck.state(t).velocity
        old.append(v_rel_true - (est[t].x[VEL] - ref.state(t).velocity))
        new.append(rel[t][3:6])
    rms_new, rms_old = (math.sqrt(np.mean(np.sum(np.square(a), axis=1))) for a in (new, old))
    assert len(new) > 100 and rms_new < rms_old / 3.0, (rms_new, rms_old)
    assert math.isclose(rms_new, r["estimation"]["rel_vel_rms_m_s"], rel_tol=0.05)


def test_ekf_consistent_over_the_landing(realistic_run):
    """NEES of the navigation error (position, velocity, attitude: 9 states) sampled every
    second from t = 2 s up to touchdown, inside the two-sided 95 % band of chi-square(K n)/K."""
    r, _, sim, _ = realistic_run
    samples = []
    for t, est, x in sim.perception.history:
        if t < 2.0 or t > r["t_touchdown"] or abs(t - round(t)) > 1e-6:
            continue
        e = estimation_error(est, x[POS], x[VEL], rotation(x[EUL]))
        samples.append(nees(est, e))
    K, n = len(samples), 9
    assert K >= 10
    lo, hi = chi2.ppf(0.025, K * n) / K, chi2.ppf(0.975, K * n) / K
    assert lo < np.mean(samples) < hi, (np.mean(samples), lo, hi)


# a deck nothing like the one flown (another phase, amplitudes and mean): what the pilot's
# side is handed as "the deck" in the replays below
WRONG_DECK = SinusoidDeck(dt_pf=2.1, scale=0.6, mean_position=(0.3, -0.2, 0.1))


def _fresh_pilot_and_onboard(sim, pilot0, cfg, onboard_deck=None):
    """A new pilot and onboard sensing for a replay. The pilot's deck predictor is fed by a
    new ship data link sampling the flown deck (the ship's side, seeded as in the run); the
    onboard sensing is handed `onboard_deck` (default the flown deck) as the deck."""
    deck = sim.deck
    x0 = sim.perception.x0  # the start state the onboard filter draws its estimate about
    dt = sim.scene.timestep * cfg.control_every
    feed = make_deck_feed(cfg, deck)
    feed.warm_up(0.0)
    pilot = LandingPilot(pilot0.params, cfg, deck, dt, predicted=feed.deck())
    ob = Onboard(cfg.sensing, sim.scene, deck if onboard_deck is None else onboard_deck, x0,
                 0.0, seed=cfg.seed, listeners=[pilot], predicted=feed.deck())
    pilot.start(ob.x_init.copy())  # the planner begins from the filter's initial estimate
    return pilot, ob, feed


def _same_commands(got, commands):
    assert len(got) == len(commands)
    for (t, u), (tc, u_rec) in zip(got, commands, strict=True):
        assert t == tc
        if u_rec is None:
            assert u is None
        else:
            np.testing.assert_array_equal(u, u_rec)


def test_commands_depend_on_the_truth_only_through_the_sensors(realistic_run):
    """Replay the recorded sensor readings and ship data-link messages into a fresh filter
    and a fresh pilot, the onboard sensing handed a wrong deck (`WRONG_DECK`, as its deck
    motion and as every tick's deck state): the same commands. (With the true deck as the
    filter's deck reference, as before the ship reference, the wrong deck moved every RTK,
    altimeter and vision prediction by centimetres to a metre and the commands differed.)"""
    r, pilot0, sim, commands = realistic_run
    cfg = preset("realistic")
    fed = sim.perception.fed
    pilot, ob, feed = _fresh_pilot_and_onboard(sim, pilot0, cfg, onboard_deck=WRONG_DECK)
    got = []
    for t, ms, ship in fed:
        obs = ob.observe(t, ms, WRONG_DECK.state(t), ship)
        feed.poll(t)  # what the loop's deck feed had taken by this tick
        got.append((t, pilot.command(obs)))
    _same_commands(got, commands)


def test_the_filters_deck_is_the_ship_links_not_the_true_deck(realistic_run):
    """The filter's deck reference is the onboard `ShipReference` fed the ship data link (the
    messages the pilot's predictor gets, from 1 s before the start). Replayed into a fresh
    reference, those messages give at every tick (50-90 ms after the newest message) a deck
    within its stated sigma of the true deck: rms of error / sigma 0.7-1.3 per degree of
    freedom, never the true deck itself."""
    r, _, sim, _ = realistic_run
    ob = sim.perception
    assert ob.ekf.deck is ob.reference and ob.reference.n_messages > 300
    assert min(m.t_valid for _, _, ship in ob.fed for m in ship) < ob.t0 - 0.9
    ref = ShipReference(ob.ship_link.config)
    z = []
    for t, _, ship in ob.fed:
        for m in ship:
            ref.add(m)
        tr, ds = sim.deck.state(t), ref.state(t)
        z.append(np.concatenate([ds.position - tr.position, ds.euler - tr.euler]) / ref.std(t))
    z = np.sqrt(np.mean(np.square(z), axis=0))
    assert np.all((0.7 < z) & (z < 1.3)), z
    assert len(ob.rel_errors) == len(ob.errors)  # a deck known from the first tick on


def test_the_filter_starts_from_a_draw_about_the_start_state(realistic_run):
    """The filter's initial estimate is the start state moved by a seeded draw from its own
    initial spreads (position, velocity, attitude), not the start state itself."""
    _, _, sim, _ = realistic_run
    ob = sim.perception
    cfg = preset("realistic").sensing
    d = ob.x_init - ob.x0
    assert np.all(d[POS] != 0.0) and np.all(d[VEL] != 0.0)
    assert np.abs(d[POS]).max() < 4 * cfg.init_position_std
    assert np.abs(d[VEL]).max() < 4 * cfg.init_velocity_std
    dth = np.degrees(np.abs(d[EUL]))
    assert 0.0 < dth.max() < 4 * cfg.init_attitude_std_deg
    np.testing.assert_array_equal(initial_estimate(cfg, ob.x0, 0), ob.x_init)
    assert not np.array_equal(initial_estimate(cfg, ob.x0, 1), ob.x_init)


class _Replayer:
    """Stands in for a truth-fed sensor: hands out the recorded readings of its kind whatever
    truth it is given."""

    def __init__(self, kind):
        self.kind, self.now = kind, []

    def due(self, t):
        return False

    def sample(self, t, *truth):
        return [m for m in self.now if m.kind == self.kind]

    def poll(self, t):  # as the ship link: every recorded message of the tick
        return list(self.now)


def test_a_perturbed_truth_with_the_same_readings_gives_the_same_commands(realistic_run):
    """`Onboard.perceive` with a truth perturbed everywhere (position, velocity, attitude,
    rates, and a wrong deck at a random time), its sensors handing out the recorded
    readings: the pilot's commands are the recorded ones, for two different perturbations,
    and so is everything the observation hands the pilot (its deck included)."""
    r, pilot0, sim, commands = realistic_run
    cfg = preset("realistic")
    fed = sim.perception.fed
    truth = {t: x for t, _, x in sim.perception.history}
    seen = []
    for seed in (1, 2):
        rng = np.random.default_rng(seed)
        pilot, ob, feed = _fresh_pilot_and_onboard(sim, pilot0, cfg)
        replay = {k: _Replayer(k) for k in ob.truth_sensors}
        ob.truth_sensors = replay
        link = _Replayer("ship")
        ob.ship_link = link
        got, fields = [], []
        for t, ms, ship in fed:
            ob._arrived = [m for m in ms if m.kind not in replay]  # the MuJoCo-fed ones
            for rp in replay.values():
                rp.now = ms
            link.now = ship
            x_wrong = truth[t] + rng.normal(0.0, 0.5, 12)
            obs = ob.perceive(None, t, x_wrong, WRONG_DECK.state(t + rng.normal()))
            assert obs.sensing == "realistic" and obs.P.shape == (12, 12)
            feed.poll(t)
            fields.append((obs.x, obs.P, obs.height_above_deck, obs.weight_on_skids,
                           None if obs.tag is None else obs.tag.value, obs.deck.position,
                           obs.deck.euler, obs.deck.velocity))
            got.append((t, pilot.command(obs)))
        _same_commands(got, commands)
        seen.append(fields)
    for a, b in zip(*seen, strict=True):  # nothing the pilot is handed saw the perturbation
        for fa, fb in zip(a, b, strict=True):
            np.testing.assert_array_equal(fa, fb)


def test_same_seed_same_run(realistic_run):
    r0, _, sim0, _ = realistic_run
    r1, _, sim1 = fly_sim(preset("realistic"), keep_history=True)
    for k in ("v_norm", "s_e", "alpha_e_deg", "t_touchdown", "estimation"):
        assert r1[k] == r0[k], k
    a = np.array([e.x for _, e, _ in sim0.perception.history])
    b = np.array([e.x for _, e, _ in sim1.perception.history])
    np.testing.assert_array_equal(a, b)


def test_losing_vision_for_2_s_near_the_deck(realistic_run):
    r0 = realistic_run[0]
    t_td = r0["t_touchdown"]
    gap = (t_td - 2.5, t_td - 0.5)  # the last seconds of the descent, about 1 m up
    base = preset("realistic")
    cam = VisionConfig(dropout=DropoutConfig(windows=(gap,)))
    cfg = dataclasses.replace(base, sensing=dataclasses.replace(base.sensing, camera=cam))
    r, _, sim = fly_sim(cfg, keep_history=True)
    h = sim.perception.history
    err = {}
    for name, (a, b) in {"before": (gap[0] - 3.0, gap[0]), "during": gap}.items():
        e = [np.linalg.norm(x[POS] - est.x[POS]) for t, est, x in h if a <= t < b]
        err[name] = float(np.sqrt(np.mean(np.square(e))))
    assert err["during"] < 0.1, err  # GNSS, RTK, altimeter, heading and the IMU hold it
    assert r["safe"], r


QUIET_IMU = ImuConfig(**{f"{s}_{k}": 0.0 for s in ("gyro", "accel") for k in (
    "noise_density", "bias_instability", "bias_random_walk", "turn_on_bias_std")})


def test_the_imu_feed_integrates_mujocos_own_motion():
    """MuJoCo's gyro and accelerometer as the loop feeds them (noise-free here), integrated by
    a filter with no corrections from the true state at t = 1 s, follow MuJoCo's own motion
    over the next 3 s of a realistic approach (tilting, accelerating): attitude 1 mdeg rms,
    velocity 0.2 mm/s. Each sample is stamped at the middle of its physics step, with the
    step before's specific force in the body frame there, as semi-implicit Euler moves the
    body (0.23 mdeg rms, 0.09 mm/s); stamped at the step's start, as instantaneous readings,
    they were off by 26 mdeg rms and 13 mm/s, more than the sensors' own noise over that
    time: the filter was inconsistent."""
    base = preset("realistic")
    cfg = dataclasses.replace(base, max_time=4.0,
                              sensing=dataclasses.replace(base.sensing, imu=QUIET_IMU))
    mp = pytest.MonkeyPatch()
    mp.setattr(landing_mod, "Onboard", _Recording)
    try:
        _, _, sim = fly_sim(cfg, keep_history=True)
    finally:
        mp.undo()
    ob = sim.perception
    truth = {t: x for t, _, x in ob.history}
    t0 = min(truth, key=lambda t: abs(t - 1.0))
    x0 = truth[t0]
    ekf = Ekf(EkfConfig(), t0, x0)
    errors = []
    for t, ms, _ in ob.fed:
        if not t0 < t <= t0 + 3.0:
            continue
        est = ekf.step(t, [m for m in ms if m.kind == "imu"])
        x = truth[t]
        errors.append(estimation_error(est, x[POS], x[VEL], rotation(x[EUL])))
    e = np.array(errors)
    assert len(e) > 250
    att_rms_mdeg = 1e3 * math.degrees(math.sqrt(float(np.mean(np.sum(e[:, 6:9] ** 2, axis=1)))))
    assert att_rms_mdeg < 1.0
    assert np.abs(e[:, 3:6]).max() < 2e-4  # m/s


def test_the_observed_pad_is_the_inverse_variance_mean_of_filter_and_predictor():
    """`Onboard._with_nowcast`: per axis, the pad position weighted by the variances of the
    helicopter's position relative to each estimate (the filter's var(dp - dd_b), var(dp) +
    the nowcast's sigma^2); the rates the nowcast's, the attitude the filter's."""
    from heli_mj.estimation.deck import DeckPrediction
    from heli_mj.estimation.ekf import DB, DP, NE, Estimate
    from heli_mj.world.deck import DeckState

    z = np.zeros(3)
    ref = DeckState(t=1.0, position=np.array([1.0, 2.0, 3.0]), euler=np.array([0.1, 0.0, 0.2]),
                    velocity=z, euler_rate=z, acceleration=z, euler_acc=z)
    Pe = np.eye(NE) * 1e-4
    Pe[DB, DB] = np.diag([1e-4, 1e-2, 1e-4])  # the pad error: as the position, worse, as
    Pe[DP, DB] = Pe[DB, DP] = np.diag([0.0, 0.0, 1e-4])  # z: dp and dd_b fully correlated
    est = Estimate(t=1.0, x=np.zeros(12), quaternion=np.array([1.0, 0, 0, 0]),
                   gyro_bias=z, accel_bias=z, P_error=Pe)
    one = lambda v: np.array([v], dtype=float)  # noqa: E731
    pred = DeckPrediction(
        times=one(1.0), t_valid=0.95, position=one([2.0, 3.0, 4.0]), euler=one([0.5, 0.5, 0.5]),
        velocity=one([0.1, 0.2, 0.3]), euler_rate=one([0.01, 0.02, 0.03]),
        acceleration=one([np.nan, 1.0, 2.0]), euler_acc=one([0.0, 0.0, 0.0]),
        position_std=one([0.0, 0.0, 0.01]), euler_std=one([0.0] * 3),
        velocity_std=one([0.0] * 3), euler_rate_std=one([0.0] * 3))
    d = Onboard._with_nowcast(ref, pred, est)
    # x: filter 2e-4 (1e-4 + 1e-4), predictor 1e-4 -> weight 2/3 on the predictor
    # y: filter 1.01e-2, predictor 1e-4 -> weight 0.99; z: filter var(dp - dd_b) ~ 0 -> 0
    np.testing.assert_allclose(d.position, [1.0 + 2 / 3, 2.0 + 1.01 / 1.02, 3.0], atol=1e-6)
    np.testing.assert_array_equal(d.euler, ref.euler)
    np.testing.assert_array_equal(d.velocity, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(d.acceleration, [0.0, 1.0, 2.0])  # NaN: not given
    assert d.t == 1.0


def test_the_descent_on_estimates_does_not_chatter(realistic_run):
    """Receding replanning from the EKF's estimate at 10 Hz: each plan starts where the noisy
    estimate says, and the continued reference takes that start as a step of its position
    (`LandingConfig.replan_shift`), not as an input to its filter (an acceleration spike fed
    forward at every replan). Measured on this landing's descent (the commands from 6.5 s):
    the flapping's spread 1.3 / 0.7 deg with the shift, 4.8 / 4.5 deg without (spikes of
    23 / 30 deg)."""
    r, _, _, commands = realistic_run
    t_td = r["t_touchdown"]
    u = np.array([c for t, c in commands if c is not None and 6.5 < t < t_td - 0.3])
    assert len(u) > 1000
    spread = np.degrees(u[:, :2].std(axis=0))
    assert np.all(spread < 2.5), spread


def test_the_trace_keeps_the_estimation_errors_and_plots_them(realistic_run):
    """`heli_mj.io.trace.estimation_errors`: the onboard sensing's errors as arrays (what a
    `TraceSink` keeps after a realistic run, for landing.png's estimation panel); their RMS over
    the last 2 s before touchdown is the verdict's `estimation`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from heli_mj.io.plots import _estimation, default_panels
    from heli_mj.io.trace import TraceSink, estimation_errors

    r, _, sim, _ = realistic_run
    est = estimation_errors(sim.perception)
    n = len(est["t"])
    assert n > 1000 and est["rel_pos"].shape == est["rel_vel"].shape == est["att"].shape == (n, 3)
    w = (est["t"] >= r["t_touchdown"] - 2.0) & (est["t"] <= r["t_touchdown"])

    def rms(a):
        return math.sqrt(float(np.mean(np.sum(a[w] ** 2, axis=1))))

    s = r["estimation"]
    assert math.isclose(rms(est["rel_pos"]), s["rel_pos_rms_m"], rel_tol=1e-12)
    assert math.isclose(rms(est["rel_vel"]), s["rel_vel_rms_m_s"], rel_tol=1e-12)
    assert math.isclose(math.degrees(rms(est["att"])), s["att_rms_deg"], rel_tol=1e-12)
    assert estimation_errors(None) is None
    tr = TraceSink()
    (panel,) = [p for p in default_panels() if p.title.startswith("estimation error")]
    assert not panel.shown(tr)  # perfect sensing: no panel
    tr.estimation, tr.result = est, r
    assert panel.shown(tr)
    fig, ax = plt.subplots()
    _estimation(ax, tr)
    assert len(ax.lines) == 6 and len(fig.axes) == 2  # 3 positions, 3 velocities, attitude
    plt.close(fig)
