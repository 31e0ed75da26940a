"""The network form T(s): against a chain built by hand from thesis eqs 5.2-5.16, closed-pipe
roots, derivatives, and the demo model (coupled and hydraulic-only)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hpsnet.assembly.frequency import network
from hpsnet.assembly.operating import operating_point
from hpsnet.analysis.roots import find_roots

RHO, BETA, NU = 816.0, 1.613e9, 7e-6
FLUID = f"""
[fluid]
density = "{RHO} kg/m^3"
bulk_modulus = "{BETA} Pa"
kinematic_viscosity = "{NU} m^2/s"
"""
DEMO = Path(__file__).parents[1] / "models" / "hps_hydraulic_demo.toml"

# pump -> tube -> S ; orifice 2: S -> tank (shunt, P_j1) ; orifice 1: S -> V (series, P_1) ;
# orifice 3: V -> tank (shunt, P_j3) ; feed pipe V -> D ; volume at D (the cylinder, eq 5.15)
CHAIN = """
[model]
name = "chain"
{fluid}
[components.pump]
type = "hydraulic.Pump"
flow = "1.33e-4 m^3/s"
boundary = "{boundary}"
[components.tube]
type = "hydraulic.Pipe"
length = "0.93 m"
inner_radius = "5 mm"
wall_thickness = "4 mm"
wall_modulus = "5e8 Pa"
wall_poisson = 0.5
[components.o1]
type = "hydraulic.Orifice"
area = "4e-6 m^2"
p_transition = "1 Pa"
[components.o2]
type = "hydraulic.Orifice"
area = "3e-6 m^2"
p_transition = "1 Pa"
[components.o3]
type = "hydraulic.Orifice"
area = "3.5e-6 m^2"
p_transition = "1 Pa"
[components.feed]
type = "hydraulic.Pipe"
length = "0.55 m"
inner_radius = "4 mm"
wall_thickness = "2 mm"
wall_modulus = "2.1e11 Pa"
[components.cyl]
type = "hydraulic.Volume"
V = "5e-5 m^3"
[components.tank]
type = "hydraulic.Tank"
[[connections]]
ports = ["pump.out", "tube.a"]
[[connections]]
ports = ["tube.b", "o1.a", "o2.a"]
[[connections]]
ports = ["o1.b", "o3.a", "feed.a"]
[[connections]]
ports = ["feed.b", "cyl.port"]
[[connections]]
ports = ["o2.b", "o3.b", "tank.port"]
"""


def pipe_T(s, l, ri, e, E, nu_w):
    """Eq 2.7 with per-unit-length R', L', C' (SPEC slip 1), written independently of hpsnet."""
    A = np.pi * ri ** 2
    ro = ri + e
    be = 1 / (1 / BETA + 2 / E * ((ro ** 2 + ri ** 2) / (ro ** 2 - ri ** 2) + nu_w))
    Rp, Lp, Cp = 8 * RHO * NU / (np.pi * ri ** 4), RHO / A, A / be
    g = np.sqrt(Cp * s * (Lp * s + Rp))
    return np.array([[np.cosh(g * l), -(Lp * s + Rp) * np.sinh(g * l) / g],
                     [-Cp * s * np.sinh(g * l) / g, np.cosh(g * l)]])


def hand_chain(s, op):
    """F_l P_j3 P_1 P_j1 F_s (eq 5.13) with orifice impedances 2ΔP̄/Q̄ (eq 5.9, ΔP̄ the drop: slip 3)."""
    pS, pV = op["tube.b"], op["o1.b"]
    cd = 0.7

    def q(area, dp):
        return cd * area * np.sqrt(2 * dp / RHO)

    Z1 = 2 * (pS - pV) / q(4e-6, pS - pV)
    Z2 = 2 * pS / q(3e-6, pS)
    Z3 = 2 * pV / q(3.5e-6, pV)
    Fs = pipe_T(s, 0.93, 0.005, 0.004, 5e8, 0.5)
    Pj1 = np.array([[1, 0], [-1 / Z2, 1]])
    P1 = np.array([[1, -Z1], [0, 1]])
    Pj3 = np.array([[1, 0], [-1 / Z3, 1]])
    Fl = pipe_T(s, 0.55, 0.004, 0.002, 2.1e11, 0.3)
    return Fl @ Pj3 @ P1 @ Pj1 @ Fs


S_TEST = np.array([3.0 + 40j, -80 + 700j, -20 + 1650j, 10 + 2900j, -150 - 2200j])


@pytest.fixture(scope="module")
def chains(tmp_path_factory):
    out = {}
    for b in ("flow", "pressure"):
        p = tmp_path_factory.mktemp(b) / "chain.toml"
        p.write_text(CHAIN.format(fluid=FLUID, boundary=b))
        out[b] = (p, network(p, subsystem="hydraulic"), operating_point(p))
    return out


def test_operating_point_of_chain(chains):
    _, _, op = chains["flow"]
    q = lambda a, dp: 0.7 * a * np.sqrt(2 * dp / RHO)  # noqa: E731
    pS, pV = op["tube.b"], op["o1.b"]
    assert q(3e-6, pS) + q(4e-6, pS - pV) == pytest.approx(1.33e-4, rel=1e-9)
    assert q(4e-6, pS - pV) == pytest.approx(q(3.5e-6, pV), rel=1e-9)
    assert op["feed.b"] == pytest.approx(pV, rel=1e-12)   # dead end: no flow, no laminar drop


@pytest.mark.parametrize("boundary", ["flow", "pressure"])
def test_network_matrix_equals_hand_built_chain(chains, boundary):
    """det T(s) of the network ∝ the characteristic function of the hand-built chain.

    Flow-source pump (Q_U = 0): Q_D = sC·P_D with P_D = M11·P_U, Q_D = M21·P_U  ->  M21 − sC·M11.
    Pressure-source pump (P_U = 0, eq 5.16): sC·det G, G the 4x4 global matrix with Z_A = 1/(sC)
    (a capacitance: SPEC slip 4)."""
    path, cn, op = chains[boundary]
    C = 5e-5 / BETA
    ratios = []
    for s in S_TEST:
        M = hand_chain(s, op)
        if boundary == "flow":
            f = M[1, 0] - s * C * M[0, 0]
        else:
            ZA = 1 / (s * C)
            G = np.array([[1, 0, -M[0, 0], -M[0, 1]], [0, 1, -M[1, 0], -M[1, 1]], [1, -ZA, 0, 0], [0, 0, 1, 0]])
            f = s * C * np.linalg.det(G)
        ratios.append(np.linalg.det(cn.T(np.array([s]))[0]) / f)
    ratios = np.array(ratios)
    assert np.allclose(ratios, ratios[0], rtol=1e-7, atol=0), ratios


@pytest.mark.parametrize("boundary", ["flow", "pressure"])
def test_network_roots_equal_hand_built_roots(chains, boundary):
    path, cn, op = chains[boundary]
    rect = (-800.0, 100.0, 50.0, 3500.0)
    res = find_roots(cn.T, cn.dT, rect)
    C = 5e-5 / BETA

    def f(s):
        M = hand_chain(s, op)
        return M[1, 0] - s * C * M[0, 0] if boundary == "flow" else M[1, 1] - s * C * M[0, 1]

    assert res.count >= 2
    for z in res.roots:
        # each network root is a zero of the hand-built function (relative to its size nearby)
        scale = max(abs(f(z + 1.0)), abs(f(z + 1j)))
        assert abs(f(z)) < 1e-6 * scale


def test_closed_lossless_pipe_roots(tmp_path):
    """A pipe between two tanks (pressure released at both ends): sinh(γl) = 0 -> s = jkπc/L."""
    L, ri, e, E = 1.0, 0.004, 0.002, 2.1e11
    text = f"""
[model]
name = "organ_pipe"
[fluid]
density = "{RHO} kg/m^3"
bulk_modulus = "{BETA} Pa"
kinematic_viscosity = "1e-14 m^2/s"
[components.p]
type = "hydraulic.Pipe"
length = "{L} m"
inner_radius = "{ri} m"
wall_thickness = "{e} m"
wall_modulus = "{E} Pa"
[components.t1]
type = "hydraulic.Tank"
[components.t2]
type = "hydraulic.Tank"
[[connections]]
ports = ["p.a", "t1.port"]
[[connections]]
ports = ["p.b", "t2.port"]
"""
    path = tmp_path / "pipe.toml"
    path.write_text(text)
    cn = network(path, subsystem="hydraulic")
    ro = ri + e
    be = 1 / (1 / BETA + 2 / E * ((ro ** 2 + ri ** 2) / (ro ** 2 - ri ** 2) + 0.3))
    c = np.sqrt(be / RHO)
    w1 = np.pi * c / L
    res = find_roots(cn.T, cn.dT, (-50.0, 50.0, 100.0, 3.5 * w1))
    assert res.count == 3
    got = np.sort(res.roots.imag)
    assert np.allclose(got, w1 * np.arange(1, 4), rtol=1e-9)
    assert np.all(np.abs(res.roots.real) < 1e-6)


def test_dT_matches_finite_difference(chains):
    _, cn, _ = chains["flow"]
    s = S_TEST
    h = 1e-4 * np.abs(s)
    fd = (cn.T(s + h) - cn.T(s - h)) / (2 * h)[:, None, None]
    assert np.allclose(cn.dT(s), fd, rtol=1e-6, atol=1e-9 * np.abs(cn.dT(s)).max())


def test_dT_dp_follows_the_operating_point(chains):
    """∂T/∂(orifice area) includes the shift of the operating point (implicit function theorem)."""
    path, _, _ = chains["flow"]
    cn = network(path, subsystem="hydraulic")
    s = S_TEST[:3]
    for name in ("o1.area", "tube.length", "fluid.bulk_modulus"):
        j = cn.names.index(name)
        D = cn.dT_dp(s)[:, j]
        p0 = cn.values.copy()
        h = 1e-6 * p0[j]
        cn.set_operating_point(values={name: p0[j] + h})
        Tp = cn.T(s)
        cn.set_operating_point(values={name: p0[j] - h})
        Tm = cn.T(s)
        cn.set_operating_point(values=p0)
        fd = (Tp - Tm) / (2 * h)
        assert np.allclose(D, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max()), name


@pytest.fixture(scope="module")
def demo():
    return {sub: network(DEMO, subsystem=sub, inputs={"twist": 0.0}) for sub in ("hydraulic", "coupled")}


def test_demo_network_structure(demo):
    h, c = demo["hydraulic"], demo["coupled"]
    assert c.unknowns[:3] == ["steering_wheel", "pinion", "housing"]
    assert "steering_wheel" not in h.unknowns
    assert h.T(np.array([1j * 300.0])).shape == (1, len(h.unknowns), len(h.unknowns))
    assert set(h.kinds) == {"hyd", "var"}


def test_demo_roots_and_coupling(demo):
    rect = (-600.0, 50.0, 1.0, 4000.0)
    rh = find_roots(demo["hydraulic"].T, demo["hydraulic"].dT, rect)
    rc = find_roots(demo["coupled"].T, demo["coupled"].dT, rect)
    assert rh.count >= 2 and rc.count > rh.count
    assert np.all(rh.roots.real < 0) and np.all(rc.roots.real < 0)      # stable, damped by the valve
    # coupling moves the hydraulic roots
    assert min(abs(rc.roots - rh.roots[0])) > 1e-3


def test_flow_gain_switch_changes_only_coupled(tmp_path):
    text = DEMO.read_text().replace('W1 = "2.5 mm"', 'W1 = "2.5 mm"\nflow_gain = false')
    p = tmp_path / "nofg.toml"
    p.write_text(text)
    s = np.array([5 + 300j, -10 + 1200j])
    a, b = network(DEMO, "hydraulic", {"twist": 0.01}), network(p, "hydraulic", {"twist": 0.01})
    da, db = np.linalg.det(a.T_raw(s)), np.linalg.det(b.T_raw(s))
    assert np.allclose(da, db, rtol=1e-10, atol=0)
    a, b = network(DEMO, "coupled", {"twist": 0.01}), network(p, "coupled", {"twist": 0.01})
    da, db = np.linalg.det(a.T_raw(s)), np.linalg.det(b.T_raw(s))
    assert np.all(np.abs(da - db) > 1e-2 * np.abs(da))
