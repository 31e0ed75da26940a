"""RODAS4's step loop, a band LU and the lookup tables, compiled by numba (``njit``, cached).

The loop of :func:`advance` is the algorithm of :func:`hpsnet.analysis.numerics.rosenbrock.rodas4`
step for step: the same stages, error norm, controller (``rodas.f``'s, with Gustafsson's predictive
step), the same retries and the same dense-output vectors, on the fast path's split
``f = L·y + r(t, y_S)`` in the banded state order of :class:`~hpsnet.analysis.timedomain.problem.FastODE`.
The two differ only in round-off: ``L·y`` is a CSR loop here (BLAS ``dgemv`` there), the band LU is
LAPACK's ``dgbtf2``/``dgbtrs`` algorithm written out (LAPACK with OpenBLAS's kernels there), sums run
in order.  The loop is resumable: it runs until a given time, a full segment store or the end, and
keeps everything it needs in the arrays it is given.

A model's two kernels -- ``kf`` (r) and ``kj`` (the Jacobian's varying entries and ∂f/∂t) -- are
numba ``cfunc`` s of :mod:`hpsnet.analysis.numerics.rodas_compiled` (a generated module per model),
passed in as first-class functions of pointers: this module is compiled once (numba caches it next
to this file, or in the user's numba cache where that is not writable) and a model compiles only
its kernels.  A function that took a jitted function (a dispatcher) as an argument could not be
cached; one that takes a function *type* can.

Layout of the scalar state ``s`` (float64): the ``S_*`` indices below.  The lookup tables are one
float64 array ``tb``: ``tb[k]`` the offset of table k, then each table's header and data
(:func:`hpsnet.analysis.numerics.rodas_compiled.pack_tables` writes it; the ``T_*`` indices below);
the evaluators take the array or a pointer to it.
"""
import math

from numba import njit, types
from numba.extending import intrinsic

#: the compiler options of every function here (and of the kernels): machine code cached, IEEE
#: arithmetic (no fast-math), division by zero gives inf/NaN as numpy does (a NaN stage is retried smaller)
OPTIONS = {"cache": True, "error_model": "numpy"}
jit = njit(**OPTIONS)


@intrinsic
def address(typingctx, arr):
    """The data pointer of a contiguous array (what the kernels take)."""
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data
    return sig, codegen


# ----------------------------------------------------------------------------- RODAS4 (rodas.f, METH = 1)
GAMMA = 0.25
C1, C2, C3 = 0.386, 0.21, 0.63
GD0, GD1, GD2, GD3 = 0.25, -0.1043, 0.1035, -0.3620000000000023e-01
A21 = 1.544
A31, A32 = 0.9466785280815826, 0.2557011698983284
A41, A42, A43 = 3.314825187068521, 2.896124015972201, 0.9986419139977817
A51, A52, A53, A54 = 1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950
C21 = -5.6688
C31, C32 = -2.430093356833875, -0.2063599157091915
C41, C42, C43 = -0.1073529058151375, -9.594562251023355, -20.47028614809616
C51, C52, C53, C54 = 7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160
C61, C62, C63, C64, C65 = 8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054
D21, D22, D23, D24, D25 = 10.12623508344586, -7.487995877610167, -34.80091861555747, -7.992771707568823, 1.025137723295662
D31, D32, D33, D34, D35 = -0.6762803392801253, 6.087714651680015, 16.43084320892478, 24.76722511418386, -6.594389125716872

# ----------------------------------------------------------------------------- the scalar state s
S_T, S_H, S_HACC, S_ERRACC, S_NACC, S_REJECT, S_LAST = 0, 1, 2, 3, 4, 5, 6
S_STEPS, S_NFEV, S_NJEV, S_TEND, S_HMAX, S_RTOL, S_T0, S_K = 7, 8, 9, 10, 11, 12, 13, 14
S_SIZE = 16

#: what :func:`advance` returns
RUNNING, DONE, FULL, UNDERFLOW, NONFINITE = 0, 1, 2, 3, 4


# ----------------------------------------------------------------------------- f, J and the band LU
@jit
def rhs(t, t0, y, out, m, r, v):
    """f(t + t0, y) = L·y + r(t + t0, y_S) into ``out`` (``m``: the model tuple, see :func:`advance`;
    t0 shifts the time as the FMU's communication steps do)."""
    Lp, Li, Lx, S, rrows, cf, tb, kf = m[0], m[1], m[2], m[3], m[4], m[6], m[8], m[9]
    n = y.size
    for i in range(n):
        acc = 0.0
        for k in range(Lp[i], Lp[i + 1]):
            acc += Lx[k] * y[Li[k]]
        out[i] = acc
    v[0] = t + t0
    for j in range(S.size):
        v[j + 1] = y[S[j]]
    kf(address(v), address(cf), address(tb), address(r))
    for j in range(rrows.size):
        out[rrows[j]] += r[j]


@jit
def jacobian(t, t0, y, ft, jv, ftv, m, v):
    """The state-dependent Jacobian entries at (t + t0, y) into ``jv``, ∂f/∂t into ``ft`` (dense)."""
    S, ftrows, cj, tb, kj = m[3], m[5], m[7], m[8], m[10]
    v[0] = t + t0
    for j in range(S.size):
        v[j + 1] = y[S[j]]
    kj(address(v), address(cj), address(tb), address(jv), address(ftv))
    for i in range(ft.size):
        ft[i] = 0.0
    for j in range(ftrows.size):
        ft[ftrows[j]] = ftv[j]


@jit
def band_factor(ab, tmpl, pos_v, jv, fac, kl, ku, piv):
    """LU (partial pivoting) of fac·I − J in LAPACK band storage (``ab`` flat, column-major, leading
    dimension 2·kl + ku + 1): the constant entries from ``tmpl``, the varying ones −jv at ``pos_v``.
    LAPACK's ``dgbtf2``, unblocked as ``dgbtrf`` runs it for kl below its block size.  False if singular."""
    ld = 2 * kl + ku + 1
    n = piv.size
    for i in range(ab.size):
        ab[i] = tmpl[i]
    for j in range(pos_v.size):
        ab[pos_v[j]] = -jv[j]
    kv = ku + kl
    for j in range(n):
        ab[kv + j * ld] += fac
    ok = True
    ju = 0
    for j in range(n):
        if j + kv < n:                       # the fill-in of column j + kv starts at zero
            for i in range(kl):
                ab[i + (j + kv) * ld] = 0.0
        km = min(kl, n - 1 - j)
        jp = 0
        big = abs(ab[kv + j * ld])
        for i in range(1, km + 1):
            a = abs(ab[kv + i + j * ld])
            if a > big:
                big, jp = a, i
        piv[j] = j + jp
        if ab[kv + jp + j * ld] == 0.0:
            ok = False
            continue
        ju = max(ju, min(j + ku + jp, n - 1))
        if jp != 0:
            for k in range(ju - j + 1):
                p, q = kv + jp - k + (j + k) * ld, kv - k + (j + k) * ld
                ab[p], ab[q] = ab[q], ab[p]
        if km > 0:
            rp = 1.0 / ab[kv + j * ld]
            for i in range(1, km + 1):
                ab[kv + i + j * ld] *= rp
            for k in range(1, ju - j + 1):
                a = ab[kv - k + (j + k) * ld]
                if a != 0.0:
                    for i in range(1, km + 1):
                        ab[kv + i - k + (j + k) * ld] -= ab[kv + i + j * ld] * a
    return ok


@jit
def band_solve(ab, kl, ku, piv, b):
    """x with (fac·I − J)·x = b from :func:`band_factor`'s LU, overwriting ``b`` (LAPACK's ``dgbtrs``)."""
    ld = 2 * kl + ku + 1
    kv = ku + kl
    n = b.size
    for j in range(n - 1):
        lm = min(kl, n - 1 - j)
        p = piv[j]
        if p != j:
            b[p], b[j] = b[j], b[p]
        bj = b[j]
        if bj != 0.0:
            for i in range(1, lm + 1):
                b[j + i] -= bj * ab[kv + i + j * ld]
    for j in range(n - 1, -1, -1):
        if b[j] != 0.0:
            b[j] /= ab[kv + j * ld]
            tj = b[j]
            for i in range(j - 1, max(0, j - kv) - 1, -1):
                b[i] -= tj * ab[kv + i - j + j * ld]


# ----------------------------------------------------------------------------- one step
@jit
def stages(t, t0, h, y, f0, ft, K, ya, yn, w, m, r, v):
    """One RODAS4 attempt (the LU factorised for h): the stages into K (rows 0..5) and
    y_new = y6 + K5 into ``yn``; the order of the operations as :func:`~.rosenbrock._stages`."""
    ab, kl, ku, piv = w[0], w[1], w[2], w[3]
    n = y.size
    ih = 1.0 / h
    for i in range(n):
        K[0, i] = ft[i] * (h * GD0) + f0[i]
    band_solve(ab, kl, ku, piv, K[0])
    for i in range(n):
        ya[i] = A21 * K[0, i] + y[i]
    rhs(t + C1 * h, t0, ya, K[1], m, r, v)
    c1, g1 = C21 * ih, h * GD1
    for i in range(n):
        K[1, i] += c1 * K[0, i] + g1 * ft[i]
    band_solve(ab, kl, ku, piv, K[1])
    for i in range(n):
        ya[i] = A31 * K[0, i] + A32 * K[1, i] + y[i]
    rhs(t + C2 * h, t0, ya, K[2], m, r, v)
    c1, c2, g2 = C31 * ih, C32 * ih, h * GD2
    for i in range(n):
        K[2, i] += c1 * K[0, i] + c2 * K[1, i] + g2 * ft[i]
    band_solve(ab, kl, ku, piv, K[2])
    for i in range(n):
        ya[i] = A41 * K[0, i] + A42 * K[1, i] + A43 * K[2, i] + y[i]
    rhs(t + C3 * h, t0, ya, K[3], m, r, v)
    c1, c2, c3, g3 = C41 * ih, C42 * ih, C43 * ih, h * GD3
    for i in range(n):
        K[3, i] += c1 * K[0, i] + c2 * K[1, i] + c3 * K[2, i] + g3 * ft[i]
    band_solve(ab, kl, ku, piv, K[3])
    for i in range(n):
        ya[i] = A51 * K[0, i] + A52 * K[1, i] + A53 * K[2, i] + A54 * K[3, i] + y[i]      # y5
    rhs(t + h, t0, ya, K[4], m, r, v)
    c1, c2, c3, c4 = C51 * ih, C52 * ih, C53 * ih, C54 * ih
    for i in range(n):
        K[4, i] += c1 * K[0, i] + c2 * K[1, i] + c3 * K[2, i] + c4 * K[3, i]
    band_solve(ab, kl, ku, piv, K[4])
    for i in range(n):
        ya[i] += K[4, i]                                                                  # y6
    rhs(t + h, t0, ya, K[5], m, r, v)
    c1, c2, c3, c4, c5 = C61 * ih, C62 * ih, C63 * ih, C64 * ih, C65 * ih
    for i in range(n):
        K[5, i] += c1 * K[0, i] + c2 * K[1, i] + c3 * K[2, i] + c4 * K[3, i] + c5 * K[4, i]
    band_solve(ab, kl, ku, piv, K[5])
    for i in range(n):
        yn[i] = ya[i] + K[5, i]


@jit
def error_norm(K5, absy, yn, absn, atol, rtol):
    """RMS of K5 over atol + rtol·max(|y|, |y_new|) (|y_new| into ``absn``)."""
    n = K5.size
    acc = 0.0
    for i in range(n):
        absn[i] = abs(yn[i])
        q = K5[i] / (max(absy[i], absn[i]) * rtol + atol[i])
        acc += q * q
    return math.sqrt(acc / n)


@jit
def accepted_step(s, err, h):
    """The controller after an accepted step (``rodas.f``, Gustafsson): the next h into s."""
    fac = max(1.0 / 6.0, min(5.0, err ** 0.25 / 0.9))
    hnew = h / fac
    s[S_NACC] += 1.0
    if s[S_NACC] > 1.0:
        fg = (s[S_HACC] / h) * (err * err / s[S_ERRACC]) ** 0.25 / 0.9
        fg = max(1.0 / 6.0, min(5.0, fg))
        fac = max(fac, fg)
        hnew = h / fac
    s[S_HACC], s[S_ERRACC] = h, max(1e-2, err)
    hnew = min(hnew, s[S_HMAX])
    if s[S_REJECT] != 0.0:
        hnew = min(hnew, h)
    s[S_REJECT] = 0.0
    s[S_H] = hnew


@jit
def keep_step(s, t, h, yn, K, T, H, Y, D):
    """Record the accepted step k: (t, h), y_new and its dense-output vectors d2, d3."""
    k = int(s[S_K])
    n = yn.size
    T[k] = t
    H[k] = h
    for i in range(n):
        Y[k + 1, i] = yn[i]
        D[k, 0, i] = D21 * K[0, i] + D22 * K[1, i] + D23 * K[2, i] + D24 * K[3, i] + D25 * K[4, i]
        D[k, 1, i] = D31 * K[0, i] + D32 * K[1, i] + D33 * K[2, i] + D34 * K[3, i] + D35 * K[4, i]
    s[S_K] = k + 1


# ----------------------------------------------------------------------------- the loop
@jit
def start(s, y, f0, ft, m, w, v, r, jv, ftv):
    """f and J at the initial state (t = 0)."""
    rhs(s[S_T], s[S_T0], y, f0, m, r, v)
    jacobian(s[S_T], s[S_T0], y, ft, jv, ftv, m, v)
    s[S_NFEV] += 1.0
    s[S_NJEV] += 1.0


@jit
def advance(t_stop, s, y, f0, ft, K, ya, yn, absy, absn, atol, m, w, v, r, jv, ftv, T, H, Y, D):
    """Steps until t ≥ ``t_stop`` (RUNNING), the end (DONE), a full store (FULL), a step size
    underflow (UNDERFLOW) or a non-finite f at an accepted state (NONFINITE).

    ``m`` = (Lp, Li, Lx, S, rrows, ftrows, cf, cj, tb, kf, kj): L in CSR, the states the kernels read, the
    rows r and ∂f/∂t fill, the kernels' constants, the tables and the kernels (cfuncs); ``w`` = (ab, kl, ku, piv, tmpl, pos_v): the
    band LU's work array, bandwidths, pivots, constant entries and the positions of the varying ones."""
    ab, kl, ku, piv, tmpl, pos_v = w[0], w[1], w[2], w[3], w[4], w[5]
    t_end, t0, rtol = s[S_TEND], s[S_T0], s[S_RTOL]
    n = y.size
    while True:
        if int(s[S_K]) >= T.size:
            return FULL
        t, h = s[S_T], s[S_H]
        if s[S_REJECT] == 0.0 and t + 1.0001 * h >= t_end:
            h = s[S_H] = t_end - t
            s[S_LAST] = 1.0
        if h <= 1e-14 * max(t, 1e-3):
            return UNDERFLOW
        if not band_factor(ab, tmpl, pos_v, jv, 1.0 / (h * GAMMA), kl, ku, piv):
            s[S_H] = h * 0.5
            s[S_REJECT], s[S_LAST] = 1.0, 0.0
            continue
        stages(t, t0, h, y, f0, ft, K, ya, yn, w, m, r, v)
        s[S_NFEV] += 5.0
        err = error_norm(K[5], absy, yn, absn, atol, rtol)
        if not math.isfinite(err):
            for i in range(6):
                for j in range(n):
                    K[i, j] = 0.0
            s[S_H] = h * 0.2
            s[S_REJECT], s[S_LAST] = 1.0, 0.0
            continue
        if err > 1.0:
            s[S_REJECT], s[S_LAST] = 1.0, 0.0
            s[S_H] = h / max(1.0 / 6.0, min(5.0, err ** 0.25 / 0.9))
            continue
        last = s[S_LAST] != 0.0
        accepted_step(s, err, h)
        keep_step(s, t, h, yn, K, T, H, Y, D)
        s[S_STEPS] += 1.0
        t = t_end if last else t + h
        s[S_T] = t
        for i in range(n):
            y[i] = yn[i]
            absy[i] = absn[i]
        if last:
            return DONE
        rhs(t, t0, y, f0, m, r, v)
        s[S_NFEV] += 1.0
        total = 0.0
        for i in range(n):
            total += f0[i]
        if not math.isfinite(total):
            return NONFINITE
        jacobian(t, t0, y, ft, jv, ftv, m, v)
        s[S_NJEV] += 1.0
        if t >= t_stop:
            return RUNNING


# ----------------------------------------------------------------------------- lookup tables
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
