"""Lookup tables (:mod:`hpsnet.core.tables`) evaluated in compiled code: numba ``njit`` (cached) twins of
``Table.ev``, ``Table.ev2``, ``Table.recip_integral`` and ``Table.recip_integral_inverse``, the same
operations in the same order (equal to the last bit; tests/test_compiled.py).

A model's kernels (:mod:`hpsnet.analysis.numerics.rodas_compiled`) call them on one float64 array
``tb`` (or a pointer to it): ``tb[k]`` the offset of table k, then each table's header (the ``T_*``
indices below) and data -- 1-D the breakpoints and the polynomial coefficients of every derivative
order, with the reciprocal integral's Gauss-Legendre rule, sub-grid and G where the kernels use it;
2-D both axes and the Hermite patches (:func:`hpsnet.analysis.numerics.rodas_compiled.pack_tables`
writes it).  Outside a table with ``extrapolation = "error"`` they return NaN (the step is retried
smaller; the failure's diagnosis re-evaluates in Python, where the table says what is outside).
"""
import math

from numba import njit

jit = njit(cache=True, error_model="numpy")


# a table's header in tb (offsets relative to the table's start o = int(tb[k]))
T_KIND, T_EXT, T_N1, T_N2, T_AUX, T_X, T_C, T_R = 0, 1, 2, 3, 4, 5, 6, 7
T_HEADER = 8
EXT_HOLD, EXT_LINEAR, EXT_ERROR = 0.0, 1.0, 2.0


@jit
def _segment(tb, xo, nseg, x):
    """bisect_right(breakpoints, x) − 1, at most nseg − 1 (the breakpoints at tb[xo:xo + nseg + 1])."""
    lo, hi = 0, nseg + 1
    while lo < hi:
        mid = (lo + hi) // 2
        if x < tb[xo + mid]:
            hi = mid
        else:
            lo = mid + 1
    return min(lo - 1, nseg - 1)


@jit
def _poly(tb, o, i, dx, nu):
    """Horner of segment i's polynomial, derivative order nu (0 beyond the degree)."""
    ncoef = int(tb[o + T_N2])
    if nu >= ncoef:
        return 0.0
    nseg = int(tb[o + T_N1])
    base = o + int(tb[o + T_C])
    for d in range(nu):                       # coefs[d] has ncoef - d rows of nseg
        base += (ncoef - d) * nseg
    acc = 0.0
    for row in range(ncoef - nu):
        acc = acc * dx + tb[base + row * nseg + i]
    return acc


@jit
def tab_ev(tb, k, x, nu):
    """d^nu N/dx^nu at x of 1-D table k (as ``Table.ev``; outside with extrapolation "error": NaN)."""
    o = int(tb[k])
    nseg = int(tb[o + T_N1])
    xo = o + int(tb[o + T_X])
    x0, xn = tb[xo], tb[xo + nseg]
    if x < x0 or x > xn:
        ext = tb[o + T_EXT]
        if ext == EXT_ERROR:
            return math.nan
        if x < x0:
            end, i = x0, 0
        else:
            end, i = xn, nseg - 1
        dxe = end - tb[xo + i]
        if ext == EXT_HOLD:
            return _poly(tb, o, i, dxe, 0) if nu == 0 else 0.0
        if nu == 0:
            return _poly(tb, o, i, dxe, 0) + (x - end) * _poly(tb, o, i, dxe, 1)
        return _poly(tb, o, i, dxe, 1) if nu == 1 else 0.0
    if x != x:
        return math.nan
    i = _segment(tb, xo, nseg, x)
    return _poly(tb, o, i, x - tb[xo + i], nu)


@jit
def _hermite(s, h, nu, linear):
    """The Hermite cell weights at s (as ``tables._hermite_s``): (value left, value right, slope
    left, slope right)."""
    if linear:
        if nu == 0:
            return 1.0 - s, s, 0.0, 0.0
        if nu == 1:
            return -1.0 / h, 1.0 / h, 0.0, 0.0
        return 0.0, 0.0, 0.0, 0.0
    s2 = s * s
    if nu == 0:
        return 2 * s2 * s - 3 * s2 + 1, -2 * s2 * s + 3 * s2, h * (s2 * s - 2 * s2 + s), h * (s2 * s - s2)
    if nu == 1:
        return (6 * s2 - 6 * s) / h, (-6 * s2 + 6 * s) / h, 3 * s2 - 4 * s + 1, 3 * s2 - 2 * s
    if nu == 2:
        h2 = h * h
        return (12 * s - 6) / h2, (-12 * s + 6) / h2, (6 * s - 4) / h, (6 * s - 2) / h
    if nu == 3:
        h3 = h * h * h
        h2 = h * h
        return 12 / h3, -12 / h3, 6 / h2, 6 / h2
    return 0.0, 0.0, 0.0, 0.0


@jit
def _basis(tb, po, npt, v, nu, linear, ext):
    """(cell, its 4 weights) of one axis at v (as ``Table._basis``, scalar); NaN weights outside
    with extrapolation "error"."""
    lo_v, hi_v = tb[po], tb[po + npt - 1]
    ncell = npt - 1
    if v < lo_v or v > hi_v:
        if ext == EXT_ERROR:
            return 0, (math.nan, math.nan, math.nan, math.nan)
        end = lo_v if v < lo_v else hi_v
        i = 0 if v < lo_v else ncell - 1
        h = tb[po + i + 1] - tb[po + i]
        s = (end - tb[po + i]) / h
        if ext == EXT_HOLD:
            return i, (_hermite(s, h, 0, linear) if nu == 0 else (0.0, 0.0, 0.0, 0.0))
        if nu >= 2:
            return i, (0.0, 0.0, 0.0, 0.0)
        b1 = _hermite(s, h, 1, linear)
        if nu == 1:
            return i, b1
        b0 = _hermite(s, h, 0, linear)
        d = v - end
        return i, (b0[0] + d * b1[0], b0[1] + d * b1[1], b0[2] + d * b1[2], b0[3] + d * b1[3])
    i = _segment(tb, po, ncell, v)
    h = tb[po + i + 1] - tb[po + i]
    return i, _hermite((v - tb[po + i]) / h, h, nu, linear)


@jit
def tab_ev2(tb, k, x, y, nux, nuy):
    """∂^(nux+nuy) N/∂x^nux ∂x2^nuy at (x, x2) of 2-D table k (as ``Table.ev2``)."""
    if x != x or y != y:
        return math.nan
    o = int(tb[k])
    nx, ny = int(tb[o + T_N1]), int(tb[o + T_N2])
    linear = tb[o + T_AUX] != 0.0
    ext = tb[o + T_EXT]
    px = o + int(tb[o + T_X])
    py = px + nx
    pa = o + int(tb[o + T_C])
    i, bx = _basis(tb, px, nx, x, nux, linear, ext)
    j, by = _basis(tb, py, ny, y, nuy, linear, ext)
    acc = 0.0
    for rr in range(4):
        wr = bx[rr]
        if wr == 0.0:
            continue
        ii = i + (rr & 1)
        for cc in range(4):
            wc = by[cc]
            if wc != 0.0:                     # A[row kind, col kind, i, j], shape (2, 2, nx, ny)
                acc += wr * wc * tb[pa + (((rr >> 1) * 2 + (cc >> 1)) * nx + ii) * ny + j + (cc & 1)]
    return acc


@jit
def _seg_int(tb, o, i, a, b):
    """∫_a^b dξ/p_i(ξ) in segment i (Gauss–Legendre, as ``Table._seg_int``)."""
    if a == b:
        return 0.0
    nseg, ncoef = int(tb[o + T_N1]), int(tb[o + T_N2])
    xi0 = tb[o + int(tb[o + T_X]) + i]
    base = o + int(tb[o + T_C])
    ro = o + int(tb[o + T_R])
    ngl = int(tb[ro])
    L = b - a
    acc = 0.0
    for q in range(ngl):
        d = a + tb[ro + 1 + q] * L - xi0
        p = 0.0
        for row in range(ncoef):
            p = p * d + tb[base + row * nseg + i]
        acc += tb[ro + 1 + ngl + q] / p
    return acc * L


@jit
def tab_recip(tb, k, x):
    """G(x) = ∫_0^x dξ/N(ξ) of 1-D table k (as ``Table.recip_integral``); NaN where it raises."""
    o = int(tb[k])
    nseg = int(tb[o + T_N1])
    xo = o + int(tb[o + T_X])
    ro = o + int(tb[o + T_R])
    ngl = int(tb[ro])
    nsub = int(tb[ro + 1 + 2 * ngl])
    sx = ro + 2 + 2 * ngl                     # nsub + 1 sub-grid points, then nsub segments, then nsub + 1 G
    sseg = sx + nsub + 1
    G = sseg + nsub
    x0, xn = tb[xo], tb[xo + nseg]
    if x < x0 or x > xn:
        ext = tb[o + T_EXT]
        if ext == EXT_ERROR:
            return math.nan
        if x < x0:
            end, i, kk = x0, 0, 0
        else:
            end, i, kk = xn, nseg - 1, nsub
        dxe = end - tb[xo + i]
        a = _poly(tb, o, i, dxe, 0)
        d = x - end
        if ext == EXT_LINEAR:
            b = _poly(tb, o, i, dxe, 1)
            z = b * d / a
            if abs(z) > 1e-12:
                if z <= -1.0:
                    return math.nan
                return tb[G + kk] + math.log1p(z) / b
        return tb[G + kk] + d / a
    if x != x:
        return math.nan
    j = _segment(tb, sx, nsub, x)
    return tb[G + j] + _seg_int(tb, o, int(tb[sseg + j]), tb[sx + j], x)


@jit
def tab_recip_inv(tb, k, phi):
    """G⁻¹(phi) of 1-D table k (as ``Table.recip_integral_inverse``: Newton from a Hermite guess)."""
    if phi != phi:
        return math.nan
    o = int(tb[k])
    nseg = int(tb[o + T_N1])
    xo = o + int(tb[o + T_X])
    ro = o + int(tb[o + T_R])
    ngl = int(tb[ro])
    nsub = int(tb[ro + 1 + 2 * ngl])
    sx = ro + 2 + 2 * ngl
    sseg = sx + nsub + 1
    G = sseg + nsub
    inc = tb[G + nsub] > tb[G]
    lo_g, hi_g = (tb[G], tb[G + nsub]) if inc else (tb[G + nsub], tb[G])
    if phi < lo_g or phi > hi_g:
        ext = tb[o + T_EXT]
        if ext == EXT_ERROR:
            return math.nan
        left = (phi < tb[G]) if inc else (phi > tb[G])
        if left:
            end, i, kk = tb[xo], 0, 0
        else:
            end, i, kk = tb[xo + nseg], nseg - 1, nsub
        dxe = end - tb[xo + i]
        a = _poly(tb, o, i, dxe, 0)
        dg = phi - tb[G + kk]
        if ext == EXT_LINEAR:
            b = _poly(tb, o, i, dxe, 1)
            if abs(b * dg) > 1e-12:
                return end + a * math.expm1(b * dg) / b
        return end + a * dg
    return _recip_newton(tb, o, xo, sx, sseg, G, nsub, inc, phi)


@jit
def _recip_newton(tb, o, xo, sx, sseg, G, nsub, inc, phi):
    """The sub-interval holding phi and Newton inside it (``Table._H_scalar``)."""
    if inc:
        j = _segment(tb, G, nsub, phi)
    else:                                     # len(G) - 1 - bisect_right(G[::-1], phi)
        lo, hi = 0, nsub + 1
        while lo < hi:
            mid = (lo + hi) // 2
            if phi < tb[G + nsub - mid]:
                hi = mid
            else:
                lo = mid + 1
        j = nsub - lo
    j = min(max(j, 0), nsub - 1)
    i = int(tb[sseg + j])
    a, b = tb[sx + j], tb[sx + j + 1]
    ga, gb = tb[G + j], tb[G + j + 1]
    xi = tb[xo + i]
    dg = gb - ga
    if dg != 0:
        s_ = (phi - ga) / dg
        na, nb = _poly(tb, o, i, a - xi, 0), _poly(tb, o, i, b - xi, 0)
        s2, s3 = s_ * s_, s_ * s_ * s_
        x = (a * (2 * s3 - 3 * s2 + 1) + b * (-2 * s3 + 3 * s2)
             + dg * (na * (s3 - 2 * s2 + s_) + nb * (s3 - s2)))
        x = min(max(x, a), b)
    else:
        x = (a + b) / 2
    for _ in range(60):
        r = ga + _seg_int(tb, o, i, a, x) - phi
        nn = _poly(tb, o, i, x - xi, 0)
        step = r * nn
        xn_ = x - step
        if abs(step) <= 1e-8 * (b - a) and a <= xn_ <= b:
            return xn_
        if xn_ < a:
            xn_ = (a + x) / 2
        elif xn_ > b:
            xn_ = (b + x) / 2
        if abs(xn_ - x) <= 4e-16 * max(abs(x), abs(b - a)):
            return xn_
        x = xn_
    return x
