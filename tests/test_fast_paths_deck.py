"""The deck reference's and the deck predictor's compiled forms against the numpy forms they
replaced, bit for bit: the ar predictor's forecast kept step by step (`_ForecastTape`, its
writes `_tape_step`, the knots `_forecast_knots`) against `_propagate` step by step, its
Kalman updates (`_kf_update`, `_rel_kf_update`), its slopes, a bin's summary (numpy's means
in their order), a prediction's states and the planned deck's Taylor step, a frozen
forecast's lazily built states, and the ship reference's fit rows (the yaw's wrap)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from heli_mj.estimation.deck import PredictedDeck, ar, make_predictor
from heli_mj.estimation.deck.base import BinnedSeries, DeckPrediction, _zero_nan
from heli_mj.sensing.ship_link import ShipLink, ShipLinkConfig
from heli_mj.world.deck import SinusoidDeck
from heli_mj.world.seastate import sea_state


def _same(a, b) -> None:
    assert len(a) == len(b)
    for u, v in zip(a, b, strict=True):
        u, v = np.asarray(u), np.asarray(v)
        assert u.shape == v.shape
        np.testing.assert_array_equal(u, v)
        np.testing.assert_array_equal(np.signbit(u), np.signbit(v))


def _predictor(deck, until: float, config: ar.ARConfig | None = None):
    link = ShipLinkConfig()
    p = ar.ARPredictor(config, link)
    msgs = ShipLink(deck, link).poll(until)
    p.update_many(msgs)
    p.update_relative(msgs[-1].t_valid, 2, float(msgs[-1].position[2]) + 0.01, 1e-4, 0.1)
    assert p.ready
    return p


@pytest.mark.parametrize("case", ["sinusoid", "sea state", "order 1", "order 5"])
def test_forecast_tape_is_propagate_step_by_step_bit_for_bit(case):
    """The forecast base from a tape extended in any order of horizons (and past its
    buffers) is the one `_propagate` builds step by step from the nowcast, for a full order,
    a short one and the one-state AR(1)."""
    config = {"order 1": ar.ARConfig(order=1), "order 5": ar.ARConfig(order=5)}.get(case)
    deck = SinusoidDeck(dt_pf=1.0) if case == "sinusoid" else sea_state(4, seed=5)
    p = _predictor(deck, 70.0, config)
    x0, P0, t_state = p._nowcast()
    assert p.a.shape[1] == {"order 1": 1, "order 5": 5}.get(case, 32)
    rng = np.random.default_rng(len(case))
    for _ in range(6):
        tape = ar._ForecastTape(p.a, p.s2, x0, P0, int(rng.integers(1, 4)))
        for n in rng.integers(1, 40, size=8):
            got = p._forecast_base(x0, P0, t_state, int(n), tape)
            _same(got, p._forecast_base_reference(x0, P0, t_state, int(n)))
        assert tape.h >= 1
    _same(p._forecast_base(x0, P0, t_state, 3), p._forecast_base_reference(x0, P0, t_state, 3))


def test_kalman_updates_compiled_are_the_numpy_form_bit_for_bit():
    """`_kf_update` against its numpy form, with finite and infinite measurement noise, and
    `_rel_kf_update` against the np.where form of a bin's relative readings."""
    rng = np.random.default_rng(3)
    for p in (1, 2, 7, 32):
        for _ in range(40):
            x = rng.normal(size=(6, p))
            A = rng.normal(size=(6, p, p))
            P = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(p)
            if rng.random() < 0.5:  # not symmetric: the symmetrisation's order counts
                P = P + 1e-3 * rng.normal(size=P.shape)
            mu = rng.normal(size=6)
            z = rng.normal(size=6)
            r = np.abs(rng.normal(size=6)) * 10.0 ** rng.integers(-4, 2, size=6)
            r[rng.random(6) < 0.3] = np.inf
            _same(ar._kf_update(x, P, z, r, mu), ar._kf_update_reference(x, P, z, r, mu))
            acc = np.zeros((2, 6))
            has = rng.random(6) < 0.6
            acc[1, has] = np.abs(rng.normal(size=int(has.sum()))) * 1e4
            acc[0, has] = rng.normal(size=int(has.sum())) * acc[1, has]
            hz = acc[1] > 0
            zr = np.where(hz, acc[0] / np.where(hz, acc[1], 1.0), mu + x[:, 0])
            rr = np.where(hz, 1.0 / np.where(hz, acc[1], 1.0), np.inf)
            _same(ar._rel_kf_update(x, P, acc, mu), ar._kf_update_reference(x, P, zr, rr, mu))


def test_compiled_slopes_are_slopes_bit_for_bit():
    rng = np.random.default_rng(5)
    for n in list(range(2, 40)) * 10:
        v = rng.normal(size=(n, 6)) * rng.uniform(0.01, 5.0)
        dt = float(rng.choice([0.5, 0.25, 0.1, 0.3, 0.04]))
        _same([ar._slopes_compiled(v, dt)], [ar._slopes(v, dt)])


def test_bin_summary_is_numpy_means_bit_for_bit():
    """A bin's centred values, mean rates and mean time against the numpy means: 1 to 200
    samples (beyond numpy's pairwise block the numpy form itself), signed zeros, values of
    very different sizes."""
    rng = np.random.default_rng(0)
    for trial in range(1500):
        b = BinnedSeries(0.5, 10)
        m = int(rng.integers(1, 200 if trial % 10 == 0 else 20))
        b._open = int(rng.integers(0, 1000))
        tc = (b._open + 0.5) * 0.5
        b._acc_t = list(tc + rng.uniform(-0.25, 0.25, m))
        if trial % 7 == 0:
            b._acc_t[0] = tc  # a sample at the centre: a zero lead
        b._acc_y = [rng.normal(size=6) * 10.0 ** rng.integers(-3, 3) for _ in range(m)]
        b._acc_dy = [rng.normal(size=6) * 10.0 ** rng.integers(-3, 3) for _ in range(m)]
        if trial % 5 == 0:
            b._acc_dy[0][:] = -0.0
            b._acc_y[0][:] = -0.0
        got, ref = b._summary(), b._summary_reference()
        assert got[0] == ref[0] and got[1] == ref[1]
        _same(got[2:], ref[2:])


def _prediction(rng, n: int) -> DeckPrediction:
    pose, rate, acc = (rng.normal(size=(n, 6)) for _ in range(3))
    acc[rng.random((n, 6)) < 0.2] = np.nan
    acc[rng.random((n, 6)) < 0.05] = np.inf
    acc[rng.random((n, 6)) < 0.05] = -np.inf
    acc[rng.random((n, 6)) < 0.05] = -0.0
    return DeckPrediction.from_dofs(np.sort(rng.uniform(0, 10, n)), 1.0, pose, rate, acc,
                                    np.abs(pose), np.abs(rate))


def test_prediction_states_and_taylor_steps_are_the_numpy_form_bit_for_bit():
    """`DeckPrediction.state` (row copies, NaN accelerations as np.nan_to_num gives them)
    and `planned_deck_state`'s Taylor step against their numpy forms; `from_dofs` is the
    dataclass's instance."""
    from heli_mj.estimation.deck.relative import planned_deck_state
    from heli_mj.world.deck import deck_state

    rng = np.random.default_rng(2)
    for _ in range(60):
        n = int(rng.integers(1, 30))
        pred = _prediction(rng, n)
        fields = {f.name: getattr(pred, f.name) for f in dataclasses.fields(DeckPrediction)}
        built = DeckPrediction(**fields)
        assert vars(built).keys() == vars(pred).keys()
        assert dataclasses.replace(pred).t_valid == pred.t_valid
        for i in range(n):
            s = pred.state(i)
            ref = deck_state(float(pred.times[i]), pred.position[i].copy(),
                             pred.euler[i].copy(), pred.velocity[i].copy(),
                             pred.euler_rate[i].copy(), _zero_nan(pred.acceleration[i]),
                             _zero_nan(pred.euler_acc[i]))
            assert s.t == ref.t
            _same([s.position, s.euler, s.velocity, s.euler_rate, s.acceleration,
                   s.euler_acc], [ref.position, ref.euler, ref.velocity, ref.euler_rate,
                                  ref.acceleration, ref.euler_acc])
        fc = type("Frozen", (), {"prediction": pred, "_taylor": None})()
        for t in rng.uniform(-1.0, 11.0, 10):
            times = pred.times
            i = min(max(int(np.searchsorted(times, t)), 1), len(times) - 1) \
                if len(times) > 1 else 0
            if len(times) > 1 and abs(times[i - 1] - t) < abs(times[i] - t):
                i -= 1
            h = float(t) - float(times[i])
            acc, eacc = _zero_nan(pred.acceleration[i]), _zero_nan(pred.euler_acc[i])
            with np.errstate(over="ignore", invalid="ignore"):  # the largest floats
                ref = [pred.position[i] + pred.velocity[i] * h + 0.5 * acc * h * h,
                       pred.euler[i] + pred.euler_rate[i] * h + 0.5 * eacc * h * h,
                       pred.velocity[i] + acc * h, pred.euler_rate[i] + eacc * h, acc, eacc]
            s = planned_deck_state(fc, float(t))
            _same([s.position, s.euler, s.velocity, s.euler_rate, s.acceleration,
                   s.euler_acc], ref)


def test_frozen_forecast_builds_its_grid_states_when_asked():
    """A `DeckForecast`'s state at a grid time is its prediction's (the same object when
    asked again), at another time the predictor's then."""
    deck = sea_state(4, seed=2)
    link = ShipLinkConfig()
    p = make_predictor("ar", link=link)
    p.update_many(ShipLink(deck, link).poll(45.0))
    grid = np.arange(45.0, 52.0, 0.1)
    fc = PredictedDeck(p).forecast(grid)
    assert not fc._states
    for k in (0, 17, 69, 17):
        s = fc.state(float(grid[k]))
        ref = fc.prediction.state(k)
        for name in ("position", "euler", "velocity", "euler_rate", "acceleration",
                     "euler_acc"):
            np.testing.assert_array_equal(getattr(s, name), getattr(ref, name))
        assert fc.state(float(grid[k]) + 1e-12) is s  # within 1e-9 s: the same state
    off = fc.state(45.05)
    ref = p.predict(np.array([45.05])).state(0)
    np.testing.assert_array_equal(off.position, ref.position)
    assert len(fc._states) == 4


def test_ship_reference_fit_rows_wrap_the_yaw_as_numpy():
    """`_fit_rows` against the numpy form (np.vander's columns, the derivative's, the yaw
    continuous about the newest row's through `_wrap`) at yaws on and about multiples of
    pi."""
    from heli_mj.estimation.ship_reference import _NP, _fit_rows, _wrap

    rng = np.random.default_rng(9)
    specials = np.array([0.0, -0.0, math.pi, -math.pi, 2 * math.pi, 3 * math.pi,
                         np.nextafter(math.pi, 0.0), np.nextafter(-math.pi, 0.0), 1e-300,
                         100.0, -7.5])
    for _ in range(400):
        n = int(rng.integers(_NP, 15))
        rows = rng.normal(size=(n, 12))
        rows[:, 5] = rng.choice(specials, n) + (rng.normal(size=n) * 0.01
                                                  if rng.random() < 0.5 else 0.0)
        ts = np.sort(rng.uniform(0.0, 1.0, n))
        t = float(rng.uniform(-1.0, 2.0))
        sel, Ap, Av = _fit_rows(ts, rows, t)
        ref = rows.copy()
        ref_psi = ref[-1, 5]
        ref[:, 5] = ref_psi + _wrap(ref[:, 5] - ref_psi)
        tau = ts - t
        _same([sel, Ap, Av], [ref, np.vander(tau, _NP, increasing=True),
                              np.column_stack([np.zeros(n), np.ones(n), 2.0 * tau])])


def test_ship_reference_singular_fit_still_raises_numpys_error():
    from heli_mj.estimation.ship_reference import ShipReference
    from heli_mj.sensing.ship_link import ShipLinkMessage

    ref = ShipReference()
    z = np.zeros(3)
    for _ in range(4):  # one time of validity four times: no quadratic through it
        ref.add(ShipLinkMessage(t_valid=1.0, t_arrival=1.0, position=z, euler=z, velocity=z,
                                omega=z))
    with pytest.raises(np.linalg.LinAlgError):
        ref.state(1.0)


def test_prediction_states_of_other_dtypes_keep_them():
    """Arrays that are not float64 (a caller's own predictor) go the numpy way: their rows'
    dtype kept, as `.copy()` and `np.nan_to_num` keep it."""
    from heli_mj.estimation.deck.relative import planned_deck_state

    ints = np.arange(12).reshape(2, 6)
    pred = DeckPrediction.from_dofs(np.array([0.0, 1.0]), 0.0, ints, ints, ints, ints, ints)
    s = pred.state(1)
    assert s.position.dtype == ints.dtype and s.acceleration.dtype == ints.dtype
    np.testing.assert_array_equal(s.euler_acc, [9, 10, 11])
    fc = type("Frozen", (), {"prediction": pred, "_taylor": None})()
    s = planned_deck_state(fc, 1.0)
    assert s.acceleration.dtype == ints.dtype
    np.testing.assert_array_equal(s.position, [6.0, 7.0, 8.0])


def test_both_pairwise_sum_kernels_are_numpys_sum_bit_for_bit():
    """The deck bins' and the judge's copies of the pairwise-sum kernel (one per file, for
    numba's per-file cache) each give numpy's `add.reduce` bits, for every n up to 128."""
    import numpy as np

    from heli_mj.estimation.deck.base import _pairwise_sum as deck_sum
    from heli_mj.sim.touchdown import _pairwise_sum as judge_sum

    rng = np.random.default_rng(5)
    for n in range(129):
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3, n)
        want = np.add.reduce(a) if n else 0.0
        for f in (deck_sum, judge_sum):
            assert f(a, n) == want, (f, n)
