"""Evaluation of ``T`` for the root search: phase, modulus and log-derivative of ``det T``.

``|det T|`` easily spans hundreds of orders of magnitude across a search
rectangle, so the determinant is never formed as a number.  At every sample
``s`` the search needs

* the phase of ``det T(s)`` and ``log|det T(s)|`` -- from ``np.linalg.slogdet``
  (an LU factorisation), which cannot overflow;
* the logarithmic derivative of ``f(s) = det T(s)`` (Jacobi's formula)::

      f'(s)/f(s) = trace(T(s)^{-1} T'(s))

  from one batched ``np.linalg.solve`` for all samples of a round.

A sample where ``T`` is exactly singular (``slogdet`` sign 0, or the solve
fails) is flagged ``singular``: it lies on a zero, and the contour logic moves
away from it.  :class:`Evaluator` caches the results by sample point, so
edges shared by neighbouring boxes of the subdivision are evaluated once, and
counts the points at which ``T`` was evaluated (the cost measure reported in
:attr:`~hpsnet.analysis.roots.RootResult.evaluations`).
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .result import RootSearchError

__all__ = ["Evaluator", "as_matrices"]


def as_matrices(v, k, what):
    """``v`` (what ``T`` or ``dT`` returned for ``k`` points) as a complex (k, n, n) array."""
    v = np.asarray(v)
    if v.ndim == 1 and v.shape[0] == k:
        v = v.reshape(k, 1, 1)
    elif v.ndim == 0 and k == 1:
        v = v.reshape(1, 1, 1)
    if v.ndim != 3 or v.shape[0] != k or v.shape[1] != v.shape[2]:
        raise RootSearchError(
            f"{what} must return an array of shape (k, n, n) (or (k,) for a scalar "
            f"function) for k = {k} points; got shape {np.shape(v)}")
    return v.astype(complex, copy=False)


class Evaluator:
    """Vectorised evaluation of phase(det T), log|det T| and f'/f, with a cache."""

    def __init__(self, T, dT):
        self.T = T
        self.dT = dT
        self.evaluations = 0
        self.cache: dict = {}   # s -> (phase, logabs, g, singular)
        self.n: Optional[int] = None

    def matrices(self, s):
        s = np.asarray(s, complex).ravel()
        A = as_matrices(self.T(s), s.size, "T")
        self.evaluations += s.size
        if not np.all(np.isfinite(A)):
            bad = s[~np.all(np.isfinite(A), axis=(1, 2))][0]
            raise RootSearchError(f"T returned non-finite values at s = {bad:.6g}; "
                                  "T must be finite (entire) in the whole rectangle")
        return s, A

    def derivs(self, s):
        """dT at s; non-finite entries are returned as they are (see evaluate)."""
        return as_matrices(self.dT(s), s.size, "dT")

    def evaluate(self, s):
        """Return phase, logabs, g = f'/f, singular for points s (not cached)."""
        s, A = self.matrices(s)
        B = self.derivs(s)
        k, n = A.shape[0], A.shape[1]
        if self.n is None:
            self.n = n
        badB = ~np.all(np.isfinite(B), axis=(1, 2))
        if np.any(badB):
            # tolerated only where T is exactly singular (e.g. a caller's
            # f'/f-based formula evaluated exactly at a root)
            B = np.where(badB[:, None, None], 0.0, B)
        with np.errstate(all="ignore"):
            if n == 1:
                d = A[:, 0, 0]
                singular = d == 0
                phase = np.angle(d)
                logabs = np.log(np.abs(d))
                g = B[:, 0, 0] / d
            else:
                sign, logabs = np.linalg.slogdet(A)
                singular = (sign == 0) | ~np.isfinite(logabs)
                phase = np.angle(sign)
                g = np.full(k, np.nan + 0j)
                ok = ~singular
                if np.any(ok):
                    try:
                        X = np.linalg.solve(A[ok], B[ok])
                        g[ok] = np.trace(X, axis1=1, axis2=2)
                    except np.linalg.LinAlgError:
                        idx = np.nonzero(ok)[0]
                        for i in idx:
                            try:
                                g[i] = np.trace(np.linalg.solve(A[i], B[i]))
                            except np.linalg.LinAlgError:
                                singular[i] = True
        if np.any(badB & ~singular):
            bad = s[badB & ~singular][0]
            raise RootSearchError(f"dT returned non-finite values at s = {bad:.6g}")
        singular = singular | badB | ~np.isfinite(g)
        return phase, logabs, g, singular

    def ensure(self, points):
        """Evaluate (once) all points not yet cached."""
        new = [p for p in dict.fromkeys(points) if p not in self.cache]
        if not new:
            return
        ph, la, g, sg = self.evaluate(np.array(new, complex))
        for p, a, b, c, d in zip(new, ph.tolist(), la.tolist(), g.tolist(), sg.tolist()):
            self.cache[p] = (a, b, c, d)

