"""hpsnet.analysis.numerics.rosenbrock (RODAS4, model-free) against textbook stiff problems: Robertson's chemical
kinetics, Van der Pol with mu = 1000, a linear stiff system with its exact solution expm(A t)
(tolerance proportionality and the method's order), a non-autonomous problem (∂f/∂t) and a
blow-up (the failure is reported)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm, qr
from scipy.optimize import brentq

from hpsnet.analysis.numerics.rosenbrock import DenseODE, dense_output, rodas4, solve


# --------------------------------------------------------------------------- Robertson
def _rober(t, y):
    return [-0.04 * y[0] + 1e4 * y[1] * y[2], 0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] ** 2, 3e7 * y[1] ** 2]


def _rober_jac(t, y):
    return [[-0.04, 1e4 * y[2], 1e4 * y[1]],
            [0.04, -1e4 * y[2] - 6e7 * y[1], -1e4 * y[1]],
            [0.0, 6e7 * y[1], 0.0]]


ROBER_40 = np.array([0.7158270687, 9.185534764e-6, 0.2841637457])     # y(40), Hairer & Wanner II, sec. IV.1


def test_robertson_reference_values():
    # the reference itself, checked by scipy's Radau at a tight tolerance
    ref = solve_ivp(_rober, (0.0, 40.0), [1.0, 0.0, 0.0], method="Radau", jac=_rober_jac, rtol=1e-10,
                    atol=[1e-12, 1e-16, 1e-12])
    assert ref.success
    np.testing.assert_allclose(ref.y[:, -1], ROBER_40, rtol=1e-8)
    sol = solve(_rober, _rober_jac, [1.0, 0.0, 0.0], 40.0, t_eval=[1.0, 10.0, 40.0], rtol=1e-8,
                atol=[1e-10, 1e-14, 1e-10], autonomous=True)
    assert sol.success and sol.t_reached == 40.0
    np.testing.assert_allclose(sol.y[:, -1], ROBER_40, rtol=1e-7)
    np.testing.assert_allclose(sol.y[:, -1], ref.y[:, -1], rtol=1e-7)
    # a linear invariant (y1 + y2 + y3 = 1) is kept to round-off by a Rosenbrock method with the exact Jacobian
    assert np.max(np.abs(sol.y.sum(axis=0) - 1.0)) < 1e-13
    assert sol.steps < 1000


# --------------------------------------------------------------------------- Van der Pol, mu = 1000
MU = 1000.0


def _vdp(t, y):
    return [y[1], MU * (1.0 - y[0] ** 2) * y[1] - y[0]]


def _vdp_jac(t, y):
    return [[0.0, 1.0], [-2.0 * MU * y[0] * y[1] - 1.0, MU * (1.0 - y[0] ** 2)]]


def _zero_crossings(fn, t_end, n=2001):
    """The zero crossings of ``fn`` (vectorised over times) on [0, t_end], bracketed on a grid, then brentq."""
    tt = np.linspace(0.0, t_end, n)
    y = fn(tt)
    idx = np.nonzero(np.diff(np.sign(y)) != 0)[0]
    return np.array([brentq(lambda t: fn(np.array([t]))[0], tt[k], tt[k + 1], xtol=1e-12) for k in idx])


def test_van_der_pol_mu_1000_against_radau():
    t_end, rtol = 2000.0, 1e-6
    ref = solve_ivp(_vdp, (0.0, t_end), [2.0, 0.0], method="Radau", jac=_vdp_jac, rtol=1e-9, atol=1e-11,
                    dense_output=True)
    assert ref.success
    sol = solve(_vdp, _vdp_jac, [2.0, 0.0], t_end, rtol=rtol, atol=rtol * 1e-2, autonomous=True)
    assert sol.success
    assert sol.steps < 3000          # Radau at 1e-9 needs ~4400; an explicit method ~1e6

    def y1(t):
        return dense_output(sol.segments, t, 2)[0]

    # y1 in the slow phases, away from the fast transitions (near 807 and 1614)
    te = np.array([400.0, 1200.0, 1800.0])
    got = dense_output(sol.segments, te, 2)[0]
    want = ref.sol(te)[0]
    assert np.all(np.abs(want) > 1.5)
    np.testing.assert_allclose(got, want, rtol=20 * rtol)
    # the transitions (zero crossings of y1) and the half period (3 - 2 ln 2)·mu/2 to leading order
    c_ref = _zero_crossings(lambda t: ref.sol(t)[0], t_end)
    c = _zero_crossings(y1, t_end)
    assert c.size == c_ref.size == 2
    np.testing.assert_allclose(c, c_ref, rtol=5 * rtol)
    assert abs((c[1] - c[0]) / ((3 - 2 * math.log(2)) * MU / 2) - 1) < 0.01
    assert abs((c[1] - c[0]) - (c_ref[1] - c_ref[0])) < 5 * rtol * (c_ref[1] - c_ref[0])


# --------------------------------------------------------------------------- a linear stiff system
def _linear_system(n=6, seed=1):
    rng = np.random.default_rng(seed)
    lam = np.logspace(0, 6, n)                      # decay rates 1 .. 1e6 1/s
    Q, _ = qr(rng.standard_normal((n, n)))
    return Q @ np.diag(-lam) @ Q.T, rng.standard_normal(n)


def test_linear_stiff_system_tolerance_proportional_and_order_4():
    A, y0 = _linear_system()
    t_end = 2.0
    grid = np.linspace(0.0, t_end, 41)[1:]
    exact = np.array([expm(A * t) @ y0 for t in grid]).T
    size = np.max(np.abs(exact))
    rtols = [1e-5 / 2 ** k for k in range(5)]       # halving the tolerance, four times
    errs, steps = [], []
    for rtol in rtols:
        sol = solve(lambda t, y: A @ y, lambda t, y: A, y0, t_end, t_eval=grid, rtol=rtol, atol=rtol * 1e-3,
                    autonomous=True)
        assert sol.success
        err = np.max(np.abs(sol.y - exact)) / size           # at the dense-output samples, end included
        assert err < rtol, (rtol, err)                        # within a tolerance-proportional bound
        errs.append(err)
        steps.append(sol.steps)
    assert all(e1 < e0 for e0, e1 in zip(errs, errs[1:])), errs          # halving rtol reduces the error
    assert all(s1 > s0 for s0, s1 in zip(steps, steps[1:])), steps
    # error ∝ rtol, and steps ∝ rtol^(-1/4): the global error falls as N^-4 (order 4)
    slope_err = np.polyfit(np.log(rtols), np.log(errs), 1)[0]
    slope_steps = np.polyfit(np.log(rtols), np.log(steps), 1)[0]
    assert 0.7 < slope_err < 1.3, slope_err
    assert 0.15 < -slope_steps < 0.35, slope_steps
    order = slope_err / -slope_steps
    assert 3.0 < order < 5.5, order


def test_stiff_components_damped_with_large_steps():
    """L-stability: at t = 0.1 the steps are far beyond 2/1e6 and the fast components are gone."""
    A, y0 = _linear_system()
    sol = solve(lambda t, y: A @ y, lambda t, y: A, y0, 1.0, rtol=1e-6, atol=1e-9, autonomous=True)
    assert np.max(sol.segments[1]) * 1e6 > 1e3
    np.testing.assert_allclose(sol.y[:, -1], expm(A) @ y0, rtol=0, atol=1e-6 * np.max(np.abs(y0)))


# --------------------------------------------------------------------------- ∂f/∂t and failures
LAM = 1e4


def _forced(t, y):           # y' = -λ(y - cos t) - sin t: y = cos t + (y0 - 1)·e^(-λt)
    return [-LAM * (y[0] - math.cos(t)) - math.sin(t)]


@pytest.mark.parametrize("how", ["given", "difference"])
def test_non_autonomous_needs_df_dt(how):
    dfdt = (lambda t, y: [-LAM * math.sin(t) - math.cos(t)]) if how == "given" else None
    sol = solve(_forced, lambda t, y: [[-LAM]], [2.0], 2.0, rtol=1e-7, atol=1e-9, dfdt=dfdt)
    assert sol.success and sol.steps < 1000      # with ∂f/∂t = 0 it takes ~1e6 steps
    np.testing.assert_allclose(sol.y[0], np.cos(sol.t) + np.exp(-LAM * sol.t), rtol=0, atol=1e-6)   # at the steps
    # between the steps: the step control does not see the continuous extension's error (on the slow
    # manifold of a stiff problem the steps grow long), so the samples need a max_step
    t_eval = np.linspace(0.0, 2.0, 201)
    sol = solve(_forced, lambda t, y: [[-LAM]], [2.0], 2.0, t_eval=t_eval, rtol=1e-7, atol=1e-9, max_step=0.02, dfdt=dfdt)
    np.testing.assert_allclose(sol.y[0], np.cos(t_eval) + np.exp(-LAM * t_eval), rtol=0, atol=1e-6)


def test_end_of_the_domain_is_reported():
    # y' = -1/(2·sqrt(y)): y = (1 - 3t/4)^(2/3) reaches 0 at t = 4/3, with an infinite slope; beyond,
    # f is undefined (math.sqrt raises: NaN, the step is retried smaller) until the step underflows
    sol = solve(lambda t, y: [-0.5 / math.sqrt(y[0])], lambda t, y: [[0.25 * y[0] ** -1.5]], [1.0], 2.0,
                t_eval=np.linspace(0.0, 2.0, 21), rtol=1e-6, atol=1e-9, autonomous=True)
    assert not sol.success
    assert abs(sol.t_reached - 4 / 3) < 1e-3
    assert "step size underflow" in sol.message
    assert sol.t[-1] <= sol.t_reached
    ok = sol.t < 1.2
    np.testing.assert_allclose(sol.y[0, ok], (1 - 0.75 * sol.t[ok]) ** (2 / 3), rtol=1e-4)


def test_dense_ode_protocol_in_place():
    A, y0 = _linear_system(n=4, seed=2)
    ode = DenseODE(lambda t, y: A @ y, lambda t, y: A, 4, autonomous=True)
    buf = np.zeros((2, 4))
    out = ode.f(0.0, y0, out=buf[1])
    assert np.shares_memory(out, buf)
    np.testing.assert_allclose(buf[1], A @ y0)
    np.testing.assert_array_equal(ode.jac(0.0, y0), np.zeros(4))
    assert ode.factor(1e3)
    b = y0.copy()
    x = ode.solve(b)
    assert x is b
    np.testing.assert_allclose((1e3 * np.eye(4) - A) @ x, y0, rtol=1e-12)
    # rodas4 directly, on the same adapter
    steps, failure, t, y, segs = rodas4(ode, y0, 0.5, 1e-8, np.full(4, 1e-12), math.inf)
    assert failure is None and t == 0.5
    np.testing.assert_allclose(y, expm(0.5 * A) @ y0, rtol=0, atol=1e-7 * np.max(np.abs(y0)))
