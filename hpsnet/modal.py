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
* Sensitivities: ∂ω²/∂p = φᵀ(∂K/∂p − ω² ∂M/∂p)φ / φᵀMφ (Nelson/Fox–Kapoor for
  distinct eigenvalues), with ∂M/∂p, ∂K/∂p generated from the symbols.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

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


def undamped(M: np.ndarray, K: np.ndarray, rigid_tol: float = 1e-9):
    """(ω², unit-max shapes, rigid mask) sorted by frequency."""
    K = 0.5 * (K + K.T)
    M = 0.5 * (M + M.T)
    w2, phi = sla.eigh(K, M)
    wmax = max(float(np.max(np.abs(w2))), 1e-300)
    rigid = w2 <= rigid_tol * wmax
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
