"""A determined steady state: Newton on a square, full-rank system, with undetermined unknowns pinned.

Steady states of a network (the operating point of the hydraulics, the rest state a simulation
starts from) are solutions of F(x) = 0 with as many equations as unknowns.  Some unknowns have
no restoring equation at rest: a friction bristle state z obeys ż = φ̇·(1 − z·tanh βφ̇)/φ_s,
which vanishes identically when φ̇ = 0, so any z is "steady".  A least-squares step on such a
rank-deficient Jacobian picks one of the solutions by the accidents of the linear algebra
(and the BLAS), and the start of a simulation then depends on the machine.  :func:`solve` never
does that:

1. **Identically vanishing equations.**  A row whose residual and Jacobian row are exactly zero at
   the start point *and* at a second, deterministic probe point is dropped (it constrains nothing
   there).  An unknown that then appears in no remaining row (its Jacobian column is exactly zero
   at both points) is **pinned** to its given value (the caller's ``pins``, else the start value,
   i.e. zero or the scenario's ``initial``) and reported by name.
2. **Rank check.**  The remaining square Jacobian is equilibrated (Ruiz's alternating row/column
   scaling, so that Pa and m³/s columns compare) and its singular values must show full rank with
   a clear margin; otherwise the unknowns spanning the null space are named in the error -- never
   guessed.
3. **Newton** with a backtracking line search on the scaled residual; a singular step is an error.
   scipy's ``hybr`` (a trust-region method for square systems) is the fallback when the line
   search stalls far from the solution; it sees the same square, full-rank system.
4. **Restarts.**  When that fails after pinning, it is retried with the pinned unknowns moved
   to ``x0 + f·(probe − x0)`` for growing factors f (:data:`RESTARTS`): an unknown may lack a
   restoring equation near its start only -- a pump dead-headed against a relief valve, shut below
   its cracking pressure, has none at zero pressure but one above it.  An unknown that is free
   there too (a bristle) is pinned again at its ``x0`` value.  A solve that succeeds from ``x0``
   never restarts.  (Not covered: a dead-headed pump against a relief valve with a spool lag -- its
   opening state starts shut as well; such a circuit solves from ``start = "rest"`` in the time
   domain.)

Written by hand because no library offers "pin exactly the structurally free unknowns, then solve"
with these guarantees; the numerics (SVD, LU, hybr) are numpy's and scipy's.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: a singular value below this fraction of the largest (equilibrated matrix) counts as rank loss
RANK_TOL = 1e-12
#: the factors on the probe offset of the restarts (a 0.37 bar probe: 3.7 bar ... 370 MPa)
RESTARTS = (10.0, 100.0, 1000.0, 10000.0)


class SteadyStateError(ValueError):
    """No determined steady state (rank deficiency that pinning does not resolve, or no convergence).

    ``pinned``: the indices of the unknowns the failed attempt had pinned."""

    pinned: tuple = ()


@dataclass
class SteadyReport:
    pinned: list = field(default_factory=list)          # names of the pinned unknowns
    dropped: list = field(default_factory=list)         # names of the identically vanishing equations
    iterations: int = 0
    method: str = "newton"
    sv_ratio: float = 1.0                               # smallest/largest singular value (equilibrated)

    def as_dict(self) -> dict:
        return {"pinned": list(self.pinned), "dropped_equations": list(self.dropped), "iterations": self.iterations,
                "method": self.method, "condition_margin": self.sv_ratio}


def equilibrate(J, iters: int = 20):
    """(row scale r, column scale c) with diag(r)·J·diag(c) of max-norm ~1 in every row and column (Ruiz)."""
    A = np.abs(np.asarray(J, float))
    r = np.ones(A.shape[0])
    c = np.ones(A.shape[1])
    for _ in range(iters):
        B = A * r[:, None] * c[None, :]
        rn = np.sqrt(B.max(axis=1, initial=0.0))
        cn = np.sqrt(B.max(axis=0, initial=0.0))
        rn[rn == 0] = 1.0
        cn[cn == 0] = 1.0
        r /= rn
        c /= cn
    return r, c


def solve(F, J, x0, *, names, eq_names, probe, pins: dict | None = None, tol: float = 1e-12,
          maxiter: int = 200) -> tuple[np.ndarray, SteadyReport]:
    """Solve F(x) = 0 (``F``: x -> residuals, ``J``: x -> dense Jacobian) from ``x0``.

    ``names`` / ``eq_names`` label unknowns and equations in messages and the report; ``probe``:
    a deterministic second point (same shape as x0) used to tell identically vanishing rows and
    columns from ones that vanish at x0 by chance; ``pins``: {index: value} for pinned unknowns
    (default: their value in x0).  Returns (x, report); raises :class:`SteadyStateError` (the
    error from ``x0`` when the restarts fail too).
    """
    x0 = np.asarray(x0, dtype=float)
    kw = dict(names=names, eq_names=eq_names, tol=tol, maxiter=maxiter)
    try:
        return _solve_from(F, J, x0, probe=probe, pins=pins, **kw)
    except SteadyStateError as first:
        error = first
    moved = list(error.pinned)
    if not moved:
        raise error
    step = np.asarray(probe, float) - x0
    held = {j: (pins or {}).get(j, x0[j]) for j in range(x0.size)}
    for f in RESTARTS:
        start = x0.copy()
        start[moved] += f * step[moved]
        try:
            x, report = _solve_from(F, J, start, probe=start + step, pins=held, **kw)
        except SteadyStateError:
            continue
        report.method += f" (restarted at {f:g}x the probe offset)"
        return x, report
    raise error


def _solve_from(F, J, x0, *, names, eq_names, probe, pins: dict | None = None, tol: float = 1e-12,
                maxiter: int = 200) -> tuple[np.ndarray, SteadyReport]:
    """One attempt of :func:`solve` from ``x0`` (stages 1-3 and the hybr fallback); an error names the
    unknowns it had pinned (``SteadyStateError.pinned``) for the restarts."""
    x = np.array(x0, dtype=float)
    if x.size == 0:
        return x, SteadyReport()
    rows, cols, report = _square_system(F, J, x, probe, names, eq_names, pins)
    if not rows:
        return x, report
    try:
        sq = _Restricted(F, J, x, np.array(rows, int), np.array(cols, int))
        v = x[sq.ci].copy()
        Jv = sq.J(v)
        rs, cs = _scaled_rank_check(Jv, report, [names[j] for j in cols])
        v, Fv, converged = _newton(sq, v, Jv, rs, cs, tol, maxiter, report, [names[j] for j in cols])
        if not converged:
            v = _hybr(sq, v, Fv, rs, report, [eq_names[i] for i in rows])
    except SteadyStateError as exc:
        exc.pinned = tuple(j for j in range(x.size) if j not in set(cols))
        raise
    x[sq.ci] = v
    return x, report


def _square_system(F, J, x, probe, names, eq_names, pins):
    """Stage 1 of :func:`solve`: drop the rows that vanish identically (residual and Jacobian row zero at
    ``x`` and at ``probe``), pin the unknowns that then appear in no row (``x`` updated in place) and check
    the rest is square.  Returns (kept rows, kept columns, the report naming what was dropped and pinned)."""
    n = x.size
    F0, J0 = np.asarray(F(x), float), np.asarray(J(x), float)
    F1, J1 = np.asarray(F(probe), float), np.asarray(J(probe), float)
    dead = [i for i in range(F0.size) if F0[i] == 0 and F1[i] == 0 and not J0[i].any() and not J1[i].any()]
    rows = [i for i in range(F0.size) if i not in set(dead)]
    free_cols = [j for j in range(n) if not (J0[rows, j].any() or J1[rows, j].any())]
    cols = [j for j in range(n) if j not in set(free_cols)]
    report = SteadyReport(pinned=[names[j] for j in free_cols], dropped=[eq_names[i] for i in dead])
    for j in free_cols:
        x[j] = (pins or {}).get(j, x[j])
    if len(rows) != len(cols):
        exc = SteadyStateError(
            f"{len(rows)} equation(s) for {len(cols)} unknown(s) after dropping the identically vanishing "
            f"{', '.join(report.dropped) or 'none'} and pinning {', '.join(report.pinned) or 'none'}")
        exc.pinned = tuple(free_cols)
        raise exc
    return rows, cols, report


class _Restricted:
    """F and J on the square system: the kept unknowns ``ci`` vary, the pinned ones hold their value in ``x``;
    the kept rows ``ri`` only."""

    def __init__(self, F, J, x, ri, ci):
        self._F, self._J, self._x, self.ri, self.ci = F, J, x, ri, ci

    def F(self, v):
        y = self._x.copy()
        y[self.ci] = v
        return np.asarray(self._F(y), float)[self.ri]

    def J(self, v):
        y = self._x.copy()
        y[self.ci] = v
        return np.asarray(self._J(y), float)[np.ix_(self.ri, self.ci)]


def _scaled_rank_check(Jv, report: SteadyReport, names) -> tuple[np.ndarray, np.ndarray]:
    """Stage 2: the Ruiz scalings (rs, cs) of the square Jacobian at the start, which must be finite and of
    full rank with a margin (``report.sv_ratio``); otherwise the unknowns involved are named."""
    if not np.all(np.isfinite(Jv)):
        bad = sorted({names[j] for j in np.flatnonzero(~np.all(np.isfinite(Jv), axis=0))})[:5]
        raise SteadyStateError("the steady-state equations are not finite at the start point (values beyond the float "
                               f"range; unknowns affected: {', '.join(bad) or 'unknown'})")
    rs, cs = equilibrate(Jv)
    s = np.linalg.svd(rs[:, None] * Jv * cs[None, :], compute_uv=False)
    report.sv_ratio = float(s[-1] / s[0]) if s[0] > 0 else 0.0
    if not report.sv_ratio > RANK_TOL:
        raise SteadyStateError(f"the steady-state equations are singular at the start point "
                               f"(undetermined: {_null_names(rs, Jv, cs, names)})")
    return rs, cs


def _newton(sq: _Restricted, v, Jv, rs, cs, tol, maxiter, report: SteadyReport, names):
    """Stage 3: Newton with a backtracking line search on the scaled residual.  Returns (v, F(v),
    converged); not converged (a stalled line search, a non-finite step) leaves the last accepted iterate."""
    Fv = sq.F(v)
    merit = np.linalg.norm(rs * Fv)
    for it in range(1, maxiter + 1):
        report.iterations = it
        try:
            dv = cs * np.linalg.solve(rs[:, None] * Jv * cs[None, :], -(rs * Fv))
        except np.linalg.LinAlgError:
            raise SteadyStateError(f"singular Jacobian in the steady-state Newton (undetermined: "
                                   f"{_null_names(rs, Jv, cs, names)})") from None
        if not np.all(np.isfinite(dv)):
            break
        if it > 1 and np.all(np.abs(dv) <= tol * np.maximum(np.abs(v), 1e-300) + 1e-300):
            return v + dv, Fv, True
        lam, vn, Fn, mn, Jn = _line_search(sq, v, dv, rs, merit)
        if lam < 1e-8:
            break                                   # stalled: try the trust-region method
        v, Fv, merit, Jv = vn, Fn, mn, Jn
        if merit == 0:
            return v, Fv, True
    return v, Fv, False


def _line_search(sq: _Restricted, v, dv, rs, merit):
    """Backtracking on ``v + λ·dv`` (λ halved from 1) until the scaled residual norm decreases
    sufficiently (Armijo, 1e-4) at a point where no unknown has lost its restoring equation (an exactly
    zero Jacobian column: a relief valve shut again by an overshoot -- a smaller residual there is a
    plateau, not progress): (λ, the new point, its residual, its norm, its Jacobian); λ < 1e-8 means
    stalled."""
    lam = 1.0
    while True:
        vn = v + lam * dv
        Fn = sq.F(vn)
        mn = np.linalg.norm(rs * Fn)
        if np.all(np.isfinite(Fn)) and (mn <= (1 - 1e-4 * lam) * merit or mn < 1e-300):
            Jn = sq.J(vn)
            if np.all(np.any(Jn != 0, axis=0)):
                return lam, vn, Fn, mn, Jn
        lam /= 2
        if lam < 1e-8:
            return lam, vn, Fn, mn, None


def _hybr(sq: _Restricted, v, Fv, rs, report: SteadyReport, eq_names):
    """Stage 4, the fallback: scipy's ``hybr`` (trust region, square systems) from the last Newton iterate
    on the same scaled system; its failure names the largest residual of that iterate."""
    from scipy.optimize import root

    sol = root(lambda vv: rs * sq.F(vv), v, jac=lambda vv: rs[:, None] * sq.J(vv), method="hybr", options={"xtol": 1e-13})
    Fsol = sq.F(sol.x)
    if sol.success and np.all(np.isfinite(Fsol)):
        report.method = "hybr"
        return sol.x
    worst = int(np.argmax(np.abs(rs * Fv)))
    raise SteadyStateError(f"Newton did not converge (largest residual: {eq_names[worst]})")


def _null_names(rs, Jv, cs, names) -> str:
    """The unknowns that carry the (near-)null space of the equilibrated Jacobian."""
    _, s, Vt = np.linalg.svd(rs[:, None] * Jv * cs[None, :])
    k = max(1, int(np.sum(s <= RANK_TOL * s[0])))
    weight = np.sum(Vt[-k:] ** 2, axis=0)
    order = np.argsort(-weight)[: min(5, len(names))]
    return ", ".join(names[j] for j in order if weight[j] > 1e-3) or "unknown"
