"""Fuzzing mutated model files through the CLI (issue 9): whatever the file holds, every command
exits 0 or 2 -- never an uncaught exception or a traceback -- and nothing is written outside ``--out``.

A case is a small valid model (a mechanical, a hydraulic, a mixed seed and one with lookup tables --
a variable-ratio gear, a table of a model parameter, a source's table of t; the slow test adds
models/hps_hydraulic_demo.toml) mutated 1-3 times: keys deleted or renamed, values replaced by
wrong types, random text and unicode, non-finite and huge numbers, tables nested in random places,
connections duplicated, or the TOML text itself damaged.  ``check``, ``modal``, ``roots`` (a small
window) and ``simulate`` (0.01 s at 200 Hz, ``--out`` in the case's out directory) run on each
through :func:`hpsnet.cli.app.main` in-process, the case's directory as the working directory.

The default suite runs ``N_DEFAULT`` cases (derandomised: the same cases every run), the slow
suite ``N_SLOW``.  Each test prints its counts (cases, command runs, exit codes, tracebacks = 0).
"""
from __future__ import annotations

import copy
import io
import math
import os
import sys
import tempfile
import tomllib
from collections import Counter
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]

N_DEFAULT = int(os.environ.get("HPSNET_FUZZ_N", 300))
N_SLOW = 2000

SEEDS = {
    "mech": """
[model]
name = "fuzz_mech"
description = "two inertias, a torsion bar, a torque source"

[parameters]
K_B = "95 N*m/rad"
J_W = "0.03 kg*m^2"

[components.wheel]
type = "rotational.Inertia"
J = "J_W"

[components.bar]
type = "rotational.Spring"
k = "K_B"

[components.pinion]
type = "rotational.Inertia"
J = 1e-4

[components.rod]
type = "rotational.Spring"
k = "200 N*m/rad"
d = "0.5 N*m*s/rad"

[components.ground]
type = "rotational.Fixed"

[components.driver]
type = "rotational.TorqueSource"
tau = "ramp(0, 0.005, 0, 1)"

[[connections]]
ports = ["wheel.flange", "bar.a", "driver.flange"]

[[connections]]
ports = ["bar.b", "pinion.flange", "rod.a"]

[[connections]]
ports = ["rod.b", "ground.flange"]

[scenarios.run]
t_end = 0.01
sample_rate = 200
start = "rest"
plot = [["wheel", "pinion"]]
signals = { twist = "wheel - pinion" }

[analysis.signals]
bar_torque = "K_B*(wheel - pinion)"
""",
    "hyd": """
[model]
name = "fuzz_hyd"

[fluid]
density = "816 kg/m^3"
bulk_modulus = "1.613e9 Pa"
kinematic_viscosity = "7e-6 m^2/s"

[components.pump]
type = "hydraulic.Pump"
flow = "1.33e-4 m^3/s"
boundary = "flow"

[components.pipe]
type = "hydraulic.Pipe"
length = "0.4 m"
inner_radius = "0.005 m"
wall_thickness = "0.004 m"
wall_modulus = "2.1e11 Pa"
n_segments = 1

[components.restrictor]
type = "hydraulic.Orifice"
area = "4e-6 m^2"

[components.tank]
type = "hydraulic.Tank"

[[connections]]
ports = ["pump.out", "pipe.a"]

[[connections]]
ports = ["pipe.b", "restrictor.a"]

[[connections]]
ports = ["restrictor.b", "tank.port"]

[scenarios.run]
t_end = 0.01
sample_rate = 200
""",
    "table": """
[model]
name = "fuzz_table"
description = "a variable-ratio gear (1-D table), a damper of a model parameter (table of), a torque of t (table)"

[parameters]
speed = "50 km/h"

[components.pin]
type = "rotational.Inertia"
J = "1e-4 kg*m^2"

[components.shaft]
type = "rotational.Spring"
k = "100 N*m/rad"

[components.g]
type = "rotational.Fixed"

[components.gear]
type = "transformers.VariableRackPinion"
ratio = { x = [-0.06, 0.0, 0.06], y = [0.008, 0.006, 0.008], x_unit = "m", unit = "m/rad", interpolation = "pchip", extrapolation = "hold" }

[components.rack]
type = "translational.Mass"
m = "2 kg"

[components.rod]
type = "translational.Spring"
k = "1e4 N/m"
d = { of = "speed", x = [0, 100], y = [5, 50], x_unit = "km/h", unit = "N*s/m" }

[components.tg]
type = "translational.Fixed"

[components.drv]
type = "rotational.TorqueSource"
tau = { x = [0, 0.005, 0.01], y = [0, 1, 1] }

[[connections]]
ports = ["g.flange", "shaft.a"]

[[connections]]
ports = ["shaft.b", "pin.flange", "gear.pinion", "drv.flange"]

[[connections]]
ports = ["gear.rack", "rack.flange", "rod.a"]

[[connections]]
ports = ["rod.b", "tg.flange"]

[scenarios.run]
t_end = 0.01
sample_rate = 200
""",
    "mixed": """
[model]
name = "fuzz_mixed"

[parameters]
m_R = "4.5 kg"

[fluid]
density = "816 kg/m^3"
bulk_modulus = "1.613e9 Pa"

[components.pump]
type = "hydraulic.Pump"
flow = "1e-5 m^3/s"
boundary = "flow"

[components.bleed]
type = "hydraulic.Orifice"
area = "2e-6 m^2"

[components.cylinder]
type = "hydraulic.Cylinder"
piston_area = "8.8e-4 m^2"
volume = "1e-4 m^3"

[components.rack]
type = "translational.Mass"
m = "m_R"

[components.rods]
type = "translational.Spring"
k = "2e5 N/m"
d = "100 N*s/m"

[components.body]
type = "translational.Fixed"

[components.tank]
type = "hydraulic.Tank"

[[connections]]
ports = ["pump.out", "bleed.a", "cylinder.A"]

[[connections]]
ports = ["bleed.b", "cylinder.B", "tank.port"]

[[connections]]
ports = ["cylinder.rod", "rack.flange", "rods.a"]

[[connections]]
ports = ["rods.b", "body.flange", "cylinder.housing"]

[scenarios.run]
t_end = 0.01
sample_rate = 200
""",
}


def _demo_seed() -> str:
    text = (ROOT / "models" / "hps_hydraulic_demo.toml").read_text()
    return text + "\n[scenarios.run]\nt_end = 0.01\nsample_rate = 200\n"


# ---------------------------------------------------------------------------- values
INTERESTING = [
    "", " ", "inf", "-inf", "nan", "1e400", "1e400 N*m/rad", "inf kg", "nan Pa", "-5 N*m/rad", "0", "-0", "1e-300 kg*m^2",
    "1e300", "0 kg*m^2", "1 furlong", "3 parsec/fortnight", "kg", "m", "rad", "t", "K_B", "J_W", "m_R", "wheel", "wheel.flange",
    "pump.out", "tank.port", "rotational.Inertia", "hydraulic.Tank", "translational.Fixed", "rotational.Nope", "os.path",
    "_private.Thing", "ramp(0, 1)", "step(0.001)", "t*t", "1/t", "wheel - pinion", "K_B*(wheel - pinion)", "0.03 kg*m^2",
    "2e5 N/m", "95 N*m/rad", "1200 rpm", "7e-6 m^2/s", "flow", "pressure", "steady", "rest", "Rodas", "BDF", "ü", "𝔘𝔫𝔦",
    "\u202e", "\x00", "\t", "\n", "日本", "[", "]", "{", "'", '"', "\\", "../../etc/passwd", "/dev/null", "model.toml",
    "1 kg 2 m", "1e-4 kg*m^2*rad", "10 %", "5 percent", "1 + 1", "2 ** 8", "(", "1 kg *", "- - 1", "°", "1 °C",
    # expressions, hostile ones too (hpsnet.core.expr refuses them; the corpus is tests/test_expr.py)
    "I", "E", "S", "N", "oo", "zoo", "pi", "sqrt(-1)", "1/0", "t/0", "log(0)", "Abs(t-0.005)", "abs(t - 0.005)", "sign(t)",
    "floor(t)", "foo(t)", "min(t, 1)", "max(t)", "clip(t, 1, 0)", "exp(exp(1000))", "9**9**9", "t**-1", "lambda: 1",
    "__import__('os').getcwd()", "open('x', 'w')", "t.real", "t[0]", "'t'", "wheel.v", "rack.v", "pump.out",
    "1e400*t", "nan*t", "ramp(0, 0)", "step(0, y0=1, y1=nan)", "ramp(1, 0, y0=2)",
]
KEYS = ["type", "J", "k", "d", "m", "tau", "F", "omega", "ports", "t_end", "sample_rate", "start", "set", "replace",
        "plot", "signals", "initial", "outputs", "method", "rtol", "atol", "max_step", "extends", "libraries", "name",
        "flow", "boundary", "area", "length", "n_segments", "density", "bulk_modulus", "components", "connections",
        "parameters", "fluid", "scenarios", "analysis", "model", "operating_point", "reductions", "K_B", "ü", "", "x y"]

text_values = st.one_of(st.sampled_from(INTERESTING), st.text(max_size=12))
numbers = st.one_of(
    st.integers(-10, 10), st.integers(-(10 ** 30), 10 ** 30), st.sampled_from([0, 1, -1, 2 ** 63 - 1, -(2 ** 63)]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([math.inf, -math.inf, math.nan, 1e308, 1e-308, 5e-324,
                                                                     1e200, 1e-200, 1e201, -0.0]),
)
scalars = st.one_of(text_values, numbers, st.booleans())
values = st.recursive(scalars, lambda ch: st.lists(ch, max_size=3) | st.dictionaries(st.sampled_from(KEYS), ch, max_size=3),
                      max_leaves=6)


def _slots(doc) -> list[tuple]:
    """Every (container, key) of a parsed TOML document, tables and arrays included."""
    out = []

    def walk(node):
        if isinstance(node, dict):
            for k in list(node):
                out.append((node, k))
                walk(node[k])
        elif isinstance(node, list):
            for i in range(len(node)):
                out.append((node, i))
                walk(node[i])

    walk(doc)
    return out


OPS = ("delete", "replace", "replace", "type", "rename", "nest", "listify", "add_key", "duplicate", "swap", "copy_value",
       "scenario_set", "scenario_key")
SCENARIO_KEYS = ("t_end", "rtol", "atol", "sample_rate", "max_step", "method", "start", "initial", "signals", "plot",
                 "outputs", "replace", "description")


def _set_keys(doc) -> list[str]:
    """The names a scenario ``set`` takes: [parameters] names, component.param, fluid.property."""
    keys = list(doc.get("parameters", {}) if isinstance(doc.get("parameters"), dict) else [])
    comps = doc.get("components") if isinstance(doc.get("components"), dict) else {}
    for c, tab in comps.items():
        if isinstance(tab, dict):
            keys += [f"{c}.{p}" for p in tab if p != "type"]
    fluid = doc.get("fluid") if isinstance(doc.get("fluid"), dict) else {}
    keys += [f"fluid.{p}" for p in fluid]
    return keys or ["K_B"]


@st.composite
def cases(draw, seeds: dict[str, str]):
    """(seed name, model text)."""
    name = draw(st.sampled_from(sorted(seeds)))
    text = seeds[name]
    if draw(st.integers(0, 9)) == 0:           # damage the text itself
        for _ in range(draw(st.integers(1, 3))):
            i = draw(st.integers(0, len(text)))
            j = min(len(text), i + draw(st.integers(0, 8)))
            text = text[:i] + draw(st.text(max_size=4)) + text[j:]
        return name, text
    doc = tomllib.loads(text)
    for _ in range(draw(st.integers(1, 3))):
        slots = _slots(doc)
        if not slots:
            break
        leaves = [(c, k) for c, k in slots if not isinstance(c[k], (dict, list))]
        # mostly a leaf (a value): deeper than the loader's structural checks
        c, k = draw(st.sampled_from(leaves if leaves and draw(st.integers(0, 9)) < 7 else slots))
        op = draw(st.sampled_from(OPS))
        if op in ("scenario_set", "scenario_key"):
            scen = doc.get("scenarios") if isinstance(doc.get("scenarios"), dict) else None
            run = scen.get("run") if scen is not None else None
            if isinstance(run, dict):
                if op == "scenario_set":
                    sset = run.setdefault("set", {})
                    if isinstance(sset, dict):
                        sset[draw(st.sampled_from(_set_keys(doc)))] = draw(values)
                else:
                    run[draw(st.sampled_from(SCENARIO_KEYS))] = draw(values)
            continue
        if op == "delete":
            del c[k]
        elif op == "replace":
            c[k] = draw(values)
        elif op == "type":                     # the same value as another type
            v = c[k]
            c[k] = draw(st.sampled_from([str(v), [v], {"value": v}, True, 1, 1.5, "1.5"]))
        elif op == "rename" and isinstance(c, dict):
            c[draw(st.sampled_from(KEYS) | st.text(max_size=6))] = c.pop(k)
        elif op == "nest":                     # the value one table deeper
            c[k] = {draw(st.sampled_from(KEYS)): c[k]}
        elif op == "listify":
            c[k] = [c[k], copy.deepcopy(c[k])]
        elif op == "add_key":
            target = c[k] if isinstance(c[k], dict) else c if isinstance(c, dict) else None
            if target is not None:
                target[draw(st.sampled_from(KEYS))] = draw(values)
        elif op == "duplicate" and isinstance(c, list):
            c.append(copy.deepcopy(c[k]))
        elif op in ("swap", "copy_value"):
            c2, k2 = draw(st.sampled_from(slots))
            if op == "swap" and c2 is not c:
                try:
                    c[k], c2[k2] = c2[k2], c[k]
                except (KeyError, IndexError):
                    pass
            elif op == "copy_value":
                try:
                    c[k] = copy.deepcopy(c2[k2])
                except (KeyError, IndexError, RecursionError):
                    pass
    import tomlkit

    try:
        return name, tomlkit.dumps(doc)
    except Exception:  # noqa: BLE001 - a document tomlkit cannot write (a table in an array of values...)
        return name, text


def _commands(model: Path, out: Path) -> list[list[str]]:
    return [
        ["check", str(model)],
        ["modal", str(model)],
        ["roots", str(model), "--re", "-50", "1", "--im", "1", "300", "--json"],
        ["simulate", str(model), "--scenario", "run", "--t-end", "0.01", "--sample-rate", "200", "--quiet",
         "--out", str(out / "run.csv")],
    ]


class Tally:
    def __init__(self):
        self.cases = 0
        self.runs = 0
        self.codes = Counter()
        self.by_command = Counter()
        self.tracebacks = 0


def run_case(text: str, tally: Tally) -> None:
    from hpsnet.cli.app import main

    with tempfile.TemporaryDirectory(prefix="hpsnet-fuzz-") as d:
        d = Path(d)
        model = d / "model.toml"
        model.write_text(text, encoding="utf-8", errors="surrogatepass")
        out = d / "out"
        out.mkdir()
        before = {p.name for p in d.iterdir()}
        cwd = os.getcwd()
        os.chdir(d)
        try:
            tally.cases += 1
            for argv in _commands(model, out):
                so, se = io.StringIO(), io.StringIO()
                try:
                    with redirect_stdout(so), redirect_stderr(se):
                        code = main(argv)
                except BaseException as exc:   # noqa: BLE001 - the finding: report it with the model text
                    tally.tracebacks += 1
                    raise AssertionError(f"{argv[0]} raised {type(exc).__name__}: {exc}\n--- model ---\n{text}") from exc
                err = se.getvalue()
                tally.runs += 1
                tally.codes[code] += 1
                tally.by_command[(argv[0], code)] += 1
                assert code in (0, 2), (argv[0], code, err, text)
                assert "Traceback" not in err and "Traceback" not in so.getvalue(), (argv[0], err, text)
                if code == 2:
                    assert "hpsnet: error: " in err, (argv[0], err, text)
                    last = [ln for ln in err.splitlines() if ln.strip()][-1]
                    assert last.startswith("hpsnet: error: ") and "Warning" not in err, (argv[0], err, text)
            after = {p.name for p in d.iterdir()}
            assert after == before, (sorted(after - before), text)
        finally:
            os.chdir(cwd)


def _report(label: str, tally: Tally) -> str:
    codes = ", ".join(f"exit {c}: {n}" for c, n in sorted(tally.codes.items()))
    per = "; ".join(f"{cmd} {c}: {n}" for (cmd, c), n in sorted(tally.by_command.items()))
    return (f"{label}: {tally.cases} mutated models, {tally.runs} command runs ({codes}), "
            f"{tally.tracebacks} tracebacks; {per}")


def _fuzz(seeds, n, label, capsys=None):
    tally = Tally()

    @settings(max_examples=n, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(cases(seeds))
    def check(case):
        run_case(case[1], tally)

    check()
    line = _report(label, tally)
    print(line, file=sys.__stderr__)
    assert tally.tracebacks == 0 and set(tally.codes) <= {0, 2}
    assert tally.cases >= n * 0.9, line          # hypothesis ran (nearly) every case
    return tally


def test_fuzz_mutated_models():
    tally = _fuzz(SEEDS, N_DEFAULT, "fuzz (default suite)")
    assert tally.codes[0] > 0 and tally.codes[2] > 0     # both valid and invalid models were exercised


@pytest.mark.slow
def test_fuzz_mutated_models_slow():
    seeds = dict(SEEDS, demo=_demo_seed())
    _fuzz(seeds, N_SLOW, "fuzz (slow suite)")
