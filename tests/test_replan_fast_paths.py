"""The receding replan's fast paths against the forms they replace, bit for bit: the deck rows'
G built straight in CSC against scipy's transpose of G'; a forecast's deck rows in one pass
(`DeckForecast.plane_rows`, `motion_rows`, the compiled `world.deck` row kernels) against its
states' properties; `Plan.euler_rates` against psi_matrix per sample; `rotation_batch`'s
in-place factors against np.stack; a planner's structures shared with an equal planner."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from heli_mj.estimation.deck.base import DeckPrediction
from heli_mj.estimation.deck.feed import DeckForecast
from heli_mj.model import dynamics
from heli_mj.model.state import EUL, RATE
from heli_mj.planning import TrajectoryPlanner
from heli_mj.planning import constraints as C
from heli_mj.planning.config import MPCConfig
from heli_mj.planning.discretize import rotation_batch
from heli_mj.planning.plan import Plan
from heli_mj.world.deck import body_rates_rows, deck_state, normal_up_rows, rotation_rows


def _bits(a: np.ndarray, b: np.ndarray) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


@pytest.mark.parametrize("points", [True, False], ids=["clearance points", "CG row"])
@pytest.mark.parametrize("m", [1, 2, 3, 35, 60])
def test_deck_rows_g_in_csc_is_the_transpose_of_g_prime(points, m):
    cfg = MPCConfig() if points else replace(MPCConfig(), clearance_points=None)
    rng = np.random.default_rng(m)
    pat = C.clearance_pattern(m, True, cfg)
    n = C.n_vars(m)
    data = rng.standard_normal(len(pat.indices))
    data[rng.random(len(data)) < 0.2] = 0.0  # explicit zeros are kept, as the transpose keeps them
    ref = sp.csc_matrix((data, pat.indices, pat.indptr), shape=(n, len(pat.k))).T.tocsc()
    new = sp.csc_matrix((data[pat.g_order], pat.g_indices, pat.g_indptr),
                        shape=(len(pat.k), n))
    assert new.shape == ref.shape and new.format == "csc"
    for name in ("data", "indices", "indptr"):
        _bits(getattr(new, name), getattr(ref, name))


def _random_euler(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    scale = rng.choice([0.01, 0.3, 1.0, 3.0], size=(n, 1))
    return rng.uniform(-1, 1, size=(n, 3)) * scale, rng.normal(size=(n, 3)) * scale


def test_deck_row_kernels_are_the_state_properties():
    E, W = _random_euler(3000, 1)
    idx = np.arange(len(E))[::-1].copy()
    n_up = np.empty((len(E), 3))
    normal_up_rows(E, idx, n_up)
    ob = np.empty_like(E)
    body_rates_rows(E, W, ob)
    R = rotation_rows(E)
    for r in range(len(E)):
        ds = deck_state(0.0, np.zeros(3), E[r].copy(), np.zeros(3), W[r].copy(), np.zeros(3),
                        np.zeros(3))
        _bits(n_up[len(E) - 1 - r], ds.normal_up)
        _bits(ob[r], ds.omega_body)
        _bits(R[r], ds.R)
        _bits(R[r] @ ob[r], ds.omega_world)


def test_forecast_rows_are_its_states():
    n = 40
    rng = np.random.default_rng(2)
    times = 3.0 + 0.1 * np.arange(n)
    E, W = _random_euler(n, 3)
    pose = np.hstack([rng.normal(size=(n, 3)), E])
    rate = np.hstack([rng.normal(size=(n, 3)), W])
    acc = rng.normal(size=(n, 6))
    pred = DeckPrediction.from_dofs(times, 2.9, pose, rate, acc, np.zeros((n, 6)),
                                    np.zeros((n, 6)))
    # on the grid: rows in one pass (times as the planner and the reference compute them)
    ask = (3.0 + 0.1 * np.arange(5, n)).tolist()
    plane = DeckForecast(None, pred).plane_rows(ask)
    motion = DeckForecast(None, pred).motion_rows(ask)
    fc = DeckForecast(None, pred)
    states = [fc.state(t) for t in ask]
    _bits(plane[:, 0:3], np.array([s.normal_up for s in states]))
    _bits(plane[:, 3:6], np.array([s.position for s in states]))
    _bits(plane[:, 6:9], np.array([s.euler for s in states]))
    for got, name in zip(motion, ("position", "euler", "velocity", "euler_rate", "normal_up",
                                  "omega_world"), strict=True):
        _bits(got, np.array([getattr(s, name) for s in states]))
    # off the grid: None (the callers then ask for the states)
    assert DeckForecast(None, pred).plane_rows([3.05]) is None
    assert DeckForecast(None, pred).motion_rows([3.0, 3.05]) is None


def test_euler_rates_are_psi_matrix_per_sample():
    rng = np.random.default_rng(4)
    for _ in range(50):
        k = int(rng.integers(1, 80))
        x = rng.normal(size=(k, 12)) * rng.choice([0.01, 0.3, 1.0, 3.0])
        plan = Plan.__new__(Plan)
        object.__setattr__(plan, "x", x)
        _bits(Plan.euler_rates(plan),
              np.stack([dynamics.psi_matrix(r[EUL]) @ r[RATE] for r in x]))


def test_rotation_batch_is_the_stacked_form():
    E, _ = _random_euler(60, 5)
    K = len(E)
    cf, sf = np.cos(E[:, 0]), np.sin(E[:, 0])
    ct, st = np.cos(E[:, 1]), np.sin(E[:, 1])
    cp, sp_ = np.cos(E[:, 2]), np.sin(E[:, 2])
    z, o = np.zeros(K), np.ones(K)

    def mat(*rows):
        return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)

    Rx = mat((o, z, z), (z, cf, -sf), (z, sf, cf))
    Ry = mat((ct, z, st), (z, o, z), (-st, z, ct))
    Rz = mat((cp, -sp_, z), (sp_, cp, z), (z, z, o))
    dRx = mat((z, z, z), (z, -sf, -cf), (z, cf, -sf))
    dRy = mat((-st, z, ct), (z, z, z), (-ct, z, -st))
    dRz = mat((-sp_, -cp, z), (cp, -sp_, z), (z, z, z))
    R, J = rotation_batch(E)
    _bits(R, Rz @ Ry @ Rx)
    _bits(J, np.stack([Rz @ Ry @ dRx, Rz @ dRy @ Rx, dRz @ Ry @ Rx], axis=1))


def test_equal_planners_share_their_structures():
    a = TrajectoryPlanner(config=MPCConfig(q_input=2.5))
    b = TrajectoryPlanner(config=MPCConfig(q_input=2.5))
    c = TrajectoryPlanner(config=MPCConfig(q_input=2.0))
    lim = a.config.limits
    assert a._structure(23, lim, True) is b._structure(23, lim, True)
    assert c._structure(23, lim, True) is not a._structure(23, lim, True)
