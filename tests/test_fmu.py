"""``hpsnet fmu``: the FMI 2.0 co-simulation FMU, run by fmpy (a client hpsnet did not write).

* a rotor on a spring-damper driven by a torque source: the FMU under fmpy against ``hpsnet
  simulate`` of the same piecewise-constant torque (<= 1e-3 of the output's range), and against the
  closed-form step response of the damped oscillator, with an FMU parameter changed (K);
* models/hps_kinematic.toml with the input driver.tau and the outputs twist_angle, rack over 0.2 s
  against ``hpsnet simulate`` with the same torque;
* fmpy's validation accepts the modelDescription.xml; the variables are what the CLI was asked for;
* a parameter tuned between communication steps (fmpy's FMU2Slave driven by hand) against the
  closed form of the oscillator that changes its stiffness there;
* bad input: an input or output that does not exist, --out not .fmu -- one line, exit 2, no file.

fmpy runs the FMUs in a child process that ends with ``os._exit``: pythonfmu 0.7.0's library can
abort the interpreter that loaded it at exit ("corrupted double-linked list", after the results
are complete; pythonfmu issue #228) -- the test must not depend on that.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

pytest.importorskip("pythonfmu")
fmpy = pytest.importorskip("fmpy")

J, K, D = 0.01, 100.0, 0.2           # kg m^2, N m/rad, N m s/rad

ROTOR = f"""
[model]
name = "rotor_on_spring"

[parameters]
K = "{K} N*m/rad"
D = "{D} N*m*s/rad"

[components.rotor]
type = "rotational.Inertia"
J = "{J} kg*m^2"

[components.spring]
type = "rotational.Spring"
k = "K"
d = "D"

[components.ground]
type = "rotational.Fixed"

[components.drive]
type = "rotational.TorqueSource"
tau = "0"

[[connections]]
ports = ["rotor.flange", "spring.a", "drive.flange"]

[[connections]]
ports = ["spring.b", "ground.flange"]

[scenarios.steps]
t_end = 0.6
set = {{ "drive.tau" = "step(0.3, y0=1, y1=2)" }}
"""

#: runs fmpy.simulate_fmu for each job of a JSON file and writes the results (npz), then os._exit
RUNNER = r"""
import json, os, sys
import numpy as np
import fmpy
jobs = json.load(open(sys.argv[1]))
out = {}
for k, job in enumerate(jobs):
    inp = None
    if job.get("input"):
        names = job["input"]["names"]
        inp = np.array([tuple(r) for r in job["input"]["rows"]], dtype=[("time", float)] + [(n, float) for n in names])
    r = fmpy.simulate_fmu(job["fmu"], stop_time=job["stop"], output_interval=job["step"], input=inp,
                          start_values=job.get("start_values", {}), output=job["outputs"])
    out[f"{k}:time"] = r["time"]
    for n in job["outputs"]:
        out[f"{k}:{n}"] = r[n]
np.savez(sys.argv[2], **out)
sys.stdout.flush()
os._exit(0)
"""


#: drives an FMU through fmpy's FMU2Slave by hand: torque set at initialisation, K changed between two
#: communication steps; the time, rotor and rotor.v rows to an .npy, then os._exit
MANUAL = r"""
import json, os, sys
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
job = json.load(open(sys.argv[1]))
md = read_model_description(job["fmu"])
vr = {v.name: v.valueReference for v in md.modelVariables}
f = FMU2Slave(guid=md.guid, unzipDirectory=extract(job["fmu"]), modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="hpsnet")
f.instantiate()
f.setupExperiment(startTime=0.0)
f.enterInitializationMode()
f.setReal([vr["drive.tau"]], [job["tau"]])
f.exitInitializationMode()
outs = [vr["rotor"], vr["rotor.v"]]
h, rows = job["step"], [[0.0] + list(f.getReal(outs))]
for k in range(job["n"]):
    if k == job["n_switch"]:
        f.setReal([vr["K"]], [job["K2"]])
    f.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    rows.append([(k + 1) * h] + list(f.getReal(outs)))
f.terminate()
f.freeInstance()
np.save(sys.argv[2], np.array(rows))
sys.stdout.flush()
os._exit(0)
"""


def run_fmpy(tmp_path, jobs, cache=None):
    """[{name: array}] per job, from fmpy in a child process (``cache``: its HPSNET_CACHE_DIR, default
    the session's)."""
    spec = tmp_path / "jobs.json"
    spec.write_text(json.dumps(jobs))
    res = tmp_path / "fmpy_result.npz"
    env = dict(os.environ)
    if cache is not None:
        env["HPSNET_CACHE_DIR"] = str(cache)
    proc = subprocess.run([sys.executable, "-c", RUNNER, str(spec), str(res)], capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = np.load(res)
    out = []
    for k, job in enumerate(jobs):
        out.append({n: data[f"{k}:{n}"] for n in ["time"] + job["outputs"]})
    return out


def read_csv(path) -> dict:
    """The columns of an ``hpsnet simulate`` CSV by name (names with dots kept)."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(header)}


def free_response(s, theta0, omega0, tau, k, d=D, j=J):
    """theta(t0 + s) of J theta'' + d theta' + k theta = tau from theta0, omega0 at t0."""
    wn = math.sqrt(k / j)
    z = d / (2 * math.sqrt(k * j))
    wd = wn * math.sqrt(1 - z * z)
    a = theta0 - tau / k
    b = (omega0 + z * wn * a) / wd
    return tau / k + np.exp(-z * wn * s) * (a * np.cos(wd * s) + b * np.sin(wd * s))


def closed_form(t, tau, k=K, d=D, j=J):
    """theta(t) of J theta'' + d theta' + k theta = tau (a step at t = 0), at rest at t = 0."""
    wn = math.sqrt(k / j)
    z = d / (2 * math.sqrt(k * j))
    wd = wn * math.sqrt(1 - z * z)
    return tau / k * (1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t)))


@pytest.fixture
def rotor_fmu(tmp_path, write_model, run_cli):
    model = write_model(ROTOR)
    fmu = tmp_path / "rotor.fmu"
    info = run_cli.json("fmu", model, "--inputs", "drive.tau", "--outputs", "rotor,rotor.v", "--scenario", "steps",
                        "--out", fmu, "--json")
    return model, fmu, info


def test_rotor_fmu_against_simulate_and_closed_form(rotor_fmu, tmp_path, run_cli):
    model, fmu, info = rotor_fmu
    assert [v["name"] for v in info["inputs"]] == ["drive.tau"]
    assert [v["name"] for v in info["outputs"]] == ["rotor", "rotor.v"]
    assert {v["name"]: v["start"] for v in info["parameters"]} == {"K": pytest.approx(K), "D": pytest.approx(D)}
    assert info["warnings"] == []           # a torque acts as it is: holding it over a step is exact
    # the resources hold the model, and the FMU does not need the user's file
    names = zipfile.ZipFile(fmu).namelist()
    assert "resources/model/model.toml" in names and "modelDescription.xml" in names
    model.unlink()

    # fmpy's own validation of modelDescription.xml
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    var = {v.name: v for v in md.modelVariables}
    assert var["drive.tau"].causality == "input" and var["drive.tau"].variability == "continuous"
    assert var["rotor"].causality == "output" and var["K"].causality == "parameter"

    # (a) the torque 1 -> 2 N m at t = 0.3 s (a communication point: fmpy applies the right-hand value there)
    step = 1e-3
    inp = {"names": ["drive.tau"], "rows": [[0.0, 1.0], [0.3, 1.0], [0.3, 2.0], [0.6, 2.0]]}
    jobs = [{"fmu": str(fmu), "stop": 0.6, "step": step, "input": inp, "outputs": ["rotor", "rotor.v"]},
            # (b) a constant torque of 1.5 N m from t = 0 and the FMU parameter K changed to 150 N m/rad
            {"fmu": str(fmu), "stop": 0.6, "step": step, "start_values": {"K": 150.0, "drive.tau": 1.5},
             "outputs": ["rotor"]}]
    # a cold cache in the child: the FMU derives its system from its resources alone (the user's file is gone)
    ra, rb = run_fmpy(tmp_path, jobs, cache=tmp_path / "cold-cache")
    assert any((tmp_path / "cold-cache").iterdir())

    # hpsnet simulate of the same input, from a fresh copy of the model file
    model.write_text(textwrap.dedent(ROTOR))
    csv = tmp_path / "ref.csv"
    code, out, err = run_cli("simulate", model, "--scenario", "steps", "--out", csv, "--quiet")
    assert code == 0, err
    ref = read_csv(csv)
    for col in ("rotor", "rotor.v"):
        x = np.interp(ra["time"], ref["t"], ref[col])
        err_max = np.max(np.abs(ra[col] - x))
        assert err_max <= 1e-3 * np.ptp(x), (col, err_max, np.ptp(x))
    assert ra["time"][-1] == pytest.approx(0.6)

    # (b) against the closed form of the damped oscillator's step response
    th = closed_form(rb["time"], 1.5, k=150.0)
    assert np.max(np.abs(rb["rotor"] - th)) <= 1e-5 * 1.5 / 150.0
    assert rb["rotor"][-1] == pytest.approx(1.5 / 150.0, rel=0.05)        # it has settled near tau/k


def test_parameter_tuned_between_steps(rotor_fmu, tmp_path):
    """K is tunable: changed between two communication steps (at t = 0.2 s, 100 -> 400 N m/rad), it holds
    from the next step on.  Against the closed form: the step response up to 0.2 s, then the free
    response of the stiffer oscillator from the closed form's own state there."""
    _, fmu, _ = rotor_fmu
    md = fmpy.read_model_description(str(fmu))
    assert {v.name: v for v in md.modelVariables}["K"].variability == "tunable"
    h, n, n_switch, tau, k2 = 1e-3, 500, 200, 1.5, 400.0
    spec = tmp_path / "manual.json"
    spec.write_text(json.dumps({"fmu": str(fmu), "step": h, "n": n, "n_switch": n_switch, "tau": tau, "K2": k2}))
    res = tmp_path / "manual.npy"
    proc = subprocess.run([sys.executable, "-c", MANUAL, str(spec), str(res)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = np.load(res)
    t, theta = rows[:, 0], rows[:, 1]
    t1 = n_switch * h
    before = t <= t1 + 1e-12
    th1 = closed_form(np.array([t1]), tau)[0]
    wn, z = math.sqrt(K / J), D / (2 * math.sqrt(K * J))
    wd = wn * math.sqrt(1 - z * z)
    om1 = tau / K * wn * wn / wd * math.exp(-z * wn * t1) * math.sin(wd * t1)     # d/dt of the step response
    want = np.where(before, closed_form(t, tau), free_response(t - t1, th1, om1, tau, k2))
    assert np.max(np.abs(theta - want)) <= 1e-5 * tau / K
    # the change is real: with K held, the FMU would follow the softer response
    assert np.max(np.abs(theta[~before] - closed_form(t[~before], tau))) > 0.2 * tau / K


def test_kinematic_fmu_against_simulate(tmp_path, write_model, run_cli, hps_kinematic):
    """hps_kinematic with the driver's torque as the input: 0.2 s under fmpy against hpsnet simulate."""
    fmu = tmp_path / "steering.fmu"
    info = run_cli.json("fmu", hps_kinematic, "--inputs", "driver.tau", "--outputs", "twist_angle,rack",
                        "--scenario", "torque_ramp", "--out", fmu, "--json")
    assert [v["name"] for v in info["outputs"]] == ["twist_angle", "rack"]
    assert {"K_B", "A_p", "T_G"} <= {v["name"] for v in info["parameters"]}
    assert {"resources/model/hps_kinematic.toml", "resources/model/hps_typical.toml"} <= set(zipfile.ZipFile(fmu).namelist())
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu)) == []
    # the reference: the same scenario with the torque signal as an expression (1 -> 3 N m at 0.05 s)
    ref_model = write_model(f"""
        [model]
        extends = {json.dumps(str(hps_kinematic))}
        [scenarios.torque_ramp]
        t_end = 0.2
        set = {{ "driver.tau" = "step(0.05, y0=1, y1=3)" }}
        """, name="kin_ref.toml")
    csv = tmp_path / "kin_ref.csv"
    code, out, err = run_cli("simulate", ref_model, "--scenario", "torque_ramp", "--out", csv, "--quiet")
    assert code == 0, err
    ref = read_csv(csv)
    inp = {"names": ["driver.tau"], "rows": [[0.0, 1.0], [0.05, 1.0], [0.05, 3.0], [0.2, 3.0]]}
    (r,) = run_fmpy(tmp_path, [{"fmu": str(fmu), "stop": 0.2, "step": 1e-3, "input": inp,
                                "outputs": ["twist_angle", "rack"]}])
    for col in ("twist_angle", "rack"):
        x = np.interp(r["time"], ref["t"], ref[col])
        assert np.ptp(x) > 0
        err_max = np.max(np.abs(r[col] - x))
        assert err_max <= 1e-3 * np.ptp(x), (col, err_max, np.ptp(x))


def test_fmu_warns_about_an_input_integrated_over_time(tmp_path, write_model, run_cli):
    """A prescribed speed's angle is its integral: held over a step, a change of it would act from t = 0."""
    text = f"""
        [model]
        name = "driven_rotor"
        [components.rotor]
        type = "rotational.Inertia"
        J = "{J} kg*m^2"
        [components.spring]
        type = "rotational.Spring"
        k = "{K} N*m/rad"
        [components.drive]
        type = "rotational.SpeedSource"
        omega = "0"
        [[connections]]
        ports = ["drive.flange", "spring.a"]
        [[connections]]
        ports = ["spring.b", "rotor.flange"]
        """
    model = write_model(text)
    info = run_cli.json("fmu", model, "--inputs", "drive.omega", "--outputs", "rotor", "--out", tmp_path / "s.fmu",
                        "--json")
    assert len(info["warnings"]) == 1 and "'drive.omega' enters the equations together with t" in info["warnings"][0]
    code, out, err = run_cli("fmu", model, "--inputs", "drive.omega", "--outputs", "rotor", "--out", tmp_path / "s.fmu")
    assert code == 0 and err.startswith("hpsnet: warning: input 'drive.omega'")
    assert "drive.omega  input" in out


def test_fmu_resources_are_self_contained(tmp_path, run_cli):
    """A model extending a base elsewhere by an absolute path: the FMU holds both, the copy extends
    the copied base, and the FMU's wrapper loads with the user's files gone."""
    import shutil

    from hpsnet.model.model import load

    (tmp_path / "lib").mkdir()
    (tmp_path / "proj").mkdir()
    base = tmp_path / "lib" / "base.toml"
    base.write_text(textwrap.dedent(ROTOR))
    top = tmp_path / "proj" / "top.toml"
    top.write_text(f'[model]\nextends = {json.dumps(str(base))}\n[parameters]\nK = "150 N*m/rad"\n')
    fmu = tmp_path / "top.fmu"
    info = run_cli.json("fmu", top, "--inputs", "drive.tau", "--outputs", "rotor", "--out", fmu, "--json")
    assert {v["name"]: v["start"] for v in info["parameters"]}["K"] == pytest.approx(150.0)
    shutil.rmtree(tmp_path / "lib")
    shutil.rmtree(tmp_path / "proj")
    unpacked = tmp_path / "unpacked"
    zipfile.ZipFile(fmu).extractall(unpacked)
    cfg = json.loads((unpacked / "resources" / "hpsnet_fmu.json").read_text())
    copied = [p for p in (unpacked / "resources" / "model").rglob("top.toml")]
    assert len(copied) == 1 and str(tmp_path) not in copied[0].read_text()
    m = load(unpacked / "resources" / cfg["model"])
    assert m.symbols["K"] == pytest.approx(150.0) and cfg["inputs"][0]["param"] in m.symbols


def test_fmu_names_and_mapping():
    from hpsnet.outputs.fmu import fmi_name

    assert fmi_name("rack.v") == "rack.v"
    assert fmi_name("tyre_L.patch.v") == "tyre_L.patch.v"
    assert fmi_name("p-1.v") == "'p-1'.v"
    assert fmi_name("2nd") == "'2nd'"


@pytest.mark.parametrize("args, needle", [
    (["--inputs", "drve.tau", "--outputs", "rotor"], "--inputs: input 'drve.tau': no component 'drve'"),
    (["--inputs", "drive.tua", "--outputs", "rotor"], "has no numeric parameter 'tua'"),
    (["--inputs", "drive", "--outputs", "rotor"], "is not COMPONENT.PARAM"),
    (["--inputs", "drive.tau", "--outputs", "rotor,rotr"], "--outputs: unknown signal 'rotr'"),
    (["--inputs", "drive.tau", "--outputs", "rotor,rotor"], "'rotor' is given twice"),
])
def test_fmu_bad_input(args, needle, tmp_path, write_model, run_cli):
    model = write_model(ROTOR)
    out = tmp_path / "x.fmu"
    err = run_cli.error("fmu", model, *args, "--out", out)
    assert needle in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_fmu_out_must_be_fmu(tmp_path, write_model, run_cli):
    model = write_model(ROTOR)
    err = run_cli.error("fmu", model, "--inputs", "drive.tau", "--outputs", "rotor", "--out", tmp_path / "x.zip")
    assert "--out" in err and "fmu" in err
    assert not (tmp_path / "x.zip").exists()
    err = run_cli.error("fmu", model, "--inputs", "drive.tau", "--outputs", "rotor", "--scenario", "nope",
                        "--out", tmp_path / "x.fmu")
    assert "unknown scenario 'nope'" in err
