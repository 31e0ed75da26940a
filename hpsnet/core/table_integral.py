"""The integral of a 1-D table's reciprocal, G(x) = ∫_0^x dξ/N(ξ), and its inverse G⁻¹ (a mixin of
:class:`hpsnet.core.tables.Table`).

G is what the variable-ratio rack's exact constraint rests on (dx/dφ = N(x) integrates to φ = G(x)).
Gauss–Legendre on a sub-grid refined until halving no longer changes a cell's integral (round-off), so
G' = 1/N to round-off also where 1/N is steep; outside the table the extrapolated N integrates
analytically.  G⁻¹ is a safeguarded Newton iteration from a cubic Hermite guess.  Hand-written: scipy
integrates a PPoly but not its reciprocal, and has no inverse of an antiderivative.
"""
from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

#: Gauss–Legendre nodes on [0, 1] for the integral of the reciprocal (exact for degree 39)
_GL_N = 20
#: the most quadrature sub-intervals of one table's ∫ dx/N (see ReciprocalIntegral._recip_prep)
_SUB_BUDGET = 4096


def fmt(v: float) -> str:
    return f"{v:.6g}"


class ReciprocalIntegral:
    """G = ∫ dx/N and G⁻¹ for a 1-D table (uses the table's ``_prepared``, ``_poly1``, ``_outside``, ``error``, ``range_error``)."""

    def _require_1d(self, what: str):
        if self.ndim != 1:
            raise self.error(f"{what} is defined for 1-D tables only")

    def _recip_prep(self):
        """Cumulative G at the breakpoints, with G(0) = 0; checks that N has no zero."""
        prep = self._prepared()
        if "G" in prep:
            return prep
        self._require_1d("the integral of the reciprocal")
        x = prep["x"]
        pp = prep["pp"]
        roots = pp.roots(extrapolate=False, discontinuity=False)
        roots = roots[np.isfinite(roots)]
        vals = self.values
        if roots.size or not ((vals > 0).all() or (vals < 0).all()):
            z = float(roots[0]) if roots.size else float(x[np.argmin(np.abs(vals))])
            raise self.error(f"the integral of 1/{self.name} needs a table without zeros; it is 0 near x = {fmt(z)}")
        t, w = np.polynomial.legendre.leggauss(_GL_N)
        prep["gl"] = ((t + 1) / 2, w / 2)
        prep["gl_l"] = (((t + 1) / 2).tolist(), (w / 2).tolist())
        # A sub-grid on which Gauss-Legendre is converged to round-off: 1/N of a cubic with a complex zero
        # close to its cell (a dip towards 0 between knots) is far from a degree-39 polynomial over the whole
        # cell, and an unconverged rule would make G' differ from 1/N -- the constraint's velocity from the
        # derivative of its position.  Cells are halved until halving no longer changes the integral.
        sx, sseg, sval = [float(x[0])], [], []
        for k in range(len(x) - 1):
            cell = self._seg_int(prep, k, float(x[k]), float(x[k + 1]))
            stack = [(float(x[k]), float(x[k + 1]), cell, 0)]
            while stack:
                a, b, whole, depth = stack.pop()
                m = 0.5 * (a + b)
                left, right = self._seg_int(prep, k, a, m), self._seg_int(prep, k, m, b)
                # converged when halving changes it by no more than round-off (~1e-15 of the cell's integral);
                # bisection refines only next to a near-zero of N, but a budget bounds any pathological case
                if (depth >= 30 or len(sval) + len(stack) >= _SUB_BUDGET
                        or abs(left + right - whole) <= 1e-14 * max(abs(left + right), abs(cell) * (b - a) / (x[k + 1] - x[k]))):
                    sx.append(b)
                    sseg.append(k)
                    sval.append(left + right)
                else:
                    stack.append((m, b, right, depth + 1))      # popped after the left half: ascending order
                    stack.append((a, m, left, depth + 1))
        G = np.concatenate([[0.0], np.cumsum(sval)])
        prep["sx"], prep["sseg"], prep["nsub"] = sx, sseg, len(sseg)
        # shift so that G(0) = 0
        prep["G"] = G              # provisional (for _G_raw)
        g0 = self._G_raw(prep, 0.0)
        prep["G"] = G - g0
        prep["Gl"] = prep["G"].tolist()
        return prep

    def _seg_int(self, prep, i: int, a: float, b: float) -> float:
        """∫_a^b dξ / p_i(ξ) within segment i (Gauss–Legendre)."""
        if a == b:
            return 0.0
        tl, wl = prep["gl_l"]
        xi0 = prep["xl"][i]
        coef = prep["cl"][0][i]
        L = b - a
        acc = 0.0
        for t, w in zip(tl, wl):
            d = a + t * L - xi0
            p = 0.0
            for c in coef:
                p = p * d + c
            acc += w / p
        return acc * L

    def _G_raw(self, prep, x: float) -> float:
        """G(x) relative to G(x0) = G[0] of prep["G"]."""
        x0, xn = prep["x0"], prep["xn"]
        G = prep["G"]
        if x < x0 or x > xn:
            if self.extrapolation == "error":
                raise self._outside(x, x0, xn)
            end, i, k = (x0, 0, 0) if x < x0 else (xn, prep["nseg"] - 1, len(G) - 1)
            dxe = end - prep["xl"][i]
            a = self._poly1(prep, i, dxe, 0)
            d = x - end
            if self.extrapolation == "linear":
                b = self._poly1(prep, i, dxe, 1)
                z = b * d / a
                if abs(z) > 1e-12:
                    if z <= -1.0:
                        raise self.error(f"1/{self.name} extrapolated linearly has a pole before x = {fmt(x)}")
                    return float(G[k]) + math.log1p(z) / b
            return float(G[k]) + d / a
        if x != x:
            return math.nan
        j = min(bisect_right(prep["sx"], x) - 1, prep["nsub"] - 1)
        return float(G[j]) + self._seg_int(prep, prep["sseg"][j], prep["sx"][j], x)

    def recip_integral(self, x):
        """G(x) = ∫_0^x dξ / N(ξ) (1-D; scalar or array)."""
        prep = self._recip_prep()
        if isinstance(x, (int, float)):
            return self._G_raw(prep, float(x))
        xa = np.asarray(np.real(x), dtype=float)
        if xa.ndim == 0:
            return self._G_raw(prep, float(xa))
        return np.array([self._G_raw(prep, float(v)) for v in xa.ravel()]).reshape(xa.shape)

    def _H_scalar(self, phi: float) -> float:
        prep = self._recip_prep()
        if phi != phi:
            return math.nan
        G = prep["Gl"]
        inc = G[-1] > G[0]
        x0, xn = prep["x0"], prep["xn"]
        xl = prep["xl"]
        lo_g, hi_g = (G[0], G[-1]) if inc else (G[-1], G[0])
        if phi < lo_g or phi > hi_g:
            if self.extrapolation == "error":
                raise self.range_error(f"G = {fmt(phi)} is outside the range of the integral of 1/{self.name} over "
                                       f"the table [{fmt(lo_g)}, {fmt(hi_g)}] (extrapolation = \"error\")")
            left = (phi < G[0]) if inc else (phi > G[0])
            end, i, k = (x0, 0, 0) if left else (xn, prep["nseg"] - 1, len(G) - 1)
            dxe = end - xl[i]
            a = self._poly1(prep, i, dxe, 0)
            dg = phi - G[k]
            if self.extrapolation == "linear":
                b = self._poly1(prep, i, dxe, 1)
                if abs(b * dg) > 1e-12:
                    return end + a * math.expm1(b * dg) / b
            return end + a * dg
        # the sub-interval of the quadrature grid: G monotone at its points
        if inc:
            j = bisect_right(G, phi) - 1
        else:
            j = len(G) - 1 - bisect_right(G[::-1], phi)
        j = min(max(j, 0), prep["nsub"] - 1)
        i = prep["sseg"][j]
        a, b = prep["sx"][j], prep["sx"][j + 1]
        ga = G[j]
        # Newton from the cubic Hermite guess of x(G) (end slopes dx/dG = N), kept inside [a, b]
        gb = G[j + 1]
        dg = gb - ga
        if dg != 0:
            s_ = (phi - ga) / dg
            na, nb = self._poly1(prep, i, a - xl[i], 0), self._poly1(prep, i, b - xl[i], 0)
            s2, s3 = s_ * s_, s_ * s_ * s_
            x = (a * (2 * s3 - 3 * s2 + 1) + b * (-2 * s3 + 3 * s2)
                 + dg * (na * (s3 - 2 * s2 + s_) + nb * (s3 - s2)))
            x = min(max(x, a), b)
        else:
            x = (a + b) / 2
        for _ in range(60):
            r = ga + self._seg_int(prep, i, a, x) - phi
            n = self._poly1(prep, i, x - xl[i], 0)
            step = r * n
            xn_ = x - step
            if abs(step) <= 1e-8 * (b - a) and a <= xn_ <= b:
                return xn_                  # quadratic convergence: the next correction is below round-off
            if xn_ < a:
                xn_ = (a + x) / 2
            elif xn_ > b:
                xn_ = (b + x) / 2
            if abs(xn_ - x) <= 4e-16 * max(abs(x), abs(b - a)):
                return xn_
            x = xn_
        return x

    def recip_integral_inverse(self, phi):
        """G⁻¹(phi): the x with G(x) = phi (1-D; scalar or array)."""
        self._recip_prep()
        if isinstance(phi, (int, float)):
            return self._H_scalar(float(phi))
        pa = np.asarray(np.real(phi), dtype=float)
        if pa.ndim == 0:
            return self._H_scalar(float(pa))
        return np.array([self._H_scalar(float(v)) for v in pa.ravel()]).reshape(pa.shape)
