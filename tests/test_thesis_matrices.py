"""M, C, K of models/hps_typical.toml against the thesis's equations 3.1-3.12,
hand-written here as force/torque balances (SPEC §5 notes applied: the leading
"I[...]" of 3.6/3.7 is the arm length l, x_TR = l*theta_FW; x_H is tied to x_V
by K_V; all damping zero except the tyre twist damping C_TT)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from hpsnet.assembly.mechanics import assemble
from hpsnet.model.model import load
from hpsnet.assembly.system import mechanical

MODEL = Path(__file__).parents[1] / "models" / "hps_typical.toml"

DOFS = ["steering_wheel", "column", "pinion", "housing", "rack", "wheel_L", "wheel_R",
        "tyre_L.patch", "tyre_R.patch", "hub_L", "hub_R", "body"]

PARAMS = ["J_SW", "J_C", "J_P", "m_H", "m_R", "J_FW", "J_CP", "m_T", "m_V", "K_C", "K_B",
          "K_P", "N", "K_TR", "l", "K_TT", "C_TT", "K_TL", "K_S", "K_V"]


def thesis_matrices():
    """(M, C, K, symbols) built from eqs 3.1-3.12, written as 'inertia term = forces'."""
    P = {n: sp.Symbol(n) for n in PARAMS}
    J_SW, J_C, J_P, m_H, m_R, J_FW, J_CP, m_T, m_V = (P[n] for n in PARAMS[:9])
    K_C, K_B, K_P, N, K_TR, l, K_TT, C_TT, K_TL, K_S, K_V = (P[n] for n in PARAMS[9:])
    # coordinates, velocities, accelerations (thesis names)
    names = ["th_SW", "th_C", "th_P", "x_H", "x_R", "th_FWL", "th_FWR", "th_CPL", "th_CPR", "x_FWL", "x_FWR", "x_V"]
    q = sp.symbols(names)
    qd = sp.symbols([n + "_d" for n in names])
    qdd = sp.symbols([n + "_dd" for n in names])
    th_SW, th_C, th_P, x_H, x_R, th_L, th_R, cp_L, cp_R, xf_L, xf_R, x_V = q
    d_SW, d_C, d_P, dx_H, dx_R, dth_L, dth_R, dcp_L, dcp_R, dxf_L, dxf_R, dx_V = qd
    a = qdd
    # zero damping except tyre twist; all external/friction/boost forces zero in free vibration
    C_C = C_B = C_P = C_V = C_TR = C_S = C_TLA = 0
    T_SW = T_FRC = F_B = F_FRH = T_FRK = T_FRG = 0
    x_TRL, x_TRR = l * th_L, l * th_R          # "where x_TR/l = theta_FW"
    dx_TRL, dx_TRR = l * dth_L, l * dth_R
    # each equation: lhs (inertia) = rhs (forces), as printed
    eqs = [
        (J_SW * a[0], T_SW - (d_SW - d_C) * C_C - (th_SW - th_C) * K_C),                                   # 3.1
        (J_C * a[1], -T_FRC + (d_SW - d_C) * C_C + (th_SW - th_C) * K_C
         - (d_C - d_P) * C_B - (th_C - th_P) * K_B),                                                       # 3.2
        (J_P * a[2], (d_C - d_P) * C_B + (th_C - th_P) * K_B
         - (d_P - dx_R / N) * C_P - (th_P - x_R / N) * K_P),                                               # 3.3
        (m_H * a[3], -F_B - (dx_H - dx_V) * C_V - (x_H - x_V) * K_V + F_FRH),                             # 3.4
        (m_R * a[4], ((d_P - dx_R / N) * C_P + (th_P - x_R / N) * K_P) / N + F_B - F_FRH
         - (dx_R - dx_TRL) * C_TR - (x_R - x_TRL) * K_TR - (dx_R - dx_TRR) * C_TR - (x_R - x_TRR) * K_TR),  # 3.5
        (J_FW * a[5], l * ((dx_R - dx_TRL) * C_TR + (x_R - x_TRL) * K_TR)
         - (dth_L - dcp_L) * C_TT - (th_L - cp_L) * K_TT - T_FRK),                                         # 3.6
        (J_FW * a[6], l * ((dx_R - dx_TRR) * C_TR + (x_R - x_TRR) * K_TR)
         - (dth_R - dcp_R) * C_TT - (th_R - cp_R) * K_TT - T_FRK),                                         # 3.7
        (J_CP * a[7], -T_FRG + (dth_L - dcp_L) * C_TT + (th_L - cp_L) * K_TT),                            # 3.11
        (J_CP * a[8], -T_FRG + (dth_R - dcp_R) * C_TT + (th_R - cp_R) * K_TT),                            # 3.12
        (m_T * a[9], (dx_V - dxf_L) * C_S + (x_V - xf_L) * K_S - dxf_L * C_TLA - xf_L * K_TL),            # 3.8
        (m_T * a[10], (dx_V - dxf_R) * C_S + (x_V - xf_R) * K_S - dxf_R * C_TLA - xf_R * K_TL),           # 3.9
        (m_V * a[11], (dx_H - dx_V) * C_V + (x_H - x_V) * K_V - (dx_V - dxf_L) * C_S - (x_V - xf_L) * K_S
         - (dx_V - dxf_R) * C_S - (x_V - xf_R) * K_S),                                                     # 3.10
    ]
    # residual r = M a + C v + K x  (= lhs - rhs), differentiated by our own coordinates
    r = sp.Matrix([lhs - rhs for lhs, rhs in eqs])
    M = r.jacobian(sp.Matrix(qdd))
    C = r.jacobian(sp.Matrix(qd))
    K = r.jacobian(sp.Matrix(q))
    return M, C, K, P


@pytest.fixture(scope="module")
def framework():
    return assemble(load(MODEL))


@pytest.fixture(scope="module")
def compiled():
    return mechanical(MODEL, use_cache=False)


def test_dof_names_and_order_are_the_spec_contract(framework, compiled):
    assert framework.dofs == DOFS
    assert compiled.dofs == DOFS


def test_parameter_symbols_are_the_model_parameters(framework):
    # the model also has hydraulic parameters; the mechanical matrices use exactly the thesis's
    assert set(PARAMS) <= {p.name for p in framework.params}
    used = set().union(*(A.free_symbols for A in (framework.M, framework.C, framework.K)))
    assert {s.name for s in used} == set(PARAMS)


def test_hand_matrices_are_symmetric():
    M, C, K, _ = thesis_matrices()
    for A in (M, C, K):
        assert sp.simplify(A - A.T) == sp.zeros(12, 12)


@pytest.mark.parametrize("which", ["M", "C", "K"])
def test_symbolic_equality(framework, which):
    M, C, K, P = thesis_matrices()
    mine = {"M": M, "C": C, "K": K}[which]
    theirs = getattr(framework, which)
    # map the framework's symbols onto ours by name (they should be the same names)
    sub = {s: P[s.name] for s in theirs.free_symbols}
    theirs = theirs.xreplace(sub)
    assert theirs.shape == (12, 12)
    assert sp.simplify(mine - theirs) == sp.zeros(12, 12)


def test_table_3_1_entries_present(framework):
    """Spot checks of the Table 3.1 entries that the transformers must produce."""
    K = framework.K
    s = {p.name: p for p in framework.params}
    i = {d: k for k, d in enumerate(DOFS)}
    assert sp.simplify(K[i["rack"], i["rack"]] - (s["K_P"] / s["N"] ** 2 + 2 * s["K_TR"])) == 0
    assert sp.simplify(K[i["pinion"], i["rack"]] + s["K_P"] / s["N"]) == 0
    assert sp.simplify(K[i["rack"], i["wheel_L"]] + s["l"] * s["K_TR"]) == 0
    assert sp.simplify(K[i["wheel_R"], i["wheel_R"]] - (s["l"] ** 2 * s["K_TR"] + s["K_TT"])) == 0
    assert sp.simplify(K[i["housing"], i["body"]] + s["K_V"]) == 0


def test_numeric_equality_random_parameters(compiled):
    M, C, K, P = thesis_matrices()
    syms = [P[n] for n in PARAMS]
    fM, fC, fK = (sp.lambdify(syms, A, "numpy") for A in (M, C, K))
    rng = np.random.default_rng(12345)
    assert set(PARAMS) <= set(compiled.names)
    for _ in range(20):
        vals = {n: float(10 ** rng.uniform(-3, 4)) for n in PARAMS}
        args = [vals[n] for n in PARAMS]
        Mf, Cf, Kf = compiled.matrices(values=vals)
        for mine, theirs in ((fM(*args), Mf), (fC(*args), Cf), (fK(*args), Kf)):
            mine = np.asarray(mine, dtype=float)
            scale = max(np.max(np.abs(mine)), 1e-300)
            np.testing.assert_allclose(theirs, mine, rtol=1e-10, atol=1e-12 * scale)


def test_file_values_one_rigid_mode(compiled):
    """Free vibration gives exactly one 0 Hz rigid mode (SPEC §5)."""
    from hpsnet.analysis.modal import analyse

    M, C, K = compiled.matrices()
    modes = analyse(M, C, K, compiled.dofs)
    assert int(np.sum(modes.rigid)) == 1
    assert np.all(modes.frequencies_hz[~modes.rigid] > 0)
