"""The root search driver: count, subdivide, locate, verify, merge.

:func:`find_roots` chains the stages of the package: the certified count of
the whole rectangle (:mod:`hpsnet.analysis.roots.contour`), bisection until every box
holds at most ``max_per_box`` zeros, the moment estimates and deflated Newton
iteration in every box (:mod:`hpsnet.analysis.roots.moments`,
:mod:`hpsnet.analysis.roots.polish`), and verification of every box against its count;
boxes that fail are bisected again (up to ``max_depth``), and if that still
fails :class:`~hpsnet.analysis.roots.RootSearchError` is raised.  A zero on an edge
shared by two boxes may be claimed twice, so the zeros are merged across boxes
before the total is checked against the certified count of the rectangle.
The residual ``sigma_min(T)/sigma_max(T)`` at every zero (one more evaluation
per zero) documents how singular ``T`` is there.

:func:`count_roots` stops after the first stage.
"""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from .contour import ContourSearch, check_rect
from .polish import RootSearch
from .result import RootResult, RootSearchError

__all__ = ["count_roots", "find_roots"]


def count_roots(T, dT, rect):
    """Certified argument-principle count of the zeros of det T in rect.

    Returns ``(count, evaluations)``.  Raises :class:`RootSearchError` if a
    zero lies on or too near the boundary.  See :mod:`hpsnet.analysis.roots` for what
    the certificate rests on.
    """
    rect = check_rect(rect)
    search = ContourSearch(T, dT, rect, 1e-12, None)
    root = search.outer()
    return root.count, search.ev.evaluations


def find_roots(T: Callable, dT: Callable, rect, *, max_per_box: int = 6, tol: float = 1e-12,
               max_depth: int = 30, max_roots: int = 200,
               progress: Optional[Callable[[str], None]] = None) -> RootResult:
    """Find all zeros of det T(s) in ``rect = (re_min, re_max, im_min, im_max)``.

    Parameters
    ----------
    T, dT : callables taking a 1-D complex array of k points and returning
        arrays of shape (k, n, n) (T(s) and dT/ds), or shape (k,) for a scalar
        function.  T must be analytic (entire) in a neighbourhood of rect.
    rect : the search rectangle; keep its edges off the zeros.
    max_per_box : boxes with more zeros are bisected before locating.
    tol : relative Newton tolerance for polishing (|step| <= tol*max(|s|, 1e-3 diam)).
    max_depth : maximum bisection depth.
    max_roots : refuse rectangles with more zeros than this.
    progress : optional callable(str) receiving progress messages.

    Returns a :class:`RootResult`.  Raises :class:`RootSearchError` if the
    rectangle is invalid, a zero lies on/near its boundary, it holds more than
    ``max_roots`` zeros, or the zeros cannot be verified against the
    certified count (never returns a partial list).
    """
    rect = check_rect(rect)
    if max_per_box < 1:
        raise RootSearchError("max_per_box must be >= 1")
    search = RootSearch(T, dT, rect, float(tol), progress)
    root = search.outer()
    N = root.count
    search.say(f"rectangle holds {N} roots (certified; {search.ev.evaluations} evaluations)")
    if N > max_roots:
        raise _too_many(N, max_roots, rect)
    if N == 0:
        return RootResult(np.zeros(0, complex), 0, search.ev.evaluations, np.zeros(0),
                          [(rect, 0)], np.zeros(0, int))
    final = _locate(search, root, max_per_box, max_depth)
    z, mult = _merge(search, final, N, rect)
    res = _residuals(search, z, mult)
    order = np.lexsort((z.real, z.imag))
    z, mult, res = z[order], mult[order], res[order]
    boxes = [(leaf.rect, leaf.count) for leaf, _ in final]
    search.say(f"done: {N} roots, {search.ev.evaluations} evaluations")
    return RootResult(np.repeat(z, mult), N, search.ev.evaluations, np.repeat(res, mult), boxes, np.repeat(mult, mult))


def _too_many(N: int, max_roots: int, rect) -> RootSearchError:
    """The error for a rectangle holding more than ``max_roots`` zeros, with a smaller rectangle to try."""
    re0, re1, im0, im1 = rect
    frac = max_roots / N * 0.8
    if (im1 - im0) >= (re1 - re0):
        sug = (re0, re1, im0, im0 + frac * (im1 - im0))
    else:
        sug = (re0, re0 + frac * (re1 - re0), im0, im1)
    sug = tuple(float(f'{v:.6g}') for v in sug)
    exc = RootSearchError(
        f"{N} roots in the rectangle, more than max_roots={max_roots}; use a smaller "
        f"rectangle, e.g. {sug}, or raise max_roots")
    exc.too_many = (N, max_roots, sug)
    return exc


def _locate(search: RootSearch, root, max_per_box: int, max_depth: int) -> list:
    """[(leaf box, [(zero, multiplicity), ...])]: boxes of at most ``max_per_box`` zeros, each located and verified
    against its count; a box that fails is bisected again, up to ``max_depth``."""
    leaves = search.subdivide([root], max_per_box, max_depth)
    final = []
    all_points: list = []
    while leaves:
        sols = search.solve_leaves(leaves, all_points)
        failed = []
        for leaf, sol in zip(leaves, sols):
            if sol is not None:
                final.append((leaf, sol))
            else:
                if leaf.depth >= max_depth:
                    raise RootSearchError(
                        f"could not verify the {leaf.count} root(s) of box {leaf.rect} "
                        f"at the maximum subdivision depth max_depth={max_depth}")
                failed.append(leaf)
        search.say(f"located roots in {len(leaves) - len(failed)} box(es), "
                   f"{len(failed)} to bisect; {search.ev.evaluations} evaluations")
        leaves = []
        if failed:
            kids = search.split(failed)
            leaves = search.subdivide([k for k in kids if k.count > 0], max_per_box, max_depth)
    return final


def _merge(search: RootSearch, final: list, N: int, rect):
    """The distinct zeros and their multiplicities, merged across boxes (a zero on a shared edge could be
    claimed twice); their total must equal the certified count ``N``."""
    merged = []
    for leaf, sol in final:
        for z, k in sol:
            for q in merged:
                if abs(q[0] - z) <= 1e-8 * float(search.scale(z)):
                    q[1] = max(q[1], k)
                    break
            else:
                merged.append([z, k])
    total = sum(k for _, k in merged)
    if total != N:
        raise RootSearchError(
            f"verification failed: found {total} roots (with multiplicity) but the "
            f"argument principle certifies {N} in {rect}")
    return np.array([q[0] for q in merged], complex), np.array([q[1] for q in merged], int)


def _residuals(search: RootSearch, z, mult):
    """sigma_min(T)/sigma_max(T) at each distinct zero (for a scalar function |m·f/f'|/max(|z|, 1)); one more
    evaluation per zero."""
    s, A = search.ev.matrices(z)
    B = search.ev.derivs(s)
    if A.shape[1] == 1:
        with np.errstate(all="ignore"):
            res = np.abs(mult * A[:, 0, 0] / B[:, 0, 0]) / np.maximum(np.abs(z), 1.0)
        return np.where(np.isfinite(res), res, 0.0)
    sv = np.linalg.svd(A, compute_uv=False)
    return sv[:, -1] / np.where(sv[:, 0] > 0, sv[:, 0], 1.0)
