"""One validation of a model file, and names in expressions (SPEC §10, issue 17).

* ``check`` refuses what any command refuses, and every command refuses what ``check`` refuses: a scenario's bad
  ``set``, a hostile signal, an invalid source expression that a scenario replaces, a bad reduction, plot panel,
  initial state or output, an operating point -- both directions, through the CLI.
* Every ``[parameters]`` name (bound by a component or not) and every ``component.param`` may appear in every
  expression field, with units checked; the simulated response to such a load equals the closed form of an
  undamped oscillator under a step torque.
* A study may vary a ``[parameters]`` name no component binds: SALib's total index of a parameter that changes no
  output is exactly 0.
* No error message lists as valid a name it has just refused.
"""
from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest

from hpsnet.core.errors import ModelError
from hpsnet.model.model import load

J, K, T1, T0_STEP = 0.03, 1000.0, 2.0, 0.01      # inertia [kg m^2], stiffness [N m/rad], torque [N m], step time [s]

BASE = """
[parameters]
ka = "1000 N*m/rad"
T1 = "2 N*m"
{extra_params}

[components.wheel]
type = "rotational.Inertia"
J = "0.03 kg*m^2"

[components.kr]
type = "rotational.Spring"
k = "ka"

[components.ground]
type = "rotational.Fixed"

[components.drive]
type = "rotational.TorqueSource"
tau = {tau}

[[connections]]
ports = ["wheel.flange", "kr.a", "drive.flange"]
[[connections]]
ports = ["kr.b", "ground.flange"]

[analysis.signals]
applied = "drive.tau"
spring_torque = "kr.k*wheel"
{signals}

[scenarios.s]
t_end = 0.05
sample_rate = 4000
rtol = 1e-9
{scenario}
"""


@pytest.fixture
def write_study(tmp_path):
    def write(text: str, name: str = "study.toml"):
        p = tmp_path / name
        p.write_text(text)
        return p

    return write


def model_text(tau='"T1*step(0.01)"', extra_params="", signals="", scenario=""):
    return BASE.format(tau=tau, extra_params=extra_params, signals=signals, scenario=scenario)


def closed_form(t, torque):
    """Undamped oscillator J·θ'' + K·θ = torque·step(t - T0_STEP), at rest at t = 0."""
    w = math.sqrt(K / J)
    return np.where(t < T0_STEP, 0.0, torque / K * (1.0 - np.cos(w * (t - T0_STEP))))


def simulated(run_cli, p, tmp_path, scenario="s"):
    out = tmp_path / f"{scenario}.csv"
    run_cli.json("simulate", p, "--scenario", scenario, "--out", out, "--json", "--quiet")
    with open(out) as f:
        rows = list(csv.reader(f))
    cols = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return {c: data[:, i] for i, c in enumerate(cols)}


# =========================================================================== names in expressions
def test_a_free_parameter_in_a_source_is_the_load(write_model, run_cli, tmp_path):
    """tau = "T1*step(0.01)" with T1 bound to no component parameter: check and simulate exit 0, and the
    response is the closed form of the step response (the applied torque is T1)."""
    p = write_model(model_text())
    j = run_cli.json("check", p, "--json")
    assert j["free_parameters"] == ["T1"] and j["parameters"] == 2 and j["scenarios"] == ["s"]
    r = simulated(run_cli, p, tmp_path)
    assert np.max(np.abs(r["applied"] - np.where(r["t"] < T0_STEP, 0, T1))) == 0
    err = np.max(np.abs(r["wheel"] - closed_form(r["t"], T1)))
    assert err < 1e-6 * T1 / K, err                          # 1e-6 of the static twist (rtol 1e-9)
    assert np.max(np.abs(r["spring_torque"] - K * r["wheel"])) < 1e-9


def test_component_parameters_are_names(write_model, run_cli, tmp_path):
    """kr.k (bound to ka) in the source and in a scenario's set; drive.tau (an expression) in a signal."""
    p = write_model(model_text(tau='"kr.k*0.001*step(0.01)"', scenario='set = { "drive.tau" = "kr.k*0.002*step(0.01)" }'))
    run_cli.json("check", p, "--json")
    m = load(p)
    assert m.free == ("T1",)
    r = simulated(run_cli, p, tmp_path)                       # the scenario's load: 2 N*m
    assert np.max(np.abs(r["wheel"] - closed_form(r["t"], 2.0))) < 1e-6 * 2.0 / K
    assert r["applied"][-1] == pytest.approx(2.0, rel=1e-12)


def test_a_free_parameter_set_by_a_scenario(write_model, run_cli, tmp_path):
    p = write_model(model_text(scenario='set = { T1 = "3 N*m" }'))
    r = simulated(run_cli, p, tmp_path)
    assert np.max(np.abs(r["wheel"] - closed_form(r["t"], 3.0))) < 1e-6 * 3.0 / K


def test_free_parameter_values(write_model):
    m = load(write_model(model_text(extra_params='L = "3 mm"\nn = 7\nw = "1200 rpm"\ntemp = "20 degC"')))
    assert m.symbols["L"] == pytest.approx(0.003) and m.symbol_units["L"] == "m"
    assert m.symbols["n"] == 7.0 and m.symbol_units["n"] == ""
    assert m.symbols["w"] == pytest.approx(1200 * 2 * math.pi / 60)
    assert m.symbols["temp"] == pytest.approx(293.15)
    assert set(m.free) == {"T1", "L", "n", "w", "temp"}


@pytest.mark.parametrize("value,word", [('"3 blargs"', "cannot read"), ("true", "got bool"),
                                        ("[1, 2]", "list"), ('"9**9**9 m"', "")])
def test_a_free_parameter_that_is_not_a_quantity(write_model, run_cli, value, word):
    err = run_cli.error("check", write_model(model_text(extra_params=f"bad = {value}")))
    assert "[parameters] 'bad'" in err and word in err


ACCEPTED = ["T1*step(0.01)", "kr.k*0.001*step(0.01)", "2*step(0.01)", "T1*sin(10*t)", "ramp(0, 0.8, T1, 2*T1)",
            "T1 + 2", "T1*(1 - exp(-t/0.1))", "n*T1", "abs(T1)*sign(T1)", "max(T1, 1, 2)", "step(Ts, y1=T1)",
            "ramp(0, Ts, 0, T1)", "T1*t/Ts", "g*t*T1", "T1/T1*5", "wheel.J*100*step(0.01)/wheel.J", "10*t"]
REFUSED = [("m_*step(0.01)", "has dimension [mass]"), ("T1 + m_", "the terms of a sum have different dimensions"),
           ("sin(T1)", "the argument of sin() must be dimensionless"), ("step(T1)", "time t0 must be in s"),
           ("min(T1, m_)", "the arguments of min() have different dimensions"), ("T1*t", "the field's unit is 'N*m'"),
           ("exp(t)", "a number next to t is the rate"), ("L**T1", "an exponent must be dimensionless"),
           ("L**n", "raised to a power that is not a constant"), ("ramp(0, 1, T1, m_)", "the values of ramp()")]


@pytest.mark.parametrize("tau", ACCEPTED)
def test_units_accepted(write_model, run_cli, tau):
    extra = 'm_ = "2 kg"\nTs = "0.5 s"\ng = "10 1/s"\nn = 3\nL = "1 m"'
    run_cli.json("check", write_model(model_text(tau=json.dumps(tau), extra_params=extra)), "--json")


@pytest.mark.parametrize("tau,word", REFUSED)
def test_units_refused(write_model, run_cli, tau, word):
    extra = 'm_ = "2 kg"\nn = 3\nL = "1 m"'
    err = run_cli.error("check", write_model(model_text(tau=json.dumps(tau), extra_params=extra)))
    assert "component 'drive' (rotational.TorqueSource): parameter 'tau'" in err and word in err, err


def test_units_in_a_set_value_and_in_a_signal(write_model, run_cli):
    err = run_cli.error("check", write_model(model_text(extra_params='m_ = "2 kg"',
                                                        scenario='set = { "drive.tau" = "m_*step(0.01)" }')))
    assert "[scenarios.s] set 'drive.tau'" in err and "[mass]" in err
    err = run_cli.error("check", write_model(model_text(signals='bad = "T1 + wheel.J"')))
    assert "signals 'bad'" in err and "different dimensions" in err
    err = run_cli.error("check", write_model(model_text(signals='bad = "sin(kr.k)"')))
    assert "signals 'bad'" in err and "dimensionless" in err
    run_cli.json("check", write_model(model_text(signals='ok = "T1*wheel/kr.k + wheel"')), "--json")  # rad + rad


def test_an_expression_that_names_itself(write_model, run_cli):
    err = run_cli.error("check", write_model(model_text(tau='"drive.tau + 1"')))
    assert "names itself (drive.tau -> drive.tau)" in err


# =========================================================================== one validation
def _both(run_cli, p, word, commands=("check", "simulate", "modal")):
    """Every command of ``commands`` refuses ``p`` with the same message."""
    args = {"check": [], "modal": [], "simulate": ["--scenario", "s", "--quiet"]}
    msgs = {run_cli.error(c, p, *args[c]).strip() for c in commands}
    assert len(msgs) == 1, msgs
    assert word in msgs.pop()


def test_a_scenario_replacing_an_invalid_source_does_not_make_the_file_valid(write_model, run_cli):
    """The file's tau is invalid; the scenario's set replaces it with a valid one: check refuses the file and so
    does simulate --scenario s."""
    p = write_model(model_text(tau='"T1*stepp(0.01)"', scenario='set = { "drive.tau" = "T1*step(0.01)" }'))
    _both(run_cli, p, "unknown function 'stepp'")


@pytest.mark.parametrize("scenario,word", [
    ('set = { "drive.tau" = "__import__(\'os\')" }', "dunder name"),        # a hostile set value
    ('set = { "drive.tau" = "T9*step(0.01)" }', "unknown name 'T9'"),
    ('set = { "kr.kk" = 1 }', "has no parameter 'kk'"),
    ('set = { "kr.k" = "-5 N*m/rad" }', "must not be negative"),
    ("plot = [[\"nope\"]]", "unknown signal 'nope' in a plot panel"),
    ("plot = [[\"kr.a\"]]", "unknown signal 'kr.a' in a plot panel"),       # a port is not a column
    ("initial = { nope = 1.0 }", "unknown state 'nope'"),
    ("outputs = [\"nope\"]", "unknown signal 'nope'"),
    ("signals = { own = \"wheel +\" }", "syntax error"),
    ("metod = \"BDF\"", "unknown key 'metod'"),
])
def test_a_bad_scenario_is_refused_by_every_command(write_model, run_cli, scenario, word):
    _both(run_cli, write_model(model_text(scenario=scenario)), word)


def test_bad_model_wide_parts_are_refused_by_every_command(write_model, run_cli):
    _both(run_cli, write_model(model_text(signals='bad = "open(1)"')), "unknown function 'open'")
    red = model_text() + '\n[analysis.reductions.r]\nremove = ["nope"]\n'
    _both(run_cli, write_model(red), "remove: no component 'nope'")
    op = model_text() + '\n[analysis.operating_point]\nfoo = 1\n'
    _both(run_cli, write_model(op), "unknown operating input 'foo'")


def test_names_only_the_derivation_decides(write_model, run_cli):
    """A signal naming what no equation gives (wheel.zz: no variable or reaction of wheel), a plot panel naming a
    component that carries no inertia (no DOF): check derives every scenario and refuses them; so does simulate."""
    p = write_model(model_text(signals='bad = "wheel.zz"'))
    for cmd, extra in (("check", ["--quiet"]), ("simulate", ["--scenario", "s", "--quiet"])):
        assert "unknown name 'wheel.zz'" in run_cli.error(cmd, p, *extra)
    p = write_model(model_text(scenario='plot = [["kr"]]'))      # a spring: no DOF, no column
    for cmd, extra in (("check", ["--quiet"]), ("simulate", ["--scenario", "s", "--quiet"])):   # no --plot: refused
        assert "unknown signal 'kr' in a plot panel" in run_cli.error(cmd, p, *extra)


def test_check_is_warm_the_second_time(write_model, run_cli):
    p = write_model(model_text(signals='unique_to_this_test = "wheel*3.25"'))
    code, out, err = run_cli("check", p)
    assert code == 0 and "deriving the time domain" in err
    code, out, err = run_cli("check", p)
    assert code == 0 and "deriving" not in err


# =========================================================================== studies
STUDY = """
[study]
model = "model.toml"
analysis = "modal"
method = "sobol"
samples = 16
seed = 3
[study.vary]
ka = {{ uniform = ["800 N*m/rad", "1200 N*m/rad"] }}
{name} = {{ uniform = ["1 N*m", "3 N*m"] }}
"""


def test_sobol_total_index_of_a_free_parameter_is_zero(write_model, write_study, run_cli, tmp_path):
    """A modal study varying ka and T1 (the load: no mode depends on it).  SALib's ST_i is E[(f(A) - f(AB_i))²]/(2V):
    every pair of samples differing in T1 only gives bit-identical frequencies, so ST(T1) is exactly 0, while ka
    carries the whole variance (f ∝ √ka: S1 = ST = 1 up to the estimator's noise at N = 16)."""
    write_model(model_text())
    run_cli.json("study", write_study(STUDY.format(name="T1")), "--out", tmp_path / "o", "--workers", "1", "--json")
    s = json.loads((tmp_path / "o" / "summary.json").read_text())["sensitivity"]["f1"]
    assert s["T1"]["ST"] == 0.0 and s["T1"]["S1"] == 0.0
    assert 0.5 < s["ka"]["ST"] < 1.5


def test_the_issue_s_study_runs(write_model, write_study, run_cli, tmp_path):
    """[study.vary] T0 with T0 a [parameters] entry only an expression uses (the issue's self-contradicting message)."""
    write_model(model_text(tau='"T0*step(0.01)"', extra_params='kb = "5 N*m/rad"\nT0 = "1 N*m"'))
    run_cli.json("study", write_study(STUDY.format(name="T0")), "--out", tmp_path / "o", "--workers", "1", "--json")


# =========================================================================== messages
def _listed_after(msg: str, name: str) -> bool:
    """Whether ``msg`` lists ``name`` among valid names: the name left once its refusals (quoted, ``'name'``, or
    the ``[study.vary] name`` of the location), the expression that names it and the 'did you mean' suggestions
    are taken out."""
    rest = re.sub(r"did you mean '[^']*'|expression '[^']*'", "", msg)
    rest = rest.replace(f"'{name}'", "").replace(f"[study.vary] {name}", "")
    return re.search(rf"(?<![\w.]){re.escape(name)}(?![\w.])", rest) is not None


def test_no_message_lists_a_name_it_refuses(write_model, write_study, run_cli, tmp_path):
    p = write_model(model_text(extra_params='kb = "5 N*m/rad"\nT0 = "1 N*m"'))
    m = load(p)
    msgs = []
    for name in ("T00", "kb2", "k.zz", "wheel.JJ"):
        with pytest.raises(ModelError) as e:
            m.variant(set={name: 1.0})
        msgs.append((name, str(e.value)))
        msgs.append((name, run_cli.error("study", write_study(STUDY.format(name=f'"{name}"')))))
        msgs.append((name, run_cli.error("sweep-scenario", p, "--scenario", "s", "--param", name, "--values", "1",
                                         "--signal", "wheel", "--quiet")))
    for k, name in enumerate(("T00", "kr.kk")):
        q = write_model(model_text(tau=json.dumps(f"{name}*step(0.01)")), name=f"bad{k}.toml")
        msgs.append((name, run_cli.error("check", q)))
    msgs.append(("nope", run_cli.error("check", write_model(model_text(scenario='plot = [["nope"]]'), name="plot.toml"),
                                       "--quiet")))
    msgs.append(("nope", run_cli.error("simulate", p, "--scenario", "nope")))
    assert len(msgs) == 16
    for name, msg in msgs:
        assert re.search(rf"(?<![\w.]){re.escape(name)}(?![\w.])", msg), msg
        assert not _listed_after(msg, name), msg
    # the helper sees a name listed again (the issue's message)
    assert _listed_after("unknown parameter 'T0'; vary a [parameters] name (ka, kb, T0) or component.param", "T0")


def test_a_fluid_value_naming_a_parameter_is_that_symbol(write_model, models_dir):
    """[fluid] density = "rho": the users of the density bind the symbol rho (one symbol, so a study varying rho
    varies the density), and rho is no free parameter."""
    base = load(models_dir / "hps_hydraulic_demo.toml")
    p = write_model(f'[model]\nextends = "{models_dir / "hps_hydraulic_demo.toml"}"\n[parameters]\nrho = "850 kg/m^3"\n'
                    '[fluid]\ndensity = "rho"\n')
    m = load(p)
    users = [(c, n) for c, pvs in m.params.items() for n, pv in pvs.items() if pv.symbol == "rho"]
    before = [(c, n) for c, pvs in base.params.items() for n, pv in pvs.items() if pv.symbol == "fluid.density"]
    assert users == before and users
    assert "rho" not in m.free and "fluid.density" not in m.symbols and m.symbols["rho"] == 850.0
