"""The thesis form J(λ) − λI (eq 5.32) of models/hps_typical.toml against a J built by hand here.

Everything hydraulic is written in this file from the thesis's equations, independently of
steering.thesis / hpsnet.assembly.frequency:

* pipes: eq 2.7 / 5.12 with per-unit-length line constants (SPEC slip 1), R' = 8μ/(πr⁴),
  L' = ρ/A, C' = A/β_e, and the thick-wall equivalent bulk modulus
  1/β_e = 1/β + (2/E)((r_o² + r_i²)/(r_o² − r_i²) + ν)  (Lamé, open ends);
* the valve's point matrices P_j1 (5.8), P_1 (5.9), P_j3 (5.10) with the orifice resistances
  linearised at the framework's operating point (hpsnet.assembly.operating.operating_point of the circuit the
  thesis form analyses -- [analysis.thesis_form] reduction, the high-pressure line -- gives the node
  pressures).  The resistances are computed from the valve's OWN AREA FORMULA (eq 3.27 with the
  component's documented smoothing), written out below, and the analytic derivative of the
  regularised turbulent orifice law q = Cd·A·sqrt(2/ρ)·Δp/(Δp² + p_t²)^(1/4) -- not by
  differentiating the framework's flows.  Their thesis value 2Δp̄/q̄ (slip 3: Δp̄ = mean drop)
  agrees to O((p_t/Δp̄)²) and is checked too;
* the chain T = F_l · P_j3 · P_1 · P_j1 · F_s, F_s = T3·T2·T1 (5.2, 5.13);
* Z from T (5.19), C1..C5 (5.24, 5.29, list after 5.31), S1 (−A_p housing, +A_p rack, times M⁻¹
  by default: slip 9), S2 (C2, C5 on the rack-velocity column), S3 = diag(C1, C4).

Only M, C, K come from the framework (they are tested against eqs 3.1-3.12 elsewhere).  The
hydraulic VALUES of hps_typical are being recalibrated: nothing here asserts a specific root
value, only relations that hold for any parameter set.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hpsnet.cli.app import main
from hpsnet.analysis.roots import RootSearchError, count_roots, find_roots

MODEL = Path(__file__).parents[1] / "models" / "hps_typical.toml"
LAMS = np.array([100j, -30 + 700j, 5 + 2000j, -200 + 3000j, 10 - 50j, -77.7 + 1234.5j, 0.3 + 15.0j])


# ---------------------------------------------------------------- fixtures (derivations once per module;
# cache_dir, the session's derivation cache: tests/conftest.py)
@pytest.fixture(scope="module")
def tf(cache_dir):
    from hpsnet.assembly.characteristic import provider

    return provider(MODEL, form="thesis")


def thesis_reduction():
    """The reduction the thesis form analyses (hps_typical: the high-pressure line only), or None."""
    import tomllib

    cfg = (tomllib.loads(MODEL.read_text()).get("analysis") or {}).get("thesis_form") or {}
    return cfg.get("reduction")


@pytest.fixture(scope="module")
def hyd(cache_dir):
    """The hydraulic subsystem (mechanical DOFs held, flow-source pump) of the same circuit."""
    from hpsnet.assembly.characteristic import provider

    red = thesis_reduction()
    return provider(MODEL, subsystem="hydraulic", **({"reduction": red} if red else {}))


def with_opts(tf, **kw):
    """The same provider with other thesis options (no re-derivation)."""
    from hpsnet.steering.thesis import ThesisOptions

    return dataclasses.replace(tf, opts=ThesisOptions(**kw))


@pytest.fixture(scope="module")
def hand(cache_dir, tf):
    return HandJ(tf)


# ---------------------------------------------------------------- the hand-built thesis model
class HandJ:
    """J(λ) of eq 5.32 and the chain T of eq 5.13, from the thesis's equations."""

    def __init__(self, tf):
        from hpsnet.model.model import load, reduced
        from hpsnet.assembly.operating import operating_point

        m = load(MODEL)
        red = thesis_reduction()
        self.model = m = reduced(m, red) if red else m
        self.op = operating_point(m)
        self.sym = m.symbols
        self.rho = m.symbols["fluid.density"]
        self.beta = m.symbols["fluid.bulk_modulus"]
        self.nu_k = m.symbols["fluid.kinematic_viscosity"]
        self.V = m.symbols["V_cyl"]
        self.Ap = m.symbols["A_p"]
        self.M, self.C, self.K = tf.mech.matrices()
        self.dofs = list(tf.dofs)
        self.n = len(self.dofs)
        self.i_housing = self.dofs.index("housing")
        self.i_rack = self.dofs.index("rack")
        # valve orifices at the operating point (node pressures from the framework)
        pn = lambda port: self.op[m.port_node[("valve", port)]]
        self.pP, self.pA, self.pT = pn("P"), pn("A"), pn("T")
        assert m.port_node[("valve", "B")] == m.port_node[("valve", "T")] == m.port_node[("tank", "port")], \
            "the high-pressure-line layout of the thesis (valve B and T at the tank) is assumed here"
        phi = self.op.inputs.get("twist", 0.0)
        a_open, a_close = self.area(-phi), self.area(phi)
        self.a_open, self.a_close = a_open, a_close
        self.R1 = 1.0 / self.conductance(a_open, self.pP - self.pA)     # orifice 1, P -> A, series (5.9)
        self.R2 = 1.0 / self.conductance(a_close, self.pP - self.pT)    # orifice P -> B = tank: shunt Z2 (5.8)
        self.R3 = 1.0 / self.conductance(a_close, self.pA - self.pT)    # orifice A -> T: shunt Z3 (5.10)

    def par(self, comp, name):
        return self.model.components[comp].values[name]

    # eq 3.27 as the valve documents it (smoothed max over phi_smooth and area_min)
    def area(self, phi):
        v = {k: self.par("valve", k) for k in ("B1", "B2", "W1", "W2", "R", "phi_key", "area_min", "phi_smooth")}
        smax = lambda x, w: (x + np.sqrt(x * x + w * w)) / 2
        a2 = v["B1"] * v["W1"] + (v["B2"] - v["R"] * v["phi_key"]) * v["W2"] - v["R"] * (phi - v["phi_key"]) * v["W1"]
        a = a2 + v["R"] * (v["W2"] - v["W1"]) * smax(v["phi_key"] - phi, v["phi_smooth"])
        return v["area_min"] + smax(a - v["area_min"], v["area_min"])

    def flow(self, a, dp):
        Cd, pt = self.par("valve", "Cd"), self.par("valve", "p_transition")
        return Cd * a * np.sqrt(2 / self.rho) * dp / (dp ** 2 + pt ** 2) ** 0.25

    def conductance(self, a, dp):
        """dq/dΔp of the regularised orifice law, analytically."""
        Cd, pt = self.par("valve", "Cd"), self.par("valve", "p_transition")
        return Cd * a * np.sqrt(2 / self.rho) * (dp ** 2 / 2 + pt ** 2) / (dp ** 2 + pt ** 2) ** 1.25

    def pipe(self, comp, s):
        """Eq 5.12 with per-unit-length constants; s (k,) -> (k, 2, 2)."""
        l, r, e, E, nu = (self.par(comp, k) for k in ("length", "inner_radius", "wall_thickness", "wall_modulus", "wall_poisson"))
        ro = r + e
        beta_e = 1 / (1 / self.beta + 2 / E * ((ro ** 2 + r ** 2) / (ro ** 2 - r ** 2) + nu))
        A = np.pi * r ** 2
        Rp, Lp, Cp = 8 * self.rho * self.nu_k / (np.pi * r ** 4), self.rho / A, A / beta_e
        Z, Y = Lp * s + Rp, Cp * s
        g = np.sqrt(Z * Y)
        Zc = Z / g                       # = sqrt(Z/Y) on the branch consistent with γ
        ch, sh = np.cosh(g * l), np.sinh(g * l)
        return np.stack([np.stack([ch, -Zc * sh], -1), np.stack([-sh / Zc, ch], -1)], -2)

    def chain(self, s):
        s = np.atleast_1d(np.asarray(s, complex))
        k = len(s)
        Fs = self.pipe("supply_hose_2", s) @ self.pipe("supply_pipe", s) @ self.pipe("supply_hose_1", s)   # 5.2
        Pj1 = np.broadcast_to(np.array([[1, 0], [-1 / self.R2, 1]], complex), (k, 2, 2))                  # 5.8
        P1 = np.broadcast_to(np.array([[1, -self.R1], [0, 1]], complex), (k, 2, 2))                       # 5.9
        Pj3 = np.broadcast_to(np.array([[1, 0], [-1 / self.R3, 1]], complex), (k, 2, 2))                  # 5.10
        return self.pipe("feed_long", s) @ Pj3 @ P1 @ Pj1 @ Fs                                              # 5.13

    def J(self, s, *, s1="mass", c1="5.24", pu_row=True):
        """J(λ) of eq 5.32 for each s: (k, N, N)."""
        s = np.atleast_1d(np.asarray(s, complex))
        n, beta, V, Ap = self.n, self.beta, self.V, self.Ap
        Minv = np.linalg.inv(self.M)
        np_ = 2 if pu_row else 1
        out = np.zeros((len(s), 2 * n + np_, 2 * n + np_), complex)
        for k, (lam, T) in enumerate(zip(s, self.chain(s))):
            T11, T21 = T[0, 0], T[1, 0]
            Z11, Z21 = T11 / T21, 1 / T21                                   # 5.19
            C1 = 2 * beta / (Z11 * V) if c1 == "5.24" else 2 * beta / (V * Z21)
            C2 = -2 * beta * Ap / V
            C4 = 2 * beta / (V * T11 * Z21)
            C5 = -2 * beta / V * Ap / T11
            S1 = np.zeros((n, 2))
            S1[self.i_housing, 0], S1[self.i_rack, 0] = -Ap, Ap
            S1p = Minv @ S1 if s1 == "mass" else S1
            S2 = np.zeros((2, n), complex)
            S2[0, self.i_rack], S2[1, self.i_rack] = C2, C5
            S3 = np.diag([C1, C4])
            Jm = np.block([[np.zeros((n, n)), np.eye(n), np.zeros((n, 2))],
                           [-Minv @ self.K, -Minv @ self.C, S1p],
                           [np.zeros((2, n)), S2, S3]])
            if not pu_row:
                Jm = Jm[:-1, :-1]
            out[k] = Jm
        return out

    def char(self, s, **kw):
        """det(J(λ) − λI), unscaled (with the poles of slip 12)."""
        s = np.atleast_1d(np.asarray(s, complex))
        J = self.J(s, **kw)
        return np.linalg.det(J - s[:, None, None] * np.eye(J.shape[1]))


def relerr(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(b))))


def shifted(rect, tries=4):
    """The rectangle, then slightly moved copies (for when a root happens to sit on an edge: the
    hydraulic values of the model are being recalibrated)."""
    for k in range(tries):
        f = 1 + 0.0137 * k
        yield (rect[0] * f, rect[1] / f, rect[2] / f, rect[3] * f)


def box(c, rel):
    """A small rectangle around c (half-width ~rel·|c|), edges placed asymmetrically."""
    a = rel * max(abs(c), 1.0)
    return (c.real - 1.03 * a, c.real + 0.97 * a, c.imag - 1.01 * a, c.imag + 0.99 * a)


def at(prov, p):
    """(T, dT) of a provider at parameter vector p, as find_roots/count_roots take them."""
    return (lambda s: prov.T(s, p)), (lambda s: prov.dT(s, p))


def matched(roots, targets):
    """For each target, the relative distance to the nearest root."""
    roots = np.asarray(roots, complex)
    return np.array([np.min(np.abs(roots - t)) / abs(t) if roots.size else np.inf for t in targets])


# ---------------------------------------------------------------- the chain T
def test_orifice_resistances_are_the_thesis_linearisation(hand):
    """R = 2Δp̄/q̄ (eq 5.9, Δp̄ the mean drop: slip 3) up to the laminar blend O((p_t/Δp̄)²)."""
    pt = hand.par("valve", "p_transition")
    for R, a, dp in ((hand.R1, hand.a_open, hand.pP - hand.pA), (hand.R2, hand.a_close, hand.pP - hand.pT),
                     (hand.R3, hand.a_close, hand.pA - hand.pT)):
        assert dp > 0
        thesis = 2 * dp / hand.flow(a, dp)
        assert abs(R - thesis) / thesis <= (pt / dp) ** 2 + 1e-12
    # flow continuity at the operating point: what enters the valve at P leaves at T
    q1, q2, q4 = hand.flow(hand.a_open, hand.pP - hand.pA), hand.flow(hand.a_close, hand.pP - hand.pT), hand.flow(hand.a_close, hand.pA - hand.pT)
    assert q1 == pytest.approx(q4, rel=1e-8)            # nothing flows into the cylinder at rest
    assert q1 + q2 == pytest.approx(hand.sym["Q_pump"], rel=1e-8)


def test_chain_T_equals_hand_product(tf, hand):
    Tf = tf.chain_T(LAMS)[0]
    Th = hand.chain(LAMS)
    for k in range(len(LAMS)):
        assert relerr(Tf[k], Th[k]) <= 1e-8, LAMS[k]
        # each entry separately, relative to itself
        assert np.all(np.abs(Tf[k] - Th[k]) <= 1e-8 * np.abs(Th[k])), LAMS[k]


def test_chain_T_unimodular_and_derivative(tf, hand):
    """det T = 1 (every factor has det 1) and dT/ds of the framework = the hand T's slope."""
    T, dT = tf.chain_T(LAMS, derivative=True)
    assert np.allclose(np.linalg.det(T), 1.0, rtol=1e-9, atol=0)
    h = 1e-4
    fd = (hand.chain(LAMS + h) - hand.chain(LAMS - h)) / (2 * h)
    for k in range(len(LAMS)):
        assert relerr(dT[k], fd[k]) <= 1e-6


# ---------------------------------------------------------------- J(λ) and the row scalings
@pytest.mark.parametrize("opts", [dict(), dict(s1="literal"), dict(c1="list"), dict(pu_row=False)],
                         ids=["default", "s1-literal", "c1-list", "no-pu-row"])
def test_thesis_T_is_row_scaled_J_minus_lambda_I(tf, hand, opts):
    """ThesisForm.T = diag(I, M, T11, T11)·(J − λI), entry by entry (thesis.py: the mechanical rows are
    multiplied by M, the P_D and P_U rows by T11(λ))."""
    t = with_opts(tf, **opts)
    F = t.T(LAMS)
    J = hand.J(LAMS, **opts)
    N = J.shape[1]
    n = hand.n
    assert N == 2 * n + (1 if opts.get("pu_row") is False else 2)
    assert F.shape == (len(LAMS), N, N)
    T11 = hand.chain(LAMS)[:, 0, 0]
    for k, lam in enumerate(LAMS):
        A = J[k] - lam * np.eye(N)
        D = np.eye(N, dtype=complex)
        D[n:2 * n, n:2 * n] = hand.M
        D[2 * n:, 2 * n:] *= T11[k]
        expect = D @ A
        assert relerr(F[k], expect) <= 1e-10, lam
    assert t.unknowns[-1] == ("P_D" if opts.get("pu_row") is False else "P_U")


@pytest.mark.parametrize("pu_row", [True, False])
def test_det_ratio_is_detM_times_T11_power(tf, hand, pu_row):
    """det(ThesisForm.T(λ)) = det(M)·T11(λ)^k·det(J(λ) − λI), k = number of pressure rows (2, or 1
    without the P_U state), at complex λ."""
    t = with_opts(tf, pu_row=pu_row)
    k = 2 if pu_row else 1
    detM = np.linalg.det(hand.M)
    T11 = hand.chain(LAMS)[:, 0, 0]
    d_form = np.linalg.det(t.T(LAMS))
    d_hand = hand.char(LAMS, pu_row=pu_row)
    ratio = d_form / (detM * T11 ** k * d_hand)
    assert np.allclose(ratio, 1.0, rtol=1e-8, atol=0), ratio


def test_det_T_derivative_consistent(tf):
    """dT of the thesis form is the s-derivative of T (the root search's log-derivative)."""
    h = 1e-4
    D = tf.dT(LAMS)
    fd = (tf.T(LAMS + h) - tf.T(LAMS - h)) / (2 * h)
    for k in range(len(LAMS)):
        assert relerr(D[k], fd[k]) <= 1e-6


# ---------------------------------------------------------------- slip 8: the spurious P_U factor
RECT = (-420.3, 0.7, 1.1, 3600.3)      # Re edge off the undamped roots on the axis, Im edge off the rigid mode at 0


@pytest.fixture(scope="module")
def searches(tf, hyd):
    """Certified searches of the same window: thesis form (default options), without the P_U state,
    with S2 on the relative velocity, and the hydraulic subsystem."""
    provs = {"thesis": tf, "no_pu": with_opts(tf, pu_row=False), "relative": with_opts(tf, s2="relative"), "hydraulic": hyd}
    last = None
    for rect in shifted(RECT):
        try:
            out = {k: find_roots(p.T, p.dT, rect) for k, p in provs.items()}
        except RootSearchError as exc:
            last = exc
            continue
        out["rect"] = rect
        return out
    raise last


def newton_scalar(f, df, z, tol=1e-14, maxit=50):
    for _ in range(maxit):
        step = f(z) / df(z)
        z = z - step
        if abs(step) <= tol * abs(z):
            return z, True
    return z, False


def test_slip8_spurious_factor_zeros_are_the_hydraulic_flow_source_roots(tf, hand, searches):
    hr = searches["hydraulic"].roots
    assert len(hr) >= 1, "no hydraulic root in the window: widen RECT"
    g = 2 * hand.beta / hand.V

    def f(z):
        T = tf.chain_T(z)[0][0]
        return g * T[1, 0] - z * T[0, 0]

    def df(z):
        T, dT = tf.chain_T(z, derivative=True)
        return g * dT[0, 1, 0] - T[0, 0, 0] - z * dT[0, 0, 0]

    for h in hr:
        z, ok = newton_scalar(f, df, complex(h))
        assert ok
        assert abs(z - h) <= 1e-8 * abs(h)          # the hydraulic root IS a zero of 2βT21/V − λT11
    # ... and a root of det(J − λI), which loses it without the P_U state
    assert np.all(matched(searches["thesis"].roots, hr) <= 1e-8)
    assert np.all(matched(searches["no_pu"].roots, hr) > 1e-6)
    assert searches["thesis"].count == searches["no_pu"].count + len(hr)


def test_slip8_factor_structure(tf, hand):
    """P_U's column of J − λI has only the diagonal C4 − λ: det(J − λI) = (C4 − λ)·det(reduced)."""
    for lam in LAMS:
        J = hand.J(lam)[0]
        N = J.shape[0]
        A = J - lam * np.eye(N)
        assert np.count_nonzero(A[:-1, -1]) == 0
        T = hand.chain(lam)[0]
        C4 = 2 * hand.beta * T[1, 0] / (hand.V * T[0, 0])
        red = A[:-1, :-1]
        assert np.linalg.det(A) == pytest.approx((C4 - lam) * np.linalg.det(red), rel=1e-9)
        # the reduced problem is the 25-state form without P_U
        assert relerr(red, hand.J(lam, pu_row=False)[0] - lam * np.eye(N - 1)) <= 1e-14


def test_slip8_spurious_roots_independent_of_piston_area(tf, searches):
    """The zeros of C4 − λ depend on V but not on A_p (rows 6, 8, 9 equal in Tables 5.3/5.4)."""
    from hpsnet.analysis import eigen

    p0 = tf.values.copy()
    pA, pV = p0.copy(), p0.copy()
    pA[tf.names.index("A_p")] *= 1.2
    pV[tf.names.index("V_cyl")] *= 1.2
    hr = searches["hydraulic"].roots
    try:    # (grouped by parameter vector: each change re-solves the operating point)
        for h in hr:
            z, ok = eigen.newton(tf, h * (1 + 1e-9), pA)
            assert ok and abs(z - h) <= 1e-8 * abs(h)                       # A_p: still a root
        for h in hr:
            assert count_roots(*at(tf, pV), box(h, 1e-6))[0] == 0             # V: it moved away
        for h in hr:
            assert count_roots(*at(tf, p0), box(h, 1e-6))[0] == 1
    finally:
        tf._at(p0)


# ---------------------------------------------------------------- slip 10: the vehicle block keeps its eigenvalues
VEHICLE = ("housing", "body", "hub_L", "hub_R")


@pytest.fixture(scope="module")
def vehicle_modes(tf, hand):
    from hpsnet.analysis.modal import undamped

    w2, phi, rigid = undamped(hand.M, hand.K)
    idx = [hand.dofs.index(d) for d in VEHICLE]
    rest = [i for i in range(hand.n) if i not in idx]
    out = []
    for k in range(len(w2)):
        if rigid[k]:
            continue
        ph = phi[:, k] / np.max(np.abs(phi[:, k]))
        if np.max(np.abs(ph[rest])) < 1e-9:
            out.append((float(np.sqrt(w2[k])), float(abs(ph[hand.i_housing]))))
    assert len(out) >= 2, "the vehicle block {housing, body, hubs} should have its own modes"
    return out


def test_vehicle_block_is_undamped(hand, vehicle_modes):
    idx = [hand.dofs.index(d) for d in VEHICLE]
    assert np.count_nonzero(hand.C[np.ix_(idx, idx)]) == 0


def test_slip10_vehicle_modes_are_exact_roots_with_s2_rod(tf, vehicle_modes):
    """S2 on the rack velocity only: the vehicle block's undamped mechanical eigenvalues are roots."""
    from hpsnet.analysis import eigen

    for w, _ in vehicle_modes:
        lam = 1j * w
        z, ok = eigen.newton(tf, lam * (1 + 1e-7) + 1e-7 * w)
        assert ok and abs(z - lam) <= 1e-9 * w
        # certified: exactly one root in a small box around jω, and it is jω
        res = find_roots(tf.T, tf.dT, box(lam, 1e-5))
        assert res.count == 1 and abs(res.roots[0] - lam) <= 1e-9 * w


def test_slip10_vehicle_modes_move_with_relative_velocity(tf, vehicle_modes, searches):
    """With s2="relative" the vehicle modes in which the housing moves are coupled and leave jω; a
    vehicle mode without housing motion (hubs in antiphase) stays."""
    rel = with_opts(tf, s2="relative")
    moved = 0
    for w, housing in vehicle_modes:
        lam = 1j * w
        n = count_roots(rel.T, rel.dT, box(lam, 1e-5))[0]
        if housing > 1e-6:
            assert n == 0, f"mode at {w:.6g} rad/s should have moved"
            if w < searches["rect"][3]:
                assert matched(searches["thesis"].roots, [lam])[0] <= 1e-9
                assert matched(searches["relative"].roots, [lam])[0] > 1e-6
            moved += 1
        else:
            assert n == 1
    assert moved >= 1


# ---------------------------------------------------------------- slip 12: poles at the zeros of T11
@pytest.fixture(scope="module")
def t11_zero(tf, searches):
    """A zero of T11 inside the search window: certified search on the scalar T11, then Newton."""
    rect = searches["rect"]
    T11 = lambda s: tf.chain_T(s)[0][:, 0, 0]
    dT11 = lambda s: tf.chain_T(s, derivative=True)[1][:, 0, 0]
    res = find_roots(T11, dT11, rect)
    assert res.count >= 1, "no zero of T11 in the window"
    z0 = complex(res.roots[0])
    z, ok = newton_scalar(lambda z: T11(z)[0], lambda z: dT11(z)[0], z0 * (1 + 1e-6))
    assert ok and abs(z - z0) <= 1e-9 * abs(z0)
    return z, res


def test_slip12_certified_count_equals_located(searches):
    for key in ("thesis", "no_pu", "relative", "hydraulic"):
        res = searches[key]
        assert res.count == len(res.roots) > 0
        assert np.all(res.residuals < 1e-10)


def test_slip12_unscaled_det_has_poles_at_T11_zeros(tf, hand, t11_zero):
    z0, _ = t11_zero
    assert abs(hand.chain(z0)[0][0, 0]) <= 1e-10 * np.max(np.abs(hand.chain(z0)[0]))
    for pu_row, order in ((True, 2), (False, 1)):
        eps = np.array([1e-3, 1e-5, 1e-7]) * abs(z0)
        vals = np.abs(hand.char(z0 + eps * np.exp(0.7j), pu_row=pu_row))
        assert vals[1] > 50 * vals[0] and vals[2] > 50 * vals[1]          # |det| blows up ...
        slope = np.diff(np.log(vals)) / np.diff(np.log(eps))
        assert np.allclose(slope, -order, atol=0.05), slope                # ... like ε^-k (k pressure rows)
        # the row-scaled form is finite and non-zero there: no pole, no zero
        t = with_opts(tf, pu_row=pu_row)
        d = np.abs(np.linalg.det(t.T(z0 + eps * np.exp(0.7j))))
        d0 = abs(np.linalg.det(t.T(z0)[0]))
        assert np.isfinite(d0) and d0 > 0
        assert np.all(np.abs(np.log(d / d0)) < 1e-2)


def test_slip12_naive_count_is_zeros_minus_poles(tf, hand, searches, t11_zero):
    """The argument principle on the unscaled det(J − λI) counts zeros − 2·(zeros of T11) in the window,
    the scaled (entire) form counts the zeros."""
    _, t11 = t11_zero
    rect = searches["rect"]
    n_poles = 2 * t11.count

    def f(s):
        return hand.char(s)

    def df(s):
        h = 1e-6 * np.maximum(np.abs(s), 1.0)
        return (hand.char(s + h) - hand.char(s - h)) / (2 * h)

    try:
        naive, _ = count_roots(f, df, rect)
    except RootSearchError as exc:     # a negative count is reported, not returned
        assert searches["thesis"].count - n_poles < 0, exc
        return
    assert naive == searches["thesis"].count - n_poles


# ---------------------------------------------------------------- the coupling CLI
def test_cli_coupling_prints_blocks_and_definitions(cache_dir, capsys):
    assert main(["coupling", str(MODEL)]) == 0
    out = capsys.readouterr().out
    for block in ("S1 =", "S2 =", "S3 =", "S4 ="):
        assert block in out
    assert out.index("S1 =") < out.index("S2 =") < out.index("S3 =") < out.index("S4 =") < out.index("where")
    for c in ("C1 =", "C2 =", "C3 =", "C4 =", "C5 =", "C6 =", "Z11 =", "Z21 ="):
        assert c in out, c
    assert "housing" in out and "rack" in out and "s1=mass, s2=rod, c1=5.24" in out


def test_cli_coupling_latex(cache_dir, capsys):
    assert main(["coupling", str(MODEL), "--latex", "--c1", "list", "--no-pu-row"]) == 0
    out = capsys.readouterr().out
    for block in ("S1 =", "S2 =", "S3 =", "S4 ="):
        i = out.index(block)
        assert out[i:].split("\n", 2)[1].startswith((r"\left[\begin{matrix}", r"\left[\begin{array}"))
    lines = {ln.split(" = ")[0].strip(): ln.split(" = ", 1)[1] for ln in out.splitlines() if " = " in ln and ln.startswith("  ")}
    assert lines["C_{1}"] == r"\frac{2 \beta}{V Z_{21}}"          # the printed list after 5.31 (slip 6)
    assert lines["C_{2}"] == r"- \frac{2 A_{p} \beta}{V}"
    assert lines["C_{4}"] == r"\frac{2 \beta}{T_{11} V Z_{21}}"
    assert lines["C_{5}"] == r"- \frac{2 A_{p} \beta}{T_{11} V}"
    assert lines["Z_{11}"] == r"\frac{T_{11}}{T_{21}}" and lines["Z_{21}"] == r"\frac{1}{T_{21}}"
    assert all(f"C_{{{k}}}" in lines for k in range(1, 7))
    assert "P_U row dropped" in out and "c1=list" in out


def test_cli_coupling_json_structure(cache_dir, capsys, hand):
    import json

    assert main(["coupling", str(MODEL), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    n = hand.n
    assert len(d["S1"]) == n and all(len(r) == 2 for r in d["S1"])
    assert d["S1"][hand.i_housing] == ["-A_p", "0"] and d["S1"][hand.i_rack] == ["A_p", "0"]
    assert sum(e != "0" for r in d["S1"] for e in r) == 2
    assert len(d["S2"]) == 2 and d["S2"][0][hand.i_rack] == "C2" and d["S2"][1][hand.i_rack] == "C5"
    assert sum(e != "0" for r in d["S2"] for e in r) == 2
    assert d["S3"] == [["C1", "0"], ["0", "C4"]] and d["S4"] == [["C3"], ["C6"]]
    assert d["definitions"]["C1"] == "2*beta/(V*Z11)"                  # eq 5.24 (default)

