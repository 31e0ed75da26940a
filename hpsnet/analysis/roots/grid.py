"""Brute-force baseline for the root search: local minima of ``log|det T|`` on a grid.

The zeros of ``det T`` are the points where ``log|det T|`` goes to minus
infinity, so on a fine enough grid each simple zero shows up as a grid point
lower than its (up to 8) neighbours.  Every such point is refined with
Newton's method on ``det T`` using a forward-difference log-derivative::

    f'/f ~ (f(s + h)/f(s) - 1)/h,   f(s + h)/f(s) = exp(Delta log|f| + i Delta arg f)

(from ``slogdet``, so the determinant never overflows).  It uses neither
``dT`` nor contour integrals, which makes it an independent oracle for the
tests and the benchmark of :func:`~hpsnet.analysis.roots.find_roots`.  Nothing is
certified: zeros closer together than about one grid step can be missed.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .contour import check_rect, wrap_angle
from .evaluate import as_matrices
from .result import RootSearchError

__all__ = ["grid_search"]


def grid_search(T: Callable, rect, step: float, *, tol: float = 1e-12, maxit: int = 50,
                chunk: int = 1 << 22):
    """Brute-force baseline: local minima of log|det T| on a grid, Newton-refined.

    Evaluates ``log|det T|`` (``slogdet``) on the grid ``re_min + i*step``,
    ``im_min + j*step`` covering ``rect``, takes every grid point that is
    strictly below its (up to 8) neighbours, and refines it with Newton's
    method using a forward-difference log-derivative (no dT needed, so this is
    independent of :func:`find_roots`).  Converged points inside ``rect`` are
    deduplicated.  Nothing is certified: roots closer than ~``step`` can be
    missed.  Returns ``(roots, evaluations)`` with roots sorted by imag, real.
    """
    re0, re1, im0, im1 = check_rect(rect)
    if not step > 0:
        raise RootSearchError("grid_search: step must be > 0")
    xs = np.arange(re0, re1 + 0.5 * step, step)
    ys = np.arange(im0, im1 + 0.5 * step, step)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    n = as_matrices(T((X[:1, 0] + 1j * Y[:1, 0]).ravel()), 1, "T").shape[1]
    L = _log_det_grid(T, (X + 1j * Y).ravel(), max(1, chunk // (n * n))).reshape(X.shape)
    evals = 1 + L.size
    s = (X + 1j * Y)[_local_minima(L)].astype(complex)
    diam = math.hypot(re1 - re0, im1 - im0)
    s, ev = _newton(T, s, step, diam, tol, maxit)
    s = s[(s.real > re0) & (s.real < re1) & (s.imag > im0) & (s.imag < im1)]
    out = []
    for z in s:
        if all(abs(z - q) > 1e-8 * max(abs(z), 1e-3 * diam) for q in out):
            out.append(z)
    out = np.array(out, complex)
    out = out[np.lexsort((out.real, out.imag))] if out.size else out
    return out, evals + ev


def _slog(T, points):
    """(arg det T, log |det T|) at ``points``."""
    A = as_matrices(T(points), points.size, "T")
    if A.shape[1] == 1:
        d = A[:, 0, 0]
        with np.errstate(divide="ignore"):
            return np.angle(d), np.log(np.abs(d))
    sign, la = np.linalg.slogdet(A)
    return np.angle(sign), la


def _log_det_grid(T, S, per: int):
    """log |det T| at every point of ``S``, ``per`` points per call of T."""
    L = np.empty(S.size)
    for i in range(0, S.size, per):
        L[i:i + per] = _slog(T, S[i:i + per])[1]
    return L


def _local_minima(L):
    """Grid points strictly below their (up to 8) neighbours."""
    Lp = np.pad(L, 1, constant_values=np.inf)
    is_min = np.ones(L.shape, bool)
    nx, ny = L.shape
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            is_min &= L < Lp[1 + dx:1 + dx + nx, 1 + dy:1 + dy + ny]
    return is_min


def _newton(T, s, step: float, diam: float, tol: float, maxit: int):
    """Newton's method on det T from the points ``s``, with a forward-difference log-derivative and steps
    capped at 2·step; returns (the converged points, evaluations)."""
    scale = lambda z: np.maximum(np.abs(z), 1e-3 * diam)
    done = np.zeros(s.size, bool)
    evals = 0
    for _ in range(maxit):
        idx = np.nonzero(~done)[0]
        if idx.size == 0:
            break
        z = s[idx]
        h = 1e-7 * scale(z)
        ph, la = _slog(T, np.concatenate([z, z + h]))
        evals += 2 * idx.size
        k = idx.size
        with np.errstate(all="ignore"):
            ratio = np.exp((la[k:] - la[:k]) + 1j * wrap_angle(ph[k:] - ph[:k]))
            w = h / (ratio - 1.0)
        exact = ~np.isfinite(la[:k])     # det exactly zero: already at a root
        w = np.where(exact | ~np.isfinite(w), 0.0, w)
        w = np.where(np.abs(w) > 2 * step, 2 * step * w / np.maximum(np.abs(w), 1e-300), w)
        s[idx] = z - w
        done[idx] |= np.abs(w) <= tol * scale(z)
    return s[done], evals
