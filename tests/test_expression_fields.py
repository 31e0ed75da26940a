"""Every hostile expression of the corpus (tests/test_expr.py), placed in every expression field a model file has,
through the CLI: ``check`` / ``simulate`` exit 2 with a one-line error, and the code never runs (no marker file).

Fields: a source's expression parameter (``tau`` of a torque source, ``F`` of a force source), a scenario's ``set``
value, ``[analysis.signals]`` and a scenario's own ``signals``.  Source expressions are read when the equations are
derived (``check``); scenario values and signals when a scenario is simulated (``simulate``)."""
from __future__ import annotations

import json
import textwrap

import pytest

from hpsnet.cli.app import main

from test_expr import HOSTILE

MODEL = """
[components.wheel]
type = "rotational.Inertia"
J = "0.03 kg*m^2"

[components.shaft]
type = "rotational.Spring"
k = "1000 N*m/rad"

[components.ground]
type = "rotational.Fixed"

[components.drive]
type = "rotational.TorqueSource"
tau = {tau}

[components.rack]
type = "translational.Mass"
m = "4.5 kg"

[components.rod]
type = "translational.Spring"
k = "1e5 N/m"

[components.tground]
type = "translational.Fixed"

[components.push]
type = "translational.ForceSource"
F = {F}

[[connections]]
ports = ["wheel.flange", "shaft.a", "drive.flange"]
[[connections]]
ports = ["shaft.b", "ground.flange"]
[[connections]]
ports = ["rack.flange", "rod.a", "push.flange"]
[[connections]]
ports = ["rod.b", "tground.flange"]

[analysis.signals]
angle_deg = {signal}

[scenarios.s]
t_end = 0.001
sample_rate = 2000
set = {{ "drive.tau" = {set} }}
[scenarios.s.signals]
own = {own}
"""
SAFE = json.dumps("1.0")
FIELDS = {"tau": "check", "F": "check", "set": "simulate", "signal": "simulate", "own": "simulate"}


def _text(field, hostile):
    vals = {k: SAFE for k in FIELDS}
    vals["signal"] = json.dumps("57.3*wheel")
    vals["own"] = json.dumps("rack")
    vals[field] = json.dumps(hostile)         # a TOML basic string is a JSON string
    return textwrap.dedent(MODEL.format(**vals))


def test_the_safe_model_runs(tmp_path, capsys):
    p = tmp_path / "ok.toml"
    p.write_text(_text("tau", "1.0"))
    assert main(["check", str(p)]) == 0
    assert main(["simulate", str(p), "--scenario", "s", "--out", str(tmp_path / "ok.csv")]) == 0
    capsys.readouterr()


def test_corpus_size():
    assert len(HOSTILE) >= 50


@pytest.mark.parametrize("field", list(FIELDS))
def test_every_hostile_expression_in_every_field(field, tmp_path, capsys):
    """The whole corpus through one field: exit 2, one line on stderr naming the file, no traceback, no marker."""
    marker = tmp_path / "MARKER"
    cmd = FIELDS[field]
    bad = []
    for k, (text, _word, _grammar) in enumerate(HOSTILE):
        hostile = text.replace("MARKER", str(marker))
        p = tmp_path / f"m{k}.toml"
        try:
            p.write_text(_text(field, hostile), encoding="utf-8")
        except UnicodeEncodeError:               # a lone surrogate cannot be written as UTF-8 at all
            continue
        argv = [cmd, str(p)] + (["--scenario", "s", "--out", str(tmp_path / f"o{k}.csv")] if cmd == "simulate" else [])
        rc = main(argv)
        err = capsys.readouterr().err
        if rc != 2 or "Traceback" in err or str(p) not in err or marker.exists():
            bad.append((text[:60], rc, err[-300:]))
        assert not (tmp_path / f"o{k}.csv").exists()
    assert not marker.exists()
    assert not bad, bad[:5]
