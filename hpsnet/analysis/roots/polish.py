"""Locating, polishing and verifying the zeros of each box of the subdivision.

For a box with ``m <= max_per_box`` certified zeros the Hankel estimates of
:mod:`hpsnet.analysis.roots.moments` start a simultaneous Newton iteration with
deflation of the other zeros of the box (Aberth-Ehrlich)::

    s_i <- s_i - 1/(f'/f(s_i) - sum_{j != i} 1/(s_i - s_j))

Deflation keeps the iterates on distinct zeros, so the iteration also copes
with clusters and an ill-conditioned Hankel matrix; steps are limited to the
box diameter.  An iterate is converged when ``|step| <= tol * max(|s|, 1e-3
diam)``.  A box that ends with fewer distinct zeros than its count is retried
from the moments deflated by the zeros already found.

Iterates that coincide (a multiple zero, or a zero found twice) get their
multiplicity ``k`` from a certified count on a tiny box around them and are
polished by Newton with multiplicity, ``s <- s - k/(f'/f)`` (which converges
quadratically to a ``k``-fold zero, where plain Newton is linear).

Verification: the distinct converged zeros inside a box, counted with
multiplicity, must equal the box's certified count.  A box failing this is
returned as ``None`` and bisected by the caller, so a partial list is never
accepted.  A zero reported with multiplicity ``k`` means: ``k`` zeros were
certified in a tiny box (half-width at most ~1e-7 max(|s|, 1e-3 diam)) around
it; they may be a cluster of distinct zeros closer than that.
"""
from __future__ import annotations

import numpy as np

from .contour import ContourSearch
from .moments import contour_moments, hankel_estimates

__all__ = ["RootSearch"]


class RootSearch(ContourSearch):
    """A :class:`~hpsnet.analysis.roots.contour.ContourSearch` that also locates and verifies the zeros."""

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
        """Newton with multiplicity, ``s <- s - k/(f'/f)``; returns (points, converged)."""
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

    def solve_leaves(self, leaves, all_points, retries=2):
        """Locate and verify roots in leaves; returns per leaf list of (s, mult) or None.

        Deflated simultaneous Newton from the Hankel estimates; leaves that end
        with fewer distinct roots than their count are retried from the moments
        deflated by the roots already found (this finds partners of clustered
        roots cheaply) before the leaf is given up (and bisected by the caller).
        """
        mus = [contour_moments(leaf, self.ev.cache, 2 * leaf.count - 1) for leaf in leaves]
        found = [np.zeros(0, complex) for _ in leaves]
        groups = [[] for _ in leaves]
        active = list(range(len(leaves)))
        for attempt in range(retries + 1):
            starts, frozen, owner = [], [], []
            for i in active:
                z, cond = hankel_estimates(leaves[i], mus[i], found[i])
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
        """Group points that coincide to 1e-8 relative (a multiple zero, or one found twice)."""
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
        """[(zero, multiplicity)] reproducing the leaf's certified count, or None."""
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
