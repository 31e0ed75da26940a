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

Layout of the scalar state ``s`` (float64): the ``S_*`` indices below.  The lookup tables the
kernels call are :mod:`hpsnet.analysis.numerics.tables_nb`.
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
