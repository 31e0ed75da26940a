"""Certified argument-principle count of the zeros of ``det T`` in a box, and bisection.

Count
-----
The number of zeros of the analytic ``f(s) = det T(s)`` inside a rectangle is
``N = (1/2 pi i) \\oint f'/f ds`` along its boundary -- the winding number of
``f`` (argument principle).  Every edge is covered by aligned dyadic segments
(integer coordinates ``0..ONE`` on a grid of ``2^96`` cells per side), which
are refined adaptively; all pending midpoints of all edges of all boxes are
evaluated in one vectorised call of ``T``/``dT``.  A segment ``[a, b]`` with
midpoint ``m`` is accepted only when

* the phase of ``det T`` (from ``slogdet``) changes by at most pi/4 over
  ``[a, m]`` and over ``[m, b]``;
* the Simpson integral of ``f'/f`` over the segment (an *independent*
  estimate of ``Delta log f``) agrees with the phase change (to 0.02 rad)
  and with the change of ``log|det T|`` (to 0.02 + 2 %);
* ``|segment| * |f'/f| <= 2`` at the three samples (a zero of ``f`` at
  distance ``d`` contributes ``1/d`` to ``|f'/f|``, so segments are never
  long compared with their distance to a zero that dominates ``f'/f``).

The count is the sum of the accepted phase increments divided by 2 pi, and the
sum of the Simpson integrals must reproduce it to within 0.05 (otherwise the
segments with the worst disagreement are refined).  If a segment cannot be
accepted before it is ``~2^-44`` of its side (or ``det T`` is exactly singular
at a sample), a zero lies on or extremely near the contour and
:class:`~hpsnet.analysis.roots.RootSearchError` reports where (for the user's
rectangle), or the cut is moved (for internal cuts).

This is a numerical certificate -- two independent estimates of every phase
increment must agree and the total must be an integer -- not interval
arithmetic: a function that is only sampled can always hide features between
samples.  For polynomial and hyperbolic entries with zeros not extremely close
to the contour the conditions are very conservative.  Poles of ``T`` break the
method (the argument principle counts zeros minus poles); a negative or
inconsistent count is reported, but poles are not detected in general.

Subdivision
-----------
Boxes with more than ``max_per_box`` zeros are bisected along the longer side.
Cuts are placed on the global dyadic grid so that the segments (and every
evaluation) of the parent edges are reused; a cut that passes too near a zero
is shifted (7/16, 9/16, 3/8, ... of the side).  The two child counts must add
up to the parent count.  Small free boxes around a located zero (their own
lines, off the grid) give the multiplicity of coinciding iterates.
"""
from __future__ import annotations

import math

import numpy as np

from .evaluate import Evaluator
from .result import RootSearchError

__all__ = ["ONE", "TWO_PI", "ContourSearch", "check_rect", "wrap_angle"]

# tuning constants (see the module docstring)
_P = 96                      # bits of the dyadic grid along each side
ONE = 1 << _P
_PHASE_MAX = math.pi / 4     # max phase change over half a segment
_CONS_ABS = 0.02             # Simpson vs phase agreement (rad)
_CONS_REL = 0.02             # Simpson vs log|det| agreement (relative part)
_G_MAX = 2.0                 # |segment| * |f'/f| bound (a zero at distance d: segments <= 2d)
_EDGE_DEPTH = 44             # finest segment = side * 2^-44 before "root on edge"
_MIN_LEVEL = 4               # outer sides start with 2^4 segments
_CUT_FRACTIONS = [(1, 2), (7, 16), (9, 16), (3, 8), (5, 8), (13, 32), (19, 32),
                  (5, 16), (11, 16), (1, 4), (3, 4)]
TWO_PI = 2.0 * math.pi


def wrap_angle(x):
    """Map an angle (array) to (-pi, pi]."""
    return (x + math.pi) % TWO_PI - math.pi


class _Line:
    """A horizontal or vertical line with an integer dyadic coordinate 0..ONE."""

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
        if k == ONE:
            return self.hi
        return self.lo + self.length * (k / ONE)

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
    h = line.length * ((b - a) / ONE)
    d1 = wrap_angle(pm - pa)
    d2 = wrap_angle(pb - pm)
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
    maxsize = ONE >> min_level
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
    edges = [(bottom, 0, ONE, 1, "bottom"), (right, 0, ONE, 1, "right"),
             (top, 0, ONE, -1, "top"), (left, 0, ONE, -1, "left")]
    return _Box(edges, (x0, x1, y0, y1))


def check_rect(rect):
    """``rect`` as four floats ``(re_min, re_max, im_min, im_max)``; RootSearchError if unusable."""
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


class ContourSearch:
    """A search rectangle: its dyadic lines and boxes, certified counts and bisection.

    The state shared by the counting and the locating stages (the evaluator
    with its cache, the lines with their accepted segments); extended by
    :class:`hpsnet.analysis.roots.polish.RootSearch`.
    """

    def __init__(self, T, dT, rect, tol, progress):
        self.ev = Evaluator(T, dT)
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
        return re0 if k == 0 else re1 if k == ONE else re0 + self.W * (k / ONE)

    def y(self, k):
        im0, im1 = self.rect[2], self.rect[3]
        return im0 if k == 0 else im1 if k == ONE else im0 + self.H * (k / ONE)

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
                N = phase / TWO_PI
                n = int(round(N))
                if abs(N - n) < 1e-6 and abs(S.imag / TWO_PI - n) <= 0.05 and n >= 0:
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
            # the shift is a fraction of the extent the edge moves along (Re for left/right), so the
            # inward value stays inside the rectangle
            side = self.W if edge in ("left", "right") else self.H
            step = 0.01 * max(abs(side), 1e-12)
            out, inward = float(f"{val + sgn * step:.6g}"), float(f"{val - sgn * step:.6g}")
            exc = RootSearchError(
                f"a root of det T lies on or near the {edge} edge of the rectangle, at "
                f"s ~ {s:.10g}; the argument principle cannot be certified there. "
                f"Shift that edge slightly (e.g. {par} = {out:.6g} or {inward:.6g}).")
            exc.edge_shift = (par, (out, inward))
            return exc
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

    def small_count(self, c, rho):
        """Certified count of a free square of half-width ~rho around c (None if none succeeds)."""
        for f in (1.0, 0.37, 2.3, 0.13):
            box = _free_box(c, rho * f)
            r = self.count_boxes([box], min_level=2)[0]
            if r[0] == "ok":
                return r[1]
        return None

    def outer(self):
        """Count the zeros in the whole rectangle; raise :class:`RootSearchError` if impossible."""
        root = self.grid_box(0, ONE, 0, ONE, 0)
        r = self.count_boxes([root])[0]
        if r[0] != "ok":
            raise self.outer_error(r[1], r[2])
        return root
