"""Tests for hpsnet.analysis.roots: certified zeros of det T(s) in a rectangle."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hpsnet.analysis.roots import RootResult, RootSearchError, count_roots, find_roots, grid_search


# ---------------------------------------------------------------- helpers
def match_error(found, expected, rel=True):
    """Max (relative) distance of a one-to-one greedy matching; inf if sizes differ."""
    found = list(np.asarray(found, complex))
    expected = list(np.asarray(expected, complex))
    if len(found) != len(expected):
        return math.inf
    err = 0.0
    for x in expected:
        d = [abs(x - y) for y in found]
        j = int(np.argmin(d))
        err = max(err, d[j] / (max(abs(x), 1.0) if rel else 1.0))
        found.pop(j)
    return err


def diag_poly(roots, Q=None):
    """T(s) = Q diag(s - r_i) Q^T: det T = prod (s - r_i) (times det Q^2)."""
    r = np.asarray(roots, complex)
    n = r.size
    if Q is None:
        Q = np.eye(n)

    def T(s):
        return np.einsum("ij,kj,lj->kil", Q, s[:, None] - r[None, :], Q)

    def dT(s):
        return np.broadcast_to(Q @ Q.T, (s.size, n, n)).astype(complex)

    return T, dT


def scalar_poly(roots):
    """Scalar f(s) = prod (s - r_i) in product form (returns shape (k,))."""
    r = np.asarray(roots, complex)

    def T(s):
        return np.prod(s[:, None] - r[None, :], axis=1)

    def dT(s):
        d = s[:, None] - r[None, :]
        out = np.zeros(s.size, complex)
        for i in range(r.size):
            out += np.prod(np.delete(d, i, axis=1), axis=1)
        return out

    return T, dT


def inside(r, rect):
    r = np.asarray(r, complex)
    return r[(r.real > rect[0]) & (r.real < rect[1]) & (r.imag > rect[2]) & (r.imag < rect[3])]


def random_orthogonal(n, seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    return q


# ---------------------------------------------------------------- polynomials
POLY_CASES = {
    "simple": [0.3 + 0.4j, -0.2 + 0.1j, 0.7 - 0.6j, -0.8 - 0.9j, 0.05j],
    "clustered_1e-3": [0.5 + 0.5j, 0.501 + 0.5j, 0.5 + 0.501j, -0.3 - 0.2j, 0.2 - 0.7j],
    "tight_pair_1e-6": [0.25 + 0.25j, 0.25 + 0.25j + 1e-6, -0.6 + 0.1j],
    "near_edges": [0.999999 + 0.2j, -0.3 + 0.999999j, 1.000001 - 0.4j, 0.1 - 1.000001j, 0.0],
    "many": [complex(x, y) for x in np.linspace(-0.9, 0.9, 4) for y in np.linspace(-0.8, 0.8, 4)],
}


@pytest.mark.parametrize("name", sorted(POLY_CASES))
@pytest.mark.parametrize("form", ["scalar", "matrix"])
def test_polynomial_known_roots(name, form):
    roots = np.array(POLY_CASES[name], complex)
    rect = (-1.0, 1.0, -1.0, 1.0)
    T, dT = scalar_poly(roots) if form == "scalar" else diag_poly(roots, random_orthogonal(roots.size, 3))
    expected = inside(roots, rect)
    res = find_roots(T, dT, rect)
    assert isinstance(res, RootResult)
    assert res.count == expected.size
    assert res.roots.size == expected.size
    assert match_error(res.roots, expected, rel=False) < 1e-10
    # sorted by imag, then real
    order = np.lexsort((res.roots.real, res.roots.imag))
    assert np.array_equal(order, np.arange(res.roots.size))
    assert res.evaluations > 0
    assert sum(c for _, c in res.boxes) == res.count
    assert count_roots(T, dT, rect)[0] == expected.size


def test_double_and_triple_roots():
    roots = [0.2 + 0.3j, 0.2 + 0.3j, -0.5 - 0.1j, -0.5 - 0.1j, -0.5 - 0.1j, 0.7j]
    T, dT = diag_poly(roots, random_orthogonal(6, 7))
    res = find_roots(T, dT, (-1, 1, -1, 1))
    assert res.count == 6
    assert res.roots.size == 6
    assert match_error(res.roots, roots, rel=False) < 1e-10
    mult = {complex(np.round(z, 8)): m for z, m in zip(res.roots, res.multiplicities)}
    assert mult[complex(0.2, 0.3)] == 2
    assert mult[complex(-0.5, -0.1)] == 3
    assert mult[complex(0, 0.7)] == 1


def test_scalar_function_shape_k_and_residuals():
    roots = [1 + 1j, 2 + 3j, -1 + 2j]
    T, dT = scalar_poly(roots)
    assert T(np.array([0j, 1j])).shape == (2,)
    res = find_roots(T, dT, (-3, 3, 0.5, 4))
    assert match_error(res.roots, roots) < 1e-12
    assert res.residuals.shape == (3,)
    assert np.all(res.residuals < 1e-12)


def test_matrix_residuals_are_small_singular_values():
    roots = [0.3 + 0.1j, -0.4 + 0.6j]
    T, dT = diag_poly(roots, random_orthogonal(2, 1))
    res = find_roots(T, dT, (-1, 1, -1, 1))
    assert np.all(res.residuals < 1e-12)
    sv = np.linalg.svd(T(res.roots), compute_uv=False)
    assert np.allclose(res.residuals, sv[:, -1] / sv[:, 0], atol=1e-15)


def test_evaluation_count_is_exact():
    roots = [0.3 + 0.4j, -0.2 + 0.1j, 0.5 + 0.5j, 0.501 + 0.5j]
    T0, dT = diag_poly(roots, random_orthogonal(4, 2))
    seen = [0]

    def T(s):
        seen[0] += np.asarray(s).size
        return T0(s)

    res = find_roots(T, dT, (-1, 1, -1, 1))
    assert res.evaluations == seen[0]
    n, ev = count_roots(T, dT, (-1, 1, -1, 1))
    assert n == 4 and ev > 0


# ---------------------------------------------------------------- pipes
def closed_pipe(L=2.0, c=1200.0, Z=1e10, a=0.0):
    """Pipe closed at both ends: transfer matrix + boundary-condition rows.

    Unknowns (p1, q1, p2, q2); [p1; q1] = M(s) [p2; q2] with
    M = [[cosh, -Z sinh], [-sinh/Z, cosh]] of (s + a) L / c, and q1 = q2 = 0.
    det T = sinh((s + a) L/c) / Z, zeros s = -a + j k pi c / L.
    """
    tau = L / c

    def T(s):
        x = (s + a) * tau
        ch, sh = np.cosh(x), np.sinh(x)
        k = s.size
        A = np.zeros((k, 4, 4), complex)
        A[:, 0, 0] = 1.0
        A[:, 0, 2] = -ch
        A[:, 0, 3] = Z * sh
        A[:, 1, 1] = 1.0
        A[:, 1, 2] = sh / Z
        A[:, 1, 3] = -ch
        A[:, 2, 1] = 1.0
        A[:, 3, 3] = 1.0
        return A

    def dT(s):
        x = (s + a) * tau
        ch, sh = np.cosh(x), np.sinh(x)
        k = s.size
        B = np.zeros((k, 4, 4), complex)
        B[:, 0, 2] = -tau * sh
        B[:, 0, 3] = Z * tau * ch
        B[:, 1, 2] = tau * ch / Z
        B[:, 1, 3] = -tau * sh
        return B

    return T, dT


@pytest.mark.parametrize("a", [0.0, 20.0])
def test_closed_pipe_roots(a):
    L, c = 2.0, 1200.0
    T, dT = closed_pipe(L, c, 1e10, a)
    rect = (-50.0, 1.0, 1.0, 10000.0)
    expected = np.array([-a + 1j * k * math.pi * c / L for k in range(1, 6)])
    res = find_roots(T, dT, rect)
    assert res.count == 5
    assert match_error(res.roots, expected) < 1e-12


def test_mass_spring_matrix_polynomial_vs_companion():
    M = np.diag([2.0, 1.0])
    C = np.array([[0.4, -0.1], [-0.1, 0.2]])
    K = np.array([[300.0, -100.0], [-100.0, 100.0]])

    def T(s):
        s = s[:, None, None]
        return M * s**2 + C * s + K

    def dT(s):
        return 2 * M * s[:, None, None] + C

    A = np.block([[np.zeros((2, 2)), np.eye(2)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    eig = scipy.linalg.eigvals(A)
    rect = (-5.0, 1.0, -30.0, 30.0)
    res = find_roots(T, dT, rect)
    assert res.count == 4
    assert match_error(res.roots, eig) < 1e-12
    up = res.pairs()                       # conjugate-symmetric set: upper half once
    assert up.size == 2 and np.all(up.imag > 0)
    assert match_error(up, eig[eig.imag > 0]) < 1e-12
    # upper half plane only: not conjugate-symmetric -> pairs() returns everything
    res2 = find_roots(T, dT, (-5.0, 1.0, 1.0, 30.0))
    assert res2.count == 2 and res2.pairs().size == 2


# ---------------------------------------------------------------- transcendental
def cosh_diag(tau=0.05, a=2.0, omega=300.0, coupling=0.0):
    def T(s):
        k = s.size
        A = np.zeros((k, 2, 2), complex)
        A[:, 0, 0] = np.cosh(s * tau) + a
        A[:, 1, 1] = s**2 + omega**2
        A[:, 0, 1] = coupling * s
        A[:, 1, 0] = coupling * 5.0
        return A

    def dT(s):
        k = s.size
        B = np.zeros((k, 2, 2), complex)
        B[:, 0, 0] = tau * np.sinh(s * tau)
        B[:, 1, 1] = 2 * s
        B[:, 0, 1] = coupling
        return B

    return T, dT


def test_transcendental_many_roots_analytic_and_grid():
    tau, a, omega = 0.05, 2.0, 300.0
    T, dT = cosh_diag(tau, a, omega)
    rect = (-40.0, 10.0, 1.0, 1500.0)
    ks = np.arange(0, 12)
    expected = np.concatenate([(-np.arccosh(a) + 1j * np.pi * (2 * ks + 1)) / tau, [1j * omega]])
    res = find_roots(T, dT, rect)
    assert res.count == expected.size == 13
    assert match_error(res.roots, expected) < 1e-12
    grid, gev = grid_search(T, rect, 1.0)
    assert match_error(grid, expected) < 1e-9
    assert res.evaluations < gev / 10      # the contour method is far cheaper


def test_coupled_transcendental_vs_grid_search():
    T, dT = cosh_diag(0.05, 2.0, 300.0, coupling=40.0)
    rect = (-100.0, 100.0, 1.0, 800.0)
    res = find_roots(T, dT, rect, max_per_box=6)
    grid, _ = grid_search(T, rect, 1.0)
    assert res.count == grid.size == 14
    assert match_error(res.roots, grid) < 1e-9


def steering_like(seed=1):
    """20x20 characteristic matrix with pipe-like cosh terms and known zeros.

    T(s) = Q D(s) (I + U o cosh(s tau)), U strictly upper triangular, so that
    det T = det Q * prod_i (s^2 + 2 sigma_i s + sigma_i^2 + beta_i^2).
    Includes two modes 0.04 Hz apart near 60.85 Hz, the pair 457.71j/467.60j
    and several lightly damped modes with Re = -0.01.
    """
    rng = np.random.default_rng(seed)
    beta = np.array([2 * np.pi * 60.83, 2 * np.pi * 60.87, 457.71, 467.60, 30.0, 95, 150, 230,
                     310, 620, 800, 1010, 1250, 1500, 1800, 2100, 2500, 2900, 3200, 3400])
    sigma = np.array([0.01, 0.012, 0.01, 0.01, 2.0, 5, 15, 0.01, 40, 0.02, 60, 1, 120, 0.5,
                      150, 10, 190, 0.01, 30, 3])
    n = beta.size
    Q = random_orthogonal(n, seed)
    tau = rng.uniform(1e-3, 5e-3, size=(n, n))
    U = np.triu(rng.normal(size=(n, n)), 1)

    def parts(s):
        s = np.asarray(s)[:, None]
        d = s**2 + 2 * sigma * s + sigma**2 + beta**2
        P = np.eye(n) + U * np.cosh(s[:, :, None] * tau)
        return s, d, P

    def T(s):
        _, d, P = parts(s)
        return np.einsum("ij,kj,kjl->kil", Q, d, P)

    def dT(s):
        s2, d, P = parts(s)
        dP = U * tau * np.sinh(s2[:, :, None] * tau)
        return (np.einsum("ij,kj,kjl->kil", Q, 2 * s2 + 2 * sigma, P)
                + np.einsum("ij,kj,kjl->kil", Q, d, dP))

    return T, dT, -sigma + 1j * beta


def test_steering_like_problem_is_cheap_and_exact():
    T, dT, expected = steering_like()
    rect = (-200.0, 1.0, 1.0, 3500.0)
    messages = []
    t0 = time.perf_counter()
    res = find_roots(T, dT, rect, max_per_box=6, progress=messages.append)
    elapsed = time.perf_counter() - t0
    assert res.count == 20
    assert match_error(res.roots, expected) < 1e-12
    assert res.evaluations < 3000
    assert messages and all(isinstance(m, str) for m in messages)
    assert elapsed < 10.0
    close = res.roots[np.abs(res.roots.imag - 2 * np.pi * 60.85) < 1]
    assert close.size == 2 and abs(close[1].imag - close[0].imag - 2 * np.pi * 0.04) < 1e-9


# ---------------------------------------------------------------- errors
@pytest.mark.parametrize("root", [1.0 + 0.5j, 1.0 + 0.3141592653589793j, 1.0 + 1.0j,
                                  0.123456789 + 0.0j, 0.0 + 0.77j])
def test_root_on_contour_raises(root):
    T, dT = scalar_poly([root, 0.5 + 0.5j])
    with pytest.raises(RootSearchError, match="on or near"):
        find_roots(T, dT, (0.0, 1.0, 0.0, 1.0))
    with pytest.raises(RootSearchError, match="edge"):
        count_roots(T, dT, (0.0, 1.0, 0.0, 1.0))


def test_root_on_contour_message_names_edge_and_location():
    T, dT = diag_poly([1.0 + 0.3j, 0.5 + 0.5j], random_orthogonal(2, 5))
    with pytest.raises(RootSearchError) as info:
        find_roots(T, dT, (0.0, 1.0, 0.0, 1.0))
    msg = str(info.value)
    assert "right edge" in msg and "re_max" in msg and "0.3" in msg


@pytest.mark.parametrize("rect", [(1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 1.0, 0.0),
                                  (0.0, 0.0, 0.0, 1.0), (0.0, 1.0, 2.0, 2.0),
                                  (0.0, float("nan"), 0.0, 1.0)])
def test_bad_rectangle_raises(rect):
    T, dT = scalar_poly([0.5 + 0.5j])
    with pytest.raises(RootSearchError):
        find_roots(T, dT, rect)
    with pytest.raises(ValueError):          # RootSearchError is a ValueError
        count_roots(T, dT, rect)


def test_too_many_roots_raises():
    T, dT = cosh_diag(0.05, 2.0, 300.0)
    with pytest.raises(RootSearchError, match=r"13 roots.*max_roots=5.*smaller rectangle"):
        find_roots(T, dT, (-40.0, 10.0, 1.0, 1500.0), max_roots=5)


def test_no_roots_gives_empty_result():
    T, dT = scalar_poly([5 + 5j])
    res = find_roots(T, dT, (-1, 1, -1, 1))
    assert res.count == 0 and res.roots.size == 0 and res.pairs().size == 0


def test_bad_shape_raises():
    with pytest.raises(RootSearchError, match="shape"):
        find_roots(lambda s: np.ones((s.size, 2, 3)), lambda s: np.ones((s.size, 2, 3)),
                   (-1, 1, -1, 1))


# ---------------------------------------------------------------- property test
coords = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pts=st.lists(st.tuples(coords, coords), min_size=1, max_size=8),
       x=st.tuples(coords, coords), y=st.tuples(coords, coords),
       matrix=st.booleans())
def test_property_count_equals_found_equals_true(pts, x, y, matrix):
    re0, re1 = sorted(x)
    im0, im1 = sorted(y)
    assume(re1 - re0 > 0.1 and im1 - im0 > 0.1)
    margin = 0.02
    roots = []
    for px, py in pts:
        dx = max(re0 - px, 0.0, px - re1)
        dy = max(im0 - py, 0.0, py - im1)
        if dx == 0 and dy == 0:
            dist = min(px - re0, re1 - px, py - im0, im1 - py)
        else:
            dist = math.hypot(dx, dy)
        z = complex(px, py)
        if dist >= margin and all(abs(z - q) > 1e-3 for q in roots):
            roots.append(z)
    assume(roots)
    rect = (re0, re1, im0, im1)
    T, dT = diag_poly(roots, random_orthogonal(len(roots), len(roots))) if matrix else scalar_poly(roots)
    true_inside = inside(roots, rect)
    res = find_roots(T, dT, rect)
    assert res.count == true_inside.size == res.roots.size
    assert match_error(res.roots, true_inside, rel=False) < 1e-9


def test_huge_dynamic_range_of_det():
    """|det T| ~ 1e800 overflows a float; the phase/log-derivative method does not care."""
    roots = [0.1 + 0.2j, -0.3 + 0.5j, 0.6 - 0.4j, -0.7 - 0.7j]
    T0, dT0 = diag_poly(roots, random_orthogonal(4, 11))
    T = lambda s: 1e200 * T0(s)
    dT = lambda s: 1e200 * dT0(s)
    with np.errstate(over="ignore", invalid="ignore"):
        assert not np.all(np.isfinite(np.linalg.det(T(np.array([0.9 + 0.9j])))))
    res = find_roots(T, dT, (-1, 1, -1, 1))
    assert res.count == 4 and match_error(res.roots, roots, rel=False) < 1e-10


def test_grid_search_is_an_independent_oracle():
    roots = [0.3 + 0.4j, -0.2 + 0.1j, 0.7 - 0.6j]
    T, _ = diag_poly(roots, random_orthogonal(3, 4))
    found, ev = grid_search(T, (-1, 1, -1, 1), 0.02)
    assert ev > 101 * 101
    assert match_error(found, roots, rel=False) < 1e-10
