"""Certified search for the zeros of ``det T(s)`` in a rectangle.

``T : C -> C^{n x n}`` is a matrix-valued function that is *entire* (holomorphic,
no poles) in and near the search rectangle -- typically the characteristic
matrix of a coupled mechanical / hydraulic network, whose entries are
polynomials in ``s`` plus pipe terms ``cosh(gamma(s) l)``,
``sinh(gamma(s) l)/gamma(s)``.  The zeros of ``f(s) = det T(s)`` are the
eigenvalues (poles) of the system.  ``|det T|`` easily spans hundreds of orders
of magnitude across the rectangle, so the module never forms ``det T`` as a
number: it works with the *phase* of the determinant (``np.linalg.slogdet``)
and with its logarithmic derivative::

    f'(s)/f(s) = trace(T(s)^{-1} T'(s))        (batched np.linalg.solve)

Public functions
----------------
``find_roots(T, dT, rect, ...) -> RootResult``
    all zeros in ``rect = (re_min, re_max, im_min, im_max)`` with a certified
    count, polished to ``tol`` (relative).
``count_roots(T, dT, rect) -> (count, evaluations)``
    only the argument-principle count.
``grid_search(T, rect, step) -> (roots, evaluations)``
    the brute-force baseline (local minima of ``log|det T|`` on a grid,
    Newton-refined); it uses no derivative and no contour integrals, so it is an
    independent oracle for tests and a benchmark.

Algorithm
---------
1. **Count** (argument principle).  ``N = (1/2 pi i) \\oint f'/f ds`` along the
   rectangle boundary.  Every edge is covered by aligned dyadic segments which
   are refined adaptively (all pending midpoints of all edges are evaluated in
   one vectorised call of ``T``/``dT``).  A segment ``[a, b]`` with midpoint
   ``m`` is accepted only when

   * the phase of ``det T`` (from ``slogdet``) changes by at most pi/4 over
     ``[a, m]`` and over ``[m, b]``;
   * the Simpson integral of ``f'/f`` over the segment (an *independent*
     estimate of ``Delta log f``) agrees with the phase change (to 0.02 rad)
     and with the change of ``log|det T|`` (to 0.02 + 2 %);
   * ``|segment| * |f'/f| <= 2`` at the three samples (a zero of ``f`` at
     distance ``d`` contributes ``1/d`` to ``|f'/f|``, so segments are never
     long compared with their distance to a zero that dominates ``f'/f``).

   The count is the sum of the accepted phase increments divided by 2 pi, and
   the sum of the Simpson integrals must reproduce it to within 0.05
   (otherwise the worst segments are refined).  If a segment cannot be
   accepted before it is ``~2^-44`` of its side (or ``det T`` is exactly
   singular at a sample), a zero lies on or extremely near the contour and
   :class:`RootSearchError` reports where (for the user's rectangle), or the
   cut is moved (for internal cuts).

2. **Subdivide.**  Boxes with more than ``max_per_box`` zeros are bisected
   along the longer side.  Cuts are placed on a global dyadic grid so that
   the segments (and every evaluation) of the parent edges are reused; a cut
   that passes too near a zero is shifted (7/16, 9/16, 3/8, ... of the side).
   The two child counts must add up to the parent count.

3. **Locate.**  For a box with ``m <= max_per_box`` zeros the moments
   ``mu_k = (1/2 pi i) \\oint z^k f'/f ds``, ``z = (s - c)/R`` centred and
   scaled, ``k = 0..2m-1`` are computed with composite Simpson on the
   already-accepted edge samples (no new evaluations).  The zeros are the
   eigenvalues of the Hankel pencil ``(H_<, H)`` with ``H = [mu_{i+j}]``,
   ``H_< = [mu_{i+j+1}]`` (Delves & Lyness 1967; Kravanja & Van Barel 2000).
   These are starting points for a simultaneous Newton iteration with
   deflation of the other zeros of the box (Aberth-Ehrlich): ``s_i <- s_i -
   1/(f'/f(s_i) - sum_{j != i} 1/(s_i - s_j))``.  Deflation keeps the
   iterates on distinct zeros, so the iteration also copes with clusters and
   an ill-conditioned Hankel matrix (the condition number is checked; a box
   whose zeros cannot be verified is bisected).  Iterates that coincide
   (multiple zero, or a zero found twice) get their multiplicity from a
   certified count on a tiny box around them and are polished by Newton with
   multiplicity, ``s <- s - k/(f'/f)``.

4. **Verify.**  In every final box the distinct converged zeros lying inside
   it, counted with multiplicity, must equal the box's certified count; boxes
   failing this are bisected (up to ``max_depth``), and if that still fails
   :class:`RootSearchError` is raised.  A partial list is never returned.

What is guaranteed -- and what it rests on
------------------------------------------
The returned ``count`` is exact **provided** ``det T`` is analytic in a
neighbourhood of the rectangle and its logarithm is resolved by the adaptive
sampling of the boundary, i.e. the phase of ``det T`` does not wind by a
multiple of 2 pi between samples in a way that also escapes the Simpson
consistency test and the ``|segment| |f'/f|`` bound.  This is a numerical
certificate (two independent estimates of every phase increment must agree,
and the total must be an integer), **not** interval arithmetic: a function
that is only sampled can always hide features between samples.  For the
functions met in practice (polynomial and hyperbolic entries, zeros not
extremely close to the contour) the conditions are very conservative.
Every returned zero is a converged Newton point (``|step| <= tol * scale``)
inside the rectangle, the zeros reproduce the certified count box by box, and
``residuals`` documents how singular ``T`` is there.  A zero reported with
multiplicity ``k`` means: ``k`` zeros (with multiplicity) were certified in a
tiny box (half-width at most ~1e-7 max(|s|, 1e-3 diam)) around it; they may be
a cluster of distinct zeros closer than that.  Poles of ``T`` break the
method (the argument principle counts zeros minus poles); a negative or
inconsistent count is reported as an error, but poles are not detected in
general -- ``T`` must really be entire near the rectangle.

Ill-conditioned Hankel matrices (clusters) are not bisected right away: the
deflated Newton iteration usually resolves them, and only boxes whose zeros
then fail verification are bisected, which saves evaluations.

Accuracy: simple zeros are polished to about ``tol`` relative (limited by the
conditioning of ``T`` near the zero); a ``k``-fold zero of a function whose
determinant is only evaluated to machine precision can be determined only to
about ``eps^(1/k)``.

Alternative: Beyn (2012) integrates the *matrix* resolvent ``T(s)^{-1}``
against random probing matrices along the contour (a block Hankel / SVD
method); it avoids determinants altogether but needs a fixed, fine
quadrature.  The scalar log-derivative approach here allows the adaptive,
phase-certified count.

References
----------
* L. M. Delves, J. N. Lyness, "A numerical method for locating the zeros of
  an analytic function", Math. Comp. 21 (1967) 543-560.
* P. Kravanja, M. Van Barel, *Computing the Zeros of Analytic Functions*,
  Lecture Notes in Mathematics 1727, Springer, 2000.
* W.-J. Beyn, "An integral method for solving nonlinear eigenvalue
  problems", Linear Algebra Appl. 436 (2012) 3839-3863.
* O. Aberth, "Iteration methods for finding all zeros of a polynomial
  simultaneously", Math. Comp. 27 (1973) 339-344.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import scipy.linalg

try:  # integrate with the project's error hierarchy when it exists
    from hpsnet.errors import AnalysisError as _ErrorBase
except Exception:  # pragma: no cover - hpsnet.errors is optional
    _ErrorBase = ValueError

__all__ = ["RootSearchError", "RootResult", "find_roots", "count_roots", "grid_search"]


class RootSearchError(_ErrorBase):
    """The root search cannot give a trustworthy (certified) answer.

    Always a :class:`ValueError`; the message says what went wrong and what to
    change (usually: move a rectangle edge, or use a smaller rectangle).
    """

    def __init__(self, message: str, **kw):
        if _ErrorBase is ValueError:
            super().__init__(message)
        else:
            super().__init__(message, **kw)


# --------------------------------------------------------------------------
# tuning constants (see module docstring)
# --------------------------------------------------------------------------
_P = 96                      # bits of the dyadic grid along each side
_ONE = 1 << _P
_PHASE_MAX = math.pi / 4     # max phase change over half a segment
_CONS_ABS = 0.02             # Simpson vs phase agreement (rad)
_CONS_REL = 0.02             # Simpson vs log|det| agreement (relative part)
_G_MAX = 2.0                 # |segment| * |f'/f| bound (a zero at distance d: segments <= 2d)
_EDGE_DEPTH = 44             # finest segment = side * 2^-44 before "root on edge"
_MIN_LEVEL = 4               # outer sides start with 2^4 segments
_CUT_FRACTIONS = [(1, 2), (7, 16), (9, 16), (3, 8), (5, 8), (13, 32), (19, 32),
                  (5, 16), (11, 16), (1, 4), (3, 4)]
_TWO_PI = 2.0 * math.pi


def _wrap(x):
    """Map an angle (array) to (-pi, pi]."""
    return (x + math.pi) % _TWO_PI - math.pi


# --------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------
@dataclass
class RootResult:
    """Result of :func:`find_roots`.

    roots       complex zeros, sorted by imaginary then real part; a zero of
                multiplicity k appears k times, so ``len(roots) == count``.
    count       certified argument-principle count for the rectangle.
    evaluations number of points s at which T (and dT) were evaluated.
    residuals   per root: sigma_min(T)/sigma_max(T) for n > 1, and the
                relative Newton correction |k f/f'|/max(|s|, 1) for n == 1.
    boxes       final leaves of the subdivision: list of (rect, count).
    multiplicities  per entry of ``roots``: multiplicity of that zero.
    """

    roots: np.ndarray
    count: int
    evaluations: int
    residuals: np.ndarray
    boxes: list = field(default_factory=list)
    multiplicities: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    def pairs(self, rtol: float = 1e-8) -> np.ndarray:
        """Roots with Im >= 0 if the root set is conjugate-symmetric, else all.

        Use this to report each complex-conjugate pair once (e.g. when the
        rectangle is symmetric about the real axis).
        """
        r = np.asarray(self.roots, complex)
        if r.size == 0:
            return r.copy()
        scale = max(1.0, float(np.max(np.abs(r))))
        tol = rtol * scale
        a = np.sort_complex(r)
        b = np.sort_complex(np.conj(r))
        # sort_complex is lexicographic (real, imag); near-equal reals can
        # permute, so match greedily instead of elementwise.
        used = np.zeros(b.size, bool)
        for z in a:
            d = np.abs(b - z)
            d[used] = np.inf
            j = int(np.argmin(d))
            if d[j] > tol:
                return r.copy()
            used[j] = True
        return r[r.imag >= -tol]


# --------------------------------------------------------------------------
# evaluation of T
# --------------------------------------------------------------------------
class _Evaluator:
    """Vectorised evaluation of phase(det T), log|det T| and f'/f, with a cache."""

    def __init__(self, T, dT):
        self.T = T
        self.dT = dT
        self.evaluations = 0
        self.cache: dict = {}   # s -> (phase, logabs, g, singular)
        self.n: Optional[int] = None

    @staticmethod
    def _as_mats(v, k, what):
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

    def matrices(self, s):
        s = np.asarray(s, complex).ravel()
        A = self._as_mats(self.T(s), s.size, "T")
        self.evaluations += s.size
        if not np.all(np.isfinite(A)):
            bad = s[~np.all(np.isfinite(A), axis=(1, 2))][0]
            raise RootSearchError(f"T returned non-finite values at s = {bad:.6g}; "
                                  "T must be finite (entire) in the whole rectangle")
        return s, A

    def derivs(self, s):
        """dT at s; non-finite entries are returned as they are (see evaluate)."""
        return self._as_mats(self.dT(s), s.size, "dT")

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


# --------------------------------------------------------------------------
# contour edges
# --------------------------------------------------------------------------
class _Line:
    """A horizontal or vertical line with an integer dyadic coordinate 0.._ONE."""

    __slots__ = ("horizontal", "fixed", "lo", "hi", "length", "dirc", "status", "name")

    def __init__(self, horizontal, fixed, lo, hi, name=""):
        self.horizontal = horizontal
        self.fixed = float(fixed)
        self.lo = float(lo)
        self.hi = float(hi)
        self.length = self.hi - self.lo
        self.dirc = 1.0 if horizontal else 1j
        self.status: dict = {}   # (a, b) -> ("ok", dphase, S, err) | ("split",) | ("fail",)
        self.name = name

    def coord(self, k):
        if k == 0:
            return self.lo
        if k == _ONE:
            return self.hi
        return self.lo + self.length * (k / _ONE)

    def point(self, k):
        x = self.coord(k)
        return complex(x, self.fixed) if self.horizontal else complex(self.fixed, x)


def _dyadic(k0, k1, maxsize):
    """Decompose [k0, k1] into aligned dyadic intervals of size <= maxsize."""
    out = []
    a = k0
    while a < k1:
        size = maxsize
        while size > 1 and (a % size != 0 or a + size > k1):
            size >>= 1
        out.append((a, a + size))
        a += size
    return out


class _EdgeResult:
    __slots__ = ("segments", "phase", "S", "failed", "fail_s")

    def __init__(self):
        self.segments = []
        self.phase = 0.0
        self.S = 0j
        self.failed = False
        self.fail_s = None


def _test_segment(ev, line, a, b):
    m = (a + b) // 2
    sa, sm, sb = line.point(a), line.point(m), line.point(b)
    pa, la, ga, xa = ev.cache[sa]
    pm, lm, gm, xm = ev.cache[sm]
    pb, lb, gb, xb = ev.cache[sb]
    if xa or xm or xb:
        return ("fail",)
    h = line.length * ((b - a) / _ONE)
    d1 = _wrap(pm - pa)
    d2 = _wrap(pb - pm)
    S = h / 6.0 * (ga + 4.0 * gm + gb) * line.dirc
    Dre = lb - la
    err = abs(S.imag - (d1 + d2))
    ok = (abs(d1) <= _PHASE_MAX and abs(d2) <= _PHASE_MAX and err <= _CONS_ABS
          and abs(S.real - Dre) <= _CONS_ABS + _CONS_REL * abs(Dre)
          and h * max(abs(ga), abs(gm), abs(gb)) <= _G_MAX)
    if ok:
        return ("ok", d1 + d2, S, err)
    min_len = max(line.length * 2.0 ** -_EDGE_DEPTH, 1e-13 * max(abs(sm), 1e-300))
    if h <= min_len or (b - a) < 4:
        return ("fail",)
    return ("split",)


def _resolve(ev, edges, min_level):
    """Adaptively resolve edges [(line, k0, k1), ...] -> list of _EdgeResult."""
    results = [_EdgeResult() for _ in edges]
    maxsize = _ONE >> min_level
    pending = []
    for i, (line, k0, k1) in enumerate(edges):
        for a, b in _dyadic(k0, k1, maxsize):
            pending.append((i, a, b))
    while pending:
        pts = []
        for i, a, b in pending:
            line = edges[i][0]
            if (a, b) not in line.status:
                pts.append(line.point(a))
                pts.append(line.point((a + b) // 2))
                pts.append(line.point(b))
        ev.ensure(pts)
        nxt = []
        for i, a, b in pending:
            r = results[i]
            if r.failed:
                continue
            line = edges[i][0]
            st = line.status.get((a, b))
            if st is None:
                st = _test_segment(ev, line, a, b)
                line.status[(a, b)] = st
            if st[0] == "ok":
                r.segments.append((a, b))
                r.phase += st[1]
                r.S += st[2]
            elif st[0] == "fail":
                r.failed = True
                r.fail_s = line.point((a + b) // 2)
            else:
                m = (a + b) // 2
                nxt.append((i, a, m))
                nxt.append((i, m, b))
        pending = nxt
    return results


class _Box:
    """A box of the subdivision (integer dyadic coordinates) or a free box."""

    __slots__ = ("edges", "rect", "depth", "count", "results", "kx", "ky")

    def __init__(self, edges, rect, depth=0, kx=None, ky=None):
        self.edges = edges          # [(line, k0, k1, orient, name)] * 4
        self.rect = rect            # physical (re_min, re_max, im_min, im_max)
        self.depth = depth
        self.count = None
        self.results = None
        self.kx = kx                # (xa, xb) integer coords or None
        self.ky = ky

    @property
    def center(self):
        r = self.rect
        return complex(0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3]))

    @property
    def halfsize(self):
        r = self.rect
        return 0.5 * max(r[1] - r[0], r[3] - r[2])

    @property
    def diameter(self):
        r = self.rect
        return math.hypot(r[1] - r[0], r[3] - r[2])

    def contains(self, s):
        r = self.rect
        return (s.real > r[0]) & (s.real < r[1]) & (s.imag > r[2]) & (s.imag < r[3])

    def dist_to_boundary(self, s):
        r = self.rect
        return min(s.real - r[0], r[1] - s.real, s.imag - r[2], r[3] - s.imag)


def _free_box(c, rho):
    """Small square box of half-width rho around c with its own lines."""
    x0, x1, y0, y1 = c.real - rho, c.real + rho, c.imag - rho, c.imag + rho
    bottom = _Line(True, y0, x0, x1)
    top = _Line(True, y1, x0, x1)
    left = _Line(False, x0, y0, y1)
    right = _Line(False, x1, y0, y1)
    edges = [(bottom, 0, _ONE, 1, "bottom"), (right, 0, _ONE, 1, "right"),
             (top, 0, _ONE, -1, "top"), (left, 0, _ONE, -1, "left")]
    return _Box(edges, (x0, x1, y0, y1))


# --------------------------------------------------------------------------
# the search context
# --------------------------------------------------------------------------
class _Search:
    def __init__(self, T, dT, rect, tol, progress):
        self.ev = _Evaluator(T, dT)
        self.rect = rect
        self.tol = tol
        self.progress = progress
        re0, re1, im0, im1 = rect
        self.W = re1 - re0
        self.H = im1 - im0
        self.diam = math.hypot(self.W, self.H)
        self.hlines: dict = {}
        self.vlines: dict = {}

    # -- geometry ----------------------------------------------------------
    def say(self, msg):
        if self.progress is not None:
            self.progress(msg)

    def x(self, k):
        re0, re1 = self.rect[0], self.rect[1]
        return re0 if k == 0 else re1 if k == _ONE else re0 + self.W * (k / _ONE)

    def y(self, k):
        im0, im1 = self.rect[2], self.rect[3]
        return im0 if k == 0 else im1 if k == _ONE else im0 + self.H * (k / _ONE)

    def hline(self, ky):
        if ky not in self.hlines:
            self.hlines[ky] = _Line(True, self.y(ky), self.rect[0], self.rect[1])
        return self.hlines[ky]

    def vline(self, kx):
        if kx not in self.vlines:
            self.vlines[kx] = _Line(False, self.x(kx), self.rect[2], self.rect[3])
        return self.vlines[kx]

    def grid_box(self, xa, xb, ya, yb, depth):
        edges = [(self.hline(ya), xa, xb, 1, "bottom"), (self.vline(xb), ya, yb, 1, "right"),
                 (self.hline(yb), xa, xb, -1, "top"), (self.vline(xa), ya, yb, -1, "left")]
        rect = (self.x(xa), self.x(xb), self.y(ya), self.y(yb))
        return _Box(edges, rect, depth, (xa, xb), (ya, yb))

    def scale(self, s):
        return np.maximum(np.abs(s), 1e-3 * self.diam)

    # -- counting ------------------------------------------------------------
    def count_boxes(self, boxes, min_level=_MIN_LEVEL):
        """Certified counts. Returns per box ("ok", N) or ("fail", s, edge_name)."""
        out = [None] * len(boxes)
        todo = list(range(len(boxes)))
        rounds = 0
        while todo:
            flat = []
            for bi in todo:
                for (line, k0, k1, orient, name) in boxes[bi].edges:
                    flat.append((line, k0, k1))
            res = _resolve(self.ev, flat, min_level)
            again = []
            for j, bi in enumerate(todo):
                box = boxes[bi]
                rs = res[4 * j:4 * j + 4]
                failed = [(r, e) for r, e in zip(rs, box.edges) if r.failed]
                if failed:
                    r, e = failed[0]
                    out[bi] = ("fail", r.fail_s, e[4])
                    continue
                phase = sum(e[3] * r.phase for r, e in zip(rs, box.edges))
                S = sum(e[3] * r.S for r, e in zip(rs, box.edges))
                N = phase / _TWO_PI
                n = int(round(N))
                if abs(N - n) < 1e-6 and abs(S.imag / _TWO_PI - n) <= 0.05 and n >= 0:
                    box.count = n
                    box.results = rs
                    out[bi] = ("ok", n)
                    continue
                if rounds >= 6:
                    out[bi] = ("fail", box.center, "inconsistent")
                    continue
                # refine the segments with the worst Simpson/phase disagreement
                segs = []
                for r, e in zip(rs, box.edges):
                    line = e[0]
                    for ab in r.segments:
                        segs.append((line.status[ab][3], line, ab))
                worst = max(s[0] for s in segs)
                for err, line, ab in segs:
                    if err >= 0.25 * worst:
                        line.status[ab] = ("split",)
                again.append(bi)
            todo = again
            rounds += 1
        return out

    def outer_error(self, s, edge):
        re0, re1, im0, im1 = self.rect
        names = {"bottom": ("im_min", im0, -1), "top": ("im_max", im1, 1),
                 "left": ("re_min", re0, -1), "right": ("re_max", re1, 1)}
        if edge in names:
            par, val, sgn = names[edge]
            side = self.H if edge in ("left", "right") else self.W
            step = 0.01 * max(abs(side), 1e-12)
            return RootSearchError(
                f"a root of det T lies on or near the {edge} edge of the rectangle, at "
                f"s ~ {s:.10g}; the argument principle cannot be certified there. "
                f"Shift that edge slightly (e.g. {par} = {val + sgn * step:.6g} "
                f"or {val - sgn * step:.6g}).")
        return RootSearchError(
            f"the argument-principle count of the rectangle {self.rect} is not "
            f"consistent (phase and log-derivative integrals disagree near s ~ {s:.6g}); "
            "is T analytic there?")

    # -- subdivision ---------------------------------------------------------
    def split(self, boxes):
        """Bisect boxes (already counted); returns the list of children."""
        state = [0] * len(boxes)
        children = []
        todo = list(range(len(boxes)))
        while todo:
            cand = []
            for bi in todo:
                box = boxes[bi]
                (xa, xb), (ya, yb) = box.kx, box.ky
                r = box.rect
                num, den = _CUT_FRACTIONS[state[bi]]
                if (r[1] - r[0]) >= (r[3] - r[2]):
                    xc = xa + (xb - xa) * num // den
                    pair = (self.grid_box(xa, xc, ya, yb, box.depth + 1),
                            self.grid_box(xc, xb, ya, yb, box.depth + 1))
                else:
                    yc = ya + (yb - ya) * num // den
                    pair = (self.grid_box(xa, xb, ya, yc, box.depth + 1),
                            self.grid_box(xa, xb, yc, yb, box.depth + 1))
                cand.append((bi, pair))
            flat = [c for _, pair in cand for c in pair]
            res = self.count_boxes(flat)
            again = []
            for j, (bi, pair) in enumerate(cand):
                r0, r1 = res[2 * j], res[2 * j + 1]
                if r0[0] == "ok" and r1[0] == "ok" and r0[1] + r1[1] == boxes[bi].count:
                    children.extend(pair)
                    continue
                state[bi] += 1
                if state[bi] >= len(_CUT_FRACTIONS):
                    raise RootSearchError(
                        f"could not bisect the box {boxes[bi].rect} without passing a root "
                        "too close to the cut; the roots are too tightly clustered")
                again.append(bi)
            todo = again
        return children

    def subdivide(self, boxes, max_per_box, max_depth):
        """Split until every box holds <= max_per_box roots; drop empty boxes."""
        leaves = []
        todo = []
        for b in boxes:
            (todo if b.count > max_per_box else leaves).append(b)
        while todo:
            for b in todo:
                if b.depth >= max_depth:
                    raise RootSearchError(
                        f"box {b.rect} still holds {b.count} roots at the maximum "
                        f"subdivision depth max_depth={max_depth}")
            kids = self.split(todo)
            self.say(f"split {len(todo)} box(es); {self.ev.evaluations} evaluations so far")
            todo = []
            for k in kids:
                if k.count == 0:
                    continue
                (todo if k.count > max_per_box else leaves).append(k)
        return leaves

    # -- locating ------------------------------------------------------------
    def moments(self, box, kmax):
        c, R = box.center, box.halfsize
        sa, sm, sb, ga, gm, gb, w = [], [], [], [], [], [], []
        cache = self.ev.cache
        for r, (line, k0, k1, orient, name) in zip(box.results, box.edges):
            for a, b in r.segments:
                m = (a + b) // 2
                pa, pm, pb = line.point(a), line.point(m), line.point(b)
                sa.append(pa); sm.append(pm); sb.append(pb)
                ga.append(cache[pa][2]); gm.append(cache[pm][2]); gb.append(cache[pb][2])
                w.append(orient * line.length * ((b - a) / _ONE) / 6.0 * line.dirc)
        za = (np.array(sa) - c) / R
        zm = (np.array(sm) - c) / R
        zb = (np.array(sb) - c) / R
        ga, gm, gb, w = np.array(ga), np.array(gm), np.array(gb), np.array(w)
        mu = np.empty(kmax + 1, complex)
        pa_, pm_, pb_ = np.ones_like(za), np.ones_like(zm), np.ones_like(zb)
        for k in range(kmax + 1):
            mu[k] = np.sum(w * (pa_ * ga + 4.0 * pm_ * gm + pb_ * gb)) / (_TWO_PI * 1j)
            pa_, pm_, pb_ = pa_ * za, pm_ * zm, pb_ * zb
        return mu

    def estimates(self, box, known=(), mu=None):
        """Starting points for the roots of box not among ``known``.

        Uses the Hankel pencil of the moments, deflated by the known roots:
        mu_k - sum_known z^k are the moments of the remaining roots.
        """
        c, R = box.center, box.halfsize
        if mu is None:
            mu = self.moments(box, 2 * box.count - 1)
        zk = (np.asarray(known, complex) - c) / R
        m = box.count - zk.size
        if m <= 0:
            return np.zeros(0, complex), 1.0
        mu = mu[:2 * m].copy()
        if zk.size:
            mu -= np.array([np.sum(zk ** k) for k in range(2 * m)])
        if m == 1:
            z = np.array([mu[1] / mu[0]])
            cond = 1.0
        else:
            H0 = np.array([[mu[i + j] for j in range(m)] for i in range(m)])
            H1 = np.array([[mu[i + j + 1] for j in range(m)] for i in range(m)])
            cond = np.linalg.cond(H0)
            try:
                z = scipy.linalg.eigvals(H1, H0)
            except Exception:
                z = np.full(m, np.nan + 0j)
        z = np.asarray(z, complex)
        bad = ~np.isfinite(z) | (np.abs(z) > 3.0)
        if np.any(bad):
            centroid = mu[1] / mu[0] if np.isfinite(mu[1] / mu[0]) else 0j
            if not abs(centroid) < 3.0:
                centroid = 0j
            nb = int(bad.sum())
            z[bad] = centroid + 0.3 * np.exp(2j * np.pi * (np.arange(nb) + 0.25) / nb)
        # separate coincident starting points (also from the known roots)
        allz = list(zk)
        for i in range(m):
            while any(abs(z[i] - q) < 1e-6 for q in allz):
                z[i] += 1e-3 * np.exp(0.7j * (i + 1 + len(allz)))
            allz.append(z[i])
        return c + R * z, cond

    def aberth(self, s, owner, diam, maxit=80, frozen=None):
        """Simultaneous Newton with deflation (Aberth-Ehrlich) within each box.

        ``frozen`` points take part in the deflation but do not move.
        """
        s = s.astype(complex).copy()
        conv = np.zeros(s.size, bool) if frozen is None else frozen.copy()
        for _ in range(maxit):
            idx = np.nonzero(~conv)[0]
            if idx.size == 0:
                break
            _, _, g, sing = self.ev.evaluate(s[idx])
            D = s[idx, None] - s[None, :]
            mask = owner[idx, None] == owner[None, :]
            mask[np.arange(idx.size), idx] = False
            with np.errstate(all="ignore"):
                defl = np.where(mask, 1.0 / np.where(D == 0, np.inf, D), 0).sum(axis=1)
                w = 1.0 / (g - defl)
            w = np.where(sing | ~np.isfinite(w), 0.0, w)
            lim = diam[idx]
            big = np.abs(w) > lim
            w[big] *= lim[big] / np.abs(w[big])
            s[idx] -= w
            conv[idx] |= np.abs(w) <= self.tol * self.scale(s[idx])
        return s, conv

    def newton_mult(self, s, mult, maxit=30):
        s = np.asarray(s, complex).copy()
        mult = np.asarray(mult, float)
        done = np.zeros(s.size, bool)
        for _ in range(maxit):
            idx = np.nonzero(~done)[0]
            if idx.size == 0:
                break
            _, _, g, sing = self.ev.evaluate(s[idx])
            with np.errstate(all="ignore"):
                w = mult[idx] / g
            w = np.where(sing | ~np.isfinite(w), 0.0, w)
            s[idx] -= w
            done[idx] |= np.abs(w) <= self.tol * self.scale(s[idx])
        return s, done

    def small_count(self, c, rho):
        for f in (1.0, 0.37, 2.3, 0.13):
            box = _free_box(c, rho * f)
            r = self.count_boxes([box], min_level=2)[0]
            if r[0] == "ok":
                return r[1]
        return None

    def solve_leaves(self, leaves, all_points, retries=2):
        """Locate and verify roots in leaves; returns per leaf list of (s, mult) or None.

        Deflated simultaneous Newton from the Hankel estimates; leaves that end
        with fewer distinct roots than their count are retried from the moments
        deflated by the roots already found (this finds partners of clustered
        roots cheaply) before the leaf is given up (and bisected by the caller).
        """
        mus = [self.moments(leaf, 2 * leaf.count - 1) for leaf in leaves]
        found = [np.zeros(0, complex) for _ in leaves]
        groups = [[] for _ in leaves]
        active = list(range(len(leaves)))
        for attempt in range(retries + 1):
            starts, frozen, owner = [], [], []
            for i in active:
                z, cond = self.estimates(leaves[i], found[i], mus[i])
                if cond > 1e12:
                    self.say(f"box {leaves[i].rect}: Hankel matrix ill-conditioned "
                             f"(cond {cond:.1e}); relying on deflated Newton")
                starts.extend([found[i], z])
                frozen.extend([np.ones(found[i].size, bool), np.zeros(z.size, bool)])
                owner.extend([i] * (found[i].size + z.size))
            s0 = np.concatenate(starts)
            owner = np.array(owner, int)
            diam = np.array([leaves[i].diameter for i in owner])
            s, conv = self.aberth(s0, owner, diam, frozen=np.concatenate(frozen))
            nxt = []
            for i in active:
                p = s[(owner == i) & conv]
                p = p[leaves[i].contains(p)]
                groups[i] = self.cluster(p)
                found[i] = np.array([complex(np.mean(g)) for g in groups[i]], complex)
                if found[i].size < leaves[i].count and attempt < retries:
                    nxt.append(i)
            all_points.extend(s[conv].tolist())
            active = nxt
            if not active:
                break
        pts_all = np.array(all_points, complex)
        return [self.verify_leaf(leaf, groups[i], pts_all) for i, leaf in enumerate(leaves)]

    def cluster(self, p):
        groups = []
        for z in p:
            delta = 1e-8 * float(self.scale(z))
            for g in groups:
                if abs(g[0] - z) <= delta:
                    g.append(z)
                    break
            else:
                groups.append([z])
        return groups

    def verify_leaf(self, leaf, groups, pts_all):
        roots = []
        for g in groups:
            c = complex(np.mean(g))
            roots.append([c, 1, len(g) > 1, max(abs(z - c) for z in g)])
        total = len(roots)

        def certify(item):
            c, spread = item[0], item[3]
            sc = float(self.scale(c))
            d = np.abs(pts_all - c)
            d = d[d > 1e-8 * sc * 10]
            others = [abs(q[0] - c) for q in roots if q is not item]
            dmin = min([float(d.min()) if d.size else np.inf] + others)
            rho = min(max(100.0 * spread, 1e-7 * sc), 0.3 * dmin,
                      0.9 * leaf.dist_to_boundary(c))
            if not rho > 4.0 * spread or not rho > 0:
                return None
            return self.small_count(c, rho)

        if any(q[2] for q in roots) or total < leaf.count:
            for q in roots:
                if q[2] or total < leaf.count:
                    k = certify(q)
                    if k is None:
                        return None
                    q[1] = k
        roots = [q for q in roots if q[1] > 0]
        if sum(q[1] for q in roots) != leaf.count:
            return None
        multi = [q for q in roots if q[1] > 1]
        if multi:
            ps, ok = self.newton_mult(np.array([q[0] for q in multi]),
                                      np.array([q[1] for q in multi]))
            for q, z, good in zip(multi, ps, ok):
                if good and leaf.contains(z):
                    q[0] = complex(z)
        return [(q[0], q[1]) for q in roots]


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------
def _check_rect(rect):
    try:
        re0, re1, im0, im1 = (float(v) for v in rect)
    except Exception as exc:
        raise RootSearchError(f"rect must be (re_min, re_max, im_min, im_max); got {rect!r}") from exc
    if not all(math.isfinite(v) for v in (re0, re1, im0, im1)):
        raise RootSearchError(f"rect bounds must be finite; got {rect!r}")
    if not (re1 > re0 and im1 > im0):
        raise RootSearchError(
            f"rect = (re_min, re_max, im_min, im_max) = {rect!r} has no area or reversed "
            "bounds; need re_min < re_max and im_min < im_max")
    return re0, re1, im0, im1


def _outer(search):
    root = search.grid_box(0, _ONE, 0, _ONE, 0)
    r = search.count_boxes([root])[0]
    if r[0] != "ok":
        raise search.outer_error(r[1], r[2])
    return root


def count_roots(T, dT, rect):
    """Certified argument-principle count of the zeros of det T in rect.

    Returns ``(count, evaluations)``.  Raises :class:`RootSearchError` if a
    zero lies on or too near the boundary.  See the module docstring for what
    the certificate rests on.
    """
    rect = _check_rect(rect)
    search = _Search(T, dT, rect, 1e-12, None)
    root = _outer(search)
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
    rect = _check_rect(rect)
    if max_per_box < 1:
        raise RootSearchError("max_per_box must be >= 1")
    search = _Search(T, dT, rect, float(tol), progress)
    root = _outer(search)
    N = root.count
    search.say(f"rectangle holds {N} roots (certified; {search.ev.evaluations} evaluations)")
    if N > max_roots:
        re0, re1, im0, im1 = rect
        frac = max_roots / N * 0.8
        if (im1 - im0) >= (re1 - re0):
            sug = (re0, re1, im0, im0 + frac * (im1 - im0))
        else:
            sug = (re0, re0 + frac * (re1 - re0), im0, im1)
        raise RootSearchError(
            f"{N} roots in the rectangle, more than max_roots={max_roots}; use a smaller "
            f"rectangle, e.g. {tuple(float(f'{v:.6g}') for v in sug)}, or raise max_roots")
    if N == 0:
        return RootResult(np.zeros(0, complex), 0, search.ev.evaluations, np.zeros(0),
                          [(rect, 0)], np.zeros(0, int))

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

    # merge across leaves (a root on a shared edge could be claimed twice)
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
    z = np.array([q[0] for q in merged], complex)
    mult = np.array([q[1] for q in merged], int)
    # residuals at the distinct roots (one more evaluation per root)
    s, A = search.ev.matrices(z)
    B = search.ev.derivs(s)
    if A.shape[1] == 1:
        with np.errstate(all="ignore"):
            res = np.abs(mult * A[:, 0, 0] / B[:, 0, 0]) / np.maximum(np.abs(z), 1.0)
        res = np.where(np.isfinite(res), res, 0.0)
    else:
        sv = np.linalg.svd(A, compute_uv=False)
        res = sv[:, -1] / np.where(sv[:, 0] > 0, sv[:, 0], 1.0)
    order = np.lexsort((z.real, z.imag))
    z, mult, res = z[order], mult[order], res[order]
    roots = np.repeat(z, mult)
    residuals = np.repeat(res, mult)
    boxes = [(leaf.rect, leaf.count) for leaf, _ in final]
    search.say(f"done: {N} roots, {search.ev.evaluations} evaluations")
    return RootResult(roots, N, search.ev.evaluations, residuals, boxes, np.repeat(mult, mult))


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
    re0, re1, im0, im1 = _check_rect(rect)
    if not step > 0:
        raise RootSearchError("grid_search: step must be > 0")
    xs = np.arange(re0, re1 + 0.5 * step, step)
    ys = np.arange(im0, im1 + 0.5 * step, step)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    S = (X + 1j * Y).ravel()
    as_mats = _Evaluator._as_mats
    first = as_mats(T(S[:1]), 1, "T")
    n = first.shape[1]
    evals = 1
    per = max(1, chunk // (n * n))
    L = np.empty(S.size)

    def slog(points):
        A = as_mats(T(points), points.size, "T")
        if A.shape[1] == 1:
            d = A[:, 0, 0]
            with np.errstate(divide="ignore"):
                return np.angle(d), np.log(np.abs(d))
        sign, la = np.linalg.slogdet(A)
        return np.angle(sign), la

    for i in range(0, S.size, per):
        L[i:i + per] = slog(S[i:i + per])[1]
    evals += S.size
    L = L.reshape(X.shape)
    Lp = np.pad(L, 1, constant_values=np.inf)
    is_min = np.ones(L.shape, bool)
    nx, ny = L.shape
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            nb = Lp[1 + dx:1 + dx + nx, 1 + dy:1 + dy + ny]
            is_min &= L < nb
    s = (X + 1j * Y)[is_min].astype(complex)
    diam = math.hypot(re1 - re0, im1 - im0)
    scale = lambda z: np.maximum(np.abs(z), 1e-3 * diam)
    done = np.zeros(s.size, bool)
    for _ in range(maxit):
        idx = np.nonzero(~done)[0]
        if idx.size == 0:
            break
        z = s[idx]
        h = 1e-7 * scale(z)
        ph, la = slog(np.concatenate([z, z + h]))
        evals += 2 * idx.size
        k = idx.size
        with np.errstate(all="ignore"):
            ratio = np.exp((la[k:] - la[:k]) + 1j * _wrap(ph[k:] - ph[:k]))
            w = h / (ratio - 1.0)
        exact = ~np.isfinite(la[:k])     # det exactly zero: already at a root
        w = np.where(exact | ~np.isfinite(w), 0.0, w)
        w = np.where(np.abs(w) > 2 * step, 2 * step * w / np.maximum(np.abs(w), 1e-300), w)
        s[idx] = z - w
        done[idx] |= np.abs(w) <= tol * scale(z)
    s = s[done]
    s = s[(s.real > re0) & (s.real < re1) & (s.imag > im0) & (s.imag < im1)]
    out = []
    for z in s:
        if all(abs(z - q) > 1e-8 * max(abs(z), 1e-3 * diam) for q in out):
            out.append(z)
    out = np.array(out, complex)
    out = out[np.lexsort((out.real, out.imag))] if out.size else out
    return out, evals
