"""Starting points for the zeros in a box from contour moments (Hankel pencil).

For a box whose certified count is ``m`` the moments

    mu_k = (1/2 pi i) \\oint z^k f'/f ds = sum_j z_j^k,    z = (s - c)/R,

(centred at the box centre ``c`` and scaled by its half-size ``R`` so that the
powers stay of order one), ``k = 0..2m-1``, are the power sums of the ``m``
zeros ``z_j`` inside.  They are computed with composite Simpson on the edge
samples the count already accepted, so locating costs no new evaluation of
``T``.  The zeros are the eigenvalues of the Hankel pencil ``(H_<, H)`` with
``H = [mu_{i+j}]`` and ``H_< = [mu_{i+j+1}]`` (Delves & Lyness 1967; Kravanja
& Van Barel 2000) -- a scalar analogue of Beyn's block-Hankel contour method.

Zeros already found are deflated from the moments (``mu_k - sum z_known^k``
are the moments of the rest), which finds the partners of clustered zeros
cheaply.  The pencil is only a source of starting points: a cluster makes
``H`` ill-conditioned (its condition number is returned), eigenvalues far
outside the box are replaced by points around the centroid, and coincident
points are separated; the deflated Newton iteration of
:mod:`hpsnet.analysis.roots.polish` then converges to the actual zeros.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from .contour import ONE, TWO_PI

__all__ = ["contour_moments", "hankel_estimates"]


def contour_moments(box, cache, kmax):
    """``mu_k = (1/2 pi i) \\oint z^k f'/f ds``, ``z = (s - c)/R``, for ``k = 0..kmax``.

    Composite Simpson on the accepted segments of the counted ``box``, from the
    samples of ``f'/f`` already in ``cache`` (no new evaluation of ``T``).
    """
    c, R = box.center, box.halfsize
    sa, sm, sb, ga, gm, gb, w = [], [], [], [], [], [], []
    for r, (line, k0, k1, orient, name) in zip(box.results, box.edges):
        for a, b in r.segments:
            m = (a + b) // 2
            pa, pm, pb = line.point(a), line.point(m), line.point(b)
            sa.append(pa); sm.append(pm); sb.append(pb)
            ga.append(cache[pa][2]); gm.append(cache[pm][2]); gb.append(cache[pb][2])
            w.append(orient * line.length * ((b - a) / ONE) / 6.0 * line.dirc)
    za = (np.array(sa) - c) / R
    zm = (np.array(sm) - c) / R
    zb = (np.array(sb) - c) / R
    ga, gm, gb, w = np.array(ga), np.array(gm), np.array(gb), np.array(w)
    mu = np.empty(kmax + 1, complex)
    pa_, pm_, pb_ = np.ones_like(za), np.ones_like(zm), np.ones_like(zb)
    for k in range(kmax + 1):
        mu[k] = np.sum(w * (pa_ * ga + 4.0 * pm_ * gm + pb_ * gb)) / (TWO_PI * 1j)
        pa_, pm_, pb_ = pa_ * za, pm_ * zm, pb_ * zb
    return mu


def hankel_estimates(box, mu, known=()):
    """Starting points for the roots of box not among ``known``.

    Uses the Hankel pencil of the moments, deflated by the known roots:
    mu_k - sum_known z^k are the moments of the remaining roots.
    """
    c, R = box.center, box.halfsize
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