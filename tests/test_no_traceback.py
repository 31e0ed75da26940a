"""No input ends in a traceback (issue 9, "Found" 3-8): a regression test per item.

* values: non-finite and overflowing numbers (``inf``, ``nan``, ``1e400``, ``"1e400 N*m/rad"``,
  ``"inf kg"``) are refused by name where the file is read -- parameters, [parameters], [fluid],
  a source's number, the scenario's numbers, ``--t-end``; magnitudes outside 1e-200..1e200 (SI)
  likewise; a modal problem whose values span more than double precision resolves is an
  AnalysisError, never a rigid 0 Hz mode;
* outputs: one writer (:func:`hpsnet.core.output.atomic_write`) and one check before any work
  (:func:`hpsnet.core.output.check_output`): unwritable places, a file as the directory, an existing
  directory, an unknown format are one-line errors (exit 2) with nothing left behind; files get
  the user's umask; plot panels are checked before the run; the output grid is bounded;
* a scenario ``set`` of a named parameter is bounds-checked;
* the CLI: ``check`` of a purely hydraulic network; ``--json`` on every subcommand; negative
  numbers in any notation as option values; advice that names existing options and values
  inside the window;
* silent or misleading cases: a port in two connections; ``tau = "nan"``; NumPy warnings.

The fuzz test of mutated model files is tests/test_fuzz_models.py.
"""
from __future__ import annotations

import os
import stat
import time
from pathlib import Path

import numpy as np
import pytest

from hpsnet.core.errors import AnalysisError, ModelError

MECH = """
[model]
name = "two"

[parameters]
K_B = "95 N*m/rad"

[components.wheel]
type = "rotational.Inertia"
J = "0.03 kg*m^2"

[components.bar]
type = "rotational.Spring"
k = "K_B"

[components.pinion]
type = "rotational.Inertia"
J = 1e-4

[components.s2]
type = "rotational.Spring"
k = "100 N*m/rad"

[components.g]
type = "rotational.Fixed"

[components.drv]
type = "rotational.TorqueSource"
tau = "0.1*t"

[[connections]]
ports = ["wheel.flange", "bar.a", "drv.flange"]

[[connections]]
ports = ["bar.b", "pinion.flange", "s2.a"]

[[connections]]
ports = ["s2.b", "g.flange"]

[scenarios.run]
t_end = 0.02
sample_rate = 500
start = "rest"
"""

HYD = """
[model]
name = "pump_pipe_tank"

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
n_segments = 2

[components.tank]
type = "hydraulic.Tank"

[[connections]]
ports = ["pump.out", "pipe.a"]

[[connections]]
ports = ["pipe.b", "tank.port"]

[scenarios.run]
t_end = 0.005
sample_rate = 1000
"""


def one_line_error(run_cli, *argv) -> str:
    """Exit 2, exactly one line on stderr starting 'hpsnet: error:', no traceback; returns that line."""
    code, out, err = run_cli(*argv)
    assert code == 2, (code, out, err)
    assert "Traceback" not in err and "Traceback" not in out
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("hpsnet: error: "), err
    return lines[0]


def listing(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


@pytest.fixture
def mech(write_model):
    return write_model(MECH, "two.toml")


def _with(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new)


# ================================================================================ Found 3: values
@pytest.mark.parametrize("value, shown", [
    ("inf", "inf"), ("-inf", "-inf"), ("nan", "nan"), ("1e400", "inf"),
    ('"1e400 kg*m^2"', "'1e400 kg*m^2'"), ('"inf kg*m^2"', "'inf kg*m^2'"), ('"nan kg*m^2"', "'nan kg*m^2'"),
    ('"-inf kg*m^2"', "'-inf kg*m^2'"),
])
def test_non_finite_parameter_is_refused_by_name(write_model, run_cli, value, shown):
    p = write_model(_with(MECH, "J = 1e-4", f"J = {value}"))
    for cmd in ("check", "modal"):
        line = one_line_error(run_cli, cmd, p)
        assert "component 'pinion'" in line and "parameter 'J'" in line and f"{shown} is not a finite number" in line


def test_overflowing_quantity_of_the_wrong_unit_is_refused(write_model, run_cli):
    p = write_model(_with(MECH, 'k = "100 N*m/rad"', 'k = "1e400 N*m/rad"'))
    line = one_line_error(run_cli, "modal", p)
    assert "component 's2'" in line and "'1e400 N*m/rad' is not a finite number" in line


def test_huge_integer_is_refused(write_model, run_cli):
    p = write_model(_with(MECH, "J = 1e-4", "J = 1" + "0" * 400))
    assert "an integer of 401 digits is not a finite number" in one_line_error(run_cli, "check", p)


@pytest.mark.parametrize("where, old, new, needle", [
    ("[parameters]", 'K_B = "95 N*m/rad"', 'K_B = "inf N*m/rad"', "'K_B'"),
    ("[parameters]", 'K_B = "95 N*m/rad"', "K_B = nan", "'K_B'"),
    ("source", 'tau = "0.1*t"', "tau = inf", "parameter 'tau'"),
])
def test_non_finite_in_parameters_and_sources(write_model, run_cli, where, old, new, needle):
    p = write_model(_with(MECH, old, new))
    line = one_line_error(run_cli, "check", p)
    assert needle in line and "not a finite number" in line


def test_non_finite_fluid_property(write_model, run_cli):
    p = write_model(_with(HYD, 'density = "816 kg/m^3"', "density = inf"))
    line = one_line_error(run_cli, "check", p)
    assert "[fluid] 'density'" in line and "not a finite number" in line


@pytest.mark.parametrize("value", ["1e300", "1e-300", '"1e-250 kg*m^2"', '"1e199 t*km^2"'])
def test_magnitudes_beyond_1e200_are_refused_at_load(write_model, run_cli, value):
    """k = 1e300 with J = 1e-300 was reported as a rigid 0 Hz mode; now the values are refused where read."""
    p = write_model(_with(MECH, "J = 1e-4", f"J = {value}"))
    line = one_line_error(run_cli, "modal", p)
    assert "parameter 'J'" in line and "outside the magnitudes hpsnet computes with (1e-200 to 1e+200, or 0)" in line


def test_values_too_far_apart_for_the_modal_analysis_are_an_analysis_error(write_model, run_cli):
    """Within the load bounds, but k/J spanning 1e40 on one DOF: no rigid 0 Hz mode, an AnalysisError."""
    p = write_model(_with(_with(MECH, "J = 1e-4", "J = 1e-20"), 'k = "100 N*m/rad"', 'k = "1e20 N*m/rad"'))
    line = one_line_error(run_cli, "modal", p)
    assert "span too many decades for a double-precision modal analysis" in line
    from hpsnet.analysis.modal import analyse

    M = np.diag([0.03, 1e-20])
    K = np.array([[95.0, -95.0], [-95.0, 95.0 + 1e20]])
    with pytest.raises(AnalysisError, match="span too many decades"):
        analyse(M, np.zeros((2, 2)), K, ["wheel", "pinion"])
    # a genuine rigid-body mode stays rigid, a soft resolved one keeps its frequency
    modes = analyse(np.diag([1.0, 1.0]), np.zeros((2, 2)), np.array([[1.0, -1.0], [-1.0, 1.0]]), ["a", "b"])
    assert modes.rigid.tolist() == [True, False] and modes.frequencies_hz[0] == 0.0
    modes = analyse(np.diag([1.0, 1.0]), np.zeros((2, 2)), np.array([[1e-8, 0.0], [0.0, 1e3]]), ["a", "b"])
    assert not modes.rigid.any() and modes.frequencies_hz[0] == pytest.approx(1e-4 / (2 * np.pi), rel=1e-6)


@pytest.mark.parametrize("key, value", [("t_end", "inf"), ("t_end", "nan"), ("rtol", "nan"), ("sample_rate", "inf"),
                                        ("max_step", "inf"), ("atol", "1e400")])
def test_non_finite_scenario_numbers(write_model, run_cli, key, value):
    text = MECH.replace("t_end = 0.02\n", "").replace("sample_rate = 500\n", "")
    p = write_model(text + ("t_end = 0.02\n" if key != "t_end" else "") + f"{key} = {value}\n")
    line = one_line_error(run_cli, "simulate", p, "--scenario", "run")
    assert f"[scenarios.run] {key}" in line


def test_non_finite_initial_state(write_model, run_cli):
    p = write_model(MECH + "initial = { wheel = inf }\n")
    line = one_line_error(run_cli, "simulate", p, "--scenario", "run")
    assert "initial 'wheel'" in line and "finite" in line


@pytest.mark.parametrize("option", [["--t-end", "inf"], ["--t-end", "nan"], ["--sample-rate", "inf"]])
def test_non_finite_option_values(mech, run_cli, option):
    line = one_line_error(run_cli, "simulate", mech, "--scenario", "run", *option)
    assert option[0] in line and "finite" in line


def test_non_finite_rectangle(run_cli, write_model):
    p = write_model(HYD)
    assert "--re" in one_line_error(run_cli, "roots", p, "--re", "-inf", "1", "--im", "1", "10")


# ================================================================================ Found 4: outputs
def test_output_to_an_unwritable_place(mech, run_cli, tmp_path):
    line = one_line_error(run_cli, "simulate", mech, "--scenario", "run", "--out", "/proc/x.csv")
    assert line == "hpsnet: error: --out: '/proc/x.csv': cannot create a file in '/proc': No such file or directory"


def test_output_below_a_file(mech, run_cli, tmp_path):
    before = listing(tmp_path)
    line = one_line_error(run_cli, "simulate", mech, "--scenario", "run", "--out", f"{mech}/x.csv")
    assert f"'{mech}' is a file, not a directory" in line
    assert listing(tmp_path) == before


def test_output_naming_an_existing_directory(mech, run_cli, tmp_path):
    (tmp_path / "x.csv").mkdir()
    before = listing(tmp_path)
    line = one_line_error(run_cli, "simulate", mech, "--scenario", "run", "--out", tmp_path / "x.csv")
    assert "is a directory; give a file name" in line
    assert listing(tmp_path) == before


def test_output_directory_missing(mech, run_cli, tmp_path):
    line = one_line_error(run_cli, "simulate", mech, "--scenario", "run", "--out", tmp_path / "no" / "x.csv")
    assert "does not exist" in line and not (tmp_path / "no").exists()


@pytest.mark.parametrize("argv, listed", [
    (["modal", "{m}", "--plot", "{d}/m.xyz"], "png, pdf, svg"),
    (["simulate", "{m}", "--scenario", "run", "--plot", "{d}/m.jpg"], "png, pdf, svg"),
    (["simulate", "{m}", "--scenario", "run", "--out", "{d}/m.txt"], "csv, npz"),
    (["simulate", "{m}", "--scenario", "run", "--out", "{d}/noextension"], "csv, npz"),
    (["calibrate", "{m}", "--targets", "t.json", "--free", "K_B", "--out", "{d}/m.csv"], "toml"),
])
def test_unknown_output_format_before_any_work(mech, run_cli, tmp_path, argv, listed):
    before = listing(tmp_path)
    t0 = time.perf_counter()
    line = one_line_error(run_cli, *[a.format(m=mech, d=tmp_path) for a in argv])
    assert "unknown output format" in line and f"this option writes {listed}" in line
    assert time.perf_counter() - t0 < 5 and listing(tmp_path) == before


def test_roots_map_format_is_checked_before_the_search(write_model, run_cli, tmp_path):
    p = write_model(HYD)
    line = one_line_error(run_cli, "roots", p, "--re", "-10", "1", "--im", "1", "10", "--map", tmp_path / "det.bmp")
    assert "--map" in line and "png, pdf, svg" in line


def test_study_out_must_be_a_directory(run_cli, tmp_path, mech):
    study = tmp_path / "s.toml"
    study.write_text(f'[study]\nmodel = "{mech.name}"\nanalysis = "modal"\nsamples = 2\n[study.vary]\n'
                     'K_B = {{ uniform = ["90 N*m/rad", "100 N*m/rad"] }}\n'.replace("{{", "{").replace("}}", "}"))
    assert "exists and is not a directory" in one_line_error(run_cli, "study", study, "--out", mech, "--workers", "0")
    line = one_line_error(run_cli, "study", study, "--out", f"{mech}/x", "--workers", "0")
    assert "is a file, not a directory" in line


def test_atomic_write_turns_os_errors_into_one_line(tmp_path):
    from hpsnet.core.output import atomic_write

    with pytest.raises(ModelError, match="cannot write") as exc:
        atomic_write(str(tmp_path), "x")
    assert "\n" not in str(exc.value)
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(ModelError, match="cannot write"):
        atomic_write(str(f / "below.csv"), "x")
    assert os.listdir(tmp_path) == ["file"]          # no temporary file left


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_output_files_get_the_users_umask(mech, run_cli, tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        code, _, err = run_cli("simulate", mech, "--scenario", "run", "--out", tmp_path / "r.csv", "--quiet")
    finally:
        os.umask(old)
    assert code == 0, err
    assert stat.S_IMODE((tmp_path / "r.csv").stat().st_mode) == mode
    # an existing file keeps its mode
    os.chmod(tmp_path / "r.csv", 0o640)
    assert run_cli("simulate", mech, "--scenario", "run", "--out", tmp_path / "r.csv", "--quiet")[0] == 0
    assert stat.S_IMODE((tmp_path / "r.csv").stat().st_mode) == 0o640


def test_plot_panels_are_checked_before_the_run(write_model, run_cli, tmp_path):
    p = write_model(MECH + 'plot = [["wheel", "nosuch"]]\n')
    line = one_line_error(run_cli, "simulate", p, "--scenario", "run", "--out", tmp_path / "r.csv",
                          "--plot", tmp_path / "r.png")
    assert "unknown signal 'nosuch' in a plot panel" in line and str(p) in line
    assert not (tmp_path / "r.csv").exists() and not (tmp_path / "r.png").exists()


@pytest.mark.parametrize("ext", ["svg", "pdf"])
def test_simulate_plot_writes_the_format_of_its_extension(mech, run_cli, tmp_path, ext):
    pytest.importorskip("matplotlib")
    out = tmp_path / f"r.{ext}"
    code, _, err = run_cli("simulate", mech, "--scenario", "run", "--plot", out, "--quiet")
    assert code == 0, err
    head = out.read_bytes()[:200]
    assert (b"<svg" in head or b"<?xml" in head) if ext == "svg" else head.startswith(b"%PDF")


# ================================================================================ Found 5: the grid
def test_output_grid_is_bounded(mech, run_cli):
    t0 = time.perf_counter()
    line = one_line_error(run_cli, "simulate", mech, "--scenario", "run", "--t-end", "1e7")
    assert "more than the 2 GiB limit" in line and "--sample-rate" in line and "--t-end" in line
    assert time.perf_counter() - t0 < 10


def test_sample_rate_option(mech, run_cli):
    d = run_cli.json("simulate", mech, "--scenario", "run", "--t-end", "0.5", "--sample-rate", "10", "--json", "--quiet")
    assert d["samples"] == 6
    assert "must be > 0" in one_line_error(run_cli, "simulate", mech, "--scenario", "run", "--sample-rate", "-5")


def test_check_grid_counts_states_and_signals(mech):
    from hpsnet.analysis.timedomain import compiled
    from hpsnet.analysis.timedomain.integrate import GRID_LIMIT_BYTES, check_grid

    ct = compiled(mech, "run")
    assert check_grid(ct, ct.scenario) == 12            # 0.02 s at 500 Hz, and the end point
    ct.scenario.sample_rate = GRID_LIMIT_BYTES           # ~2e9 samples x rows x 8 bytes
    with pytest.raises(ModelError, match="lower the sample rate"):
        check_grid(ct, ct.scenario)


# ================================================================================ Found 6: scenario set
def test_scenario_set_of_a_named_parameter_is_bounds_checked(write_model, run_cli):
    p = write_model(MECH + 'set = { K_B = "-5 N*m/rad" }\n')
    line = one_line_error(run_cli, "simulate", p, "--scenario", "run")
    assert "[scenarios.run] set 'K_B'" in line and "must not be negative" in line


# ================================================================================ Found 7: the CLI
def test_check_a_purely_hydraulic_model(write_model, run_cli):
    p = write_model(HYD)
    code, out, err = run_cli("check", p)
    assert code == 0, err
    assert "OK -- no mechanical DOFs" in out and "hydraulic nodes" in out
    d = run_cli.json("check", p, "--json")
    assert d["dofs"] == [] and d["hydraulic_nodes"] and d["unknowns"]
    # the analyses that handled it before still do
    assert run_cli("roots", p, "--re", "-10", "1", "--im", "1", "10")[0] == 0


def test_check_reports_a_mixed_model(run_cli, hps_hydraulic_demo):
    d = run_cli.json("check", hps_hydraulic_demo, "--json")
    assert d["dofs"] == ["steering_wheel", "pinion", "housing"]
    assert len(d["hydraulic_nodes"]) == 9 and d["operating_inputs"] == {"twist": 0.0}


def test_check_validates_the_hydraulic_structure(write_model, run_cli):
    text = _with(HYD, 'ports = ["pipe.b", "tank.port"]', 'ports = ["pipe.b", "cap.port"]')
    p = write_model(text.replace('[components.tank]\ntype = "hydraulic.Tank"',
                                 '[components.cap]\ntype = "hydraulic.Volume"\nV = "1e-4 m^3"'))
    assert "no path to a pressure reference" in one_line_error(run_cli, "check", p)


def test_equations_and_check_json(mech, run_cli):
    d = run_cli.json("equations", mech, "--json")
    assert [r["dof"] for r in d["dofs"]] == ["wheel", "pinion"] and "K_B" in d["dofs"][0]["rhs"]
    d = run_cli.json("check", mech, "--json")
    assert d["dofs"] == ["wheel", "pinion"] and d["hydraulic_nodes"] == []


def test_every_subcommand_accepts_json():
    """Every subcommand in `hpsnet --help` (the plugins' too) takes --json."""
    from hpsnet.cli.app import build_parser

    ap = build_parser()
    sub = next(a for a in ap._actions if a.dest == "command")
    names = list(sub.choices)
    assert {"check", "equations", "valve", "stability", "coupling", "study"} <= set(names)
    for name in names:
        p = sub.choices[name]
        assert any("--json" in a.option_strings for a in p._actions), name


@pytest.mark.parametrize("cmd", ["check", "matrices", "modal", "equations", "sensitivity", "linearise", "coupling"])
def test_json_output_of_the_model_commands(run_cli, hps_hydraulic_demo, hps_typical, cmd):
    """(valve, stability, simulate, roots, study ... --json: their own test modules)"""
    model = hps_typical if cmd == "coupling" else hps_hydraulic_demo
    assert isinstance(run_cli.json(cmd, model, "--json"), (dict, list))


@pytest.mark.parametrize("notation", ["-1e1", "-1E+1", "-10.", "-.5e2", "-1_0", "-10"])
def test_negative_numbers_in_any_notation(write_model, run_cli, notation):
    p = write_model(HYD)
    d = run_cli.json("roots", p, "--re", notation, "1", "--im", "-10", "10", "--json")
    assert d["count"] >= 0


def test_negative_number_is_not_read_as_an_option():
    from hpsnet.cli.app import _protect_negative_numbers, _unprotect, build_parser

    argv, prot = _protect_negative_numbers(["roots", "m.toml", "--re", "-1e9", "1", "--im", "-inf", "1e3",
                                            "--input", "twist=-0.5deg", "--twist", "-1deg"])
    args = build_parser().parse_args(argv)
    _unprotect(args, prot)
    assert args.re == [-1e9, 1.0] and args.im[0] == -np.inf
    assert args.inputs == ["twist=-0.5deg", "twist=-1deg"]


def test_root_count_advice_names_an_option_that_exists(run_cli, hps_hydraulic_demo):
    line = one_line_error(run_cli, "roots", hps_hydraulic_demo, "--re", "-200", "1", "--im", "-3500", "3500", "--max-roots", "2",
                          "--json")
    assert "more than --max-roots 2" in line and "or give --max-roots 4" in line and "--re -200 1 --im" in line
    assert "max_roots" not in line
    d = run_cli.json("roots", hps_hydraulic_demo, "--re", "-200", "1", "--im", "-3500", "3500", "--max-roots", "4", "--json")
    assert d["count"] == 4
    assert "--max-roots" in one_line_error(run_cli, "roots", hps_hydraulic_demo, "--re", "-1", "1", "--im", "1", "2",
                                            "--max-roots", "0")


def _edge_suggestions(line: str) -> list[tuple[float, float, float, float]]:
    import re

    out = []
    for m in re.finditer(r"--re (\S+) (\S+) --im (\S+) (\S+?)(?:\.$| or)", line):
        out.append(tuple(float(x) for x in m.groups()))
    return out


def test_edge_advice_stays_inside_the_window(run_cli, hps_hydraulic_demo):
    """A root on the left edge: the suggested re_min values are both below re_max (the step was
    a fraction of the height, so re_min = 32.9 > re_max = 1 was offered)."""
    roots = run_cli.json("roots", hps_hydraulic_demo, "--re", "-200", "1", "--im", "1", "3500", "--json")["roots"]
    lam = min(roots, key=lambda r: abs(r["im"]))
    for argv, edge in (((repr(lam["re"]), "1", "1", "3500"), "left"), (("-200", repr(lam["re"]), "1", "3500"), "right"),
                       (("-200", "1", repr(lam["im"]), "3500"), "bottom")):
        line = one_line_error(run_cli, "roots", hps_hydraulic_demo, "--re", argv[0], argv[1], "--im", argv[2], argv[3], "--json")
        assert f"{edge} edge" in line and "re_min" not in line and "im_min" not in line
        sug = _edge_suggestions(line)
        assert len(sug) == 2, line
        for re0, re1, im0, im1 in sug:
            assert re0 < re1 and im0 < im1, line


# ================================================================================ Found 8: silent or misleading
def test_a_port_in_two_connections_is_an_error(write_model, run_cli):
    p = write_model(MECH.split("[scenarios.run]")[0] + '[[connections]]\nports = ["wheel.flange", "g.flange"]\n')
    line = one_line_error(run_cli, "check", p)
    assert ("connection #4: port 'wheel.flange' is listed in connection #1 and in connection #4" in line
            and "merge" in line)


def test_a_reduction_may_still_join_ports_to_existing_nodes(run_cli, hps_typical):
    d = run_cli.json("roots", hps_typical, "--re", "-400", "1", "--im", "1", "3000", "--subsystem", "hydraulic",
                     "--reduce", "high_pressure", "--pairs", "--json")
    assert d["count"] == 4 and len(d["roots"]) == 4


def _tau_nan_message(run_cli, write_model):
    p = write_model(_with(MECH, 'tau = "0.1*t"', 'tau = "nan"'))
    return one_line_error(run_cli, "check", p)


def test_tau_nan_is_named(write_model, run_cli):
    """`tau = "nan"` reported "the model has no inertia" (the old parser's nan poisoned the node);
    the expression language refuses it naming the parameter."""
    line = _tau_nan_message(run_cli, write_model)
    assert "'tau'" in line and "inertia" not in line, line


def test_numpy_warnings_never_precede_the_error(write_model, run_cli):
    """Values that overflow inside NumPy (ω² ~ 1e400): one line, no RuntimeWarning before it."""
    p = write_model(_with(_with(MECH, "J = 1e-4", "J = 1e-200"), 'k = "100 N*m/rad"', 'k = "1e200 N*m/rad"'))
    line = one_line_error(run_cli, "modal", p)
    assert "Warning" not in line


def test_cli_leaves_warning_filters_as_they_were(mech, run_cli):
    import warnings

    before = list(warnings.filters)
    state = np.geterr()
    assert run_cli("modal", mech)[0] == 0
    assert warnings.filters == before and np.geterr() == state
