"""models/hps_vehicle.toml (issue 19): hps_kinematic with a regulated pump, a relief valve, rack end stops and the
torsion-bar stop.

Default run (cheap): the stops are open at the reference configuration, so the mechanical modes are hps_kinematic's
exactly (the stops contribute exact zeros, not small numbers), and the analyses say so; ``inherit = false`` is what
drops the base pump's ``flow``.

Slow (``-m slow``; each scenario is its own derivation, ~1-3 min of CPU each):
* ``lock_to_lock``: the rack reaches its stops (30-100 mm of travel) and the relief valve holds the pressure: at most
  12 MPa, and at each lock between the cracking and the fully-open pressure (8.3-8.8 MPa);
* ``manual`` (pump at 0 rpm): the rack moves, the torsion bar sits on its stop (4 deg) and carries no more than its
  6.6 N*m -- the rest goes through the stop;
* ``cold_start`` and ``hot`` run; the cold oil's line losses raise the pump pressure;
* the static boost curve (``hpsnet valve``) levels off at the relief pressure where hps_kinematic's keeps rising;
* at the operating point the relief and suction valves carry nothing: the pressures equal those of hps_kinematic
  with Q_pump set to the regulated flow.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis import timedomain as td
from hpsnet.model.model import load

MODELS = Path(__file__).resolve().parents[1] / "models"
VEH = MODELS / "hps_vehicle.toml"
KIN = MODELS / "hps_kinematic.toml"
P_CRACK, P_FULL = 8.3e6, 8.8e6
K_B, TWIST_MAX = 95.0, math.radians(4.0)


def test_vehicle_modes_are_kinematic_modes_with_the_stops_open(run_cli):
    v = run_cli.json("modal", VEH, "--json")
    k = run_cli.json("modal", KIN, "--json")
    assert [m["frequency_hz"] for m in v["modes"]] == [m["frequency_hz"] for m in k["modes"]]   # bit for bit
    notes = " | ".join(v["notes"])
    assert "'rack_stop'" in notes and "'twist_stop'" in notes and "open at the linearisation point" in notes
    assert "notes" not in k


def test_vehicle_pump_is_regulated():
    m = load(VEH)
    pump = m.components["pump"]
    assert pump.regulated and m.components["pump"].values["flow"] == 0.0
    assert m.symbols["D_pump"] == pytest.approx(9.6e-6)
    assert load(KIN).components["pump"].regulated is False          # the base keeps its fixed flow


def test_inherit_false_needs_a_base_and_a_bool(write_model, run_cli):
    text = """
[model]
name = "x"
[components.m]
type = "translational.Mass"
inherit = false
m = 1.0
"""
    err = run_cli.error("check", write_model(text))
    assert "component 'm': inherit" in err and "variant file" in err
    base = write_model(text.replace("inherit = false\n", ""), "base.toml")
    child = write_model(f'[model]\nname = "y"\nextends = "{base.name}"\n[components.m]\ninherit = "no"\n', "child.toml")
    assert "must be true or false" in run_cli.error("check", child)
    child = write_model(f'[model]\nname = "y"\nextends = "{base.name}"\n[components.m]\ninherit = false\n', "child2.toml")
    assert "has no 'type'" in run_cli.error("check", child)           # replaced whole: nothing of the base's is left


# ------------------------------------------------------------------------------------------------ slow: the scenarios
_RUNS: dict = {}


def _run(scenario):
    if scenario not in _RUNS:
        r = td.simulate(VEH, scenario)
        assert r.complete
        _RUNS[scenario] = r
    return _RUNS[scenario]


@pytest.mark.slow
def test_lock_to_lock_relief_holds_the_pressure_at_the_stops():
    r = _run("lock_to_lock")
    t = r.t
    rack = r["rack"]
    assert 0.030 <= np.max(np.abs(rack)) <= 0.100                      # measured: 78.7 mm
    assert np.max(rack) > 0.075 and np.min(rack) < -0.075               # both locks reached
    assert np.max(r["cylinder_pressure"]) <= 12e6                       # measured: 8.68 MPa (the impact)
    assert np.max(r["cylinder_pressure_B"]) <= 12e6
    for name, span in (("cylinder_pressure", (2.7, 3.0)), ("cylinder_pressure_B", (7.9, 8.2))):
        held = r[name][(t >= span[0]) & (t <= span[1])]                 # held at a lock: the relief valve's range
        assert P_CRACK < held.min() and held.max() < P_FULL             # measured: 8.60 MPa
    stroke = r["rack_stroke"][(t >= 2.7) & (t <= 3.0)]
    assert np.all(stroke > 0.075) and np.all(stroke < 0.0760)           # on the stop (0.3-0.4 mm into it)


@pytest.mark.slow
def test_manual_steering_through_the_twist_stop():
    r = _run("manual")
    t = r.t
    assert r["rack"][-1] > 5e-3                                         # the rack moves (measured: 10.9 mm)
    late = t >= 1.5
    assert np.all(r["twist_angle"][late] > TWIST_MAX)                   # on the stop (measured 4.02 deg)
    assert np.all(r["twist_angle"][late] < TWIST_MAX * 1.05)
    # the driver's torque exceeds what the bar carries at its stop: the rest goes through the stop
    assert np.min(r["driver.torque"][late]) > 1.1 * K_B * TWIST_MAX      # measured: 8.1-9.5 N*m against 6.6 N*m
    assert np.max(np.abs(r["boost_force"])) < 50                        # no assistance (measured 22 N: the oil's drag)


@pytest.mark.slow
def test_cold_start_and_hot_run():
    cold, hot = _run("cold_start"), _run("hot")
    for r in (cold, hot):
        assert r["rack"][-1] > 0.03                                      # the 3 rad/s input steers both
    # 170x the viscosity: the supply line's laminar loss raises the pump pressure at the same flow (measured 1.36 / 0.66 MPa)
    assert np.median(cold["pump_pressure"]) > 1.5 * np.median(hot["pump_pressure"])


@pytest.mark.slow
def test_boost_curve_levels_off_at_the_relief_pressure(run_cli):
    """hps_kinematic's closes its valve into a dead end: 1305 MPa at 2.3 deg, no steady state past 2.35 deg (the
    stability map had to stop there); hps_vehicle's relief valve holds 8.6 MPa from 2.4 deg on, to 3 deg and beyond."""
    v = run_cli.json("valve", VEH, "--twist-max", "3deg", "--points", "31", "--json")
    k = run_cli.json("valve", KIN, "--twist-max", "2.3deg", "--points", "47", "--json")
    pv, pk = np.array(v["signals"]["cylinder_pressure"]), np.array(k["signals"]["cylinder_pressure"])
    assert P_CRACK < pv.max() < P_FULL                                   # measured: 8.60 MPa from 2.4 deg
    assert pk.max() > 100 * P_FULL                                       # measured: 1305 MPa at 2.3 deg


@pytest.mark.slow
def test_relief_and_suction_carry_nothing_at_the_operating_point(run_cli):
    """hps_vehicle's operating point equals hps_kinematic's with Q_pump at the regulated flow (1200 rpm): the shut
    relief and suction valves add no flow, the regulated pump is the same flow source."""
    n, d, q, p = 1200.0 / 60, 9.6e-6, 1.33e-4, 8
    q_reg = n * d * (1 + (n * d / q) ** p) ** (-1 / p)
    v = run_cli.json("check", VEH, "--json")
    kin = load(KIN).variant(set={"Q_pump": q_reg})
    from hpsnet.assembly.operating import operating_point

    op = operating_point(kin)
    for node, pv in v["operating_point"].items():
        if node in op.names:
            assert pv == pytest.approx(op[node], rel=1e-9, abs=1e-6)
    assert any("'relief'" in s and "closed" in s for s in v["notes"])
