"""Bad model files through the CLI: exit code 2, one clear line on stderr
naming the file and the thing at fault, no traceback."""
from __future__ import annotations

import pytest

from hpsnet.cli.app import main

GOOD = """
[parameters]
J_W = "0.03 kg*m^2"

[components.wheel]
type = "rotational.Inertia"
J = "J_W"

[components.shaft]
type = "rotational.Spring"
k = "1000 N*m/rad"

[components.rack]
type = "translational.Mass"
m = "4.5 kg"

[components.rod]
type = "translational.Spring"
k = "1e5 N/m"

[components.ground]
type = "rotational.Fixed"

[components.tground]
type = "translational.Fixed"

[[connections]]
ports = ["wheel.flange", "shaft.a"]

[[connections]]
ports = ["shaft.b", "ground.flange"]

[[connections]]
ports = ["rack.flange", "rod.a"]

[[connections]]
ports = ["rod.b", "tground.flange"]
"""


def run_bad(capsys, path, *needles, commands=("check", "modal")):
    """Run each command; assert exit 2, a single 'hpsnet: error:' line naming file + needles."""
    for cmd in commands:
        code = main([cmd, str(path)])
        out, err = capsys.readouterr()
        assert code == 2, (cmd, out, err)
        assert "Traceback" not in err and "Traceback" not in out
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1, err
        line = lines[0]
        assert line.startswith("hpsnet: error: "), line
        assert str(path) in line, line
        for n in needles:
            assert n in line, (n, line)
    return line


def test_good_model_is_fine(write_model, capsys):
    p = write_model(GOOD, "good.toml")
    assert main(["check", str(p)]) == 0
    assert "OK" in capsys.readouterr().out
    assert main(["modal", str(p)]) == 0


def test_malformed_toml(write_model, capsys):
    p = write_model(GOOD.replace('[components.rod]', '[components.rod'))
    run_bad(capsys, p, "TOML")


def test_malformed_toml_unterminated_string(write_model, capsys):
    p = write_model(GOOD.replace('k = "1e5 N/m"', 'k = "1e5 N/m'))
    run_bad(capsys, p, "TOML")


def test_duplicate_table_is_a_toml_error(write_model, capsys):
    p = write_model(GOOD + '\n[components.wheel]\ntype = "rotational.Inertia"\nJ = 1\n')
    run_bad(capsys, p, "TOML")


def test_unknown_component_type_suggests(write_model, capsys):
    p = write_model(GOOD.replace('type = "rotational.Inertia"', 'type = "rotational.Inertai"'))
    line = run_bad(capsys, p, "wheel", "rotational.Inertai", "'rotational.Inertia'")
    assert "did you mean" in line


def test_unknown_component_type_unknown_module(write_model, capsys):
    p = write_model(GOOD.replace('type = "rotational.Inertia"', 'type = "rotationl.Inertia"'))
    run_bad(capsys, p, "wheel", "rotationl.Inertia", "'rotational.Inertia'")


def test_unknown_port_suggests(write_model, capsys):
    p = write_model(GOOD.replace('"wheel.flange", "shaft.a"', '"wheel.flang", "shaft.a"'))
    line = run_bad(capsys, p, "wheel", "flang", "'flange'")
    assert "connection #1" in line


def test_unknown_component_in_connection(write_model, capsys):
    p = write_model(GOOD.replace('"wheel.flange", "shaft.a"', '"wheels.flange", "shaft.a"'))
    run_bad(capsys, p, "wheels", "'wheel'")


def test_ports_of_different_kinds(write_model, capsys):
    # join a rot port (wheel.flange) with trans ports
    text = GOOD.replace('ports = ["rod.b", "tground.flange"]', 'ports = ["rod.b", "tground.flange", "wheel.flange"]')
    p = write_model(text)
    line = run_bad(capsys, p, "different kinds", "wheel.flange", "rot", "trans")
    assert "rod.b" in line or "tground.flange" in line


def test_unconnected_port(write_model, capsys):
    p = write_model(GOOD.replace('[[connections]]\nports = ["rod.b", "tground.flange"]\n', ''))
    line = run_bad(capsys, p, "not connected")
    assert "rod.b" in line or "tground.flange" in line


def test_unconnected_component(write_model, capsys):
    p = write_model(GOOD + '\n[components.lonely]\ntype = "rotational.Inertia"\nJ = 1\n')
    run_bad(capsys, p, "lonely", "lonely.flange", "not connected")


def test_parameter_named_like_component(write_model, capsys):
    p = write_model(GOOD.replace('J_W = "0.03 kg*m^2"', 'J_W = "0.03 kg*m^2"\nshaft = "5 kg"'))
    run_bad(capsys, p, "shaft", "duplicate")


def test_port_listed_twice_in_one_connection(write_model, capsys):
    p = write_model(GOOD.replace('"wheel.flange", "shaft.a"', '"wheel.flange", "shaft.a", "wheel.flange"'))
    run_bad(capsys, p, "wheel.flange", "twice")


def test_missing_parameter(write_model, capsys):
    p = write_model(GOOD.replace('k = "1000 N*m/rad"\n', ''))
    run_bad(capsys, p, "shaft", "missing parameter", "'k'")


def test_unknown_parameter_suggests(write_model, capsys):
    p = write_model(GOOD.replace('k = "1000 N*m/rad"', 'k = "1000 N*m/rad"\ndamping = 3'))
    run_bad(capsys, p, "shaft", "unknown parameter", "'damping'")
    p = write_model(GOOD.replace('k = "1000 N*m/rad"', 'kk = "1000 N*m/rad"'), "typo.toml")
    run_bad(capsys, p, "shaft", "'kk'", "did you mean 'k'")


def test_unknown_parameter_case_typo_suggests(write_model, capsys):
    p = write_model(GOOD.replace('J = "J_W"', 'j = "J_W"'), "typo.toml")
    run_bad(capsys, p, "wheel", "'j'", "did you mean 'J'")


def test_unknown_model_parameter_reference_suggests(write_model, capsys):
    p = write_model(GOOD.replace('J = "J_W"', 'J = "J_WW"'))
    run_bad(capsys, p, "wheel", "J_WW", "'J_W'")


def test_wrong_dimension(write_model, capsys):
    p = write_model(GOOD.replace('k = "1000 N*m/rad"', 'k = "1000 N/m"'))
    line = run_bad(capsys, p, "shaft", "'k'", "1000 N/m")
    assert "dimension" in line


def test_wrong_dimension_via_model_parameter(write_model, capsys):
    p = write_model(GOOD.replace('J_W = "0.03 kg*m^2"', 'J_W = "0.03 kg"'))
    run_bad(capsys, p, "wheel", "J_W", "dimension")


def test_unreadable_quantity(write_model, capsys):
    p = write_model(GOOD.replace('k = "1e5 N/m"', 'k = "1e5 Nxyz/m"'))
    run_bad(capsys, p, "rod", "'k'")


@pytest.mark.parametrize("value", ['"0 kg"', '"-4.5 kg"', "0", "-1"])
def test_non_positive_mass(write_model, capsys, value):
    p = write_model(GOOD.replace('m = "4.5 kg"', f"m = {value}"))
    run_bad(capsys, p, "rack", "'m'", "positive")


@pytest.mark.parametrize("value", ['"0 kg*m^2"', '"-0.03 kg*m^2"'])
def test_non_positive_inertia_via_model_parameter(write_model, capsys, value):
    p = write_model(GOOD.replace('J_W = "0.03 kg*m^2"', f"J_W = {value}"))
    run_bad(capsys, p, "wheel", "'J'", "positive")


def test_negative_stiffness(write_model, capsys):
    p = write_model(GOOD.replace('k = "1e5 N/m"', 'k = "-1e5 N/m"'))
    run_bad(capsys, p, "rod", "'k'", "negative")


def test_no_dof(write_model, capsys):
    p = write_model("""
        [components.s]
        type = "rotational.Spring"
        k = 100
        [components.g1]
        type = "rotational.Fixed"
        [components.g2]
        type = "rotational.Fixed"
        [[connections]]
        ports = ["g1.flange", "s.a"]
        [[connections]]
        ports = ["s.b", "g2.flange"]
        """)
    line = run_bad(capsys, p)
    assert "no inertia" in line or "degree of freedom" in line


def test_all_inertias_fixed_no_dof(write_model, capsys):
    p = write_model("""
        [components.w]
        type = "rotational.Inertia"
        J = 1
        [components.g]
        type = "rotational.Fixed"
        [[connections]]
        ports = ["w.flange", "g.flange"]
        """)
    line = run_bad(capsys, p)
    assert "degree of freedom" in line


def test_massless_node_with_damper(write_model, capsys):
    p = write_model("""
        [components.a]
        type = "rotational.Inertia"
        J = 0.1
        [components.k1]
        type = "rotational.Spring"
        k = 300
        d = 2
        [components.k2]
        type = "rotational.Spring"
        k = 600
        [components.g]
        type = "rotational.Fixed"
        [[connections]]
        ports = ["a.flange", "k1.a"]
        [[connections]]
        ports = ["k1.b", "k2.a"]
        [[connections]]
        ports = ["k2.b", "g.flange"]
        """)
    run_bad(capsys, p, "k1.b", "damping", "k2.a")


def test_nonexistent_file(tmp_path, capsys):
    p = tmp_path / "does_not_exist.toml"
    run_bad(capsys, p, "no such model file")


def test_no_components(write_model, capsys):
    p = write_model('[model]\nname = "empty"\n')
    run_bad(capsys, p, "components")


def test_bad_expression_in_source(write_model, capsys):
    p = write_model(GOOD.replace('"wheel.flange", "shaft.a"', '"wheel.flange", "shaft.a", "drv.flange"')
                    + '\n[components.drv]\ntype = "rotational.TorqueSource"\ntau = "2 + foo*t"\n')
    run_bad(capsys, p, "drv", "'tau'", "foo")


def test_bad_expression_in_source_names_component(write_model, capsys):
    """The message names the component, the parameter and the unknown name."""
    p = write_model(GOOD.replace('"wheel.flange", "shaft.a"', '"wheel.flange", "shaft.a", "drv.flange"')
                    + '\n[components.drv]\ntype = "rotational.TorqueSource"\ntau = "2 + foo*t"\n')
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hpsnet: error: ") and "Traceback" not in err
    assert "drv" in err and "foo" in err and "'tau'" in err


def test_unknown_section_suggests(write_model, capsys):
    p = write_model(GOOD + '\n[parameter]\nx = 1\n')
    run_bad(capsys, p, "[parameter]", "'parameters'")


@pytest.mark.parametrize("lib, words", [("hpsnet_no_such_library", ("cannot be imported", "hpsnet_no_such_library")),
                                        ("hpsnet_no_such_parent.sub", ("cannot be imported", "hpsnet_no_such_parent")),
                                        ("textwrap", ("is a module, not a package",))])
def test_library_that_cannot_be_used(write_model, capsys, lib, words):
    """A ``[model] libraries`` entry that is not an importable package: one line naming it (it was a
    ModuleNotFoundError traceback)."""
    p = write_model(f'[model]\nname = "m"\nlibraries = ["{lib}"]\n' + GOOD)
    run_bad(capsys, p, "[model] libraries", *words)


@pytest.mark.parametrize("where", ["model", "extends", "table", "big"])
def test_files_that_are_not_read(write_model, capsys, tmp_path, where):
    """A device (/dev/zero: reading it never ends), or a file over 16 MiB, named as the model file, its
    ``extends`` or a table file: a one-line error at once (reading /dev/zero exhausted the memory)."""
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:
        fh.truncate(17 * 1024 * 1024)
    if where == "model":
        assert main(["check", "/dev/zero"]) == 2
        err = capsys.readouterr().err
        assert "not a regular file" in err and "Traceback" not in err
        return
    if where == "extends":
        p = write_model('[model]\nname = "m"\nextends = "/dev/zero"\n')
        assert main(["check", str(p)]) == 2
        err = capsys.readouterr().err
        assert "extends = '/dev/zero'" in err and "not a regular file" in err and "Traceback" not in err
        return
    src = "/dev/zero" if where == "table" else str(big)
    text = GOOD.replace('[components.rod]\ntype = "translational.Spring"\nk = "1e5 N/m"',
                        '[components.rod]\ntype = "translational.Spring"\nk = "1e5 N/m"\n'
                        f'd = {{ of = "J_W", x_unit = "kg*m^2", file = "{src}" }}')
    assert text != GOOD
    p = write_model(text)
    run_bad(capsys, p, "rod", "not a regular file" if where == "table" else "larger than 16 MiB")
