"""The realistic landing's fast paths against the reference forms they replace, bit for bit:
the planner's one-step QP structure (`constraints.equality_matrix`, `cost_hessian`) against
scipy's stack of the family builders."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from heli_mj.planning import TrajectoryPlanner
from heli_mj.planning import constraints as C
from heli_mj.planning.config import APPROACH_LIMITS, MPCConfig


def _same_csc(a: sp.csc_matrix, b: sp.csc_matrix) -> None:
    assert a.shape == b.shape
    assert a.indices.dtype == b.indices.dtype and a.indptr.dtype == b.indptr.dtype
    np.testing.assert_array_equal(a.indptr, b.indptr)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.data, b.data)  # bit for bit (assert_array_equal: ==)
    assert a.has_canonical_format and b.has_canonical_format


@pytest.mark.parametrize("approach", [False, True], ids=["touchdown", "approach"])
@pytest.mark.parametrize("m", [1, 2, 3, 17, 60, 131])
def test_qp_structure_in_one_step_is_the_family_builders_stacked(approach, m):
    planner = TrajectoryPlanner(config=MPCConfig(q_input=3.0))
    lim = APPROACH_LIMITS if approach else planner.config.limits
    sx, su = C.variable_scales(lim)
    dyn = C.dynamics(planner.model, m, sx, su)
    ref = sp.vstack([C.initial_state(m), dyn.A, C.terminal_state(m)], format="csc")
    ref.eliminate_zeros()
    _same_csc(C.equality_matrix(planner.model, m, sx, su), ref)
    np.testing.assert_array_equal(C.dynamics_rhs(planner.model, m, sx), dyn.b)
    for q_rate in (0.0, 200.0, 0.37):
        ref = C.tracking_hessian(m, planner.config, sx, su)
        if q_rate > 0.0 and m > 1:
            ref = (ref + C.input_rate_hessian(m, q_rate, su)).tocsc()
        _same_csc(C.cost_hessian(m, planner.config, sx, su, q_rate), ref)


def test_planner_structure_uses_the_one_step_builders():
    planner = TrajectoryPlanner()
    lim = APPROACH_LIMITS
    st = planner._structure(40, lim, False, 200.0)
    sx, su = C.variable_scales(lim)
    _same_csc(st.P, (C.tracking_hessian(40, planner.config, sx, su)
                     + C.input_rate_hessian(40, 200.0, su)).tocsc())
    assert st.Aeq.shape == (42 * 12, 41 * 12 + 40 * 4)
