"""Frequency responses (``hpsnet frf``, :mod:`hpsnet.analysis.frf`) and the state space of the linearised model
(``Linearisation.to_control()``, ``hpsnet linearise --export``), against independent references:

* a mass-spring-damper against its closed form (exact network form and --lumped, <= 1e-9);
* a tank-pipe-volume line against the exact transfer matrix of the distributed line, written here from
  the thesis's line equations (eq 2.7 with per-unit-length R', L', C'; <= 1e-6);
* python-control's StateSpace: its poles against ``hpsnet linearise``'s eigenvalues and
  ``control.frequency_response`` against ``hpsnet frf --lumped``;
* the npz/mat export's contents, and bad input (one line, exit 2).
"""
from __future__ import annotations

import numpy as np
import pytest

M, K, C = 2.0, 800.0, 4.0

MSD = f"""
[model]
name = "msd"

[parameters]
m = "{M} kg"
k = "{K} N/m"
c = "{C} N*s/m"

[components.mass]
type = "translational.Mass"
m = "m"

[components.spring]
type = "translational.Spring"
k = "k"
d = "c"

[components.wall]
type = "translational.Fixed"

[components.push]
type = "translational.ForceSource"
F = "0"

[[connections]]
ports = ["mass.flange", "spring.a", "push.flange"]

[[connections]]
ports = ["spring.b", "wall.flange"]

[analysis.signals]
spring_force = "k*(mass.flange - wall.flange)"

[scenarios.hold]
t_end = 0.05
set = {{ "push.F" = "3" }}
"""

# the thesis's line (eq 2.7) between a tank (p = 0) and a volume fed by a flow source
RHO, BETA, NU = 870.0, 1.5e9, 3e-5
L_LINE, R_I, WALL, E_WALL, POISSON = 2.5, 5e-3, 3e-3, 5e8, 0.5
V_VOL = 2e-5

TPV = f"""
[model]
name = "tank_pipe_volume"

[fluid]
density = "{RHO} kg/m^3"
bulk_modulus = "{BETA} Pa"
kinematic_viscosity = "{NU} m^2/s"

[components.pump]
type = "hydraulic.Pump"
flow = "1e-4 m^3/s"

[components.line]
type = "hydraulic.Pipe"
length = "{L_LINE} m"
inner_radius = "{R_I} m"
wall_thickness = "{WALL} m"
wall_modulus = "{E_WALL} Pa"
wall_poisson = {POISSON}
n_segments = 6

[components.vol]
type = "hydraulic.Volume"
V = "{V_VOL} m^3"

[components.tank]
type = "hydraulic.Tank"

[[connections]]
ports = ["tank.port", "line.a"]

[[connections]]
ports = ["line.b", "vol.port", "pump.out"]

[analysis.signals]
volume_pressure = "vol.port"
"""


def msd_closed_form(f):
    s = 2j * np.pi * np.asarray(f)
    x = 1.0 / (M * s ** 2 + C * s + K)
    return {"mass": x, "mass.v": s * x, "spring_force": K * x}


def line_closed_form(f):
    """p_volume / q_pump of the tank-line-volume circuit from the distributed line (thesis eq 2.7):
    [p_b; -q_b] = [[cosh γl, -Z_c sinh γl], [-sinh(γl)/Z_c, cosh γl]]·[p_a; q_a], γ = sqrt(Z'Y'),
    Z_c = sqrt(Z'/Y'), Z' = L's + R', Y' = C's; p_a = 0 at the tank; at the volume
    q_pump = -q_b + (V/β)·s·p_b."""
    s = 2j * np.pi * np.asarray(f)
    r_o = R_I + WALL
    area = np.pi * R_I ** 2
    beta_e = 1.0 / (1.0 / BETA + 2.0 / E_WALL * ((r_o ** 2 + R_I ** 2) / (r_o ** 2 - R_I ** 2) + POISSON))
    Rp, Lp, Cp = 8 * RHO * NU / (np.pi * R_I ** 4), RHO / area, area / beta_e
    Z, Y = Lp * s + Rp, Cp * s
    g, Zc = np.sqrt(Z * Y), np.sqrt(Z / Y)
    ch, sh = np.cosh(g * L_LINE), np.sinh(g * L_LINE)
    # p_a = 0: p_b = -Z_c·sinh·q_a and the flow into the line at b is q_b = -cosh·q_a = cosh·p_b/(Z_c·sinh);
    # at the volume's node q_pump = q_b + (V/β)·s·p_b
    return 1.0 / (ch / (Zc * sh) + V_VOL / BETA * s)


@pytest.fixture
def msd(write_model):
    return write_model(MSD, "msd.toml")


@pytest.fixture
def tpv(write_model):
    return write_model(TPV, "tpv.toml")


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(b))))


# ------------------------------------------------------------------------- closed forms
def test_msd_against_closed_form(msd):
    from hpsnet.analysis.frf import frf

    f = np.geomspace(0.5, 50, 41)
    ref = msd_closed_form(f)
    for out, h in ref.items():
        exact = frf(msd, "push.F", out, f)
        assert exact.method == "network"
        assert rel(exact.response, h) <= 1e-9, out
        lumped = frf(msd, "push.F", out, f, lumped=True)
        assert rel(lumped.response, h) <= 1e-9, out
    pk = frf(msd, "push.F", "mass", np.linspace(1, 6, 501)).peak()
    wd = np.sqrt(K / M - (C / M) ** 2 / 2) / (2 * np.pi)        # resonance of |x/F| (closed form)
    assert abs(pk["interpolated_hz"] - wd) < 1e-4 * wd


def test_pipe_line_against_transfer_matrix(tpv):
    from hpsnet.analysis.frf import frf

    f = np.geomspace(1.0, 3000.0, 60)
    res = frf(tpv, "pump.flow", "volume_pressure", f)
    assert rel(res.response, line_closed_form(f)) <= 1e-6
    same = frf(tpv, "pump.flow", "vol.port", f)               # the node by its port: the same quantity
    assert rel(same.response, res.response) <= 1e-12
    # the lumped line (6 segments) agrees at low frequency only: the exact form is not the lumped one
    low = np.array([1.0, 2.0, 5.0])
    lump = frf(tpv, "pump.flow", "volume_pressure", low, lumped=True)
    assert rel(lump.response, line_closed_form(low)) < 1e-2


# ------------------------------------------------------------------------- state space / python-control
def test_to_control_against_linearise_and_frf_lumped(msd, run_cli):
    control = pytest.importorskip("control")
    from hpsnet.analysis.linearise import linearise

    lin = linearise(msd, "hold", at=0.02)
    sys = lin.to_control()
    assert sys.input_labels == ["push_F"] and sys.state_labels == ["mass", "mass_v"]
    assert "spring_force" in sys.output_labels
    lam = np.sort_complex(control.poles(sys))
    cli = run_cli.json("linearise", msd, "--scenario", "hold", "--at", "0.02", "--json")
    ref = [complex(r["re"], r["im"]) for r in cli["eigenvalues"]]
    ref = np.sort_complex(np.array(ref + [z.conjugate() for z in ref if z.imag > 0]))
    assert np.allclose(lam, ref, rtol=1e-12, atol=0)
    f = np.geomspace(1, 30, 13)
    fr = run_cli.json("frf", msd, "--input", "push.F", "--output", "spring_force", "--freq", "1:30:13", "--lumped",
                      "--scenario", "hold", "--at", "0.02", "--json")
    assert np.allclose(fr["frequency_hz"], f, rtol=1e-12)
    resp = control.frequency_response(sys, 2 * np.pi * f)
    h = resp.complex[sys.output_labels.index("spring_force"), 0]
    assert rel(np.array(fr["re"]) + 1j * np.array(fr["im"]), h) <= 1e-10
    assert rel(h, msd_closed_form(f)["spring_force"]) <= 1e-9


def test_to_control_hydraulic_line(tpv):
    control = pytest.importorskip("control")
    from hpsnet.analysis.frf import frf
    from hpsnet.analysis.linearise import linearise

    lin = linearise(tpv, inputs=["pump.flow"])
    sys = lin.to_control()
    assert np.allclose(np.sort_complex(control.poles(sys)), np.sort_complex(lin.eigenvalues), rtol=1e-10)
    f = np.array([3.0, 30.0, 300.0])
    h = control.frequency_response(sys, 2 * np.pi * f).complex[sys.output_labels.index("volume_pressure"), 0]
    assert rel(frf(tpv, "pump.flow", "volume_pressure", f, lumped=True).response, h) <= 1e-10


def test_export_npz_and_mat(msd, run_cli, tmp_path):
    out = tmp_path / "ss.npz"
    cli = run_cli.json("linearise", msd, "--scenario", "hold", "--at", "0.02", "--export", out, "--json")
    d = np.load(out)
    assert set(d.files) == {"A", "B", "C", "D", "states", "inputs", "outputs"}
    assert list(d["states"]) == ["mass", "mass.v"] and list(d["inputs"]) == ["push.F"]
    assert list(d["outputs"])[:2] == ["mass", "mass.v"] and "spring_force" in list(d["outputs"])
    assert np.allclose(d["A"], [[0, 1], [-K / M, -C / M]], rtol=1e-12)
    assert np.allclose(d["B"], [[0], [1 / M]], rtol=1e-12)
    i = list(d["outputs"]).index("spring_force")
    assert np.allclose(d["C"][i], [K, 0], rtol=1e-12) and np.allclose(d["D"], 0)
    lam = np.linalg.eigvals(d["A"])
    assert np.allclose(np.sort(lam.imag[lam.imag > 0]), [r["im"] for r in cli["eigenvalues"]], rtol=1e-12)
    scipy_io = pytest.importorskip("scipy.io")
    mat = tmp_path / "ss.mat"
    run_cli.json("linearise", msd, "--scenario", "hold", "--at", "0.02", "--export", mat, "--json")
    m = scipy_io.loadmat(mat)
    assert np.allclose(m["A"], d["A"]) and np.allclose(m["B"], d["B"]) and np.allclose(m["C"], d["C"])
    assert [str(x[0]) for x in m["inputs"].ravel()] == ["push.F"]


def test_frf_json_contract(msd, run_cli, tmp_path):
    d = run_cli.json("frf", msd, "--input", "push.F", "--output", "mass", "--freq", "1:10:5", "--json",
                     "--plot", tmp_path / "bode.png")
    for k in ("input", "output", "frequency_hz", "re", "im", "magnitude", "phase_deg"):
        assert k in d
    assert d["input"] == "push.F" and d["output"] == "mass" and len(d["magnitude"]) == 5
    assert np.allclose(d["frequency_hz"], np.geomspace(1, 10, 5))
    h = np.array(d["re"]) + 1j * np.array(d["im"])
    assert np.allclose(np.abs(h), d["magnitude"]) and (tmp_path / "bode.png").stat().st_size > 1000
    code, out, _ = run_cli("frf", msd, "--input", "push.F", "--output", "mass", "--freq", "lin:0:10:6")
    assert code == 0 and "peak |H|" in out


# ------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, words", [
    (["--input", "push.X", "--output", "mass", "--freq", "1:10:5"], ["--input", "'X'"]),
    (["--input", "nobody.F", "--output", "mass", "--freq", "1:10:5"], ["--input", "'nobody'"]),
    (["--input", "pushF", "--output", "mass", "--freq", "1:10:5"], ["--input"]),
    (["--input", "push.F", "--output", "masss", "--freq", "1:10:5"], ["--output", "'masss'", "mass"]),
    (["--input", "push.F", "--output", "k", "--freq", "1:10:5"], ["--output", "'k'"]),
    (["--input", "push.F", "--output", "mass", "--freq", "1:10"], ["--freq"]),
    (["--input", "push.F", "--output", "mass", "--freq", "0:10:5"], ["--freq", "LO > 0"]),
    (["--input", "push.F", "--output", "mass", "--freq", "a:b:c"], ["--freq"]),
    (["--input", "push.F", "--output", "mass", "--freq", "10:1:5"], ["--freq"]),
    (["--input", "push.F", "--output", "mass", "--freq", "1:10:5", "--at", "0.1"], ["--at"]),
    (["--input", "push.F", "--output", "mass", "--freq", "1:10:5", "--lumped", "--output", "nothing"], ["'nothing'"]),
])
def test_bad_input(msd, run_cli, args, words):
    err = run_cli.error("frf", msd, *args)
    assert err.count("\n") == 1 and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


ROT = """
[model]
name = "rot"
[components.disc]
type = "rotational.Inertia"
J = "0.01 kg*m^2"
[components.shaft]
type = "rotational.Spring"
k = "50 N*m/rad"
[components.motor]
type = "rotational.SpeedSource"
omega = "0"
[components.load]
type = "rotational.TorqueSource"
[[connections]]
ports = ["motor.flange", "shaft.a"]
[[connections]]
ports = ["shaft.b", "disc.flange", "load.flange"]
"""


def test_prescribed_motion_is_no_input(write_model, run_cli):
    p = write_model(ROT, "rot.toml")
    err = run_cli.error("frf", p, "--input", "motor.omega", "--output", "disc", "--freq", "1:10:5")
    assert "prescribed motion" in err and err.count("\n") == 1
    d = run_cli.json("frf", p, "--input", "load.tau", "--output", "disc", "--freq", "1:10:3", "--json")
    s = 2j * np.pi * np.array(d["frequency_hz"])
    assert rel(np.array(d["re"]) + 1j * np.array(d["im"]), 1 / (0.01 * s ** 2 + 50)) <= 1e-9


def test_ripple_peak_against_coupled_root(hps_kinematic, run_cli):
    """The thesis's ripple cross-check, exactly: the FRF from the pump's flow to the cylinder pressure
    (distributed lines) peaks at the lightly damped coupled root's frequency |Im λ|/2π."""
    fr = run_cli.json("frf", hps_kinematic, "--input", "pump.flow", "--output", "cylinder_pressure",
                      "--freq", "lin:220:255:351", "--json")
    roots = run_cli.json("roots", hps_kinematic, "--re", "-300", "1", "--im", "1300", "1700", "--json")["roots"]
    assert len(roots) == 1
    f_root = roots[0]["frequency_hz"]
    assert abs(fr["peak"]["interpolated_hz"] - f_root) < 1e-3 * f_root


def test_coupled_network_against_lumped_lines(tmp_path):
    """Mechanics and hydraulics coupled (the demo circuit with a driver torque): the exact response (distributed
    lines, T(s)) and the linearised time-domain model (8 lumped segments per line) are two independent
    derivations. Below the first line resonances they agree to the lumping error (~1e-9 at 2 Hz), for both a
    mechanical and a hydraulic input and outputs of every kind (a signal, a DOF, a DOF velocity, a port of a
    massless node)."""
    from pathlib import Path

    from hpsnet.analysis.frf import frf
    from hpsnet.analysis.linearise import linearise

    txt = (Path(__file__).resolve().parents[1] / "models" / "hps_hydraulic_demo.toml").read_text()
    txt = txt.replace('ports = ["steering_wheel.flange", "torsion_bar.a", "valve.spool"]',
                      'ports = ["steering_wheel.flange", "torsion_bar.a", "valve.spool", "driver.flange"]')
    txt += ('\n[components.driver]\ntype = "rotational.TorqueSource"\ntau = "0"\n'
            '[analysis.signals]\ncylinder_pressure = "cylinder.A"\nrack_position = "gear.rack"\n')
    p = tmp_path / "demo.toml"
    p.write_text(txt)
    f = np.array([2.0, 10.0])
    op = {"twist": 0.01}
    lin = linearise(p, operating=op, inputs=["driver.tau", "pump.flow"])
    for inp in ("driver.tau", "pump.flow"):
        for out, lumped_out in (("cylinder_pressure", "cylinder_pressure"), ("housing", "housing"),
                                ("steering_wheel.v", "steering_wheel.v"), ("gear.rack", "rack_position")):
            exact = frf(p, inp, out, f, operating=op).response
            lumped = lin.frequency_response(f, inp, lumped_out)
            err = np.abs(lumped - exact) / np.abs(exact)
            assert err[0] < 1e-7 and err[1] < 1e-5, (inp, out, err)
