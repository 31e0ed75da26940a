"""Plugins (hpsnet/plugins.py) and operating inputs (hpsnet/inputs.py).

* the steering layer is found through its ``hpsnet.plugins`` entry point: the registry lists its
  ``thesis`` form and its ``valve``/``stability``/``coupling`` commands, and the core never names it;
* a plugin that cannot be imported is a one-line error naming it, never skipped;
* an operating input's unit comes from the declared port kind (a translational input reads
  "1 mm" as 0.001), an undeclared name in [analysis.operating_point] or --input is rejected by
  name, and ``--twist V`` is ``--input twist=V``.
"""
from __future__ import annotations

import ast
import math
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from hpsnet.core import plugins
from hpsnet.core.errors import ModelError

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "models" / "hps_hydraulic_demo.toml"

PARTS = '''
from hpsnet.components.translational import Spring


class SensedSpring(Spring):
    """A translational spring whose extension is an operating input."""

    operating_inputs = {"x": ("a", "b")}
    summary = "test: translational spring with the operating input x = x(a) - x(b)"
'''

SPRING_MODEL = '''
[model]
name = "sensed"
libraries = ["h2b_testlib"]

[components.mass]
type = "translational.Mass"
m = "1 kg"

[components.spring]
type = "parts.SensedSpring"
k = "1000 N/m"

[components.ground]
type = "translational.Fixed"

[[connections]]
ports = ["mass.flange", "spring.a"]
[[connections]]
ports = ["spring.b", "ground.flange"]

[analysis.operating_point]
x = "1 mm"
'''


@pytest.fixture
def testlib(tmp_path, monkeypatch):
    """A component library with a translational operating input, importable as ``h2b_testlib``."""
    pkg = tmp_path / "lib" / "h2b_testlib"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "parts.py").write_text(PARTS)
    monkeypatch.syspath_prepend(str(tmp_path / "lib"))
    return pkg


@pytest.fixture
def fresh_plugins():
    """The plugin registry rescanned before and after the test."""
    plugins.load.cache_clear()
    yield plugins
    plugins.load.cache_clear()


# ------------------------------------------------------------------------ the registry
def test_registry_lists_the_steering_layer():
    names = [pl.name for pl in plugins.load()]
    assert "steering" in names
    assert "thesis" in plugins.forms() and plugins.form_names()[0] == "network"
    assert "thesis" in plugins.form_names()
    keys = {k for pl in plugins.load() for k in (pl.hook("BENCHMARKS") or {})}
    assert {"matrices", "rhs", "time_signals"} <= keys


def test_benchmark_baselines_are_found_by_key(hps_typical):
    import numpy as np

    from hpsnet.assembly.system import mechanical

    cm = mechanical(hps_typical)
    build = plugins.baseline("matrices", cm.names)
    p = cm.param_vector()
    assert all(np.array_equal(a, b) for a, b in zip(cm.matrices(p), build(p)))
    assert plugins.baseline("matrices", ["not", "hps_typical"]) is None     # does not fit: no baseline
    assert plugins.baseline("no such key") is None


def test_plugin_commands_and_form_choices():
    from hpsnet.cli.app import build_parser

    def commands(ap):
        sub = next(a for a in ap._actions if a.dest == "command")
        return sub.choices

    core, full = commands(build_parser(plugins=False)), commands(build_parser())
    for cmd in ("valve", "stability", "coupling"):
        assert cmd in full and cmd not in core, cmd
    form = next(a for a in full["roots"]._actions if a.dest == "form")
    assert list(form.choices) == ["network", "thesis"]
    assert any(a.dest == "s1" for a in full["sweep"]._actions)        # the thesis form's options


def test_the_core_never_names_the_steering_layer():
    for path in sorted((ROOT / "hpsnet").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            assert not any(n in ("steering", "hpsnet.steering") or n.startswith(("steering.", "hpsnet.steering."))
                           for n in names), f"{path}:{node.lineno}"


def test_a_broken_plugin_is_an_error_naming_it(fresh_plugins, monkeypatch, run_cli):
    broken = EntryPoint("broken_layer", "h2b_no_such_module.plugin", plugins.GROUP)
    with pytest.raises(plugins.PluginError, match="broken_layer") as exc:
        plugins.load_entry_points([broken])
    assert "h2b_no_such_module" in str(exc.value) and "\n" not in str(exc.value)
    monkeypatch.setattr(plugins, "discover", lambda: [broken])
    err = run_cli.error("roots", DEMO, "--re", -10, 1, "--im", 1, 10)
    assert "plugin 'broken_layer'" in err and err.count("\n") == 1
    # a command that needs no plugin does not load them
    code, _, err = run_cli("check", DEMO)
    assert code == 0, err


def test_two_plugins_defining_one_form_is_an_error(fresh_plugins, monkeypatch):
    ep = plugins.discover()
    twin = EntryPoint("twin", "hpsnet.steering.plugin", plugins.GROUP)
    monkeypatch.setattr(plugins, "discover", lambda: list(ep) + [twin])
    with pytest.raises(plugins.PluginError, match="both define the form 'thesis'"):
        plugins.forms()


def test_unknown_form_lists_the_forms():
    from hpsnet.assembly.characteristic import provider

    with pytest.raises(ModelError, match="unknown form 'nope'; forms: network, thesis"):
        provider(DEMO, form="nope")


# ------------------------------------------------------------------------ operating inputs
def test_input_unit_comes_from_the_port_kind(testlib, write_model):
    from hpsnet.assembly.characteristic import default_inputs
    from hpsnet.model.inputs import declared, resolve
    from hpsnet.model.model import load

    path = write_model(SPRING_MODEL)
    m = load(path)
    d = declared(m)
    assert list(d) == ["x"] and d["x"].kind.name == "trans" and d["x"].unit == "m"
    assert default_inputs(path) == {"x": pytest.approx(0.001, rel=1e-15)}
    assert resolve(m, {"x": "2.5 cm"})["x"] == pytest.approx(0.025, rel=1e-15)
    assert resolve(m, {"x": 0.3}) == {"x": 0.3}                  # a bare number is SI
    with pytest.raises(ModelError, match="dimension"):
        resolve(m, {"x": "1 deg"})                             # an angle is not a length


def test_rotational_input_reads_angles(hps_typical):
    from hpsnet.model.inputs import declared, resolve
    from hpsnet.model.model import load

    m = load(hps_typical)
    assert declared(m)["twist"].unit == "rad"
    assert resolve(m, {"twist": "1 deg"})["twist"] == pytest.approx(math.pi / 180, rel=1e-15)


def test_unknown_operating_point_entry_is_rejected_by_name(write_model, run_cli):
    from hpsnet.assembly.characteristic import default_inputs, provider

    path = write_model(f'[model]\nextends = "{DEMO.as_posix()}"\n\n[analysis.operating_point]\ntwist = "0 rad"\nspeed = "3 m/s"\n')
    with pytest.raises(ModelError, match=r"unknown operating input 'speed'.*declare: twist") as exc:
        default_inputs(path)
    assert "[analysis.operating_point]" in str(exc.value)
    with pytest.raises(ModelError, match="'speed'"):
        provider(path)
    err = run_cli.error("roots", path, "--re", -10, 1, "--im", 1, 10)
    assert "'speed'" in err and err.count("\n") == 1
    err = run_cli.error("roots", DEMO, "--re", -10, 1, "--im", 1, 10, "--input", "speed=3")
    assert "--input" in err and "'speed'" in err and "twist" in err


def test_single_input_is_found_or_named(testlib, write_model, hps_typical):
    from hpsnet.model.inputs import single
    from hpsnet.model.model import load

    assert single(load(write_model(SPRING_MODEL))).name == "x"
    assert single(load(hps_typical)).name == "twist"
    txt = (DEMO.read_text()
           .replace('name = "hps_hydraulic_demo"', 'name = "both"\nlibraries = ["h2b_testlib"]')
           .replace('"tie_rods.a", "cylinder.rod"]', '"tie_rods.a", "cylinder.rod", "sensor.a"]')
           .replace('"mount.a", "cylinder.housing"]', '"mount.a", "cylinder.housing", "sensor.b"]'))
    both = write_model(txt + '\n[components.sensor]\ntype = "parts.SensedSpring"\nk = "1 N/m"\n', name="both.toml")
    m = load(both)
    with pytest.raises(ModelError, match=r"2 operating inputs \(twist, x\); name one"):
        single(m)
    assert single(m, "x").kind.name == "trans"


def test_twist_is_shorthand_for_input():
    from hpsnet.cli.app import build_parser

    ap = build_parser()
    base = ["roots", str(DEMO), "--re", "-1", "1", "--im", "1", "2"]
    assert ap.parse_args(base + ["--twist", "0.01"]).inputs == ["twist=0.01"]
    assert ap.parse_args(base + ["--input", "twist=1deg", "--twist", "0.5deg"]).inputs == ["twist=1deg", "twist=0.5deg"]
    assert ap.parse_args(base).inputs is None


def test_twist_and_input_give_the_same_roots(run_cli):
    win = ["--re", -300, 1, "--im", 1, 2000, "--json"]
    a = run_cli.json("roots", DEMO, *win, "--twist", 0.01)
    b = run_cli.json("roots", DEMO, *win, "--input", "twist=0.01rad")
    c = run_cli.json("roots", DEMO, *win)
    assert a == b and a != c


def test_the_steering_layer_uses_hpsnets_public_names_only():
    """steering/ is an application of hpsnet: no ``_private`` name of an hpsnet module."""
    bad = []
    for path in sorted((ROOT / "steering").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "hpsnet":
                mod_private = any(p.startswith("_") for p in node.module.split("."))
                bad += [f"{path.name}:{node.lineno} {node.module}.{a.name}" for a in node.names
                        if mod_private or (a.name.startswith("_") and not a.name.startswith("__"))]
    assert not bad, bad
