"""The speed-sensitive valve (thesis 6.3, VARIATRONIC) and the valve families (``hpsnet valve --family``).

References, each independent of the code under test:
* the family over the pump flow against the closed form: with the cylinder blocked both bridge paths
  carry fixed fractions of the pump flow Q (the same drop P -> T over the same orifice pairs), so the
  chamber pressure (the drop over the closing A -> T orifice) scales exactly as Q^2;
* the valve's orifice areas against the CSV table evaluated by scipy's RegularGridInterpolator and
  against the generator's closed form (eq 3.27 with the twist scale) at the grid nodes;
* the 50 km/h curve against hps_kinematic's eq 3.27 valve, which the table reproduces at that speed.
"""
from __future__ import annotations

import copy
import importlib.util

import numpy as np
import pytest

FAMILY = "vehicle_speed=0 km/h,15 km/h,50 km/h,100 km/h"
SPEEDS_SI = [0.0, 15 / 3.6, 50 / 3.6, 100 / 3.6]


@pytest.fixture(scope="module")
def hps_speed_sensitive(models_dir):
    return models_dir / "hps_speed_sensitive.toml"


def _positive_branch(member, key):
    T = np.asarray(member["steering_torque"], float)
    y = np.asarray(member[key], float)
    k = T >= 0
    return T[k], y[k]


def test_family_shape_and_no_rise_with_speed(run_cli, hps_speed_sensitive, tmp_path):
    png = tmp_path / "family.png"
    res = run_cli.json("valve", hps_speed_sensitive, "--family", FAMILY, "--points", "31", "--plot", png, "--json", "--quiet")
    assert png.stat().st_size > 0
    fam = res["family"]
    assert [m["parameter"] for m in fam] == ["vehicle_speed"] * 4
    assert [m["value"] for m in fam] == pytest.approx(SPEEDS_SI, rel=1e-12)
    for m in fam:
        assert {"steering_torque", "cylinder_pressure", "boost_force"} <= set(m)
        assert len(m["steering_torque"]) == len(m["cylinder_pressure"]) == len(m["boost_force"]) == 31
    # every curve on a common torque grid (interpolated here from the arrays): the pressure never rises with speed
    tmax = min(_positive_branch(m, "cylinder_pressure")[0].max() for m in fam)
    grid = np.linspace(0.0, tmax, 60)
    P = np.array([np.interp(grid, *_positive_branch(m, "cylinder_pressure")) for m in fam])
    assert np.all(np.diff(P, axis=0) <= 1e-6 * P[1:])
    # the mechanism, with margin: at 2 N*m high pressure when parking, little assistance at 100 km/h
    p2 = [np.interp(2.0, *_positive_branch(m, "cylinder_pressure")) for m in fam]
    p0 = np.interp(0.0, *_positive_branch(fam[0], "cylinder_pressure"))      # the on-centre pressure
    assert p2[0] > 2e6 and p2[0] > 5 * p2[3]
    assert p2[3] < 2 * p0
    assert p2[0] > p2[1] > p2[2] > p2[3]
    # the summary at torques is the same interpolation
    at = {a["steering_torque"]: a["cylinder_pressure"] for a in res["at_torque"]}
    assert at[2.0] == pytest.approx(p2, rel=1e-9)


def test_family_over_pump_flow_scales_as_flow_squared(run_cli, hps_kinematic):
    q = [1.0e-4, 1.33e-4, 1.6e-4]
    res = run_cli.json("valve", hps_kinematic, "--family", "Q_pump=1.0e-4 m^3/s,1.33e-4 m^3/s,1.6e-4", "--twist-max", "2deg",
                       "--points", "21", "--json", "--quiet")
    fam = res["family"]
    assert [m["value"] for m in fam] == pytest.approx(q, rel=1e-12)
    p = np.array([m["cylinder_pressure"] for m in fam])
    f = np.array([m["boost_force"] for m in fam])
    assert np.all(p[1] > p[0]) and np.all(p[2] > p[1])          # the pressure rises with the flow
    for k in (1, 2):
        assert p[k] == pytest.approx(p[0] * (q[k] / q[0]) ** 2, rel=1e-3)
        assert f[k] == pytest.approx(f[0] * (q[k] / q[0]) ** 2, rel=1e-3, abs=1e-6)


@pytest.mark.parametrize("family, words", [
    ("vehicle_sped=0 km/h", ["vehicle_sped", "did you mean 'vehicle_speed'"]),
    ("vehicle_speed=5 kg", ["dimension"]),
    ("vehicle_speed=fast", ["fast"]),
    ("vehicle_speed=-5 km/h", ["negative"]),
    ("vehicle_speed", ["NAME=V1,V2"]),
    ("vehicle_speed=0 km/h,", ["empty value"]),
    ("=3", ["no parameter name"]),
    ("vehicle_speed=inf", ["not a finite number"]),
])
def test_family_bad_input(run_cli, hps_speed_sensitive, family, words):
    err = run_cli.error("valve", hps_speed_sensitive, "--family", family, "--points", "5", "--json", "--quiet")
    assert err.count("\n") == 1
    for w in words:
        assert w in err


def _csv_table(path):
    rows = [line.strip().split(",") for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]
    speed = np.array(rows[0][1:], float) / 3.6                        # km/h -> m/s
    twist = np.deg2rad([float(r[0]) for r in rows[1:]])
    area = np.array([r[1:] for r in rows[1:]], float) * 1e-6          # mm^2 -> m^2
    return twist, speed, area


def test_valve_areas_against_the_table(hps_speed_sensitive, models_dir):
    """SpeedSensitiveValve.areas against scipy on the CSV: exact on the grid lines (where the 2-D pchip
    patches are 1-D pchip, as RegularGridInterpolator's), within the difference of the two pchip
    surfaces off them; opening = A(-phi), closing = A(phi); the neutral area the same at every speed."""
    import sympy as sp
    from scipy.interpolate import RegularGridInterpolator

    from hpsnet.model.model import load
    from hpsnet.model.table_functions import TableHandle

    model = load(hps_speed_sensitive)
    comp = copy.copy(model.components["valve"])              # bound here as flatten binds it while the equations run
    comp.area = TableHandle(model.tables["valve.area"])
    comp.area_min = sp.Float(comp.values["area_min"])
    twist, speed, area = _csv_table(models_dir / "tables" / "speed_sensitive_valve.csv")
    ref = RegularGridInterpolator((twist, speed), area, method="pchip")

    def areas(phi, v):
        comp.vehicle_speed = sp.Float(v)
        a_open, a_close = comp.areas(sp, sp.Float(phi))
        return float(a_open), float(a_close)

    on_lines = [(twist[130], 4.0), (twist[150], 21.3), (0.0123, speed[2]), (-0.0311, speed[7]), (0.05, speed[10])]
    off_lines = [(0.0123, 4.1667), (0.02, 13.9), (-0.017, 7.7), (0.031, 27.0), (0.0005, 1.0)]
    for phi, v in on_lines + off_lines:
        a_open, a_close = areas(phi, v)
        rel = 1e-9 if (phi, v) in on_lines else 1e-2
        assert a_close == pytest.approx(float(ref([[phi, v]])[0]), rel=rel)
        assert a_open == pytest.approx(float(ref([[-phi, v]])[0]), rel=rel)
    neutral = [areas(0.0, v)[1] for v in SPEEDS_SI]
    assert neutral == pytest.approx([neutral[0]] * 4, rel=1e-12)
    assert neutral[0] == pytest.approx(4.594e-6, rel=1e-3)                 # hps_kinematic's B1*W1 + B2*W2
    # Fig 6.10's shape: at a given twist the closing area is smaller at a lower speed
    for phi in (0.01, 0.02, 0.03):
        a = [areas(phi, v)[1] for v in SPEEDS_SI]
        assert a[0] < a[1] < a[2] < a[3]


def test_table_is_the_generators(models_dir):
    """The CSV is what models/tables/make_speed_sensitive_valve.py computes (eq 3.27 with the twist scale)."""
    spec = importlib.util.spec_from_file_location("_make_ssv", models_dir / "tables" / "make_speed_sensitive_valve.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    twist, speed, area = _csv_table(models_dir / "tables" / "speed_sensitive_valve.csv")
    expect = gen.area(twist[:, None], speed[None, :] * 3.6)
    assert area == pytest.approx(expect, rel=1e-7)
    assert gen.twist_scale(50.0) == pytest.approx(1.0)


def test_50_kmh_is_the_kinematic_valve(run_cli, hps_speed_sensitive, hps_kinematic):
    """s(50 km/h) = 1: below the floor's reach the curve is hps_kinematic's eq 3.27 valve (within the table's
    interpolation, 0.05 deg nodes)."""
    a = run_cli.json("valve", hps_speed_sensitive, "--family", "vehicle_speed=50 km/h", "--twist-max", "1.5deg", "--points", "13",
                     "--json", "--quiet")["family"][0]
    b = run_cli.json("valve", hps_kinematic, "--twist-max", "1.5deg", "--points", "13", "--json", "--quiet")["boost_curve"]
    assert a["steering_torque"] == pytest.approx(b["steering_torque"], rel=1e-12)
    assert a["cylinder_pressure"] == pytest.approx(b["cylinder_pressure"], rel=5e-3)


def test_time_domain_at_100_kmh_follows_the_quasi_static_curve(run_cli, hps_speed_sensitive, tmp_path):
    """The speed scenario (wheels held, ripple off): the slow torque ramp passes through the quasi-static
    boost curve where the rack hardly moves (100 km/h: a shallow curve, the wheels turn < 1 deg)."""
    out = tmp_path / "s100.csv"
    code, _, err = run_cli("simulate", hps_speed_sensitive, "--scenario", "speed_100", "--out", out, "--quiet")
    assert code == 0, err
    d = np.genfromtxt(out, delimiter=",", names=True)
    fam = run_cli.json("valve", hps_speed_sensitive, "--family", "vehicle_speed=100 km/h", "--twist-max", "2.5deg",
                       "--points", "26", "--json", "--quiet")["family"][0]
    T, P = _positive_branch(fam, "cylinder_pressure")
    for t in (1.0, 2.0, 3.4):
        i = int(np.searchsorted(d["t"], t))
        assert d["cylinder_pressure"][i] == pytest.approx(np.interp(d["steering_torque"][i], T, P), rel=0.03)
    assert np.rad2deg(d["road_wheel_angle"][-1]) < 1.0
    assert np.all(np.abs(np.diff(d["cylinder_pressure"])) < 1e3)   # ripple off: smooth (the 1.7 % ripple gives ~4e3 Pa steps)


def test_extends_replaces_a_component_whose_type_changes(write_model):
    """[model] extends: a component table with another type replaces the base's (its keys belong to the
    base's type); the same type merges key by key."""
    from hpsnet.model.model import load

    write_model("""
        [model]
        name = "base"
        [components.a]
        type = "rotational.Inertia"
        J = 0.1
        [components.s]
        type = "rotational.Spring"
        k = 100
        d = 2
        [[connections]]
        ports = ["a.flange", "s.a"]
        [components.g]
        type = "rotational.SpeedSource"
        omega = "2"
        [[connections]]
        ports = ["s.b", "g.flange"]
        """, name="base.toml")
    child = write_model("""
        [model]
        name = "child"
        extends = "base.toml"
        [components.a]
        J = 0.2
        [components.g]
        type = "rotational.Fixed"
        """, name="child.toml")
    m = load(child)
    assert m.components["a"].values["J"] == pytest.approx(0.2)        # merged
    assert m.components["s"].values["d"] == pytest.approx(2.0)
    assert type(m.components["g"]).__name__ == "Fixed"                # replaced: the base's omega is not carried over
