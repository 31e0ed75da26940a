"""Issue 19's components against closed forms: the relief valve, the regulated pump, the end stops.

* ``hydraulic.ReliefValve``: a constant flow into a volume relieved to tank -- fully open, the steady pressure of the
  turbulent orifice law ρ/2·(Q/(Cd·A))²; at half the flow, cracked, the root of Q/2 = Cd·A·x(Δp)·√(2Δp/ρ) (solved here
  with scipy); the small-signal root −(∂q/∂p)·β/V of each circuit (the spool lag's quadratic with ``tau > 0``), and a
  closed valve that contributes no branch;
* ``hydraulic.Pump`` with ``displacement``/``flow_limit``: within 1 % of displacement·speed at 0.4× the corner speed and
  of the limit at 4× it; zero flow (and ripple) at speed 0;
* ``translational/rotational.HardStop``: a mass thrown at a stop -- d = 0: contact time π√(m/k), rebound speed, the
  penetration from the energy, and for n = 1.5 the Hertz-type closed forms; d > 0: the clipped Kelvin-Voigt contact's
  rebound speed (the contact ends when k·pen + d·ṗen reaches 0) and no pulling force; C¹ at every piece boundary;
  linear analyses: open -> nothing, preloaded -> its stiffness;
* the bad inputs the issue lists.

Margins: every tolerance is stated with the error measured today in a comment.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq
from scipy.special import gamma

from hpsnet.analysis import timedomain as td
from hpsnet.assembly.operating import operating_point

RHO, BETA, NU = 850.0, 1.5e9, 1e-5
FLUID = f"""
[fluid]
density = "{RHO} kg/m^3"
bulk_modulus = "{BETA} Pa"
kinematic_viscosity = "{NU} m^2/s"
"""
CD, A_MAX, P_CRACK, P_RANGE, V = 0.7, 1e-6, 8e6, 1e6, 1e-4
Q_FULL = CD * A_MAX * math.sqrt(2 * 12e6 / RHO)       # fully open at 12 MPa (> p_crack + p_range = 9 MPa)


def _circuit(name, flow, *, tau=0.0, orifice=None):
    """pump (flow, no ripple) -> volume -> relief valve -> tank (own tank), optionally an orifice in parallel."""
    text = f"""
[components.{name}_pump]
type = "hydraulic.Pump"
flow = "{flow} m^3/s"
ripple = 0
[components.{name}_vol]
type = "hydraulic.Volume"
V = "{V} m^3"
[components.{name}_rv]
type = "hydraulic.ReliefValve"
p_crack = "{P_CRACK} Pa"
p_range = "{P_RANGE} Pa"
area_max = "{A_MAX} m^2"
Cd = {CD}
tau = "{tau} s"
[components.{name}_tank]
type = "hydraulic.Tank"
[[connections]]
ports = ["{name}_pump.out", "{name}_vol.port", "{name}_rv.a"{f', "{name}_orf.a"' if orifice else ''}]
[[connections]]
ports = ["{name}_rv.b", "{name}_tank.port"{f', "{name}_orf.b"' if orifice else ''}]
"""
    if orifice:
        text += f"""
[components.{name}_orf]
type = "hydraulic.Orifice"
area = "{orifice} m^2"
Cd = {CD}
"""
    return text


A_LEAK, TAU = 2e-7, 0.002
RELIEF = "[model]\nname = \"relief\"\n" + _circuit("full", Q_FULL) + _circuit("half", Q_FULL / 2) \
    + _circuit("lag", Q_FULL / 2 + 2e-5, tau=TAU, orifice=A_LEAK) + _circuit("shut", 1e-4, orifice=2e-6) + FLUID + """
[scenarios.fill]
t_end = 0.3
start = "rest"
rtol = 1e-8
"""


def _opening(dp):
    xi = min(max((dp - P_CRACK) / P_RANGE, 0.0), 1.0)
    return xi * xi * (3 - 2 * xi)


def _orf(area, dp, pt=1000.0):
    """The regularised turbulent orifice, written out independently."""
    return CD * area * math.sqrt(2 / RHO) * dp / (dp * dp + pt * pt) ** 0.25


def _q(dp):
    """The relief valve's flow: the orifice at the opened area."""
    return _orf(A_MAX * _opening(dp), dp)


@pytest.fixture(scope="module")
def relief(tmp_path_factory):
    p = tmp_path_factory.mktemp("relief") / "relief.toml"
    p.write_text(RELIEF)
    return p


def test_relief_fully_open_pressure_is_the_orifice_law(relief):
    op = operating_point(relief)
    p_law = RHO / 2 * (Q_FULL / (CD * A_MAX)) ** 2                 # 12 MPa, fully open
    assert op["full_pump.out"] > P_CRACK + P_RANGE                  # fully open indeed
    assert op["full_pump.out"] == pytest.approx(p_law, rel=5e-3)   # measured: 3.5e-9 (the laminar blend)
    res = td.simulate(relief, "fill")                               # the time domain gets there from rest
    assert res["full_pump.out"][-1] == pytest.approx(p_law, rel=5e-3)


def test_relief_half_flow_is_between_cracking_and_fully_open(relief):
    op = operating_point(relief)
    p = op["half_pump.out"]
    assert P_CRACK < p < P_CRACK + P_RANGE
    ref = brentq(lambda dp: _q(dp) - Q_FULL / 2, P_CRACK + 1.0, P_CRACK + P_RANGE)
    assert p == pytest.approx(ref, rel=1e-9)
    # the lagged spool with a leak orifice in parallel: the same steady law (the lag changes no steady state)
    ref_lag = brentq(lambda dp: _q(dp) + _orf(A_LEAK, dp) - (Q_FULL / 2 + 2e-5), P_CRACK + 1.0, P_CRACK + P_RANGE)
    assert op["lag_pump.out"] == pytest.approx(ref_lag, rel=1e-9)
    res = td.simulate(relief, "fill")
    assert res["half_pump.out"][-1] == pytest.approx(ref, rel=1e-6)
    assert res["lag_pump.out"][-1] == pytest.approx(ref_lag, rel=1e-6)


def test_relief_small_signal_roots(relief, run_cli):
    """Each circuit's roots: −G·β/V with G = ∂q/∂p at its operating point (finite differences of the independent
    formula); the lagged spool's pair from (C·s + q_p)(τ·s + 1) + q_x·x_p = 0; the shut relief valve adds nothing
    (only the parallel orifice's conductance); its note says so."""
    op = operating_point(relief)
    C = V / BETA

    def dq(f, p, h=1.0):
        return (f(p + h) - f(p - h)) / (2 * h)

    expect = [-dq(_q, op["full_pump.out"]) / C, -dq(_q, op["half_pump.out"]) / C]
    p = op["lag_pump.out"]
    q_p = dq(lambda d: _orf(A_MAX * _opening(p) + A_LEAK, d), p)      # at a fixed opening, the leak included
    q_x = _orf(A_MAX, p)
    x_p = dq(_opening, p)
    expect += list(np.roots([C * TAU, C + q_p * TAU, q_p + q_x * x_p]))
    ps = op["shut_pump.out"]
    assert ps < P_CRACK
    expect.append(-dq(lambda d: _orf(2e-6, d), ps) / C)
    out = run_cli.json("roots", relief, "--re", -3e4, 10, "--im", -3e3, 3e3, "--json")
    got = sorted((complex(r["re"], r["im"]) for r in out["roots"]), key=lambda z: (z.real, z.imag))
    assert out["count"] == len(expect) == 5
    np.testing.assert_allclose(got, sorted(expect, key=lambda z: (z.real, z.imag)), rtol=1e-5)   # measured: 1.5e-9
    assert any("shut_rv" in n and "closed at the operating point" in n for n in out["notes"])
    assert any("full_rv" in n and "open 100 %" in n for n in out["notes"])


# ------------------------------------------------------------------------------------------------ the regulated pump
D_PUMP, Q_LIM = 9.6e-6, 1.33e-4
N_CORNER = Q_LIM / D_PUMP * 60          # rpm


def _pump_circuit(name, rpm):
    return f"""
[components.{name}]
type = "hydraulic.Pump"
displacement = "{D_PUMP} m^3"
flow_limit = "{Q_LIM} m^3/s"
speed_rpm = "{rpm} rpm"
[components.{name}_orf]
type = "hydraulic.Orifice"
area = "5e-6 m^2"
[components.{name}_vol]
type = "hydraulic.Volume"
V = "1e-5 m^3"
[components.{name}_tank]
type = "hydraulic.Tank"
[[connections]]
ports = ["{name}.out", "{name}_orf.a", "{name}_vol.port"]
[[connections]]
ports = ["{name}_orf.b", "{name}_tank.port"]
"""


def test_regulated_pump_flow_at_low_and_high_speed(write_model):
    text = "[model]\nname = \"pumps\"\n" + _pump_circuit("slow", 0.4 * N_CORNER) + _pump_circuit("fast", 4 * N_CORNER) \
        + _pump_circuit("stopped", 0) + FLUID + "[scenarios.run]\nt_end = 0.05\n"
    path = write_model(text)
    op = operating_point(path)
    q_slow, q_fast = op["slow_tank.q"], op["fast_tank.q"]      # the flow into each tank = the pump's delivered flow
    assert q_slow == pytest.approx(D_PUMP * 0.4 * N_CORNER / 60, rel=1e-2)    # measured: 8e-5 (p = 8: 0.4^8/8)
    assert q_fast == pytest.approx(Q_LIM, rel=1e-2)                            # measured: 2e-6
    assert q_slow < D_PUMP * 0.4 * N_CORNER / 60 and q_fast < Q_LIM              # a smooth min lies below both
    assert op["stopped_tank.q"] == 0.0 and op["stopped.out"] == 0.0             # speed 0: nothing, no error
    res = td.simulate(path, "run")                                              # ripple at vanes x speed: none at 0
    assert np.max(np.abs(res["stopped.out"])) == 0.0
    assert np.ptp(res["fast.out"]) > 0                                          # the running pumps do ripple


# ------------------------------------------------------------------------------------------------ end stops
M_, K_, V0, GAP = 1.0, 1e4, 1.0, 0.01        # pen_max = v0*sqrt(m/k) = 10 mm, contact time pi*sqrt(m/k) = 31.4 ms
ZETA = 0.1
D_ = 2 * ZETA * math.sqrt(K_ * M_)
N_H, K_H = 1.5, 1.25e5                        # Hertz-type exponent; k in N/m^1.5 (pen_max 10 mm)
J_, KR = 0.01, 100.0                          # rotational: contact time pi*sqrt(J/k) = 31.4 ms, pen_max 0.01 rad


def _thrown(name, kind, inertia, k, d, n=1):
    tr = kind == "translational"
    return f"""
[components.{name}]
type = "{kind}.{'Mass' if tr else 'Inertia'}"
{'m' if tr else 'J'} = {inertia}
[components.{name}_stop]
type = "{kind}.HardStop"
lower = -1.0
upper = {GAP}
k = {k}
d = {d}
n = {n}
[components.{name}_ground]
type = "{kind}.Fixed"
[[connections]]
ports = ["{name}.flange", "{name}_stop.a"]
[[connections]]
ports = ["{name}_stop.b", "{name}_ground.flange"]
"""


STOPS = "[model]\nname = \"stops\"\n" + _thrown("elastic", "translational", M_, K_, 0.0) \
    + _thrown("damped", "translational", M_, K_, D_) + _thrown("hertz", "translational", M_, K_H, 0.0, N_H) \
    + _thrown("rotor", "rotational", J_, KR, 0.0) + """
[scenarios.throw]
t_end = 0.08
rtol = 1e-9
sample_rate = 200000
initial = { "elastic.v" = 1.0, "damped.v" = 1.0, "hertz.v" = 1.0, "rotor.v" = 1.0 }
"""


@pytest.fixture(scope="module")
def thrown(tmp_path_factory):
    p = tmp_path_factory.mktemp("stops") / "stops.toml"
    p.write_text(STOPS)
    return td.simulate(p, "throw"), p


def _contact(t, x):
    """(time in contact, speed after) from the crossings of x = GAP (linear interpolation)."""
    s = x - GAP
    idx = np.flatnonzero(np.diff(np.sign(s)) != 0)
    assert len(idx) == 2, "one contact expected"

    def cross(i):
        return t[i] - s[i] * (t[i + 1] - t[i]) / (s[i + 1] - s[i])

    return cross(idx[1]) - cross(idx[0])


def test_stop_elastic_contact_time_and_rebound(thrown):
    res, _ = thrown
    tc = math.pi * math.sqrt(M_ / K_)
    for name, ref in (("elastic", tc), ("rotor", math.pi * math.sqrt(J_ / KR))):
        assert _contact(res.t, res[name]) == pytest.approx(ref, rel=2e-2)     # measured: 2e-10 (the C1 onset, width 1e-5)
        assert res[f"{name}.v"][-1] == pytest.approx(-V0, rel=2e-2)           # measured: 8e-11
        assert res[name].max() - GAP == pytest.approx(V0 * math.sqrt(M_ / K_), rel=2e-2)   # energy: k pen^2/2 = m v0^2/2; measured 1.4e-7


def test_stop_energy_is_returned_without_damping(thrown):
    res, _ = thrown
    for name in ("elastic", "hertz", "rotor"):
        assert (res[f"{name}.v"][-1] / V0) ** 2 == pytest.approx(1.0, abs=5e-3)    # measured: 3e-9
    # Hertz-type n = 1.5: k pen^(n+1)/(n+1) = m v0^2/2, and t_c = 2 (pen/v0) * int_0^1 dxi / sqrt(1 - xi^(n+1))
    pen = ((N_H + 1) * M_ * V0 ** 2 / (2 * K_H)) ** (1 / (N_H + 1))
    a = 1 / (N_H + 1)
    tc = 2 * pen / V0 * math.sqrt(math.pi) * gamma(1 + a) / gamma(0.5 + a)
    assert res["hertz"].max() - GAP == pytest.approx(pen, rel=2e-2)                 # measured: 7e-9
    assert _contact(res.t, res["hertz"]) == pytest.approx(tc, rel=2e-2)            # measured: 7e-10


def test_stop_damped_rebound_and_no_pull(thrown):
    """Kelvin-Voigt contact clipped at zero force: it ends when k·pen + d·ṗen = 0, at ω_d·t = π − atan(2ζ√(1−ζ²)/(1−2ζ²)),
    leaving at ṗen(t_s); slower than the impact (restitution < 1).  The reaction never pulls (the unclipped law would
    pull with d·|ṗen| ≈ 16 N at the end of the contact, 16 % of the peak)."""
    res, _ = thrown
    wn = math.sqrt(K_ / M_)
    wd = wn * math.sqrt(1 - ZETA ** 2)
    ts = (math.pi - math.atan(2 * ZETA * math.sqrt(1 - ZETA ** 2) / (1 - 2 * ZETA ** 2))) / wd
    v_out = V0 * math.exp(-ZETA * wn * ts) * (math.cos(wd * ts) - ZETA * wn / wd * math.sin(wd * ts))
    v_end = res["damped.v"][-1]
    assert v_end == pytest.approx(v_out, rel=2e-2)                                   # measured: 1.0e-4
    assert 0 < -v_end < V0                                                           # restitution 0.744 < 1
    f = res["damped_ground.force"]           # the reaction at the ground: the stop pushes the mass back (f <= 0)
    assert f.min() < -50
    assert f.max() <= 1e-9 * abs(f.min())


def test_stop_force_is_c1_at_every_boundary():
    """contact_force and its derivatives in (pen, rate) are continuous across pen = 0, pen = width and the clip's
    F = 0 and F = F_w (one-sided values at ±1e-9 of each boundary; derivatives by sympy, not by the code)."""
    from hpsnet.components._partial import contact_force

    pen, rate = sp.symbols("pen rate")
    k, d, n, w = 1e4, 50.0, 1, 1e-3
    f = contact_force(sp, pen, rate, k, d, n, w)
    fp, fr = sp.diff(f, pen), sp.diff(f, rate)

    def ev(e, p, r):
        return float(e.subs({pen: p, rate: r}))

    eps = 1e-9
    r_clip = -k * 2 * w / d            # at pen = 2w the sum k·pen + d·rate vanishes for this rate
    for p0, r0 in ((0.0, 0.3), (w, 0.3), (w, -0.3), (2 * w, r_clip), (2 * w, r_clip + k * w / d)):
        for e, scale in ((f, k * w), (fp, k), (fr, d)):     # a kink would jump by O(k) in fp, O(d) in fr
            lo, hi = ev(e, p0 - eps, r0 - eps), ev(e, p0 + eps, r0 + eps)
            assert abs(hi - lo) <= 1e-4 * scale, (p0, r0, e)     # measured: <= 4e-6 of the scale
    assert ev(f, -1e-3, 5.0) == 0 and ev(fp, -1e-3, 5.0) == 0 and ev(fr, -1e-3, 5.0) == 0   # free: nothing at all
    assert ev(f, 2 * w, -10.0) == 0                                                          # never pulls


def test_stop_in_linear_analyses(write_model, run_cli):
    """Open at the reference position: the modes of a mass on a spring are untouched; a stop in contact there (a
    bound excluding 0, penetration 2 mm) adds its stiffness: sqrt((k_s + k)/m)/2π.  Both say so."""
    base = """
[model]
name = "sprung"
[components.mass]
type = "translational.Mass"
m = 2.0
[components.spring]
type = "translational.Spring"
k = 5000.0
[components.stop]
type = "translational.HardStop"
lower = {lower}
upper = 0.01
k = 3e4
d = 10.0
[components.g]
type = "translational.Fixed"
[[connections]]
ports = ["mass.flange", "spring.a", "stop.a"]
[[connections]]
ports = ["spring.b", "stop.b", "g.flange"]
"""
    open_ = run_cli.json("modal", write_model(base.format(lower=-0.01), "open.toml"), "--json")
    assert open_["modes"][0]["frequency_hz"] == pytest.approx(math.sqrt(5000 / 2) / (2 * math.pi), rel=1e-12)
    assert "open at the linearisation point" in open_["notes"][0]
    pre = run_cli.json("modal", write_model(base.format(lower=0.002), "pre.toml"), "--json")
    assert pre["modes"][0]["frequency_hz"] == pytest.approx(math.sqrt(3.5e4 / 2) / (2 * math.pi), rel=1e-12)
    assert "IN CONTACT" in pre["notes"][0]


# ------------------------------------------------------------------------------------------------ bad input
def _bad(write_model, run_cli, text, *words):
    err = run_cli.error("check", write_model(text))
    assert err.count("\n") == 1
    for w in words:
        assert w in err, err


def test_bad_relief_range(write_model, run_cli):
    text = RELIEF.replace(f'p_range = "{P_RANGE} Pa"', 'p_range = "0 Pa"', 1)
    _bad(write_model, run_cli, text, "component 'full_rv'", "parameter 'p_range'")
    text = RELIEF.replace(f'p_range = "{P_RANGE} Pa"', 'p_range = "-1 MPa"', 1)
    _bad(write_model, run_cli, text, "component 'full_rv'", "parameter 'p_range'")


def test_bad_stop_bounds_and_stiffness(write_model, run_cli):
    _bad(write_model, run_cli, STOPS.replace("lower = -1.0", f"lower = {GAP}", 1), "component 'elastic_stop'", "parameter 'lower'")
    _bad(write_model, run_cli, STOPS.replace(f"k = {K_}", "k = -1e4", 1), "component 'elastic_stop'", "parameter 'k'")
    _bad(write_model, run_cli, STOPS.replace("n = 1\n", "n = 0.5\n", 1), "component 'elastic_stop'", "parameter 'n'")


def test_bad_pump_flow_and_displacement(write_model, run_cli):
    both = "[model]\nname = \"p\"\n" + _pump_circuit("pump", 1000).replace(
        'displacement = "', 'flow = "1e-4 m^3/s"\ndisplacement = "') + FLUID
    _bad(write_model, run_cli, both, "component 'pump'", "parameter 'displacement'", "not both")
    half = "[model]\nname = \"p\"\n" + _pump_circuit("pump", 1000).replace(f'flow_limit = "{Q_LIM} m^3/s"\n', "") + FLUID
    _bad(write_model, run_cli, half, "component 'pump'", "parameter 'flow_limit'")
