"""Analytic frequency sensitivities ∂f/∂p (modal.frequency_sensitivities with
cm.derivatives()) against central finite differences.

On hps_typical the frequencies span 4 Hz .. 72 kHz, so a float64 eigensolver
has absolute ω² errors ~ eps·ω²_max, far too large for a 1e-6 relative step on
the low modes.  The tight comparison therefore takes the finite differences of
the eigenvalues of the very matrices ``cm.matrices(values=...)`` returns,
computed in 40-digit arithmetic (mpmath); a second, looser check uses
``modal.analyse`` itself.  The L/R mode pairs of hps_typical are nearly
degenerate; every model parameter is shared by both sides, so the symmetric /
antisymmetric modes keep well-defined derivatives, and a variant with one-sided
parameters is checked through the sums over each near-degenerate cluster.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

from hpsnet.analysis import modal
from hpsnet.assembly.system import mechanical

MODEL = Path(__file__).parents[1] / "models" / "hps_typical.toml"
H = 1e-6          # relative step
RTOL = 1e-6
FLOOR = 1e-8      # absolute floor on the normalised sensitivity (p/f)·∂f/∂p


def mp_frequencies(M, K, dps=40):
    """Sorted undamped frequencies [Hz] of (M, K), in extended precision (mpf list)."""
    with mp.workdps(dps):
        Mm, Km = mp.matrix(M.tolist()), mp.matrix(K.tolist())
        L = mp.cholesky((Mm + Mm.T) / 2)
        Li = mp.inverse(L)
        A = Li * ((Km + Km.T) / 2) * Li.T
        A = (A + A.T) / 2
        E = mp.eigsy(A, eigvals_only=True)
        w2 = sorted(E[i] for i in range(len(E)))
        return [mp.sqrt(max(w, 0)) / (2 * mp.pi) for w in w2]


def fd_sensitivities(cm, h=H, precise=True):
    """Central differences ∂f/∂p_j, shape (n_modes, n_params)."""
    p0 = np.array(cm.values, dtype=float)
    out = np.zeros((len(cm.dofs), len(p0)))
    for j in range(len(p0)):
        d = h * p0[j] if p0[j] != 0 else h
        pp, pm = p0.copy(), p0.copy()
        pp[j] += d
        pm[j] -= d
        d_eff_p, d_eff_m = pp[j] - p0[j], p0[j] - pm[j]   # the representable steps
        if precise:
            Mp, _, Kp = cm.matrices(pp)
            Mn, _, Kn = cm.matrices(pm)
            fp, fm = mp_frequencies(Mp, Kp), mp_frequencies(Mn, Kn)
            with mp.workdps(40):
                out[:, j] = [float((a - b) / (mp.mpf(d_eff_p) + mp.mpf(d_eff_m))) for a, b in zip(fp, fm)]
        else:
            fp = modal.analyse(*cm.matrices(pp), cm.dofs).frequencies_hz
            fm = modal.analyse(*cm.matrices(pm), cm.dofs).frequencies_hz
            out[:, j] = (fp - fm) / (d_eff_p + d_eff_m)
    return out


def analytic(cm):
    M, C, K = cm.matrices()
    modes = modal.analyse(M, C, K, cm.dofs)
    dM, dC, dK = cm.derivatives()
    return modes, modal.frequency_sensitivities(modes, dM, dK)


def normalised(S, f, p):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f[:, None] > 0, S * p[None, :] / f[:, None], 0.0)


def assert_close(cm, modes, S_a, S_fd, rtol=RTOL, floor=FLOOR):
    f = modes.frequencies_hz
    p = np.asarray(cm.values)
    a, b = normalised(S_a, f, p), normalised(S_fd, f, p)
    bad = []
    for k in np.where(~modes.rigid)[0]:
        for j, name in enumerate(cm.names):
            if abs(a[k, j] - b[k, j]) > rtol * abs(b[k, j]) + floor:
                bad.append((f"{f[k]:.4f} Hz", name, a[k, j], b[k, j]))
    assert not bad, bad


@pytest.fixture(scope="module")
def typical():
    return mechanical(MODEL, use_cache=False)


def test_shapes_and_rigid_rows(typical):
    modes, S = analytic(typical)
    assert S.shape == (len(typical.dofs), len(typical.names))
    assert np.all(S[modes.rigid] == 0)
    # C_TT enters only the damping: no undamped-frequency sensitivity
    assert np.all(S[:, typical.names.index("C_TT")] == 0)


def test_typical_every_mode_every_parameter(typical):
    modes, S = analytic(typical)
    S_fd = fd_sensitivities(typical)
    assert_close(typical, modes, S, S_fd)


def test_typical_against_plain_modal_analyse(typical):
    """A coarser cross-check through modal.analyse itself (float64 eigensolver)."""
    modes, S = analytic(typical)
    S_fd = fd_sensitivities(typical, h=1e-4, precise=False)
    assert_close(typical, modes, S, S_fd, rtol=1e-3, floor=2e-3)


def test_dimensional_sum_rules(typical):
    """Dimensional analysis: f is invariant under a change of the length or mass unit and
    scales as 1/time, so with m_j, k_j, s_j the metre/kilogram/second exponents of p_j:
    Σ m_j (p/f)∂f/∂p = 0, Σ k_j (p/f)∂f/∂p = 0, Σ s_j (p/f)∂f/∂p = -1 for every mode."""
    modes, S = analytic(typical)
    f = modes.frequencies_hz
    p = np.asarray(typical.values)
    units = typical.units
    # exponent of the metre in each parameter's SI unit (kg*m^2 -> 2, N*m/rad = kg m^2 s^-2 -> 2, ...)
    from hpsnet.core.units import registry

    ureg = registry()
    m_exp, k_exp, s_exp = [], [], []
    for n in typical.names:
        dim = ureg.Quantity(1.0, units[n]).to_base_units().dimensionality
        m_exp.append(dim.get("[length]", 0))
        k_exp.append(dim.get("[mass]", 0))
        s_exp.append(dim.get("[time]", 0))
    rel = normalised(S, f, p)
    nz = ~modes.rigid
    # length unit change x -> a·x: p_j -> a^{m_j} p_j, f unchanged  => Σ m_j (p/f) ∂f/∂p = 0
    np.testing.assert_allclose(rel[nz] @ np.array(m_exp, float), 0, atol=1e-6)
    np.testing.assert_allclose(rel[nz] @ np.array(k_exp, float), 0, atol=1e-6)
    # time unit change: f -> f/a, p_j -> a^{s_j} p_j  => Σ s_j (p/f) ∂f/∂p = -1
    # (C_TT does not enter the undamped problem, its column is 0)
    np.testing.assert_allclose(rel[nz] @ np.array(s_exp, float), -1, atol=1e-6)


def test_near_degenerate_clusters_with_one_sided_parameters(tmp_path):
    """The left wheel/tyre get their own (literal) copies of J_FW and K_TT, same values: the
    L/R pairs stay nearly degenerate but per-side derivatives of the individual modes are
    ill-conditioned; the sums over each near-degenerate cluster are not."""
    import tomllib

    text = MODEL.read_text()
    pars = tomllib.loads(text)["parameters"]
    # the first occurrences in the file are the left side (wheel_L before wheel_R, tyre_L before tyre_R)
    for a, b in (('k_twist = "K_TT"', f'k_twist = "{pars["K_TT"]}"'), ('J = "J_FW"', f'J = "{pars["J_FW"]}"')):
        assert text.count(a) == 2, a
        text = text.replace(a, b, 1)
    p = tmp_path / "one_sided.toml"
    p.write_text(text)
    cm = mechanical(p, use_cache=False)
    assert "tyre_L.k_twist" in cm.names and "wheel_L.J" in cm.names
    modes, S = analytic(cm)
    S_fd = fd_sensitivities(cm)
    f = modes.frequencies_hz
    # clusters of nearly equal frequencies (relative gap < 1e-3)
    idx = [k for k in range(len(f)) if not modes.rigid[k]]
    clusters, cur = [], [idx[0]]
    for k in idx[1:]:
        if f[k] - f[cur[-1]] < 1e-3 * f[k]:
            cur.append(k)
        else:
            clusters.append(cur)
            cur = [k]
    clusters.append(cur)
    pv = np.asarray(cm.values)
    for c in clusters:
        fa = S[c].sum(axis=0) * pv / f[c].mean()
        fb = S_fd[c].sum(axis=0) * pv / f[c].mean()
        np.testing.assert_allclose(fa, fb, rtol=RTOL, atol=FLOOR * len(c))


ASYM = """
[parameters]
J1 = "0.1 kg*m^2"
J2 = "0.03 kg*m^2"
J3 = "0.4 kg*m^2"
m = "2 kg"
k0 = "500 N*m/rad"
k1 = "300 N*m/rad"
K_P = "800 N*m/rad"
N = "0.05 m/rad"
k3 = "2e4 N/m"
l = "0.12 m"
c1 = "0.4 N*m*s/rad"

[components.g]
type = "rotational.Fixed"
[components.a]
type = "rotational.Inertia"
J = "J1"
[components.b]
type = "rotational.Inertia"
J = "J2"
[components.rack]
type = "translational.Mass"
m = "m"
[components.w]
type = "rotational.Inertia"
J = "J3"
[components.s0]
type = "rotational.Spring"
k = "k0"
[components.s1]
type = "rotational.Spring"
k = "k1"
d = "c1"
[components.mesh]
type = "rotational.Spring"
k = "K_P"
[components.gear]
type = "transformers.RackPinion"
N = "N"
[components.rod]
type = "translational.Spring"
k = "k3"
[components.arm]
type = "transformers.Lever"
l = "l"

[[connections]]
ports = ["g.flange", "s0.a"]
[[connections]]
ports = ["s0.b", "a.flange", "s1.a"]
[[connections]]
ports = ["s1.b", "b.flange", "mesh.a"]
[[connections]]
ports = ["mesh.b", "gear.pinion"]
[[connections]]
ports = ["gear.rack", "rack.flange", "rod.a"]
[[connections]]
ports = ["rod.b", "arm.trans"]
[[connections]]
ports = ["arm.rot", "w.flange"]
"""


@pytest.fixture(scope="module")
def asym(tmp_path_factory):
    p = tmp_path_factory.mktemp("asym") / "asym.toml"
    p.write_text(textwrap.dedent(ASYM))
    return mechanical(p, use_cache=False)


def test_asymmetric_layout_plain_finite_differences(asym):
    """Well-conditioned small layout: FD through modal.analyse itself at 1e-6."""
    modes, S = analytic(asym)
    assert not modes.rigid.any()
    f = modes.frequencies_hz
    assert np.all(np.diff(f) > 1e-3 * f[1:])       # distinct
    S_fd = fd_sensitivities(asym, precise=False)
    assert_close(asym, modes, S, S_fd, rtol=1e-6, floor=1e-8)


def test_asymmetric_layout_precise_finite_differences(asym):
    modes, S = analytic(asym)
    S_fd = fd_sensitivities(asym, precise=True)
    assert_close(asym, modes, S, S_fd, rtol=1e-7, floor=1e-10)
    # damping does not move undamped frequencies
    assert np.all(S[:, asym.names.index("c1")] == 0)
