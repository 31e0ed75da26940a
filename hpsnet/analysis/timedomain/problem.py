"""The numeric problem: right-hand side, Jacobian and outputs at one parameter vector.

:class:`Problem` evaluates the compiled system (:mod:`hpsnet.analysis.timedomain.compile`):
``rhs(t, y)`` and its sparse analytic Jacobian ``jac(t, y)`` for the scipy
solvers, the inner Newton solve of an index-1 DAE's algebraic unknowns
(``solve_z``; a failure raises :class:`InnerFailure`), the output columns, and,
for an explicit ODE with diagonal A, the fast path ``f = L·y + r(t, y_S)``.
A configuration-dependent mass matrix (``ct.a_state``: a variable-ratio gear with inertia on its
eliminated node) is factorised per call (sparse LU of A(t, y), reused while (t, y) is unchanged)
and the Jacobian is ``df/dy = −A⁻¹(b_y + ∂(A·ẏ_d)/∂y)`` with ∂(A·ẏ_d)/∂y generated from the symbols.

:class:`FastODE` is that fast path as the ``ode`` of the RODAS4 integrator
(:mod:`hpsnet.analysis.numerics.rosenbrock`): the exact Jacobian (constant entries once, ≈ 20
varying ones per step) and ∂f/∂t, and the LU of (1/(hγ))·I − J as a LAPACK band
factorisation in the reverse-Cuthill-McKee order of the Jacobian pattern
(half-bandwidths 10 for 105 states).
"""
from __future__ import annotations

import numpy as np

from hpsnet.core.errors import ModelError


class Problem:
    """The numeric right-hand side and Jacobian at one parameter vector.

    ``ct``: the :class:`~hpsnet.analysis.timedomain.compile.CompiledTime` (``CompiledTime.problem(p)``
    makes one); ``p``: the parameter vector, in the order of ``ct.params``.
    """

    def __init__(self, ct, p: np.ndarray):
        # scipy.sparse is imported only off the fast path (it costs ~0.15 s of a warm ``simulate``):
        # ``Ainv`` and the Jacobian's top block are built on first use
        self.ct = ct
        self.p = p
        self.n = len(ct.states)
        self.nm = ct.n_mech
        self.na = len(ct.algebraic)
        self._b = ct._fn("td_b")
        self._jac = ct._fn("td_jac")
        if self.na:
            self._g = ct._fn("td_g")
        self._pl = [float(v) for v in p]
        nd = self.n - self.nm
        #: A depends on the configuration: factorised per call (rhs, jac), see _solve_A
        self.a_state = bool(getattr(ct, "a_state", False))
        self._Ainv = None
        if self.a_state:
            self._dinv = None
            self._A_at = None
        else:
            Ad = ct.dense("A", ct._fn("td_A")(self._pl)[0])
            if Ad.shape != (nd, nd):  # pragma: no cover - guarded at derivation
                raise ModelError("internal: A has the wrong shape")
            if ct.a_diagonal:
                dg = np.diagonal(Ad).copy()
                if np.any(dg == 0):
                    raise ModelError("a zero mass, capacitance or inductance at these parameter values", file=ct.file)
                self._dinv = 1.0 / dg
            else:
                if np.linalg.matrix_rank(Ad) < nd:
                    raise ModelError("the mass/capacitance matrix is singular at these parameter values", file=ct.file)
                Ai = np.linalg.inv(Ad)
                Ai[np.abs(Ai) < 1e-300] = 0.0
                self._Ainv_dense = Ai
                self._dinv = None
        self.z = np.zeros(self.na)
        #: what the steady start pinned and how it was solved (set by initial_state)
        self.initial_report = None
        self.nfev = 0
        self.njev = 0
        self.nnewton = 0
        self._top_block = False
        self._ode_python = self._ode_compiled = None
        # fast path (explicit ODE, diagonal A): hoisted plain-float kernels, see _fast_kernels
        self.fast = "td_fk" in ct.sources and not self.na
        if self.fast:
            pt = ct.patterns
            self._fk = ct._fn("td_fk")(self._pl)
            self._jk = ct._fn("td_jk")(self._pl)
            self._jc = ct._fn("td_jc")(self._pl)(())[0]
            self._jrows = np.concatenate([pt["f_y_const"][0], pt["f_y_var"][0]])
            self._jcols = np.concatenate([pt["f_y_const"][1], pt["f_y_var"][1]])
            self._L = np.zeros((self.n, self.n))
            self._L[pt["f_y_const"]] = self._jc
            self._rrows = pt["f_r"]
            self._ftrows = pt["f_t"]
            self._S = pt["f_S"]

    def python_ode(self) -> "FastODE":
        """The fast path as :class:`FastODE` (numpy and LAPACK), built once."""
        if self._ode_python is None:
            self._ode_python = FastODE(self)
        return self._ode_python

    def compiled_ode(self):
        """The fast path as compiled code (:func:`compiled_ode`, numba), built once (a failure too: it
        is raised again, not retried)."""
        if self._ode_compiled is None:
            try:
                self._ode_compiled = compiled_ode(self)
            except Exception as exc:
                self._ode_compiled = exc
                raise
        if isinstance(self._ode_compiled, Exception):
            raise self._ode_compiled
        return self._ode_compiled

    @property
    def Ainv(self):
        """A⁻¹ as a sparse matrix (``None`` when A depends on the state), built on first use."""
        if self._Ainv is None and not self.a_state:
            import scipy.sparse as sps

            self._Ainv = sps.diags(self._dinv).tocsc() if self._dinv is not None else sps.csc_matrix(self._Ainv_dense)
        return self._Ainv

    @property
    def _top(self):
        """The Jacobian's rows of the positions, [0 I 0] (sparse; ``None`` without DOFs)."""
        if self._top_block is False:
            import scipy.sparse as sps

            self._top_block = sps.hstack([sps.csc_matrix((self.nm, self.nm)), sps.identity(self.nm, format="csc"),
                                          sps.csc_matrix((self.nm, self.n - 2 * self.nm))]) if self.nm else None
        return self._top_block

    # -- fast path: f = L·y + r(t, y_S), its Jacobian entries and ∂f/∂t --------------------
    def f_fast(self, t, y):
        """f(t, y) (NaNs outside a function's domain)."""
        self.nfev += 1
        f = self._L @ y
        try:
            r = self._fk([float(t)] + y[self._S].tolist())[0]
        except (ValueError, OverflowError, ZeroDivisionError):
            return np.full(self.n, np.nan)
        f[self._rrows] += r
        return f

    def jac_entries(self, t, y):
        """(values aligned with ``(_jrows, _jcols)``, ∂f/∂t as a dense vector)."""
        self.njev += 1
        jv, ftv = self._jk([float(t)] + y[self._S].tolist())
        ft = np.zeros(self.n)
        ft[self._ftrows] = ftv
        return np.concatenate([self._jc, jv]), ft

    # -- the algebraic part -------------------------------------------------------
    def solve_z(self, t, y, z0=None):
        if not self.na:
            return self.z
        z = (self.z if z0 is None else z0).copy()
        args_head = self._pl + [float(t)] + y.tolist()
        for it in range(50):
            g, gz = self._g(args_head + z.tolist())
            g = g[:, 0]
            Gz = self.ct.dense("g_z", gz)
            self.nnewton += 1
            try:
                dz = np.linalg.solve(Gz, -g)
            except np.linalg.LinAlgError:
                raise InnerFailure(t, "the algebraic equations are singular (index > 1) at this state") from None
            lam = 1.0
            g0 = np.linalg.norm(g)
            while True:
                zn = z + lam * dz
                try:
                    gn = self._g(args_head + zn.tolist())[0][:, 0]
                except (ValueError, OverflowError, ZeroDivisionError):
                    gn = np.full(self.na, np.nan)
                if np.all(np.isfinite(gn)) and (np.linalg.norm(gn) <= (1 - 1e-4 * lam) * g0 or lam < 1e-3):
                    break
                lam *= 0.5
                if lam < 1e-8:
                    break
            z = zn
            if np.all(np.abs(lam * dz) <= 1e-12 * np.maximum(np.abs(z), 1.0) + 1e-300) or np.linalg.norm(gn) == 0:
                self.z = z
                return z
        if np.all(np.isfinite(z)) and np.linalg.norm(gn) <= 1e-9 * max(1.0, g0):
            self.z = z
            return z
        raise InnerFailure(t, f"the algebraic equations did not converge (unknowns {', '.join(self.ct.algebraic)})")

    # -- f and its Jacobian ---------------------------------------------------------
    def rhs(self, t, y):
        if self.fast:
            return self.f_fast(t, y)
        self.nfev += 1
        try:
            z = self.solve_z(t, y)
            b = self._b(self._pl + [float(t)] + y.tolist() + z.tolist())[0][:, 0]
        except (ValueError, OverflowError, ZeroDivisionError):
            return np.full(self.n, np.nan)   # outside the domain of a function: the solver retries a smaller step
        if self.a_state:
            try:
                fd = -self._lu_A(t, y, z).solve(b)
            except (ValueError, OverflowError, ZeroDivisionError, RuntimeError):
                return np.full(self.n, np.nan)
        elif self._dinv is not None:
            fd = -self._dinv * b
        else:
            fd = -(self.Ainv @ b)
        return np.concatenate([y[self.nm:2 * self.nm], fd])

    def _lu_A(self, t, y, z):
        """The sparse LU of A(t, y) (configuration-dependent inertia), reused while (t, y) is unchanged."""
        from scipy.sparse.linalg import splu

        key = (float(t), y.tobytes())
        if self._A_at is not None and self._A_at[0] == key:
            return self._A_at[1]
        vals = self.ct._fn("td_A")(self._pl + [float(t)] + y.tolist() + z.tolist())[0]
        A = self.ct._sparse("A", vals).tocsc()
        try:
            lu = splu(A)
        except RuntimeError:
            raise ModelError(f"the mass matrix is singular in the configuration reached at t = {float(t):.6g} s",
                             file=self.ct.file) from None
        self._A_at = (key, lu)
        return lu

    def jac(self, t, y):
        import scipy.sparse as sps

        self.njev += 1
        z = self.solve_z(t, y)
        by, bz, gy, gz = self._jac(self._pl + [float(t)] + y.tolist() + z.tolist())
        Jb = self.ct._sparse("b_y", by)
        if self.na:
            Bz = self.ct._sparse("b_z", bz)
            Gy = self.ct._sparse("g_y", gy)
            Gz = self.ct.dense("g_z", gz)
            dzdy = -np.linalg.solve(Gz, Gy.toarray())
            Jb = Jb + sps.csc_matrix(Bz @ dzdy)
        if self.a_state:
            # A(y)·ẏ_d = −b: ∂ẏ_d/∂y = −A⁻¹(b_y + ∂(A·ẏ_d)/∂y) at the current ẏ_d (dz/dy enters only
            # through b: A depends on the DOF displacements alone)
            head = self._pl + [float(t)] + y.tolist() + z.tolist()
            b = self._b(head)[0][:, 0]
            lu = self._lu_A(t, y, z)
            fd = -lu.solve(b)
            Ay = self.ct._sparse("A_y", self.ct._fn("td_Ay")(head + fd.tolist())[0])
            bottom = sps.csc_matrix(-lu.solve((Jb + Ay).toarray()))
        else:
            bottom = -(self.Ainv @ Jb)
        if self._top is not None:
            return sps.vstack([self._top, bottom]).tocsc()
        return sps.csc_matrix(bottom)

    def outputs(self, t, Y, Z=None):
        """Columns at sample times ``t`` (1-D) for states ``Y`` (n_states, n_t)."""
        t = np.atleast_1d(np.asarray(t, float))
        nt = t.shape[0]
        Z = np.zeros((self.na, nt)) if Z is None else Z
        # parameters as scalars (they broadcast), states as sample rows: no (n_p + n_y) x n_t copy
        args = self._pl + list(Y) + list(Z)
        out = self.ct._fn("td_out")(args, t)[0]
        return out.reshape(nt, -1).T


class BandLayout:
    """The fast path's state order and the Jacobian's band in it: the reverse Cuthill-McKee
    permutation ``perm`` (``iperm`` its inverse) of the Jacobian pattern (fixed at derivation), L and
    the kernels' rows and states in that order, the half-bandwidths ``kl``/``ku`` and each Jacobian
    entry's flat position ``pos`` in the column-major LAPACK band array (leading dimension
    2·kl + ku + 1) -- or, when the band would not pay (``banded`` False), in the dense matrix."""

    def __init__(self, prob: "Problem", *, band: bool | None = None):
        n = prob.n
        rows, cols = prob._jrows, prob._jcols
        perm = prob.ct.fast_order()
        ip = np.empty(n, np.int64)
        ip[perm] = np.arange(n)
        self.n, self.perm, self.iperm = n, perm, ip
        self.L = np.ascontiguousarray(prob._L[np.ix_(perm, perm)])
        self.S = ip[prob._S]
        self.rrows = ip[prob._rrows]
        self.ftrows = ip[prob._ftrows]
        pr, pc = ip[rows], ip[cols]
        kl = int(max(0, np.max(pr - pc))) if rows.size else 0
        ku = int(max(0, np.max(pc - pr))) if rows.size else 0
        self.banded = (2 * kl + ku + 1) * 2 < n if band is None else band
        self.kl, self.ku, self.ld = kl, ku, 2 * kl + ku + 1
        if self.banded:
            self.pos = (kl + ku + pr - pc) + pc * self.ld      # flat index in the column-major (ld, n) band array
        else:
            self.pos = pc * n + pr                              # column-major dense
        self.nc = prob._jc.size                                 # the first nc entries are the constant ones


class FastODE:
    """``f = L·y + r(t, y_S)`` of a :class:`Problem` in a bandwidth-reducing state order.

    The order is the reverse Cuthill-McKee permutation of the Jacobian pattern (fixed at
    derivation, :class:`BandLayout`); the integrator works in it throughout, so the LU of
    ``(1/(hγ))·I − J`` is a LAPACK band factorisation (hps_typical: 105 states, half-bandwidths ≈ 10)
    and no per-solve permutation is needed.  Dense LU when the band would not pay.
    """

    def __init__(self, prob: "Problem"):
        from hpsnet.analysis.numerics.lapack import lapack as _lapack

        lapack = _lapack()
        lay = BandLayout(prob)
        n = lay.n
        self.prob, self.n = prob, n
        self.perm, self.iperm = lay.perm, lay.iperm
        self.L, self.S, self.rrows, self.ftrows = lay.L, lay.S, lay.rrows, lay.ftrows
        self.banded = lay.banded
        self._jc = prob._jc
        self._fk, self._jk = prob._fk, prob._jk
        self.pos = lay.pos
        if self.banded:
            self.kl, self.ku, self.ld = lay.kl, lay.ku, lay.ld
            self._diag = slice(lay.kl + lay.ku, None, lay.ld)   # the diagonal's flat positions
            self._trf, self._trs = lapack.dgbtrf, lapack.dgbtrs
        else:
            self._diag = slice(None, None, n + 1)
            self._trf, self._trs = lapack.dgetrf, lapack.dgetrs
        nc = self._jc.size
        self._pos_c, self._pos_v = self.pos[:nc], self.pos[nc:]
        self._template = np.zeros((self.ld if self.banded else n) * n)
        self._template[self._pos_c] = -self._jc
        self._njv = None

    def f(self, t, y, out=None):
        """f(t, y), into ``out`` (a contiguous float vector) when given; NaNs outside a function's domain."""
        self.prob.nfev += 1
        out = np.dot(self.L, y, out=out)
        try:
            r = self._fk([float(t)] + y[self.S].tolist())[0]
        except (ValueError, OverflowError, ZeroDivisionError):
            out.fill(np.nan)
            return out
        out[self.rrows] += r
        return out

    def jac(self, t, y):
        """Store J(t, y) (entries) and return ∂f/∂t."""
        self.prob.njev += 1
        try:
            jv, ftv = self._jk([float(t)] + y[self.S].tolist())
        except (ValueError, OverflowError, ZeroDivisionError):
            jv = np.full(self.prob._jrows.size - self._jc.size, np.nan)
            ftv = np.full(self.ftrows.size, np.nan)
        self._njv = -jv
        ft = np.zeros(self.n)
        ft[self.ftrows] = ftv
        return ft

    def factor(self, fac):
        """LU of fac·I − J; False if singular."""
        n = self.n
        buf = self._template.copy()
        buf[self._pos_v] = self._njv
        buf[self._diag] += fac
        if self.banded:
            lu, piv, info = self._trf(buf.reshape(n, self.ld).T, self.kl, self.ku, overwrite_ab=1)
        else:
            lu, piv, info = self._trf(buf.reshape(n, n).T, overwrite_a=1)
        self._lu, self._piv = lu, piv
        return info == 0

    def solve(self, b):
        """x with (fac·I − J)·x = b, overwriting ``b`` (a contiguous float vector) and returning it."""
        if self.banded:     # positional (trans, n, ldab, ldb, overwrite_b): cheaper than keywords
            x = self._trs(self._lu, self.kl, self.ku, b, self._piv, 0, self.n, self.ld, self.n, 1)[0]
        else:
            x = self._trs(self._lu, self._piv, b, overwrite_b=1)[0]
        if x is not b:            # LAPACK wrote a copy (not expected for a contiguous float vector)
            b[...] = x
        return b


def compiled_ode(prob: "Problem"):
    """The fast path of ``prob`` as compiled code (:class:`hpsnet.analysis.numerics.rodas_compiled.CompiledRodas`,
    numba): its generated kernels with the integrator, in the state order of :class:`BandLayout`
    (always band storage there), kept with the compiled system for its parameter vector's next runs."""
    from hpsnet.analysis.numerics.rodas_compiled import CompiledRodas

    lay = BandLayout(prob, band=True)
    src = prob.ct.sources
    ode = CompiledRodas((src["td_fk"], src["td_jk"], prob._fk, prob._jk), lay.L, lay.S, lay.rrows, lay.ftrows,
                        prob._jc, lay.pos[:lay.nc], lay.pos[lay.nc:], lay.kl, lay.ku)
    ode.perm, ode.iperm = lay.perm, lay.iperm
    return ode


class InnerFailure(Exception):
    def __init__(self, t, msg):
        super().__init__(msg)
        self.t = t
