"""The allocation-free paths of the RODAS4 integrator (hpsnet.analysis.numerics.rosenbrock.rodas4): the in-place
f/solve of hpsnet.analysis.timedomain.problem.FastODE (band and dense LU), the growing segment store, the blocked dense output,
and the retry after a non-finite stage."""
from __future__ import annotations

import numpy as np
import pytest

from hpsnet.analysis import timedomain as td
from hpsnet.analysis.numerics.rosenbrock import SegmentStore, dense_output, rodas4
from hpsnet.analysis.timedomain.problem import FastODE


def _chain(nm: int) -> str:
    """nm damped masses in a row, the last one driven: a 2·nm-state explicit ODE."""
    parts = ['[model]\nname = "chain"\n[components.g]\ntype = "translational.Fixed"\n']
    for i in range(1, nm + 1):
        parts.append(f'[components.m{i}]\ntype = "translational.Mass"\nm = "{1.0 + 0.1 * i} kg"\n'
                     f'[components.s{i}]\ntype = "translational.Spring"\nk = "{1e4 * (1 + 0.05 * i)} N/m"\n'
                     f'd = "{2.0 + 0.1 * i} N*s/m"\n')
    parts.append('[components.force]\ntype = "translational.ForceSource"\nF = "0"\n')
    parts.append('[[connections]]\nports = ["g.flange", "s1.a"]\n')
    for i in range(1, nm + 1):
        nxt = f', "s{i + 1}.a"' if i < nm else ', "force.flange"'
        parts.append(f'[[connections]]\nports = ["s{i}.b", "m{i}.flange"{nxt}]\n')
    parts.append('[scenarios.pull]\nt_end = 0.05\nrtol = 1e-8\nset = { "force.F" = "10*sin(40*t)" }\n')
    return "".join(parts)


@pytest.mark.parametrize("nm, banded", [(1, False), (12, True)])
def test_fast_ode_in_place_f_and_solve(write_model, nm, banded):
    ct = td.compiled(str(write_model(_chain(nm), "chain.toml")), "pull")
    prob = ct.problem()
    assert prob.fast
    ode = FastODE(prob)
    assert ode.banded is banded          # both LU paths are exercised
    n, perm = ode.n, ode.perm
    rng = np.random.default_rng(3)
    y = rng.standard_normal(n) * 1e-3
    t = 0.013
    yp = y[perm]
    buf = np.full((3, n), 7.0)
    f = ode.f(t, yp, out=buf[1])
    assert np.shares_memory(f, buf)
    np.testing.assert_allclose(buf[1], prob.rhs(t, y)[perm], rtol=1e-13, atol=1e-300)
    assert np.all(buf[[0, 2]] == 7.0)
    np.testing.assert_array_equal(ode.f(t, yp), buf[1])
    J = prob.jac(t, y).toarray()[np.ix_(perm, perm)]
    ode.jac(t, yp)
    for fac in (1e3, 4e5):
        assert ode.factor(fac)
        b = rng.standard_normal(n)
        buf[2] = b
        x = ode.solve(buf[2])
        assert np.shares_memory(x, buf)          # overwrote its argument
        np.testing.assert_allclose(buf[2], np.linalg.solve(fac * np.eye(n) - J, b), rtol=1e-10, atol=1e-14)


def test_segment_store_grows_and_links_steps():
    n = 3
    store = SegmentStore(np.arange(n, dtype=float), cap=1)
    for k in range(9):                       # 1 -> 2 -> 4 -> 8 -> 16 rows
        d = store.next_d()
        d[0], d[1] = 100.0 + k, 200.0 + k
        store.push(0.1 * k, 0.1, np.full(n, k + 1.0))
    st, sh, Y0, Y1, D2, D3 = store.segments()
    assert store.T.size == 16 and st.size == 9
    np.testing.assert_array_equal(st, 0.1 * np.arange(9))
    np.testing.assert_array_equal(sh, np.full(9, 0.1))
    np.testing.assert_array_equal(Y0[0], np.arange(n, dtype=float))
    np.testing.assert_array_equal(Y0[1:], Y1[:-1])             # a step starts where the last one ended
    np.testing.assert_array_equal(Y1[:, 0], np.arange(1.0, 10.0))
    np.testing.assert_array_equal(D2[:, 1], 100.0 + np.arange(9))
    np.testing.assert_array_equal(D3[:, 2], 200.0 + np.arange(9))


def test_dense_output_in_blocks_with_a_row_order():
    rng = np.random.default_rng(5)
    n, ns = 4, 7
    sh = rng.uniform(0.05, 0.2, ns)
    st = np.concatenate([[0.0], np.cumsum(sh)[:-1]])
    Y = rng.standard_normal((ns + 1, n))
    D2, D3 = rng.standard_normal((ns, n)), rng.standard_normal((ns, n))
    segs = (st, sh, Y[:-1], Y[1:], D2, D3)
    grid = np.sort(np.concatenate([rng.uniform(0, st[-1] + sh[-1], 23), st]))
    rows = np.array([2, 0, 3, 1])
    out = np.full((n, grid.size + 2), np.nan)
    dense_output(segs, grid, n, rows=rows, out=out[:, 1:-1], block=3)
    assert np.isnan(out[:, [0, -1]]).all()
    k = np.minimum(np.searchsorted(st + sh, grid - 1e-15 * np.maximum(1.0, grid), side="left"), ns - 1)
    s = np.clip((grid - st[k]) / sh[k], 0.0, 1.0)[:, None]
    ref = Y[:-1][k] * (1 - s) + s * (Y[1:][k] + (1 - s) * (D2[k] + s * D3[k]))
    np.testing.assert_array_equal(out[:, 1:-1], ref.T[rows])
    at_start = np.isin(grid, st)                              # the states at the step boundaries
    np.testing.assert_allclose(out[:, 1:-1][:, at_start], Y[np.searchsorted(st, grid[at_start])].T[rows], rtol=1e-12)
    np.testing.assert_array_equal(dense_output(segs, grid, n), dense_output(segs, grid, n, block=10**6))


class _Decay:
    """y' = -λ·y with the ode protocol of hpsnet.analysis.numerics.rosenbrock; f returns NaN on call number ``nan_call``."""

    def __init__(self, lam, nan_call):
        self.lam = np.asarray(lam, float)
        self.n = self.lam.size
        self.calls = 0
        self.nan_call = nan_call

    def f(self, t, y, out=None):
        self.calls += 1
        out = np.empty(self.n) if out is None else out
        np.multiply(-self.lam, y, out=out)
        if self.calls == self.nan_call:
            out[0] = np.nan
        return out

    def jac(self, t, y):
        return np.zeros(self.n)

    def factor(self, fac):
        self._m = fac + self.lam             # fac·I − J, J = −diag(λ)
        return True

    def solve(self, b):
        b /= self._m
        return b


def test_rodas_retries_after_a_non_finite_stage():
    lam = np.array([1.0, 30.0])
    ref = rodas4(_Decay(lam, 0), np.ones(2), 1.0, 1e-6, np.full(2, 1e-9), np.inf)
    assert ref[1] is None
    # call 4 = the first attempt's stage 3 (calls: f0, then stages 1..5): its NaN rejects the
    # attempt and must not reach the retry through the rows it weighs by zero
    ode = _Decay(lam, 4)
    steps, failure, t, y, segs = rodas4(ode, np.ones(2), 1.0, 1e-6, np.full(2, 1e-9), np.inf)
    assert failure is None
    assert t == 1.0
    np.testing.assert_allclose(y, np.exp(-lam), rtol=1e-5, atol=1e-9)
    assert abs(steps - ref[0]) <= 3
    assert segs[1][0] == pytest.approx(0.2e-5)       # the retry: h/5
