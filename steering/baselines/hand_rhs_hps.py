"""A hand-written numpy right-hand side ẏ = f(t, y) of models/hps_typical.toml (time domain).

Written from the thesis's equations, not from the framework (it imports nothing of
hpsnet or of the component library), as the baseline the generated code is timed
against in ``hpsnet bench`` and as an independent check of the generated equations
(tests/test_bench_time.py):

* mechanics, eqs 3.1-3.12: steering wheel driven at the ``rate_*`` scenarios' speed
  ω(t) = ω·min(t/t_ramp, 1) (θ_SW its integral), column K_C / torsion bar K_B / pinion mesh K_P with the
  rack at θ_r = x_R/N, tie rods K_TR on the steering arms l·θ_FW, tyre twist K_TT, C_TT
  to the contact patch, tyre lateral K_TL and suspension K_S at the hubs, housing
  mount K_V to the body; friction as tanh (β = 1000): column T_FR-C (eq 3.2), kingpin
  T_FR-K (3.6), rack/housing F_FR-H (3.4/3.5), ground friction on the patch T_FR-G
  (3.11); boost force A_p·(P_A − P_B) on the rack, its reaction on the housing (3.4);
* valve bridge, eqs 3.21-3.24 with the area curves of eq 3.27 (the model's smoothed
  form: corner at φ_key rounded over φ_smooth, leakage floor a_min) and the turbulent
  orifice law 3.20 regularised near Δp = 0 as q = C_d·A·sqrt(2/ρ)·Δp/(Δp² + p_t²)^¼;
* cylinder chambers, eqs 3.25-3.26 (each chamber V/2, capacitance V/(2β));
* pump: Q̄·(1 + α·sin(2π·N_v·n/60·t)) into the supply line;
* lines: n lumped π-segments per pipe (series R'l/n, L'l/n; shunt C'l/n, half of it
  at each end node), line constants R' = 8μ/(πr⁴), L' = ρ/(πr²), C' = πr²/β_e with the
  thick-wall equivalent bulk modulus 1/β_e = 1/β + (2/E)·((r_o²+r_i²)/(r_o²−r_i²) + ν).

The segment and node equations are vectorised over all five pipes at once (index
arrays built once); the valve and the mechanics are a few scalar lines.  States are
taken by *name* from the compiled system's state list, parameters by name from its
parameter list, so both sides evaluate the same point.
"""
import math

import numpy as np

DOFS = ("column", "pinion", "housing", "rack", "wheel_L", "wheel_R", "tyre_L.patch", "tyre_R.patch",
        "hub_L", "hub_R", "body")
# pipe: (length parameter, radius, wall thickness, wall modulus, Poisson (parameter name or number),
#        node at a, node at b) -- node names are the compiled system's hydraulic node states
PIPES = (
    ("supply_hose_1", "supply_hose_1.length", "r_supply", "t_supply", "E_hose", "supply_hose_1.wall_poisson",
     "pump.out", "supply_hose_1.b"),
    ("supply_pipe", "supply_pipe.length", "r_supply", "t_supply", "E_steel", 0.3, "supply_hose_1.b", "supply_pipe.b"),
    ("supply_hose_2", "supply_hose_2.length", "r_supply", "t_supply", "E_hose", "supply_hose_2.wall_poisson",
     "supply_pipe.b", "supply_hose_2.b"),
    ("feed_long", "feed_long.length", "r_feed", "t_feed", "E_steel", 0.3, "valve.A", "feed_long.b"),
    ("feed_short", "feed_short.length", "r_feed", "t_feed", "E_steel", 0.3, "valve.B", "feed_short.b"),
)
NODES = ("pump.out", "supply_hose_1.b", "supply_pipe.b", "supply_hose_2.b", "valve.A", "valve.B", "feed_long.b",
         "feed_short.b")
VALVE_DEFAULTS = {"valve.area_min": 1e-9, "valve.phi_smooth": 1e-4, "valve.p_transition": 1000.0}


def _segments(states, name):
    n = 0
    while f"{name}.q{n + 1}" in states:
        n += 1
    return n


def make_rhs(param_names, state_names, p, omega=3.0, beta_ground=1000.0, t_ramp=0.1):
    """``rhs(t, y) -> ẏ`` at the parameter vector ``p`` (in ``param_names`` order), states in ``state_names`` order."""
    P = {k: float(v) for k, v in zip(param_names, p)}
    P.update({k: v for k, v in VALVE_DEFAULTS.items() if k not in P})
    S = {s: i for i, s in enumerate(state_names)}
    n = len(state_names)
    iu = [S[d] for d in DOFS]
    iw = [S[d + ".v"] for d in DOFS]
    rho, beta, nu = P["fluid.density"], P["fluid.bulk_modulus"], P["fluid.kinematic_viscosity"]
    mu = rho * nu

    # ---- lumped lines: one index set over all pipes
    q_idx, up_idx, dn_idx, invL, R = [], [], [], [], []
    pi_idx, qin_idx, qout_idx, invC = [], [], [], []
    node_cap = {k: 0.0 for k in NODES}
    node_q = {k: [] for k in NODES}            # (state index of a segment flow, sign) entering the node
    for (name, lp, rp, tp, ep, nup, na, nb) in PIPES:
        ns = _segments(S, name)
        r_i, e, E = P[rp], P[tp], P[ep]
        nuw = P[nup] if isinstance(nup, str) else nup
        r_o = r_i + e
        A = math.pi * r_i ** 2
        k = (r_o ** 2 + r_i ** 2) / (r_o ** 2 - r_i ** 2) + nuw
        beta_e = 1.0 / (1.0 / beta + 2.0 * k / E)
        dl = P[lp] / ns
        Rs, Ls, Cs = 8 * mu / (math.pi * r_i ** 4) * dl, rho / A * dl, A / beta_e * dl
        press = [S[na]] + [S[f"{name}.p{j}"] for j in range(1, ns)] + [S[nb]]
        qs = [S[f"{name}.q{j}"] for j in range(1, ns + 1)]
        for j in range(ns):
            q_idx.append(qs[j])
            up_idx.append(press[j])
            dn_idx.append(press[j + 1])
            invL.append(1.0 / Ls)
            R.append(Rs)
        for j in range(1, ns):
            pi_idx.append(press[j])
            qin_idx.append(qs[j - 1])
            qout_idx.append(qs[j])
            invC.append(1.0 / Cs)
        node_cap[na] += Cs / 2
        node_cap[nb] += Cs / 2
        node_q[na].append((qs[0], -1.0))
        node_q[nb].append((qs[-1], 1.0))
    Vh = P["V_cyl"] / 2
    node_cap["feed_long.b"] += Vh / beta
    node_cap["feed_short.b"] += Vh / beta
    q_idx, up_idx, dn_idx = (np.array(a) for a in (q_idx, up_idx, dn_idx))
    invL, R = np.array(invL), np.array(R)
    pi_idx, qin_idx, qout_idx, invC = np.array(pi_idx), np.array(qin_idx), np.array(qout_idx), np.array(invC)
    nodes_idx = np.array([S[k] for k in NODES])
    inv_node_cap = np.array([1.0 / node_cap[k] for k in NODES])
    Bq = np.zeros((len(NODES), n))            # pipe-end flows into the nodes
    for r, k in enumerate(NODES):
        for (qi, sg) in node_q[k]:
            Bq[r, qi] += sg
    Bq = Bq[:, q_idx]
    iP, iA, iB = S["supply_hose_2.b"], S["valve.A"], S["valve.B"]
    iCA, iCB = S["feed_long.b"], S["feed_short.b"]

    # ---- valve (eq 3.27 areas, smoothed as the model states them), orifices (3.20 regularised)
    Cd, B1, B2, W1, W2, Rv, phk = (P[f"valve.{k}"] for k in ("Cd", "B1", "B2", "W1", "W2", "R", "phi_key"))
    amin, phs, pt = P["valve.area_min"], P["valve.phi_smooth"], P["valve.p_transition"]
    korf = Cd * math.sqrt(2.0 / rho)

    def smax(x, w):
        return 0.5 * (x + math.sqrt(x * x + w * w))

    def area_closing(phi):
        a2 = B1 * W1 + (B2 - Rv * phk) * W2 - Rv * (phi - phk) * W1
        a = a2 + Rv * (W2 - W1) * smax(phk - phi, phs)
        return amin + smax(a - amin, amin)

    def orifice(a, dp):
        return korf * a * dp / (dp * dp + pt * pt) ** 0.25

    # ---- mechanics (eqs 3.1-3.12)
    JC, JP, mH, mR, JFW, JCP, mT, mV = (P[k] for k in ("J_C", "J_P", "m_H", "m_R", "J_FW", "J_CP", "m_T", "m_V"))
    KC, KB, KP, N, KTR, l, KTT, CTT = (P[k] for k in ("K_C", "K_B", "K_P", "N", "K_TR", "l", "K_TT", "C_TT"))
    KTL, KS, KV, TG, Ap = (P[k] for k in ("K_TL", "K_S", "K_V", "T_G", "A_p"))
    TC, bC = P["column_friction.T0"], P["column_friction.beta"]
    TKL, bKL = P["kingpin_friction_L.T0"], P["kingpin_friction_L.beta"]
    TKR, bKR = P["kingpin_friction_R.T0"], P["kingpin_friction_R.beta"]
    FH, bH = P["rack_friction.F0"], P["rack_friction.beta"]
    Q, alpha, wq = P["Q_pump"], P["pump.ripple"], 2 * math.pi * P["pump.vanes"] * P["pump.speed_rpm"] / 60
    tanh = math.tanh
    iu_a, iw_a = np.array(iu), np.array(iw)

    def rhs(t, y):
        f = np.empty(n)
        th_sw = omega * (t - 0.5 * t_ramp) if t >= t_ramp else 0.5 * omega * t * t / t_ramp
        (thC, thP, xH, xR, thL, thR, cpL, cpR, hL, hR, xV) = y[iu_a].tolist()
        (wC, wP, vH, vR, wL, wR, vcL, vcR, vhL, vhR, vV) = y[iw_a].tolist()
        pP, pA, pB, pCA, pCB = y[iP], y[iA], y[iB], y[iCA], y[iCB]
        Fb = Ap * (pCA - pCB)                                   # boost force (3.4)
        Fmesh = KP * (thP - xR / N)                             # pinion mesh torque
        Ffr = FH * tanh(bH * (vR - vH))                         # rack/housing friction
        TtL, TtR = KTT * (thL - cpL) + CTT * (wL - vcL), KTT * (thR - cpR) + CTT * (wR - vcR)
        FtrL, FtrR = KTR * (xR - l * thL), KTR * (xR - l * thR)
        acc = (
            (KC * (th_sw - thC) - KB * (thC - thP) - TC * tanh(bC * wC)) / JC,
            (KB * (thC - thP) - Fmesh) / JP,
            (-KV * (xH - xV) - Fb + Ffr) / mH,
            (Fmesh / N - FtrL - FtrR + Fb - Ffr) / mR,
            (l * FtrL - TtL - TKL * tanh(bKL * wL)) / JFW,
            (l * FtrR - TtR - TKR * tanh(bKR * wR)) / JFW,
            (TtL - TG * tanh(beta_ground * vcL)) / JCP,
            (TtR - TG * tanh(beta_ground * vcR)) / JCP,
            (-KTL * hL - KS * (hL - xV)) / mT,
            (-KTL * hR - KS * (hR - xV)) / mT,
            (KV * (xH - xV) + KS * (hL - xV) + KS * (hR - xV)) / mV,
        )
        f[iu_a] = y[iw_a]
        f[iw_a] = acc
        # lines
        q = y[q_idx]
        f[q_idx] = (y[up_idx] - y[dn_idx] - R * q) * invL
        f[pi_idx] = (y[qin_idx] - y[qout_idx]) * invC
        # node balances: pipe ends + pump + valve (3.21-3.24) + cylinder (3.25-3.26)
        qn = Bq @ q
        phi = thC - thP
        a_open, a_close = area_closing(-phi), area_closing(phi)
        q1, q2 = orifice(a_open, pP - pA), orifice(a_close, pP - pB)     # P->A, P->B
        q3, q4 = orifice(a_open, pB), orifice(a_close, pA)               # B->T, A->T (tank at 0)
        vrel = vR - vH
        qn[0] += Q * (1 + alpha * math.sin(wq * t))
        qn[3] -= q1 + q2
        qn[4] += q1 - q4
        qn[5] += q2 - q3
        qn[6] -= Ap * vrel
        qn[7] += Ap * vrel
        f[nodes_idx] = qn * inv_node_cap
        return f

    return rhs
