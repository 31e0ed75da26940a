"""Linearisation of the time-domain model, static operating points, stability map, valve characteristic,
and the sweep-scenario / valve / linearise / stability subcommands (JSON contracts, bad input)."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis import linearise as L

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "models" / "hps_hydraulic_demo.toml"

EXTRA = """
[analysis.signals]
twist_angle = "valve.spool - valve.sleeve"
boost_force = "cylinder.piston_area*(cylinder.A - cylinder.B)"
cylinder_pressure = "cylinder.A"
steering_torque = "K_B*(valve.spool - valve.sleeve)"

[scenarios.hold]
description = "a small steering-wheel torque, pump ripple on"
t_end = 0.1
set = { "driver.tau" = "1.0" }
"""


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    d = tmp_path_factory.mktemp("lin")
    txt = DEMO.read_text()
    # a driver torque source on the steering wheel so that a scenario can load it
    txt = txt.replace('ports = ["steering_wheel.flange", "torsion_bar.a", "valve.spool"]',
                      'ports = ["steering_wheel.flange", "torsion_bar.a", "valve.spool", "driver.flange"]')
    txt += '\n[components.driver]\ntype = "rotational.TorqueSource"\ntau = "0"\n' + EXTRA
    p = d / "demo.toml"
    p.write_text(txt)
    return {"dir": d, "model": str(p)}


# ------------------------------------------------------------------------ eigen helpers
def test_modes_and_band_max_of_a_known_matrix():
    wn, z = 2 * math.pi * 20.0, 0.05
    A = np.array([[0, 1, 0], [-wn ** 2, -2 * z * wn, 0], [0, 0, -3.0]])
    lam = L.eigenvalues(A)
    rows = L.modes(lam)
    assert len(rows) == 2
    osc = [r for r in rows if r["frequency_hz"] > 0][0]
    assert osc["frequency_hz"] == pytest.approx(20.0 * math.sqrt(1 - z * z), rel=1e-10)
    assert osc["damping_ratio"] == pytest.approx(z, rel=1e-10)
    assert L.band_max(lam, (5, 50)).real == pytest.approx(-z * wn, rel=1e-10)
    assert L.band_max(lam, (30, 50)) is None


# ------------------------------------------------------------------------ the cross-check
def test_linearised_eigenvalues_match_network_roots_finely_segmented(tmp_path):
    """demo model, pipes in 24 segments: eigenvalues of the time-domain Jacobian at a static point
    equal the certified roots of the exact (distributed-pipe) network form to < 1 %."""
    from hpsnet.analysis.roots.window import search
    from hpsnet.assembly.frequency import network

    txt = re.sub(r'(type = "hydraulic.Pipe"\n)', r'\1n_segments = 24\n', DEMO.read_text())
    p = tmp_path / "demo24.toml"
    p.write_text(txt)
    ct, prob = L.time_problem(str(p))
    imap = L.input_map(str(p), ct)
    phi = 0.01
    y = L.static_state(prob, imap, phi)
    lam = L.eigenvalues(prob.jac(0.0, y))
    rect = (-600.0, 10.0, 1.0, 3000.0)
    cn = network(str(p), "coupled", {"twist": phi})
    roots = search(cn, rect).roots
    assert len(roots) >= 4
    inside = lam[(lam.real > rect[0]) & (lam.real < rect[1]) & (lam.imag > rect[2]) & (lam.imag < rect[3])]
    assert len(inside) == len(roots)
    for r in roots:
        k = int(np.argmin(np.abs(inside - r)))
        assert abs(inside[k] - r) / abs(r) < 0.01, (r, inside[k])
    # the same operating point: the time-domain steady pressures equal the operating-point solver's
    d = cn.op.as_dict()
    for name in ("valve.A", "pump.out"):
        assert y[ct.states.index(name)] == pytest.approx(d[name], rel=1e-6)


# ------------------------------------------------------------------------ valve
def test_valve_json_contract(env, run_cli, tmp_path):
    png = tmp_path / "valve.png"
    code, out, _ = run_cli("valve", env["model"], "--points", 9, "--twist-max", "3deg", "--json", "--plot", png)
    assert code == 0
    d = json.loads(out)
    assert set(d) >= {"model", "twist_rad", "twist_deg", "signals", "pressures", "boost_curve", "missing"}
    tw = np.array(d["twist_rad"])
    assert len(tw) == 9 and tw[0] == pytest.approx(-math.radians(3)) and tw[-1] == pytest.approx(math.radians(3))
    s = d["signals"]
    assert d["missing"] == []
    assert np.allclose(s["steering_torque"], 95.0 * tw, rtol=1e-9, atol=1e-12)           # K_B * twist
    bf = np.array(s["boost_force"])
    assert np.allclose(bf, -bf[::-1], rtol=1e-6, atol=1e-6)                               # symmetric valve
    assert np.all(np.diff(bf) > 0)                                                        # boost grows with twist
    p = np.array(s["cylinder_pressure"])
    assert np.all(np.diff(p[4:]) > 0) and p[-1] > 10 * p[4]                               # the valve closes
    assert d["boost_curve"]["steering_torque"] == s["steering_torque"]
    assert png.exists() and png.stat().st_size > 1000


def test_valve_bad_input(env, run_cli):
    code, _, err = run_cli("valve", env["model"], "--twist-max", "0")
    assert code == 2 and "--twist-max" in err
    code, _, err = run_cli("valve", env["model"], "--points", 1)
    assert code == 2 and "--points" in err
    code, _, err = run_cli("valve", env["model"], "--twist-max", "3 kg")
    assert code == 2


# ------------------------------------------------------------------------ linearise / stability
def test_linearise_static_and_simulated(env, run_cli):
    code, out, _ = run_cli("linearise", env["model"], "--twist", "0.01", "--json")
    assert code == 0
    d = json.loads(out)
    assert set(d) >= {"model", "at", "t", "n_states", "eigenvalues", "unstable", "signals", "band_max"}
    ev = d["eigenvalues"]
    assert all(set(r) == {"re", "im", "frequency_hz", "damping_ratio"} for r in ev)
    assert [r["frequency_hz"] for r in ev] == sorted(r["frequency_hz"] for r in ev)
    assert d["signals"]["steering_torque"] == pytest.approx(0.95)
    # from a simulation: the state at t = 0 of scenario hold is the steady start (twist 0)
    code, out, _ = run_cli("linearise", env["model"], "--scenario", "hold", "--at", 0.02, "--json", "--states")
    assert code == 0
    d2 = json.loads(out)
    assert d2["t"] == pytest.approx(0.02) and d2["states"] and len(d2["states"]) == d2["n_states"]
    assert d2["signals"]["twist_angle"] > 0          # the torque twisted the bar


def test_linearise_bad_input(env, run_cli):
    code, _, err = run_cli("linearise", env["model"], "--at", 0.1)
    assert code == 2 and "--scenario" in err
    code, _, err = run_cli("linearise", env["model"], "--scenario", "nope", "--at", 0.1)
    assert code == 2 and "unknown scenario" in err
    code, _, err = run_cli("linearise", env["model"], "--scenario", "hold", "--at", -1)
    assert code == 2 and "--at" in err


def test_stability_json_contract(env, run_cli, tmp_path):
    png = tmp_path / "stab.png"
    code, out, _ = run_cli("stability", env["model"], "--points", 4, "--band", 5, 400, "--json", "--plot", png)
    assert code == 0
    d = json.loads(out)
    assert set(d) >= {"model", "sliding", "band_hz", "n_states", "points", "onset"}
    assert len(d["points"]) == 4 and d["points"][0]["twist_rad"] == 0.0
    for r in d["points"]:
        assert set(r) >= {"twist_rad", "twist_deg", "max_re", "frequency_hz", "damping_ratio", "unstable_total", "steering_torque"}
    assert png.exists()
    # the demo mechanism is held by the tie rods: it cannot slide
    code, _, err = run_cli("stability", env["model"], "--points", 3, "--sliding", 1.0)
    assert code == 2 and "rigid-body" in err


# ------------------------------------------------------------------------ sweep-scenario
def test_sweep_scenario_json_contract(env, run_cli, tmp_path):
    png = tmp_path / "sweep.png"
    code, out, err = run_cli("sweep-scenario", env["model"], "--scenario", "hold", "--param", "pump.speed_rpm",
                             "--values", "900,1200", "--window", 0.06, 0.1, "--band", 100, 400, "--json", "--plot", png)
    assert code == 0, err
    d = json.loads(out)
    assert set(d) >= {"model", "scenario", "param", "signal", "window", "rows", "peak"}
    assert d["signal"] == "boost_force" and d["window"] == [0.06, 0.1]
    rows = d["rows"]
    assert [r["value"] for r in rows] == [900.0, 1200.0]
    for r in rows:
        assert set(r) >= {"value", "ripple_hz", "ripple_rad_s", "amplitude"}
        # the measured dominant frequency is the vane frequency (10 vanes)
        assert r["ripple_hz"] == pytest.approx(10 * r["value"] / 60, rel=5e-3)
        assert r["ripple_rad_s"] == pytest.approx(2 * math.pi * r["ripple_hz"])
        assert r["amplitude"] > 0
    assert d["peak"]["amplitude"] == max(r["amplitude"] for r in rows)
    assert "[1/2]" in err                          # progress on stderr
    assert png.exists()
    # the default window [1.6, 1.7] s is clipped to t_end = 0.1 (length kept)
    code, out, _ = run_cli("sweep-scenario", env["model"], "--scenario", "hold", "--param", "pump.speed_rpm",
                           "--values", "1000", "--json", "--quiet")
    assert code == 0
    assert json.loads(out)["window"] == pytest.approx([0.0, 0.1])


@pytest.mark.parametrize("argv, what", [
    (["--scenario", "hold", "--param", "pump.nope", "--values", "1000"], "unknown parameter"),
    (["--scenario", "nope", "--param", "pump.speed_rpm", "--values", "1000"], "unknown scenario"),
    (["--scenario", "hold", "--param", "pump.speed_rpm", "--values", ","], "--values"),
    (["--scenario", "hold", "--param", "pump.speed_rpm", "--values", "a,b"], "--values"),
    (["--scenario", "hold", "--param", "pump.speed_rpm", "--range", "1:2"], "--range"),
    (["--scenario", "hold", "--param", "pump.speed_rpm"], "--values"),
    (["--scenario", "hold", "--param", "pump.speed_rpm", "--values", "1000", "--signal", "nope"], "unknown signal"),
    (["--scenario", "hold", "--param", "pump.speed_rpm", "--values", "1000", "--window", "0.05", "0.01"], "--window"),
])
def test_sweep_scenario_bad_input(env, run_cli, argv, what):
    code, _, err = run_cli("sweep-scenario", env["model"], *argv)
    assert code == 2
    assert what in err
