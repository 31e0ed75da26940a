"""RODAS4: a stiff Rosenbrock integrator with step control and dense output (model-free).

The method
----------
RODAS4 of Hairer & Wanner (*Solving Ordinary Differential Equations II*, 2nd ed.,
sec. VI.4; the coefficients of their ``rodas.f``, ``METH = 1``): 6 stages, order 4
with an embedded solution of order 3, stiffly accurate and L-stable, with a
continuous extension of order 3.  It is linearly implicit: one LU of
``(1/(hγ))·I − J`` per step (γ = 1/4, J = ∂f/∂y at the step's start), no Newton
iteration -- which suits a system whose Jacobian is exact and cheap.  In the
variables of ``rodas.f`` the stages K_0..K_5 of a step from (t, y) with size h are

    (1/(hγ)·I − J)·K_i = f(t + c_i·h, y + Σ_{j<i} a_ij·K_j) + Σ_{j<i} (C_ij/h)·K_j + γ_i·h·∂f/∂t

(γ_i = 0 for i = 4, 5).  Stiffly accurate: stages 4 and 5 are evaluated at t + h, at
y_5 = y + Σ_{j<4} a_4j·K_j and at the embedded (order 3) solution y_6 = y_5 + K_4; the
new state (order 4) is y_new = y_6 + K_5.

Error estimate and step-size control (as ``rodas.f``)
-----------------------------------------------------
The local error estimate is the difference of the two solutions, K_5, measured as
``err = sqrt(mean((K_5 / (atol + rtol·max(|y|, |y_new|)))²))``; a step is accepted
when err ≤ 1.  The next step is ``h/fac`` with ``fac = clip(err^¼/0.9, 1/6, 5)``
and, from the second accepted step on, Gustafsson's predictive controller
``fac_G = clip((h_prev/h)·(err²/err_prev)^¼/0.9, 1/6, 5)``, ``fac = max(fac, fac_G)``
(err_prev ≥ 1e-2).  After a rejection the step may not grow.  A non-finite stage
(e.g. f outside its domain: NaN) rejects the step with h/5, a singular matrix with
h/2; a step below 1e-14·max(t, 1e-3) is a failure.  The first step is
min(1e-5, max_step, t_end); the last is cut to end at t_end exactly.

Dense output
------------
Each accepted step keeps d_2 = Σ_{j<5} D2_j·K_j and d_3 = Σ_{j<5} D3_j·K_j, and
between t_old and t_old + h

    y(t_old + s·h) = y_old·(1 − s) + s·(y_new + (1 − s)·(d_2 + s·d_3)),   0 ≤ s ≤ 1,

a continuous extension of order 3 (:func:`dense_output` evaluates it on a whole
sample grid at the end; :class:`SegmentStore` keeps the steps).  Its error is not part
of the step control: on the slow manifold of a very stiff problem the steps grow long
and the samples between them can be far less accurate than the steps themselves
(y' = −λ(y − cos t) − sin t, λ = 1e6, rtol 1e-6: 1e-7 at the steps, 7e-3 between);
a ``max_step`` bounds it.

The ``ode`` protocol
--------------------
:func:`rodas4` calls only these members of its ``ode`` (J is held by the object):

``n``
    the number of states;
``f(t, y, out=None)``
    the right-hand side f(t, y) as a contiguous float vector, written into ``out``
    (a contiguous float vector of length n) and returned when ``out`` is given;
    NaN entries where f is not defined (the step is retried smaller);
``jac(t, y)``
    evaluate and keep J = ∂f/∂y at (t, y) for the following ``factor`` calls, and
    return ∂f/∂t there (a vector; zeros for an autonomous system).  Called once per
    accepted step, so J is frozen across the retries of a rejected step;
``factor(fac)``
    LU-factorise ``fac·I − J``; return False if it is singular;
``solve(b)``
    solve ``(fac·I − J)·x = b`` with the last factorisation, overwriting ``b`` (a
    contiguous float vector) and returning it.

The integrator works in the state order of ``ode``; an adapter that reorders the
states (e.g. to reduce a band, as :class:`hpsnet.analysis.timedomain.problem.FastODE` does with
its ``perm``/``iperm``) permutes ``y0`` and ``atol`` in and the results back out
itself (``dense_output(..., rows=iperm)``).  :class:`DenseODE` adapts any
``f(t, y)`` / ``jac(t, y)`` with a dense LAPACK LU; :func:`solve` is the one-call
form::

    from hpsnet.analysis.numerics.rosenbrock import solve
    sol = solve(f, jac, y0, t_end, t_eval=np.linspace(0, t_end, 101), rtol=1e-6, atol=1e-9)
    sol.y          # (n, 101)
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

# RODAS4 (Hairer & Wanner, Solving ODEs II, sec. VI.4; coefficients of their rodas.f, METH = 1):
# γ, c_i, γ_i (∂f/∂t weights of stages 0..3), a_ij, C_ij and the dense-output weights D2, D3.
_RO_G = 0.25
_RO_C = (0.0, 0.386, 0.21, 0.63, 1.0, 1.0)
_RO_D = (0.25, -0.1043, 0.1035, -0.3620000000000023e-01)
_RO_A = ((), (1.544,), (0.9466785280815826, 0.2557011698983284),
         (3.314825187068521, 2.896124015972201, 0.9986419139977817),
         (1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950))
_RO_CC = ((), (-5.6688,), (-2.430093356833875, -0.2063599157091915),
          (-0.1073529058151375, -9.594562251023355, -20.47028614809616),
          (7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160),
          (8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054))
_RO_D2 = (10.12623508344586, -7.487995877610167, -34.80091861555747, -7.992771707568823, 1.025137723295662)
_RO_D3 = (-0.6762803392801253, 6.087714651680015, 16.43084320892478, 24.76722511418386, -6.594389125716872)


def _rodas_coefficients():
    """RODAS4's tables as arrays, for one small matrix product per stage combination.

    ``a[i]``: the weights of K_0..K_{i-1} in stage i's argument;
    ``CC7`` (6, 7) and ``D7`` (6, 7): stage i (1..3) adds ``(CC7[i]/h + h·D7[i]) @ K`` to
    its right-hand side, K being (7, n) with the stages in rows 0..5 and ∂f/∂t in row 6 (the
    weights of K_i..K_5 are zero); stages 4 and 5 add ``(CC7[i, :i]/h) @ K[:i]``;
    ``d23`` (2, 5): the dense-output coefficients d2, d3 of K_0..K_4.
    """
    a = [np.array(r) for r in _RO_A]
    CC7 = np.zeros((6, 7))
    D7 = np.zeros((6, 7))
    for i in range(1, 6):
        CC7[i, :i] = _RO_CC[i]
    D7[:4, 6] = _RO_D
    return a, CC7, D7, np.array([_RO_D2, _RO_D3])


class SegmentStore:
    """The accepted steps of :func:`rodas4` in arrays that grow by doubling.

    ``Y`` holds the states at the step boundaries (row 0 the initial state), so step k runs
    from ``Y[k]`` to ``Y[k + 1]``; ``D`` holds its dense-output vectors (d2, d3).
    """

    def __init__(self, y0, cap=256):
        n = y0.size
        cap = max(1, int(cap))
        self.k = 0
        self.T = np.empty(cap)
        self.H = np.empty(cap)
        self.Y = np.empty((cap + 1, n))
        self.D = np.empty((cap, 2, n))
        self.Y[0] = y0

    def next_d(self):
        """The (2, n) row for the next step's (d2, d3), doubling the arrays when full."""
        k = self.k
        if k == self.T.size:
            self.grow()
        return self.D[k]

    def grow(self):
        """Double the capacity (the steps kept)."""
        k = self.T.size
        for name in ("T", "H", "Y", "D"):
            old = getattr(self, name)
            new = np.empty((old.shape[0] + k,) + old.shape[1:])
            new[:old.shape[0]] = old
            setattr(self, name, new)

    def push(self, t, h, ynew):
        """Record step k = (t, h, Y[k] -> ynew), after its ``next_d()`` row is filled."""
        k = self.k
        self.T[k] = t
        self.H[k] = h
        self.Y[k + 1] = ynew
        self.k = k + 1

    def segments(self):
        """(t_old, h, y_old, y_new, d2, d3), one row per accepted step."""
        k = self.k
        return self.T[:k], self.H[:k], self.Y[:k], self.Y[1:k + 1], self.D[:k, 0], self.D[:k, 1]


class _StepControl:
    """RODAS4's step-size controller (as ``rodas.f``): the proposed step, the last-step cut, and
    the factor after an accepted or a rejected step (Gustafsson's predictive controller from the
    second accepted step on; after a rejection the step may not grow)."""

    def __init__(self, t_end, max_step):
        self.t_end = t_end
        self.hmax = min(max_step, t_end)
        self.h = min(1e-5, self.hmax)
        self.reject = False
        self.last = False
        self.h_acc, self.err_acc, self.n_acc = self.h, 1.0, 0

    def propose(self, t):
        """The step to try from t (cut to end at t_end exactly)."""
        if not self.reject:
            if t + 1.0001 * self.h >= self.t_end:
                self.h = self.t_end - t
                self.last = True
        return self.h

    def retry(self, factor):
        """A failed attempt (singular matrix, non-finite stage): try again with h·factor."""
        self.h *= factor
        self.reject, self.last = True, False

    def rejected(self, err):
        """err > 1: the step is retried with the controller's smaller h."""
        self.reject, self.last = True, False
        self.h = self.h / max(1.0 / 6.0, min(5.0, err ** 0.25 / 0.9))

    def accepted(self, err):
        """err <= 1: the next step size (set in ``h``)."""
        h = self.h
        fac = max(1.0 / 6.0, min(5.0, err ** 0.25 / 0.9))
        hnew = h / fac
        self.n_acc += 1
        if self.n_acc > 1:
            fg = (self.h_acc / h) * (err * err / self.err_acc) ** 0.25 / 0.9
            fg = max(1.0 / 6.0, min(5.0, fg))
            fac = max(fac, fg)
            hnew = h / fac
        self.h_acc, self.err_acc = h, max(1e-2, err)
        hnew = min(hnew, self.hmax)
        if self.reject:
            hnew = min(hnew, h)
        self.reject = False
        self.h = hnew


class _Work:
    """The work arrays of :func:`rodas4` (preallocated once): the stages K (rows 0..5, ∂f/∂t in
    row 6), a stage's argument, |y| and |y_new|, and the error-norm scratch."""

    def __init__(self, n, y, atol, rtol):
        self.n = n
        self.atol = np.ascontiguousarray(atol, float)
        self.rtol = np.array(float(rtol))          # 0-d: an array operand is cheaper than a Python float
        self.a, self.CC7, self.D7, self.d23 = _rodas_coefficients()
        self.CI = np.empty((6, 7))
        self.K = np.zeros((7, n))
        self.ya = np.empty(n)
        self.tmp = np.empty(n)
        self.absy, self.absn = np.abs(y), np.empty(n)
        self.sk = np.empty(n)


def _stages(ode, w, t, h, y, f0, ft):
    """One RODAS4 attempt from (t, y) with step h (``ode`` factorised for it): the stages into
    ``w.K`` and the new state y_new = y6 + K5 (returned)."""
    C, D, a, K, ya, tmp, CI = _RO_C, _RO_D, w.a, w.K, w.ya, w.tmp, w.CI
    K0, K4, K5 = K[0], K[4], K[5]
    ih = 1.0 / h
    K[6] = ft
    np.multiply(w.CC7, ih, out=CI)
    CI += h * w.D7
    np.multiply(ft, h * D[0], out=K0)
    K0 += f0
    ode.solve(K0)
    for i in (1, 2, 3):
        np.dot(a[i], K[:i], out=ya)
        ya += y
        Ki = ode.f(t + C[i] * h, ya, out=K[i])
        Ki += np.dot(CI[i], K, out=tmp)      # rows i..5 weigh 0 (and hold no NaN: see rodas4)
        ode.solve(Ki)
    y56 = np.dot(a[4], K[:4], out=ya)
    y56 += y                          # y5
    ode.f(t + h, y56, out=K4)
    K4 += np.dot(CI[4, :4], K[:4], out=tmp)
    ode.solve(K4)
    y56 += K4                         # y6 = y5 + K4
    ode.f(t + h, y56, out=K5)
    K5 += np.dot(CI[5, :5], K[:5], out=tmp)
    ode.solve(K5)
    return y56 + K5


def _error(w, ynew):
    """RMS of the embedded difference K5 over atol + rtol·max(|y|, |y_new|) (|y_new| into ``w.absn``)."""
    sk = w.sk
    np.abs(ynew, out=w.absn)
    np.maximum(w.absy, w.absn, out=sk)
    sk *= w.rtol
    sk += w.atol
    np.divide(w.K[5], sk, out=sk)
    return math.sqrt(float(sk @ sk) / w.n)


def progress_reporter(progress, t_end, wall0):
    """``report(t, steps)``: ``progress(msg)`` about every 10 % of [0, t_end] once the run has taken
    more than 1 s of wall time (a no-op without ``progress``)."""
    if progress is None:
        return lambda t, steps: None
    state = {"next": 0.1}

    def report(t, steps):
        if t >= state["next"] * t_end - 1e-15 and _time.perf_counter() - wall0 > 1.0:
            while state["next"] * t_end <= t + 1e-15 and state["next"] <= 1.0 + 1e-9:
                state["next"] += 0.1
            progress(f"t = {t:.4g} s of {t_end:g} s ({100 * t / t_end:.0f} %), {steps} steps, "
                     f"{_time.perf_counter() - wall0:.1f} s")
    return report


def rodas4(ode, y0, t_end, rtol, atol, max_step, progress=None, wall0=None, on_step=None):
    """Integrate with RODAS4 on [0, t_end]; returns (steps, failure, t_last, y_last, segments).

    ``segments``: arrays with one row per accepted step (t_old, h, y_old, y_new, d2, d3) for
    the continuous extension y(t_old + s·h) = y_old·(1−s) + s·(y_new + (1−s)·(d2 + s·d3)).
    Step control as rodas.f: error = RMS of the embedded difference over
    atol + rtol·max(|y|, |y_new|), h_new = h/max(1/6, min(5, err^¼/0.9)), with
    Gustafsson's predictive controller; a non-finite stage rejects the step (h/5).

    ``ode`` needs ``n``, ``f(t, y, out)``, ``jac(t, y)`` (-> ∂f/∂t), ``factor(fac)`` and an
    in-place ``solve(b)`` (the protocol in the module docstring; e.g. :class:`DenseODE`).
    ``atol`` is one number per state; ``progress(msg)`` is called about every 10 % of
    [0, t_end] once the run has taken more than 1 s of wall time (``wall0``: its start,
    ``time.perf_counter()``; default now).  ``on_step(t, store)`` is called after every accepted
    step (``store.segments()``: the steps so far), e.g. to sample and write output as it comes.  ``failure`` is None or (t, message, y) --
    step size underflow, or a right-hand side that is non-finite at an accepted state.
    Each stage is evaluated into its row of ``K`` with preallocated work vectors
    (:func:`_stages`, :func:`_error`; the controller :class:`_StepControl`).
    """
    y = np.array(y0, float)
    w = _Work(ode.n, y, atol, rtol)
    ctl = _StepControl(t_end, max_step)
    report = progress_reporter(progress, t_end, _time.perf_counter() if wall0 is None else wall0)
    store = SegmentStore(y)
    t, steps, failure = 0.0, 0, None
    f0 = ode.f(t, y)
    ft = ode.jac(t, y)
    while True:
        h = ctl.propose(t)
        if h <= 1e-14 * max(t, 1e-3):
            failure = (t, f"step size underflow (h = {h:.3g} s)", y)
            break
        if not ode.factor(1.0 / (h * _RO_G)):
            ctl.retry(0.5)
            continue
        ynew = _stages(ode, w, t, h, y, f0, ft)
        err = _error(w, ynew)
        if not math.isfinite(err):
            w.K[:6].fill(0.0)             # no NaN left in rows that the retry weighs by 0 (0·NaN = NaN)
            ctl.retry(0.2)
            continue
        if err > 1.0:
            ctl.rejected(err)
            continue
        last = ctl.last
        ctl.accepted(err)
        np.dot(w.d23, w.K[:5], out=store.next_d())
        store.push(t, h, ynew)
        steps += 1
        t = t_end if last else t + h
        y = ynew
        w.absy, w.absn = w.absn, w.absy
        if on_step is not None:
            on_step(t, store)
        if last:
            break
        f0 = ode.f(t, y, out=f0)
        if not math.isfinite(f0.sum()) and not np.isfinite(f0).all():
            failure = (t, "the right-hand side became non-finite", y)
            break
        ft = ode.jac(t, y)
        report(t, steps)
    return steps, failure, t, y, store.segments()


def dense_output(segs, grid, n, rows=None, out=None, block=512):
    """The continuous extension of the accepted steps at the sample times ``grid``: (n, len(grid)).

    Row r of the result is the integrator's state ``rows[r]`` (all states in order when
    ``rows`` is None); written into ``out`` when given.  Evaluated in blocks of ``block``
    samples, whose temporaries stay in cache.
    """
    st, sh, Y0, Y1, D2, D3 = segs
    Y0, Y1, D2, D3 = np.asarray(Y0), np.asarray(Y1), np.asarray(D2), np.asarray(D3)
    ng = grid.size
    if out is None:
        out = np.empty((n, ng))
    if not st.size or not ng:
        out[...] = 0.0
        return out
    ends = st + sh
    k = np.minimum(np.searchsorted(ends, grid - 1e-15 * np.maximum(1.0, np.abs(grid)), side="left"), st.size - 1)
    s = np.clip((grid - st[k]) / sh[k], 0.0, 1.0)
    s1 = 1.0 - s
    for j0 in range(0, ng, block):
        j1 = min(j0 + block, ng)
        kb, sb, s1b = k[j0:j1], s[j0:j1, None], s1[j0:j1, None]
        w = D3[kb]                 # y_old·(1−s) + s·(y_new + (1−s)·(d2 + s·d3)), in place
        w *= sb
        w += D2[kb]
        w *= s1b
        w += Y1[kb]
        w *= sb
        v = Y0[kb]
        v *= s1b
        v += w
        out[:, j0:j1] = (v if rows is None else v[:, rows]).T
    return out


# =========================================================================== a generic adapter
class DenseODE:
    """The ``ode`` protocol of :func:`rodas4` for any ``f(t, y)`` and ``jac(t, y)``, dense LU.

    ``f(t, y)`` returns the derivative (array-like of length n); ``jac(t, y)`` the
    (n, n) Jacobian ∂f/∂y (an array, or anything with ``toarray()``, e.g. a scipy
    sparse matrix).  ∂f/∂t: ``dfdt(t, y)`` when given; zero when ``autonomous``;
    else a forward difference of f in t (one more f call per step).  A ValueError,
    OverflowError, ZeroDivisionError or FloatingPointError raised by ``f`` is taken
    as "outside the domain" (NaN: the step is retried smaller).  The LU of
    ``fac·I − J`` is LAPACK's ``getrf`` (``scipy.linalg.lapack``).
    """

    def __init__(self, f, jac, n: int, *, dfdt=None, autonomous: bool = False):
        from .lapack import lapack as _lapack

        lapack = _lapack()

        self.n = int(n)
        self._f, self._jac, self._dfdt, self.autonomous = f, jac, dfdt, bool(autonomous)
        self._trf, self._trs = lapack.dgetrf, lapack.dgetrs
        self._J = np.zeros((self.n, self.n))
        self._lu = self._piv = None
        self.nfev = self.njev = self.nlu = 0

    def _eval(self, t, y):
        self.nfev += 1
        try:
            v = np.asarray(self._f(t, y), dtype=float).reshape(self.n)
        except (ValueError, OverflowError, ZeroDivisionError, FloatingPointError):
            v = np.full(self.n, np.nan)
        return v

    def f(self, t, y, out=None):
        """f(t, y) as a new float vector, or written into ``out`` and returned."""
        v = self._eval(t, y)
        if out is None:
            return np.array(v, dtype=float)
        out[...] = v
        return out

    def jac(self, t, y):
        """Keep J(t, y); return ∂f/∂t(t, y)."""
        self.njev += 1
        J = self._jac(t, y)
        J = J.toarray() if hasattr(J, "toarray") else J
        self._J = np.array(J, dtype=float).reshape(self.n, self.n)
        if self._dfdt is not None:
            return np.array(self._dfdt(t, y), dtype=float).reshape(self.n)
        if self.autonomous:
            return np.zeros(self.n)
        dt = math.sqrt(np.finfo(float).eps) * max(1.0, abs(t))
        return (self._eval(t + dt, y) - self._eval(t, y)) / dt

    def factor(self, fac):
        """LU of fac·I − J; False if singular."""
        self.nlu += 1
        m = np.array(-self._J, order="F")
        m[np.diag_indices(self.n)] += fac
        lu, piv, info = self._trf(m, overwrite_a=1)
        self._lu, self._piv = lu, piv
        return info == 0

    def solve(self, b):
        """x with (fac·I − J)·x = b, overwriting ``b`` and returning it."""
        x, info = self._trs(self._lu, self._piv, b, overwrite_b=1)
        if x is not b:
            b[...] = x
        return b


@dataclass
class Solution:
    """What :func:`solve` returns: ``y[:, k]`` is the state at ``t[k]``."""

    t: np.ndarray
    y: np.ndarray
    steps: int
    success: bool
    message: str
    t_reached: float
    segments: tuple


def solve(f, jac, y0, t_end, *, t_eval=None, rtol=1e-6, atol=1e-9, max_step=math.inf, dfdt=None,
          autonomous=False) -> Solution:
    """Integrate y' = f(t, y), y(0) = y0, on [0, t_end] with RODAS4 (through :class:`DenseODE`).

    ``atol``: a number or one per state.  ``t_eval``: the output times (default: the
    accepted step points, 0 included), evaluated by the continuous extension; on a
    failure only those up to the time reached.
    """
    y0 = np.array(y0, dtype=float).ravel()
    n = y0.size
    ode = DenseODE(f, jac, n, dfdt=dfdt, autonomous=autonomous)
    atol_v = np.broadcast_to(np.asarray(atol, dtype=float), (n,)).copy()
    steps, failure, t_last, y_last, segs = rodas4(ode, y0, float(t_end), rtol, atol_v, max_step)
    if t_eval is None:
        grid = np.concatenate([[0.0], segs[0] + segs[1]])
    else:
        grid = np.asarray(t_eval, dtype=float).ravel()
        if failure is not None:
            grid = grid[grid <= t_last]
    y = dense_output(segs, grid, n)
    if not segs[0].size:               # no step taken: only the initial state is known
        y[:, grid == 0.0] = y0[:, None]
    msg = "ok" if failure is None else f"failed at t = {failure[0]:.6g}: {failure[1]}"
    return Solution(grid, y, steps, failure is None, msg, float(t_last), segs)
