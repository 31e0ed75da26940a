"""The hand-written hps_typical right-hand side (steering/baselines/hand_rhs_hps.py, from the thesis's
equations) equals the generated one at random states -- an independent check of the generated
equations -- and the fast kernels' Jacobian equals the sparse analytic one."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis import timedomain as td
from hpsnet.analysis.timedomain.initial import state_scales

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "hps_typical.toml"


@pytest.fixture(scope="module")
def rate3():
    ct = td.compiled(MODEL, "rate_3")
    prob = ct.problem()
    return ct, prob, td.initial_state(prob, ct.scenario)


def _states(ct, y0, n, seed):
    rng = np.random.default_rng(seed)
    sc = state_scales(ct, y0)
    for _ in range(n):
        yield float(rng.uniform(0, 2)), y0 + 0.3 * sc * rng.standard_normal(y0.size)


def test_hand_written_rhs_equals_generated(rate3):
    ct, prob, y0 = rate3
    from hpsnet.steering.baselines.hand_rhs_hps import make_rhs

    hand = make_rhs(ct.params, ct.states, prob.p)
    for t, y in _states(ct, y0, 5, 1):
        fg, fh = prob.rhs(t, y), hand(t, y)
        scale = np.abs(fg) + np.abs(fh) + 1e-300
        bad = np.argmax(np.abs(fg - fh) / scale)
        assert np.abs(fg - fh)[bad] / scale[bad] < 1e-9, (ct.states[bad], fg[bad], fh[bad])


def test_fast_jacobian_equals_sparse_analytic(rate3):
    ct, prob, y0 = rate3
    assert prob.fast
    for t, y in _states(ct, y0, 3, 2):
        J = prob.jac(t, y).toarray()
        vals, ft = prob.jac_entries(t, y)
        Jf = np.zeros_like(J)
        Jf[prob._jrows, prob._jcols] = vals
        assert np.max(np.abs(Jf - J)) <= 1e-12 * np.max(np.abs(J))
        h = 1e-6
        fd = (prob.rhs(t + h, y) - prob.rhs(t - h, y)) / (2 * h)
        assert np.max(np.abs(fd - ft)) <= 1e-5 * max(1.0, np.max(np.abs(ft)))
