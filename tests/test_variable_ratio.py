"""Configuration-dependent constraints: transformers.VariableRackPinion (issue 12, thesis 6.2).

References are independent of hpsnet's derivation: the closed-form linearisation of a two-DOF
Lagrangian (effective inertia m + J/N(x)², geometric stiffness of a static load), a hand-derived
equation of motion integrated by scipy's solve_ivp, the kinematics dx/dt = N(x)·ω, scipy's
PchipInterpolator for N(x) and quad for G(x) = ∫dx/N.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad, solve_ivp
from scipy.interpolate import PchipInterpolator

XT = [-0.05, -0.02, 0.0, 0.02, 0.05]
YT = [9.0e-3, 6.6e-3, 6.0e-3, 6.6e-3, 9.0e-3]
N = PchipInterpolator(XT, YT)
dN = N.derivative()


def G(x):
    return quad(lambda s: 1.0 / N(s), 0.0, x, epsabs=1e-14, epsrel=1e-13)[0]


def _ratio(extrapolation="hold"):
    return (f'ratio = {{ x = {XT}, y = {YT}, x_unit = "m", unit = "m/rad", interpolation = "pchip", '
            f'extrapolation = "{extrapolation}" }}')


J, J2, M_R, KT, KG = 2e-3, 5e-3, 3.0, 500.0, 200.0


def _two_inertias(ground_spring: bool, extrapolation="hold", gear=None) -> str:
    """pinion inertia J -- VR gear -- rack mass m; a shaft kt from the pinion to a second inertia J2;
    optionally a spring kg from the pinion to ground (then a rack held off-centre loads the gear)."""
    extra = ""
    if ground_spring:
        extra = """
[components.anchor]
type = "rotational.Spring"
k = "KG"
[components.ground]
type = "rotational.Fixed"
[[connections]]
ports = ["anchor.b", "ground.flange"]
"""
    pin_ports = '"pin.flange", "shaft.a", "gear.pinion"' + (', "anchor.a"' if ground_spring else "")
    return f"""
[model]
name = "vr_two"
[parameters]
J = "{J} kg*m^2"
J2 = "{J2} kg*m^2"
m = "{M_R} kg"
kt = "{KT} N*m/rad"
KG = "{KG} N*m/rad"
[components.pin]
type = "rotational.Inertia"
J = "J"
[components.other]
type = "rotational.Inertia"
J = "J2"
[components.shaft]
type = "rotational.Spring"
k = "kt"
[components.gear]
{gear or 'type = "transformers.VariableRackPinion"' + chr(10) + _ratio(extrapolation)}
[components.rack]
type = "translational.Mass"
m = "m"
[[connections]]
ports = [{pin_ports}]
[[connections]]
ports = ["other.flange", "shaft.b"]
[[connections]]
ports = ["gear.rack", "rack.flange"]
{extra}
"""


def _closed_form(x, ground_spring):
    """Frequencies [Hz] of L = ½J2·ψ̇² + ½(m + J G'²)ẋ² − ½kt(G(x) − ψ)² [− ½kg G(x)²] about the static
    point with x held and ψ relaxed (ψ = G(x)): M = diag(J2, m + J/N²), and with the ground spring
    K_xx = (kt + kg) G'² + kg·G·G'' (the last term: geometric stiffness of the static load), G'' = −N'/N²."""
    n, dn = float(N(x)), float(dN(x))
    g1, g2 = 1.0 / n, -dn / n ** 2
    kg = KG if ground_spring else 0.0
    Mm = np.diag([J2, M_R + J * g1 ** 2])
    Kxx = (KT + kg) * g1 ** 2 + kg * G(x) * g2
    Km = np.array([[KT, -KT * g1], [-KT * g1, Kxx]])
    w2 = sla.eigh(Km, Mm, eigvals_only=True)
    return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)


@pytest.mark.parametrize("ground_spring", [False, True])
def test_modal_at_against_closed_form(write_model, run_cli, ground_spring):
    path = write_model(_two_inertias(ground_spring))
    j = run_cli.json("modal", path, "--at", "rack=-0.04:0.045:5", "--json")
    assert [a["dof"] for a in j["at"]] == ["rack"] * 5
    for a in j["at"]:
        f = sorted(m["frequency_hz"] for m in a["modes"])
        ref = _closed_form(a["value"], ground_spring)
        nz = ref > 1e-6
        assert np.allclose(np.array(f)[nz], ref[nz], rtol=1e-9), (a["value"], f, ref)
        if not ground_spring:
            assert f[0] == 0.0                          # the free rotation of the whole chain
        assert a["static"]["other"] == pytest.approx(G(a["value"]), rel=1e-9, abs=1e-12)   # the shaft relaxed
    code, out, _ = run_cli("modal", path, "--at", "rack=0.04")
    assert code == 0
    if ground_spring:
        assert "LOADED" in out and "geometric stiffness" in out
        assert j["at"][-1]["geometric_stiffness"] > 1e-3
    else:
        assert "unloaded" in out


def test_modal_without_at_is_the_centre_and_a_constant_table_is_the_constant_gear(write_model, run_cli):
    path = write_model(_two_inertias(True))
    j0 = run_cli.json("modal", path, "--json")
    f0 = sorted(m["frequency_hz"] for m in j0["modes"])
    assert np.allclose(f0, _closed_form(0.0, True), rtol=1e-9)
    code, out, _ = run_cli("modal", path)
    assert "linearised at u = 0" in out
    # a VR gear whose table is constant is the constant-ratio gear at every configuration
    const_table = 'type = "transformers.VariableRackPinion"\nratio = { x = [-0.05, 0.05], y = [6e-3, 6e-3], x_unit = "m", unit = "m/rad" }'
    const = run_cli.json("modal", write_model(_two_inertias(True, gear=const_table), "const.toml"), "--at", "rack=-0.03:0.03:3", "--json")
    crp = _two_inertias(True, gear='type = "transformers.RackPinion"\nN = "6e-3 m/rad"')
    ref = sorted(m["frequency_hz"] for m in run_cli.json("modal", write_model(crp, "crp.toml"), "--json")["modes"])
    for a in const["at"]:
        f = sorted(m["frequency_hz"] for m in a["modes"])
        # the same chain, but held at x the ground spring is loaded (kg*x/N): its geometric stiffness is zero
        # for a constant ratio (G'' = 0), so the frequencies are the constant gear's everywhere
        assert np.allclose(f, ref, rtol=1e-9)


def test_modal_at_bad_input(write_model, run_cli):
    path = write_model(_two_inertias(False))
    err = run_cli.error("modal", path, "--at", "rck=0.01")
    assert "unknown DOF 'rck'" in err and "rack" in err and len(err.strip().splitlines()) == 1
    err = run_cli.error("modal", path, "--at", "rack=0.01:0.02")
    assert "DOF=VALUE or DOF=LO:HI:N" in err and len(err.strip().splitlines()) == 1
    err = run_cli.error("modal", path, "--at", "rack")
    assert "DOF=VALUE" in err
    strict = write_model(_two_inertias(False, extrapolation="error"), "strict.toml")
    assert run_cli.json("modal", strict, "--at", "rack=0.049", "--json")["at"][0]["value"] == 0.049
    err = run_cli.error("modal", strict, "--at", "rack=0.07")
    assert len(err.strip().splitlines()) == 1 and "0.07" in err


def test_modal_at_plot(write_model, run_cli, tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "sweep.png"
    code, out, _ = run_cli("modal", write_model(_two_inertias(False)), "--at", "rack=-0.04:0.04:5", "--plot", png)
    assert code == 0 and png.stat().st_size > 1000 and "drawn to" in out


def test_nonlinear_constraint_not_explicit_is_refused(write_model, run_cli, tmp_path, monkeypatch):
    """A nonlinear constraint explicit in no node (x_a² + x_b² = r²) is a one-line error naming the component."""
    pkg = tmp_path / "vrtest_lib"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "links.py").write_text(
        "from hpsnet.model.component import Component\nfrom hpsnet.core.ports import TRANS\n\n\n"
        "class Circle(Component):\n    summary = 'x_a^2 + x_b^2 = 1'\n    ports = {'a': TRANS, 'b': TRANS}\n\n"
        "    def equations(self, eq):\n        eq.constraint(eq.x('a') ** 2 + eq.x('b') ** 2 - 1)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    text = """
[model]
name = "circle"
libraries = ["components", "vrtest_lib"]
[components.m1]
type = "translational.Mass"
m = "1 kg"
[components.m2]
type = "translational.Mass"
m = "1 kg"
[components.link]
type = "links.Circle"
[[connections]]
ports = ["m1.flange", "link.a"]
[[connections]]
ports = ["m2.flange", "link.b"]
"""
    err = run_cli.error("modal", write_model(text))
    assert "'link'" in err and "explicit in no node" in err and len(err.strip().splitlines()) == 1


def test_modal_at_linear_model(run_cli, hps_kinematic):
    j = run_cli.json("modal", hps_kinematic, "--at", "rack=-0.02:0.02:2", "--json")
    base = run_cli.json("modal", hps_kinematic, "--json")["modes"]
    assert len(j["at"]) == 2 and {a["dof"] for a in j["at"]} == {"rack"}
    for a in j["at"]:
        assert [m["frequency_hz"] for m in a["modes"]] == [m["frequency_hz"] for m in base]
        assert set(a["modes"][0]) == {"frequency_hz", "damping_ratio", "dominant", "shape", "energy"}
    code, out, _ = run_cli("modal", hps_kinematic, "--at", "rack=0.01")
    assert code == 0 and "every constraint is linear" in out


# ------------------------------------------------------------------------------ time domain
OMEGA, T_RAMP, K_DRIVE, T_END = 15.0, 0.05, 300.0, 0.35


def _driven() -> str:
    return f"""
[model]
name = "vr_driven"
[components.drive]
type = "rotational.SpeedSource"
omega = "{OMEGA}*ramp(0, {T_RAMP})"
[components.shaft]
type = "rotational.Spring"
k = "{K_DRIVE} N*m/rad"
[components.pin]
type = "rotational.Inertia"
J = "{J} kg*m^2"
[components.gear]
type = "transformers.VariableRackPinion"
{_ratio()}
[components.rack]
type = "translational.Mass"
m = "{M_R} kg"
[[connections]]
ports = ["drive.flange", "shaft.a"]
[[connections]]
ports = ["shaft.b", "pin.flange", "gear.pinion"]
[[connections]]
ports = ["gear.rack", "rack.flange"]
[scenarios.run]
t_end = {T_END}
rtol = 1e-8
sample_rate = 4000
"""


def _theta(t):
    """∫ω dt of OMEGA·ramp(0, T_RAMP)."""
    t = np.asarray(t, float)
    return OMEGA * np.where(t < T_RAMP, t * t / (2 * T_RAMP), T_RAMP / 2 + (t - T_RAMP))


def test_speed_driven_pinion_free_rack(write_model):
    """The exact constraint in the time domain: the rack position against (a) the hand-derived equation of
    motion (m + J/N²)ẍ − J·N'/N³·ẋ² = k(θ(t) − G(x))/N, solve_ivp at tight tolerance, and (b) the kinematics
    dx/dt = N(x)·ω(t) the stiff drive approaches (the drive spring's wind-up is the difference)."""
    from hpsnet.analysis import timedomain as td

    res = td.simulate(write_model(_driven()), "run")
    t, x = np.asarray(res.t), np.asarray(res["rack"])
    omega = lambda tt: OMEGA * min(tt / T_RAMP, 1.0)    # noqa: E731

    def eom(tt, y):              # y = (x, ẋ, G(x)): dG/dt = ẋ/N(x)
        xx, v, g = y
        n, dn = float(N(xx)), float(dN(xx))
        return [v, (K_DRIVE * (float(_theta(tt)) - g) / n + J * dn / n ** 3 * v * v) / (M_R + J / n ** 2), v / n]

    ref = solve_ivp(eom, (0, T_END), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13, dense_output=True)
    xr = ref.sol(t)[0]
    assert x[-1] > 0.03                                      # well into the quicker part of the table
    assert np.max(np.abs(x - xr)) < 1e-7 * np.max(np.abs(xr))     # measured 3e-10
    kin = solve_ivp(lambda tt, y: [float(N(y[0])) * omega(tt)], (0, T_END), [0.0], rtol=1e-11, atol=1e-13,
                    dense_output=True, max_step=1e-3)
    xk = kin.sol(t)[0]
    assert np.max(np.abs(x - xk)) < 0.01 * np.max(np.abs(xk))     # measured 0.08 %
    # the constant-ratio rack would have travelled N(0)·θ: the variable ratio is quicker off-centre
    assert x[-1] > 1.05 * float(N(0.0)) * float(_theta(T_END))     # measured 1.076


def test_coasting_conserves_energy(write_model):
    """No spring, no load: a rack coasting with the pinion inertia keeps E = ½(m + J/N(x)²)ẋ² while N changes
    1.5-fold along the travel -- the velocity terms of the exact constraint (N frozen per step would not)."""
    from hpsnet.analysis import timedomain as td

    text = f"""
[model]
name = "vr_coast"
[components.pin]
type = "rotational.Inertia"
J = "0.05 kg*m^2"
[components.gear]
type = "transformers.VariableRackPinion"
{_ratio()}
[components.rack]
type = "translational.Mass"
m = "1 kg"
[[connections]]
ports = ["pin.flange", "gear.pinion"]
[[connections]]
ports = ["gear.rack", "rack.flange"]
[scenarios.coast]
t_end = 1.5
rtol = 1e-9
sample_rate = 1000
initial = {{ rack = -0.06, "rack.v" = 0.1 }}
"""
    res = td.simulate(write_model(text), "coast")
    x, v = np.asarray(res["rack"]), np.asarray(res["rack.v"])
    n = N(np.clip(x, XT[0], XT[-1]))                           # extrapolation "hold"
    e = 0.5 * (1.0 + 0.05 / n ** 2) * v ** 2
    assert x[-1] > 0.04 and v.max() > 1.3 * v.min()          # through the centre: it slows and speeds up again
    assert np.max(np.abs(e / e[0] - 1)) < 1e-6


def test_hps_variable_ratio_centre_and_sweep(run_cli, models_dir, hps_kinematic):
    vr = models_dir / "hps_variable_ratio.toml"
    base = [m["frequency_hz"] for m in run_cli.json("modal", hps_kinematic, "--json")["modes"]]
    j = run_cli.json("modal", vr, "--json")
    assert "rack" in j["modes"][0]["shape"]
    assert np.allclose([m["frequency_hz"] for m in j["modes"]], base, rtol=1e-9)     # N(0) = hps_kinematic's N
    at = run_cli.json("modal", vr, "--at", "rack=0:0.05:2", "--json")["at"]
    f0 = np.array([m["frequency_hz"] for m in at[0]["modes"]])
    f1 = np.array([m["frequency_hz"] for m in at[1]["modes"]])
    assert np.allclose(f0, base, rtol=1e-9)
    k133 = int(np.argmin(np.abs(f0 - 133.0)))
    k175 = int(np.argmin(np.abs(f0 - 175.7)))
    assert at[0]["modes"][k133]["energy"]["rack"] > 0.5          # the rack on the mesh stiffness K_P/N(x)^2
    assert f1[k133] < 0.85 * f0[k133]                          # N 1.6x at the end: K_P/N^2 2.56x softer
    assert abs(f1[k175] / f0[k175] - 1) < 0.01                 # the column mode hardly involves the gear
    assert json.dumps(at)                                     # plain JSON


@pytest.mark.slow
def test_hps_variable_ratio_time_domain(models_dir, hps_kinematic):
    """Figs 6.7/6.8 (issue 12): rate_0p2 is the constant-ratio response (road wheel at 2 s within 5 %); at rate_3
    the road wheel at 2 s is at least 15 % larger, and so are the boost force and the twist (mean over 1-2 s:
    the shudder's limit cycle makes the value at one instant depend on its phase).  Measured: +0.13 %, +33 %,
    boost +24 % (at 2 s), twist +5.8 % (mean)."""
    from hpsnet.analysis import timedomain as td

    vr = models_dir / "hps_variable_ratio.toml"
    out = {}
    for path in (hps_kinematic, vr):
        for sc in ("rate_0p2", "rate_3"):
            r = td.simulate(path, sc)
            t = np.asarray(r.t)
            late = (t >= 1.0) & (t <= 2.0)
            out[(path.stem, sc)] = {k: (float(np.interp(2.0, t, r[k])), float(np.mean(np.asarray(r[k])[late])))
                                    for k in ("road_wheel_angle", "boost_force", "twist_angle")}
    cr0, vr0 = out[("hps_kinematic", "rate_0p2")], out[("hps_variable_ratio", "rate_0p2")]
    cr3, vr3 = out[("hps_kinematic", "rate_3")], out[("hps_variable_ratio", "rate_3")]
    assert abs(vr0["road_wheel_angle"][0] / cr0["road_wheel_angle"][0] - 1) < 0.05
    assert vr3["road_wheel_angle"][0] > 1.15 * cr3["road_wheel_angle"][0]
    assert vr3["boost_force"][0] > cr3["boost_force"][0] and vr3["boost_force"][1] > cr3["boost_force"][1]
    assert vr3["twist_angle"][1] > cr3["twist_angle"][1]
