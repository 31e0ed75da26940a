"""Modal analysis of the mechanical subsystem.

* Undamped: the generalized symmetric eigenproblem K φ = ω² M φ
  (scipy.linalg.eigh).  Modes with ω² ≤ ``rigid_tol``·ω²_max are rigid-body
  modes and are reported at exactly 0 Hz.
* Damped: the state-space form of thesis eq 4.1,
  A = [[0, I], [−M⁻¹K, −M⁻¹C]], whose complex eigenvalues λ give the damping
  ratio ζ = −Re λ/|λ| and the damped frequency Im λ/2π.  Each damped
  eigenvalue is paired with an undamped mode by shape (MAC), not by order.
* Shapes are normalised to unit maximum (largest |entry| = +1, SI units: rad
  and m mixed, the thesis's convention), the dominant DOF is that entry, and
  the kinetic-energy fraction of DOF i is φ_i (Mφ)_i / φᵀMφ.
* About a configuration (:func:`modal_at`, ``hpsnet modal --at DOF=VALUE``): with a configuration-
  dependent constraint, the static configuration with that DOF held (the other DOFs and the prescribed
  motions' offsets from the static balance, Newton with the analytic Jacobian; springs relaxed where
  they can be) and M, C, K there, K with the geometric stiffness of the static load (∂Jᵀ/∂u·ρ),
  all generated from the symbols (:func:`configuration`).  Without ``--at`` such a model is
  linearised at u = 0 (unloaded).
* Sensitivities: ∂ω²/∂p = φᵀ(∂K/∂p − ω² ∂M/∂p)φ / φᵀMφ (Nelson/Fox–Kapoor for
  distinct eigenvalues), with ∂M/∂p, ∂K/∂p generated from the symbols.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from hpsnet.core import cache
from hpsnet.assembly.codegen import GeneratedFunctions
from hpsnet.core.errors import ModelError

TWO_PI = 2.0 * np.pi


@dataclass
class Modes:
    dofs: list[str]
    omega2: np.ndarray        # undamped ω², rigid modes exactly 0
    shapes: np.ndarray        # (n, n) columns, unit max
    eigenvalues: np.ndarray   # damped λ (Im ≥ 0) paired to each mode (nan if none)
    M: np.ndarray
    rigid: np.ndarray         # bool per mode

    @property
    def frequencies_hz(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.omega2, 0.0)) / TWO_PI

    @property
    def damping_ratios(self) -> np.ndarray:
        lam = self.eigenvalues
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.where(np.abs(lam) > 0, -lam.real / np.abs(lam), 0.0)
        z[self.rigid] = 0.0
        z[np.abs(z) < 1e-12] = 0.0
        return np.nan_to_num(z)

    def dominant(self, k: int) -> str:
        return self.dofs[int(np.argmax(np.abs(self.shapes[:, k])))]

    def energy(self, k: int) -> np.ndarray:
        phi = self.shapes[:, k]
        e = phi * (self.M @ phi)
        tot = e.sum()
        return e / tot if tot > 0 else e

    def as_json(self) -> dict:
        modes = []
        fd = self.eigenvalues.imag / TWO_PI
        for k in range(len(self.omega2)):
            modes.append({
                "frequency_hz": float(self.frequencies_hz[k]),
                "damping_ratio": float(self.damping_ratios[k]),
                "damped_frequency_hz": float(0.0 if self.rigid[k] or np.isnan(fd[k]) else fd[k]),
                "eigenvalue": [float(np.nan_to_num(self.eigenvalues[k].real)), float(np.nan_to_num(self.eigenvalues[k].imag))],
                "rigid": bool(self.rigid[k]),
                "dominant": self.dominant(k),
                "shape": {d: float(v) for d, v in zip(self.dofs, self.shapes[:, k])},
                "energy": {d: float(v) for d, v in zip(self.dofs, self.energy(k))},
            })
        return {"dofs": list(self.dofs), "modes": modes}


def normalise_unit_max(phi: np.ndarray) -> np.ndarray:
    phi = np.array(phi, dtype=float if np.isrealobj(phi) else complex)
    for k in range(phi.shape[1]):
        i = int(np.argmax(np.abs(phi[:, k])))
        if phi[i, k] != 0:
            phi[:, k] = phi[:, k] / phi[i, k]
    return phi


def mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Modal assurance criterion between the columns of a and b."""
    num = np.abs(a.conj().T @ b) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
    return num / np.where(den > 0, den, 1.0)


#: ω² below this many ulps of the largest ω² cannot be told from 0 (eigh's absolute accuracy)
RESOLUTION_ULPS = 1e3


def undamped(M: np.ndarray, K: np.ndarray, rigid_tol: float = 1e-9):
    """(ω², unit-max shapes, rigid mask) sorted by frequency.

    A mode is rigid when ω² ≤ ``rigid_tol``·ω²_max *and* the stiffness matrix has a rigid-body motion
    for it: the nullity of K scaled to unit diagonal (a count that does not depend on how far apart
    the stiffnesses are).  A soft mode above eigh's resolution (``RESOLUTION_ULPS`` ulps of ω²_max)
    keeps its ω²; one below it with no rigid-body motion behind it means the model's values span more
    than double precision resolves (k = 1e150 with J = 1e-150): :class:`~hpsnet.core.errors.AnalysisError`,
    never a rigid 0 Hz mode.  Non-finite matrices and an indefinite mass matrix are errors too.
    """
    from hpsnet.core.errors import AnalysisError

    for name, A in (("mass", M), ("stiffness", K)):
        if not np.all(np.isfinite(A)):
            raise AnalysisError(f"the {name} matrix has non-finite entries (values overflow double precision)")
    K = 0.5 * (K + K.T)
    M = 0.5 * (M + M.T)
    try:
        w2, phi = sla.eigh(K, M)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise AnalysisError(f"the modal eigenproblem cannot be solved ({exc}); is every DOF given an inertia?") from None
    if not np.all(np.isfinite(w2)):
        raise AnalysisError("the modal eigenproblem gives non-finite frequencies: the stiffness and inertia values "
                            "span more than double precision resolves")
    wmax = max(float(np.max(np.abs(w2))) if w2.size else 0.0, 1e-300)
    rigid = w2 <= rigid_tol * wmax
    if np.any(rigid):
        d = np.sqrt(np.abs(np.diag(K)))
        d = np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), 1.0)
        Ks = K * d[:, None] * d[None, :]
        ev = np.linalg.eigvalsh(Ks)
        nullity = int(np.sum(np.abs(ev) <= RESOLUTION_ULPS * len(ev) * np.finfo(float).eps * max(1.0, float(np.max(np.abs(ev))))))
        flagged = np.flatnonzero(rigid)
        extra = flagged[np.argsort(w2[flagged], kind="stable")][nullity:]       # the largest ω² of the flagged
        floor = RESOLUTION_ULPS * np.finfo(float).eps * wmax
        for k in extra:
            if w2[k] > floor:
                rigid[k] = False          # a soft mode, resolved: keep its frequency
            else:
                raise AnalysisError(
                    "the stiffness and inertia values span too many decades for a double-precision modal analysis: "
                    f"a mode at ω² = {w2[k]:.3g} 1/s² is below its resolution next to ω²_max = {wmax:.3g} 1/s² "
                    f"(ratio {wmax / max(abs(w2[k]), 1e-300):.1e}) and is no rigid-body motion; check the extreme values")
    w2 = np.where(rigid, 0.0, w2)
    order = np.argsort(w2, kind="stable")
    return w2[order], phi[:, order], rigid[order]


def damped_eigen(M, C, K):
    """Eigenvalues/vectors of the state matrix of thesis eq 4.1."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    lam, V = np.linalg.eig(A)
    return lam, V[:n, :]


def analyse(M: np.ndarray, C: np.ndarray, K: np.ndarray, dofs: list[str], rigid_tol: float = 1e-9) -> Modes:
    w2, phi_m, rigid = undamped(M, K, rigid_tol)
    shapes = normalise_unit_max(phi_m)
    n = len(dofs)
    lam = np.full(n, np.nan + 0j)
    if np.any(C != 0):
        ev, vecs = damped_eigen(M, C, K)
        sel = ev.imag > 1e-12 * max(1.0, np.max(np.abs(ev)))
        # oscillatory roots (Im > 0) and overdamped/real roots, paired by shape
        cand = np.where(sel | (np.abs(ev.imag) <= 1e-12 * max(1.0, np.max(np.abs(ev)))))[0]
        cv = vecs[:, cand]
        m = mac(phi_m, cv)
        # prefer matching frequency as well: penalise frequency mismatch lightly
        wn = np.sqrt(np.maximum(w2, 0))
        cost = (1.0 - m) + 0.1 * np.abs(np.abs(ev[cand])[None, :] - wn[:, None]) / np.maximum(wn[:, None], 1.0)
        r, c = linear_sum_assignment(cost)
        for i, j in zip(r, c):
            lam[i] = ev[cand[j]]
    else:
        lam = 1j * np.sqrt(np.maximum(w2, 0)) + 0j
    lam[rigid] = 0.0
    return Modes(list(dofs), w2, shapes, lam, M, rigid)


def frequency_sensitivities(modes: Modes, dM: np.ndarray, dK: np.ndarray, phi_raw: np.ndarray | None = None) -> np.ndarray:
    """∂f_i/∂p_j [Hz per SI unit of p_j], shape (n_modes, n_params); 0 for rigid modes."""
    phi = modes.shapes
    M = modes.M
    w2 = modes.omega2
    den = np.einsum("ik,ij,jk->k", phi, M, phi)
    # dω²_k/dp = φᵀ(dK − ω² dM)φ / φᵀMφ
    t_k = np.einsum("ik,pij,jk->kp", phi, dK, phi)
    t_m = np.einsum("ik,pij,jk->kp", phi, dM, phi)
    dw2 = (t_k - w2[:, None] * t_m) / den[:, None]
    w = np.sqrt(np.maximum(w2, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        df = np.where(w[:, None] > 0, dw2 / (2 * w[:, None]) / TWO_PI, 0.0)
    df[modes.rigid, :] = 0.0
    return df


# --------------------------------------------------------------------------- linearisation about a configuration

@dataclass
class CompiledConfiguration(GeneratedFunctions):
    """The linearisation of the mechanical subsystem about a static configuration (generated, cached).

    ``dependent`` False: every constraint is linear -- M, C, K do not depend on the configuration and
    :meth:`at` returns the model's matrices for any value.  Otherwise (a configuration-dependent constraint,
    :func:`hpsnet.assembly.mechanics._configuration`): the static equations in q = (u, s) -- the DOFs and the
    prescribed motions' offsets -- with their Jacobian, and M(q), C(q), K(q) (geometric stiffness included),
    K_el(q) (without it), all generated from the same symbols.
    """

    file: str
    model_name: str
    dofs: list[str]
    dependent: bool
    names: list[str]
    values: np.ndarray
    sources: dict
    n_offsets: int = 0
    components: list[str] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    _fns: dict = field(default_factory=dict, repr=False, compare=False)

    def _call(self, name, p, q):
        try:
            with np.errstate(divide="raise", invalid="raise", over="raise", under="ignore"):
                return self._fn(name)(p, *[float(v) for v in q])
        except ModelError:
            raise
        except (ValueError, ArithmeticError, FloatingPointError) as exc:
            raise ModelError(f"the linearisation cannot be evaluated in this configuration ({exc})", file=self.file) from None

    def static(self, held: int, value: float, p=None, guess=None) -> np.ndarray:
        """q = (u, s) of the static configuration with DOF ``held`` at ``value``: the other DOFs and the
        prescribed motions' offsets solve the static balance (springs relaxed where they can be; where the
        static equations leave a motion free, the minimum-norm one), Newton with the analytic Jacobian."""
        p = self.values if p is None else p
        n = len(self.dofs) + self.n_offsets
        q = np.zeros(n) if guess is None else np.array(guess, float)
        q[held] = value
        rows = [i for i in range(n) if i != held]
        cols = rows
        scale = None
        for _ in range(60):
            F, Jq = self._call("cfg_static", p, q)
            F = np.asarray(F, float).ravel()
            Jq = np.asarray(Jq, float)
            if scale is None:
                scale = max(float(np.max(np.abs(Jq))) if Jq.size else 1.0, 1e-300)
            Fr = F[rows]
            Jr = Jq[np.ix_(rows, cols)]
            dq = np.linalg.lstsq(Jr, -Fr, rcond=1e-13)[0]
            q[cols] += dq
            if np.all(np.abs(dq) <= 1e-13 * np.maximum(1.0, np.abs(q[cols]))):
                break
        F = np.asarray(self._call("cfg_static", p, q)[0], float).ravel()
        if np.max(np.abs(F[rows]), initial=0.0) > 1e-8 * scale * max(1.0, float(np.max(np.abs(q)))):
            raise ModelError(f"no static configuration found with {self.dofs[held]} = {value:g} (Newton did not converge)",
                             file=self.file)
        return q

    def holding(self, held: int, q, p=None) -> float:
        """The generalised force that holds DOF ``held`` at q (the static balance's residual there)."""
        p = self.values if p is None else p
        return float(np.asarray(self._call("cfg_static", p, q)[0], float).ravel()[held])

    def matrices(self, q, p=None):
        """(M, C, K, K_el) at q = (u, s): K includes the geometric stiffness of the static load, K_el not."""
        p = self.values if p is None else p
        M, C, K, Kel = self._call("cfg_mck", p, q)
        return np.asarray(M, float), np.asarray(C, float), np.asarray(K, float), np.asarray(Kel, float)


def configuration(path_or_model, *, use_cache: bool = True) -> CompiledConfiguration:
    """The compiled linearisation about a configuration of a model (file path or loaded Model; cached)."""
    from hpsnet.model.model import as_model

    model = as_model(path_or_model)

    def build():
        from hpsnet.assembly.codegen import generate
        from hpsnet.assembly.mechanics import assemble

        sysm = assemble(model)
        params = sysm.params
        names = [p_.name for p_ in params]
        vals = np.array([sysm.values[n] for n in names], float)
        cfg = sysm.configuration
        if cfg is None:
            return CompiledConfiguration(file=model.file, model_name=model.name, dofs=list(sysm.dofs), dependent=False,
                                         names=names, values=vals, sources={}, kinds=list(sysm.kinds))
        q = list(cfg["q"])
        src = {"cfg_static": generate("cfg_static", params, [cfg["static"], cfg["static_jac"]], extra_args=tuple(q)),
               "cfg_mck": generate("cfg_mck", params, [cfg["M"], cfg["C"], cfg["K"], cfg["K_el"]], extra_args=tuple(q))}
        return CompiledConfiguration(file=model.file, model_name=model.name, dofs=list(sysm.dofs), dependent=True,
                                     names=names, values=vals, sources=src, n_offsets=len(cfg["offsets"]),
                                     components=list(cfg["components"]), kinds=list(sysm.kinds))

    cc = cache.cached(model, "mechanical-configuration", build, use_cache=use_cache)
    cc.file = model.file
    cc.values = np.array([model.symbols[n] for n in cc.names], dtype=float)
    return cc


def parse_at(spec: str, dofs: list[str], file: str | None = None) -> tuple[str, list[float]]:
    """``DOF=VALUE`` or ``DOF=LO:HI:N`` (SI: m or rad) -> (DOF, values)."""
    from hpsnet.core.names import suggest

    name, eq_, rhs = str(spec).partition("=")
    name = name.strip()
    if not eq_ or not name or not rhs.strip():
        raise ModelError(f"--at {spec!r}: expected DOF=VALUE or DOF=LO:HI:N", file=file)
    if name not in dofs:
        raise ModelError(f"--at: unknown DOF {name!r}{suggest(name, dofs)}; DOFs: {', '.join(dofs)}", file=file)
    parts = rhs.split(":")
    try:
        if len(parts) == 1:
            values = [float(parts[0])]
        elif len(parts) == 3:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1:
                raise ValueError
            values = [lo] if n == 1 else list(np.linspace(lo, hi, n))
        else:
            raise ValueError
    except ValueError:
        raise ModelError(f"--at {spec!r}: expected DOF=VALUE or DOF=LO:HI:N (numbers in SI units, N a positive integer)",
                         file=file) from None
    if not all(np.isfinite(values)):
        raise ModelError(f"--at {spec!r}: the values must be finite", file=file)
    return name, [float(v) for v in values]


def modal_at(path_or_model, spec: str, *, use_cache: bool = True, rigid_tol: float = 1e-9) -> dict:
    """Modes about the static configurations of ``spec`` (``DOF=VALUE`` / ``DOF=LO:HI:N``).

    Returns ``{"dof", "values", "dependent", "components", "results": [{"value", "modes" (Modes), "geometric"
    (max|K − K_el| / max|K_el|), "static" {DOF: value}, "holding" (the force/torque holding the DOF)}]}``.
    """
    cc = configuration(path_or_model, use_cache=use_cache)
    dof, values = parse_at(spec, cc.dofs, cc.file)
    h = cc.dofs.index(dof)
    results = []
    if not cc.dependent:
        from hpsnet.assembly.system import mechanical

        cm = mechanical(path_or_model, use_cache=use_cache)
        M, C, K = cm.matrices()
        modes = analyse(M, C, K, cm.dofs, rigid_tol)
        for v in values:
            results.append({"value": v, "modes": modes, "geometric": 0.0, "static": None, "holding": None})
    else:
        guess = None
        for v in values:
            try:
                q = cc.static(h, v, guess=guess)
            except ModelError as exc:
                raise exc.located(where=f"--at {dof}={v:g}")
            guess = q
            M, C, K, Kel = cc.matrices(q)
            geo = float(np.max(np.abs(K - Kel)) / max(float(np.max(np.abs(Kel))), 1e-300))
            results.append({"value": v, "modes": analyse(M, C, K, cc.dofs, rigid_tol), "geometric": geo,
                            "static": {d: float(x) for d, x in zip(cc.dofs, q[:len(cc.dofs)])},
                            "holding": cc.holding(h, q)})
    kinds = cc.kinds or []
    unit = {"rot": "rad", "trans": "m"}.get(kinds[h] if h < len(kinds) else "", "SI")
    return {"dof": dof, "values": values, "dependent": cc.dependent, "components": cc.components, "results": results,
            "model_name": cc.model_name, "unit": unit}
