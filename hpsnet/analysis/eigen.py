"""The nonlinear eigenproblem T(λ)·v = 0: null vectors, root sensitivities, continuation.

Works on any *provider* exposing ``T(s, p=None)``, ``dT(s, p=None)`` (∂T/∂s) and
``dT_dp(s, p=None, only=None)`` (∂T/∂p_j, shape (k, n_params, n, n); ``only=j``:
entry j alone) for 1-D arrays of complex ``s`` -- the network form, the thesis
form and the hydraulic subsystem all do.

* Null vectors: right/left singular vectors of the smallest singular value.
* Sensitivity of a simple root (first-order perturbation of T(λ(p), p) v = 0):
  dλ/dp_j = −(wᴴ ∂T/∂p_j v) / (wᴴ ∂T/∂s v).
* Continuation: a root is followed from one parameter value to the next by a
  predictor (the analytic dλ/dp) and a Newton corrector on det T
  (λ ← λ − 1/tr(T⁻¹T')); a step is halved when the corrector fails, or when it
  lands nearer another tracked root than its own prediction (a root swap).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hpsnet.core.errors import AnalysisError


def _one(f, s, p):
    return f(np.atleast_1d(np.asarray(s, dtype=complex)), p)[0]


def null_vectors(prov, lam: complex, p=None):
    """(v, w, sigma_ratio): right and left null vectors of T(λ) and σ_min/σ_max.

    The SVD's singular vectors are refined by two steps of inverse iteration: their small
    components (mechanical DOFs next to pressures) are otherwise accurate only to ~1e-5.
    """
    T = _one(prov.T, lam, p)
    U, S, Vh = np.linalg.svd(T)
    v = Vh[-1].conj()
    w = U[:, -1]
    Tn = T + (S[0] * 1e-15) * np.eye(T.shape[0])     # keep the solves finite at an exact root
    for _ in range(2):
        try:
            v = np.linalg.solve(Tn, v)
            w = np.linalg.solve(Tn.conj().T, w)
        except np.linalg.LinAlgError:
            break
        v /= np.linalg.norm(v)
        w /= np.linalg.norm(w)
    return v, w, float(S[-1] / S[0]) if S[0] > 0 else 0.0


def log_derivative(prov, s, p=None):
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    T = prov.T(s, p)
    D = prov.dT(s, p)
    return np.trace(np.linalg.solve(T, D), axis1=1, axis2=2)


def newton(prov, s0: complex, p=None, *, tol: float = 1e-12, maxit: int = 40) -> tuple[complex, bool]:
    s = complex(s0)
    for _ in range(maxit):
        try:
            g = complex(log_derivative(prov, s, p)[0])
        except np.linalg.LinAlgError:       # T(s) exactly singular: s is a root
            return s, True
        if not np.isfinite(g) or g == 0:
            return s, False
        step = 1.0 / g
        s -= step
        if abs(step) <= tol * max(1.0, abs(s)):
            return s, True
    return s, False


def root_sensitivity(prov, lam: complex, p=None, *, only: int | None = None) -> np.ndarray:
    """dλ/dp_j for every parameter (complex), at a simple root λ.

    ``only=j``: entry j alone (the others 0), asking the provider for ∂T/∂p_j only
    (``dT_dp(s, p, only=j)``: the thesis form differentiates one parameter instead of all)."""
    v, w, _ = null_vectors(prov, lam, p)
    dTs = _one(prov.dT, lam, p)
    s = np.atleast_1d(np.asarray(lam, dtype=complex))
    dTp = (prov.dT_dp(s, p) if only is None else prov.dT_dp(s, p, only=only))[0]     # (n_params, n, n)
    den = w.conj() @ dTs @ v
    if den == 0:
        raise AnalysisError(f"root {lam} is not simple: its sensitivity is undefined")
    if only is None:
        num = np.einsum("i,pij,j->p", w.conj(), dTp, v)
    else:
        num = np.zeros(dTp.shape[0], complex)
        num[only] = np.einsum("i,pij,j->p", w.conj(), dTp[only:only + 1], v)[0]
    return -num / den


@dataclass
class Track:
    factors: list[float]
    roots: np.ndarray             # (n_roots, n_factors) complex
    steps: int


def continuation(prov, roots: np.ndarray, param_index: int, factors, p0=None, *, max_halvings: int = 12) -> Track:
    """Follow ``roots`` (at factor 1 of parameter ``param_index``) to every factor in ``factors``."""
    p0 = np.array(prov.values if p0 is None else p0, dtype=float)
    factors = sorted(float(f) for f in factors)
    roots = np.asarray(roots, dtype=complex)
    out = np.full((len(roots), len(factors)), np.nan + 0j)
    steps = 0
    base = p0[param_index]

    def pvec(f):
        p = p0.copy()
        p[param_index] = base * f
        return p

    for direction in (+1, -1):
        targets = [f for f in factors if (f >= 1.0 if direction > 0 else f < 1.0)]
        targets = targets if direction > 0 else targets[::-1]
        cur = roots.copy()
        fcur = 1.0
        for ft in targets:
            while fcur != ft:
                h = ft - fcur
                ok = False
                # the predictor's slopes dλ/dp at fcur: once per step (not on every halving), and for
                # the swept parameter only
                pcur = pvec(fcur)
                slope = np.array([root_sensitivity(prov, lam, pcur, only=param_index)[param_index] for lam in cur],
                                 dtype=complex)
                for _ in range(max_halvings):
                    f_new = fcur + h
                    pnew = pvec(f_new)
                    pred = cur + slope * base * h
                    new = np.empty_like(cur)
                    good = True
                    for i, lam in enumerate(pred):
                        r, conv = newton(prov, lam, pnew)
                        steps += 1
                        new[i] = r
                        if not conv:
                            good = False
                            break
                    if good:
                        # no swap: each corrected root is closest to its own prediction
                        dist = np.abs(new[:, None] - pred[None, :])
                        if np.all(np.argmin(dist, axis=1) == np.arange(len(new))) and len(np.unique(np.round(new, 6))) == len(new):
                            ok = True
                            break
                    h /= 2.0
                if not ok:
                    raise AnalysisError(f"continuation failed near factor {fcur:g} (roots could not be followed without a swap); use finer factors")
                cur = new
                fcur = f_new
            out[:, factors.index(ft)] = cur
    if 1.0 in factors:
        out[:, factors.index(1.0)] = roots
    return Track(factors, out, steps)


def shape(prov, lam: complex, unknowns: list[str], mechanical: list[str], p=None) -> dict:
    """Mode shape at a root: the null vector split into mechanical DOFs and the rest (pressures...)."""
    v, w, ratio = null_vectors(prov, lam, p)
    if hasattr(prov, "unscale"):       # equilibrated matrices: back to physical units
        v = prov.unscale(v)
    idx = {u: i for i, u in enumerate(unknowns)}
    mech = np.array([v[idx[d]] for d in mechanical]) if mechanical else np.zeros(0)
    out = {"root": [float(lam.real), float(lam.imag)], "frequency_hz": float(abs(lam.imag) / (2 * np.pi)), "sigma_ratio": ratio}
    if len(mech):
        k = int(np.argmax(np.abs(mech)))
        ref = mech[k]
        mech_n = mech / ref
        out["dominant"] = mechanical[k]
        out["mechanical"] = {d: {"abs": float(abs(c)), "re": float(c.real), "im": float(c.imag)} for d, c in zip(mechanical, mech_n)}
        scale = ref
    else:
        scale = v[int(np.argmax(np.abs(v)))]
    rest = [u for u in unknowns if u not in set(mechanical)]
    out["other"] = {u: {"abs": float(abs(v[idx[u]] / scale)), "re": float((v[idx[u]] / scale).real), "im": float((v[idx[u]] / scale).imag)} for u in rest}
    return out
