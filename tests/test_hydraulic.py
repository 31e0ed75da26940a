"""Hydraulic components: pipe transfer matrix, wall compliance, lumped pipe, valve
operating point, cylinder energy balance, and the errors for bad data."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from hpsnet.components.hydraulic import Cylinder, Pipe, equivalent_bulk_modulus
from hpsnet.assembly.codegen import compile_source, generate
from hpsnet.model.component import Equations
from hpsnet.core.errors import ModelError
from hpsnet.model.model import load
from hpsnet.assembly.operating import operating_point

RHO, BETA, NU = 816.0, 1.613e9, 7e-6
E_STEEL = 2.1e11

FLUID = f"""
[fluid]
density = "{RHO} kg/m^3"
bulk_modulus = "{BETA} Pa"
kinematic_viscosity = "{NU} m^2/s"
"""


def _pipe(length=0.4, ri=0.005, e=0.004, E=E_STEEL, nu_w=0.3, nu=NU, n=8):
    vals = dict(length=length, inner_radius=ri, wall_thickness=e, wall_modulus=E, wall_poisson=nu_w,
                n_segments=n, density=RHO, bulk_modulus=BETA, kinematic_viscosity=nu)
    p = Pipe("pipe", vals)
    for k, v in vals.items():
        setattr(p, k, sp.Float(v))
    return p


def _context(comp, s=None):
    nodes = {"a": "A", "b": "B"}
    syms = {n: (sp.Symbol(n), sp.Symbol(n + "'"), sp.Symbol(n + "''")) for n in ("A", "B")}
    return Equations(comp, nodes, syms, sp.Symbol("t"), sp, s=s)


def pipe_matrix_fn(pipe):
    """Numeric s -> 2x2 transfer matrix [p_b; -q_b] = M [p_a; q_a] from Pipe.frequency (generated code)."""
    s = sp.Symbol("s")
    eq = _context(pipe, s)
    pipe.frequency(eq)
    pa, pb = sp.Symbol("A"), sp.Symbol("B")
    qa = eq.variables[0]
    flows = {ft.node: ft.expr for ft in eq.flows}
    # residual: pb - (M11 pa + M12 qa) = 0 ; q_b (into pipe at b) = flows["B"]
    assert eq.residuals[0].diff(pb) == 1
    pb_expr = pb - eq.residuals[0]
    mqb = -flows["B"]
    M = sp.Matrix([[pb_expr.diff(pa), pb_expr.diff(qa)], [mqb.diff(pa), mqb.diff(qa)]])
    assert flows["A"] == qa
    f = compile_source(generate("pm", [], [M], extra_args=(s,), complex_out=True, vectorised="s"), "pm")
    return lambda sv: f([], np.atleast_1d(np.asarray(sv, complex)))[0]


def constants(ri=0.005, e=0.004, E=E_STEEL, nu_w=0.3, nu=NU):
    A = np.pi * ri ** 2
    be = 1 / (1 / BETA + 2 / E * (((ri + e) ** 2 + ri ** 2) / ((ri + e) ** 2 - ri ** 2) + nu_w))
    return 8 * RHO * nu / (np.pi * ri ** 4), RHO / A, A / be, be


RNG = np.random.default_rng(7)
S_RANDOM = RNG.uniform(-500, 200, 12) + 1j * RNG.uniform(-6000, 6000, 12)


def test_pipe_det_one_and_reciprocity():
    M = pipe_matrix_fn(_pipe())(S_RANDOM)
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    assert np.allclose(det, 1, rtol=0, atol=1e-10)
    assert np.allclose(M[:, 0, 0], M[:, 1, 1], rtol=1e-13)     # symmetric line: T11 = T22


def test_pipe_matches_independent_formula():
    l = 0.4
    M = pipe_matrix_fn(_pipe(length=l))(S_RANDOM)
    Rp, Lp, Cp, _ = constants()
    g = np.sqrt(Cp * S_RANDOM * (Lp * S_RANDOM + Rp))
    ref = np.array([[np.cosh(g * l), -(Lp * S_RANDOM + Rp) * np.sinh(g * l) / g],
                    [-Cp * S_RANDOM * np.sinh(g * l) / g, np.cosh(g * l)]]).transpose(2, 0, 1)
    assert np.allclose(M, ref, rtol=1e-11, atol=0)


def test_pipe_entire_near_zero():
    f = pipe_matrix_fn(_pipe())
    M = f(np.array([0.0, 1e-9j, 1e-6 + 1e-6j]))
    assert np.all(np.isfinite(M))
    Rp = constants()[0]
    assert np.allclose(M[0], [[1, -Rp * 0.4], [0, 1]], rtol=1e-12, atol=1e-12)   # s = 0: pure resistance
    assert np.allclose(M[1:], [[1, -Rp * 0.4], [0, 1]], rtol=1e-3, atol=1e-10)


def test_lossless_limit_is_cos_sin():
    l, nu = 0.55, 1e-14
    f = pipe_matrix_fn(_pipe(length=l, ri=0.004, e=0.002, nu=nu))
    w = np.array([10.0, 800.0, 3000.0, 12000.0])
    M = f(1j * w)
    _, Lp, Cp, be = constants(ri=0.004, e=0.002, nu=nu)
    c = np.sqrt(be / RHO)
    Z0 = RHO * c / (np.pi * 0.004 ** 2)
    k = w * l / c
    assert np.allclose(M[:, 0, 0], np.cos(k), atol=1e-6)
    assert np.allclose(M[:, 0, 1] / Z0, -1j * np.sin(k), atol=1e-6)
    assert np.allclose(M[:, 1, 0] * Z0, -1j * np.sin(k), atol=1e-6)


def test_low_frequency_blocked_end_versus_eq_2_5():
    """Blocked end (q_b = 0): P_d/P_u = 1/T22 = 1/cosh(γl).

    At low frequency 1/cosh γl = 1/(1 + (γl)²/2 + ...) = 1/(1 + (L_h C_h s² + R_h C_h s)/2 + ...),
    with the totals R_h, L_h, C_h of eqs 2.2-2.4.  Eq 2.5, 1/(L_h C_h s² + R_h C_h s + 1),
    is the single lump with the whole capacitance at the blocked end: it agrees to first
    order only when its C_h is halved (the distributed line's compliance is spread
    evenly, half of it 'behind' the series impedance).  Both forms -> 1 as s -> 0."""
    l = 0.4
    f = pipe_matrix_fn(_pipe(length=l))
    Rp, Lp, Cp, _ = constants()
    Rh, Lh, Ch = Rp * l, Lp * l, Cp * l
    s = np.array([1j * 1.0, 2.0 + 5j, 1j * 30.0])
    ratio = 1 / f(s)[:, 1, 1]
    eq25_half = 1 / (Lh * (Ch / 2) * s ** 2 + Rh * (Ch / 2) * s + 1)
    eq25 = 1 / (Lh * Ch * s ** 2 + Rh * Ch * s + 1)
    x = np.abs((Lh * s + Rh) * Ch * s)
    # first-order agreement with the half-capacitance lump, error O(x^2)
    assert np.all(np.abs(ratio - eq25_half) <= 0.2 * x ** 2 + 1e-14)
    # eq 2.5 as printed differs at first order by x/2
    assert np.all(np.abs(ratio - eq25) >= 0.3 * x)
    assert np.all(np.abs(ratio - 1) < 1e-3)


def test_wall_compliance_hand_calculation():
    # r_i = 5 mm, r_o = 9 mm, E = 2.1e11 Pa, nu = 0.3 (Table 4.1 supply line, steel)
    k = (81 + 25) / (81 - 25) + 0.3                    # 2.192857...
    inv = 1 / 1.613e9 + 2 * k / 2.1e11                 # 6.19963e-10 + 2.08844e-11
    assert equivalent_bulk_modulus(1.613e9, 0.005, 0.009, 2.1e11, 0.3) == pytest.approx(1 / inv, rel=1e-14)
    assert 1 / inv == pytest.approx(1.56043e9, rel=1e-5)
    # thin-wall limit: 1/be -> 1/b + d/(e E)
    ri, e, E = 0.01, 1e-5, 2e11
    be = equivalent_bulk_modulus(BETA, ri, ri + e, E, 0.0)
    assert 1 / be == pytest.approx(1 / BETA + 2 * ri / (e * E), rel=1e-3)


def lumped_matrix(pipe, s_values):
    """Transfer matrix of the time-domain lumped pipe (linear equations in phasors)."""
    eq = _context(pipe)
    pipe.equations(eq)
    s = sp.Symbol("s")
    pa, pb = sp.Symbol("A"), sp.Symbol("B")
    sub = {sp.Symbol("A'"): s * pa, sp.Symbol("B'"): s * pb}
    for v in eq.variables:
        sub[sp.Symbol(v.name + "'")] = s * v
    flows = {ft.node: sp.sympify(ft.expr).xreplace(sub) for ft in eq.flows}
    qa, qb = sp.symbols("qa qb")
    eqs = [r.xreplace(sub) for r in eq.residuals] + [flows["A"] - qa, flows["B"] - qb]
    unknowns = list(eq.variables) + [pb, qb]
    A, b = sp.linear_eq_to_matrix(eqs, unknowns)
    fa = sp.lambdify((s, pa, qa), A, "numpy")
    fb = sp.lambdify((s, pa, qa), b, "numpy")
    out = []
    for sv in s_values:
        cols = []
        for pa_v, qa_v in ((1.0, 0.0), (0.0, 1.0)):
            x = np.linalg.solve(np.array(fa(sv, pa_v, qa_v), complex), np.array(fb(sv, pa_v, qa_v), complex).ravel())
            cols.append([x[-2], -x[-1]])
        out.append(np.array(cols).T)
    return np.array(out)


def test_lumped_pipe_converges_to_exact():
    s = np.array([1j * 1500.0, -50 + 3000j])
    exact = pipe_matrix_fn(_pipe())(s)
    scale = np.array([[1, 1e9], [1e-9, 1]])       # make p and q entries comparable
    errs = []
    for n in (2, 4, 8, 16):
        L = lumped_matrix(_pipe(n=n), s)
        errs.append(np.max(np.abs((L - exact) / scale)))
    print(errs)
    assert errs[-1] < 1e-2
    for e1, e2 in zip(errs, errs[1:]):
        assert e2 < e1 / 3          # second order: ~ /4 per doubling


def test_cylinder_energy_balance():
    c = Cylinder("cyl", {"volume": 1e-4})
    c.piston_area, c.volume, c.bulk_modulus = sp.Symbol("Ap"), sp.Symbol("V"), sp.Symbol("beta")
    c.volume_a = c.volume_b = sp.Integer(0)
    nodes = {"A": "A", "B": "B", "rod": "r", "housing": "h"}
    syms = {n: (sp.Symbol(n), sp.Symbol(n + "'"), sp.Symbol(n + "''")) for n in nodes.values()}
    eq = Equations(c, nodes, syms, sp.Symbol("t"), sp)
    c.equations(eq)
    power = sum(syms[ft.node][0 if ft.node in ("A", "B") else 1] * ft.expr for ft in eq.flows)
    pA, pB = sp.Symbol("A"), sp.Symbol("B")
    stored_rate = sp.Symbol("V") / 2 / sp.Symbol("beta") * (pA * sp.Symbol("A'") + pB * sp.Symbol("B'"))
    assert sp.simplify(power - stored_rate) == 0


VALVE_MODEL = """
[model]
name = "valve_test"
{fluid}
[components.pump]
type = "hydraulic.Pump"
flow = "{Q} m^3/s"
[components.valve]
type = "hydraulic.OpenCentreValve"
Cd = 0.7
R = "0.011 m"
phi_key = "0.035 rad"
B2 = "0.385 mm"
W2 = "8 mm"
B1 = "0.3 mm"
W1 = "2.5 mm"
p_transition = "1 Pa"
[components.cyl]
type = "hydraulic.Cylinder"
piston_area = "8e-4 m^2"
volume = "1e-4 m^3"
[components.tank]
type = "hydraulic.Tank"
[components.g1]
type = "rotational.Fixed"
[components.g2]
type = "rotational.Fixed"
[components.g3]
type = "translational.Fixed"
[components.g4]
type = "translational.Fixed"
[[connections]]
ports = ["pump.out", "valve.P"]
[[connections]]
ports = ["valve.A", "cyl.A"]
[[connections]]
ports = ["valve.B", "cyl.B"]
[[connections]]
ports = ["valve.T", "tank.port"]
[[connections]]
ports = ["valve.spool", "g1.flange"]
[[connections]]
ports = ["valve.sleeve", "g2.flange"]
[[connections]]
ports = ["cyl.rod", "g3.flange"]
[[connections]]
ports = ["cyl.housing", "g4.flange"]
"""


def test_symmetric_valve_operating_point(write_model):
    Q = 1.33e-4
    path = write_model(VALVE_MODEL.format(fluid=FLUID, Q=Q))
    op = operating_point(path, twist=0.0)
    A0 = 0.3e-3 * 2.5e-3 + 0.385e-3 * 8e-3
    dp = RHO / 2 * (Q / 2 / (0.7 * A0)) ** 2            # eq 3.20 with q = Q/2
    assert op["valve.A"] == pytest.approx(dp, rel=1e-5)  # area-curve rounding (phi_smooth) shifts A0 by ~1e-6
    assert op["valve.B"] == pytest.approx(dp, rel=1e-5)  # area-curve rounding (phi_smooth) shifts A0 by ~1e-6
    assert op["pump.out"] == pytest.approx(2 * dp, rel=1e-5)  # area-curve rounding (phi_smooth) shifts A0 by ~1e-6
    assert op["tank.q"] == pytest.approx(Q, rel=1e-9)
    # the four orifice flows, from eq 3.20 at the solved pressures: all Q/2
    for a, b in (("pump.out", "valve.A"), ("pump.out", "valve.B"), ("valve.A", "valve.T"), ("valve.B", "valve.T")):
        dpi = op[a] - (op[b] if b != "valve.T" else 0.0)
        assert 0.7 * A0 * np.sqrt(2 * dpi / RHO) == pytest.approx(Q / 2, rel=1e-5)  # area-curve rounding (phi_smooth) shifts A0 by ~1e-6


def test_twisted_valve_loads_one_side(write_model):
    path = write_model(VALVE_MODEL.format(fluid=FLUID, Q=1.33e-4))
    op = operating_point(path, twist=0.02)
    assert op["valve.A"] > op["valve.B"]          # P->A opens, A->T closes
    assert op["pump.out"] > op["valve.A"]


def test_floating_hydraulic_node(write_model):
    text = f"""
[model]
name = "floating"
{FLUID}
[components.pump]
type = "hydraulic.Pump"
flow = 1e-4
[components.vol]
type = "hydraulic.Volume"
V = 1e-4
[[connections]]
ports = ["pump.out", "vol.port"]
"""
    with pytest.raises(ModelError, match=r"pump\.out.*no path to a pressure reference"):
        operating_point(write_model(text))


PIPE_MODEL = """
[model]
name = "pipe_bad"
{fluid}
[components.p1]
type = "hydraulic.Pipe"
length = "0.4 m"
inner_radius = "{ri}"
wall_thickness = "{e}"
wall_modulus = "2.1e11 Pa"
[components.t1]
type = "hydraulic.Tank"
[components.t2]
type = "hydraulic.Tank"
[[connections]]
ports = ["p1.a", "t1.port"]
[[connections]]
ports = ["p1.b", "t2.port"]
"""


def test_zero_radius_is_an_error(write_model):
    with pytest.raises(ModelError, match=r"p1.*inner_radius.*positive"):
        load(write_model(PIPE_MODEL.format(fluid=FLUID, ri="0 m", e="1 mm")))


def test_negative_wall_thickness_is_an_error(write_model):
    with pytest.raises(ModelError, match=r"p1.*wall_thickness.*positive"):
        load(write_model(PIPE_MODEL.format(fluid=FLUID, ri="4 mm", e="-1 mm")))


def test_fluid_table_supplies_properties(write_model):
    m = load(write_model(PIPE_MODEL.format(fluid=FLUID, ri="4 mm", e="1 mm")))
    assert m.params["p1"]["density"].symbol == "fluid.density"
    assert m.symbols["fluid.bulk_modulus"] == BETA


def test_missing_fluid_property_names_it(write_model):
    with pytest.raises(ModelError, match=r"p1.*density.*\[fluid\]"):
        load(write_model(PIPE_MODEL.format(fluid="", ri="4 mm", e="1 mm")))


def test_bad_option_value(write_model):
    text = VALVE_MODEL.format(fluid=FLUID, Q=1e-4).replace('[components.pump]', '[components.pump]\nboundary = "pressur"')
    with pytest.raises(ModelError, match=r"pump.*boundary.*'flow', 'pressure'"):
        load(write_model(text))
