"""Every hostile expression of the corpus (tests/test_expr.py), placed in every expression field a model file has,
through the CLI: every command exits 2 with one line naming the file and the field -- the same line ``check``
prints -- and the code never runs (no marker file; eval/exec/compile never see the text or the marker's path).

Fields: a source's expression parameter (``tau`` of a torque source, ``F`` of a force source), a scenario's ``set``
value, a scenario's ``replace`` (the expression of the replacing source), ``[analysis.signals]`` and a scenario's own
``signals``.  The loader reads them all (hpsnet.model.validate), so every command refuses the file: ``check``,
``simulate``, ``linearise``, ``frf``, ``fmu``, ``report``, ``study``, ``sweep-scenario``, ``roots`` and ``modal``.

The whole corpus goes through ``check`` in every field.  Through the nine other commands (~70 ms a run, 153
expressions x 6 fields x 9 commands would be ~10 min) each field takes a sample: the first expression of each of
the corpus's 87 categories (the keyword its message names), every sixth category per field with a per-field offset
-- so the six fields together cover every category -- plus the five that try to run code (``__import__``, eval,
exec, open), in every field.
"""
from __future__ import annotations

import ast
import builtins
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
t_end = 0.05
sample_rate = 2000
set = {{ "drive.tau" = {set} }}
[scenarios.s.signals]
own = {own}

[scenarios.r]
t_end = 0.05
sample_rate = 2000
[scenarios.r.replace.push]
type = "translational.ForceSource"
F = {replace}
"""
SAFE = json.dumps("1.0")
FIELDS = ("tau", "F", "set", "replace", "signal", "own")
STUDY = """
[study]
model = "{model}"
analysis = "modal"
method = "monte_carlo"
samples = 2
[study.vary]
"shaft.k" = {{ tolerance = "5 %" }}
"""


def _text(field, hostile):
    vals = {k: SAFE for k in FIELDS}
    vals["signal"] = json.dumps("57.3*wheel")
    vals["own"] = json.dumps("rack")
    vals[field] = json.dumps(hostile)         # a TOML basic string is a JSON string
    return textwrap.dedent(MODEL.format(**vals))


def _argv(cmd, p, d):
    """The command line of ``cmd`` on the model file ``p`` (outputs in ``d``)."""
    out = {
        "check": ["check", p],
        "simulate": ["simulate", p, "--scenario", "s", "--out", d / "o.csv", "--quiet"],
        "linearise": ["linearise", p, "--scenario", "s", "--at", "0", "--quiet"],
        "frf": ["frf", p, "--input", "drive.tau", "--output", "wheel", "--freq", "1:10:3"],
        "fmu": ["fmu", p, "--inputs", "drive.tau", "--outputs", "wheel", "--out", d / "x.fmu"],
        "report": ["report", p, "--out", d / "r.html"],
        "study": ["study", p.parent / f"{p.stem}.study.toml", "--out", d / "st", "--quiet", "--workers", "1"],
        "sweep-scenario": ["sweep-scenario", p, "--scenario", "s", "--param", "shaft.k", "--values", "1000", "--signal",
                           "wheel", "--t-end", "0.05", "--window", "0", "0.05", "--quiet"],
        "roots": ["roots", p, "--re", "-10", "1", "--im", "1", "100"],
        "modal": ["modal", p],
    }[cmd]
    if cmd == "study":
        (p.parent / f"{p.stem}.study.toml").write_text(STUDY.format(model=p.name))
    return [str(a) for a in out]


COMMANDS = ("check", "simulate", "linearise", "frf", "fmu", "report", "study", "sweep-scenario", "roots", "modal")
OUTPUTS = ("o.csv", "x.fmu", "r.html", "st")


def _sample(field: str) -> list[str]:
    """The per-field sample of the corpus (see the module's docstring)."""
    first = {}
    for text, word, _ in HOSTILE:
        first.setdefault(word.lower(), text)
    cats = list(first.values())
    code = [h[0] for h in HOSTILE[:5]]
    i = FIELDS.index(field)
    return list(dict.fromkeys(code + cats[i::len(FIELDS)]))


class _NoCode:
    """builtins.eval/exec/compile patched to record a call whose source holds the hostile text or the marker's
    path (sympy compiles code of its own -- polynomial monomials -- which is not the file's)."""

    def __init__(self, monkeypatch, marker):
        self.calls, self.text, self.marker = [], None, str(marker)
        real_eval, real_exec, real_compile = builtins.eval, builtins.exec, builtins.compile

        def theirs(src) -> bool:
            if isinstance(src, bytes):
                src = src.decode("utf-8", "replace")
            return isinstance(src, str) and (self.marker in src or (self.text is not None and self.text.strip() in src))

        def fake_eval(src, *a, **k):
            if theirs(src):
                self.calls.append(("eval", src))
                raise AssertionError("eval of the file's text")
            return real_eval(src, *a, **k)

        def fake_exec(src, *a, **k):
            if theirs(src):
                self.calls.append(("exec", src))
                raise AssertionError("exec of the file's text")
            return real_exec(src, *a, **k)

        def fake_compile(src, filename, mode, flags=0, *a, **k):
            if theirs(src) and not flags & ast.PyCF_ONLY_AST:
                self.calls.append(("compile", src))
                raise AssertionError("compile of the file's text to code")
            return real_compile(src, filename, mode, flags, *a, **k)

        monkeypatch.setattr(builtins, "eval", fake_eval)
        monkeypatch.setattr(builtins, "exec", fake_exec)
        monkeypatch.setattr(builtins, "compile", fake_compile)


def test_the_safe_model_runs_every_command(tmp_path, capsys):
    """The file without a hostile value passes every command (roots needs a hydraulic node: its refusal says so)."""
    p = tmp_path / "ok.toml"
    p.write_text(_text("tau", "1.0"))
    for cmd in COMMANDS:
        rc = main(_argv(cmd, p, tmp_path))
        err = capsys.readouterr().err
        if cmd == "roots":
            assert rc == 2 and "no hydraulic node" in err, err
        else:
            assert rc == 0, (cmd, err)


def test_corpus_size():
    assert len(HOSTILE) >= 50
    assert set().union(*[set(_sample(f)) for f in FIELDS]) >= {h[0] for h in HOSTILE[:5]}
    cats = {w.lower() for _, w, _ in HOSTILE}
    covered = {w.lower() for t, w, _ in HOSTILE if any(t in _sample(f) for f in FIELDS)}
    assert covered == cats


@pytest.mark.parametrize("field", FIELDS)
def test_every_hostile_expression_in_every_field(field, tmp_path, capsys):
    """The whole corpus through one field and ``check``: exit 2, one line on stderr naming the file, no traceback,
    no marker."""
    marker = tmp_path / "MARKER"
    bad = []
    for k, (text, _word, _grammar) in enumerate(HOSTILE):
        hostile = text.replace("MARKER", str(marker))
        p = tmp_path / f"m{k}.toml"
        try:
            p.write_text(_text(field, hostile), encoding="utf-8")
        except UnicodeEncodeError:               # a lone surrogate cannot be written as UTF-8 at all
            continue
        rc = main(["check", str(p)])
        err = capsys.readouterr().err
        if rc != 2 or "Traceback" in err or str(p) not in err or marker.exists() or len(err.strip().splitlines()) != 1:
            bad.append((text[:60], rc, err[-300:]))
    assert not marker.exists()
    assert not bad, bad[:5]


@pytest.fixture(scope="module")
def warm_commands(tmp_path_factory):
    """Every command run once on the safe file: their lazy imports are done before the guard is set."""
    d = tmp_path_factory.mktemp("warm")
    warm = d / "warm.toml"
    warm.write_text(_text("tau", "1.0"))
    for cmd in COMMANDS:
        main(_argv(cmd, warm, d))


@pytest.mark.parametrize("field", FIELDS)
def test_every_command_refuses_what_check_refuses(field, tmp_path, capsys, monkeypatch, warm_commands):
    """A sample of the corpus in one field through every command: each exits 2 with check's very line, writes
    nothing, and no code ran (marker; eval/exec/compile)."""
    marker = tmp_path / "MARKER"
    capsys.readouterr()
    guard = _NoCode(monkeypatch, marker)
    with pytest.raises(AssertionError):          # the guard sees what it is there for
        eval(repr(str(marker)))
    assert guard.calls and guard.calls.pop()
    bad = []
    for k, text in enumerate(_sample(field)):
        p = tmp_path / f"m{k}.toml"
        guard.text = text.replace("MARKER", str(marker))
        try:
            p.write_text(_text(field, guard.text), encoding="utf-8")
        except UnicodeEncodeError:
            continue
        lines = {}
        for cmd in COMMANDS:
            d = tmp_path / f"out{k}_{cmd}"
            d.mkdir()
            rc = main(_argv(cmd, p, d))
            err = capsys.readouterr().err.strip()
            lines[cmd] = err
            if rc != 2 or "Traceback" in err or any((d / o).exists() for o in OUTPUTS):
                bad.append((cmd, text[:60], rc, err[-200:]))
        head = f"hpsnet: error: {p}: "
        assert lines["check"].startswith(head), lines["check"]
        what = lines["check"][len(head):]             # the field and the construct at fault
        for cmd, line in lines.items():
            if not (line.endswith(f"{p.name}: {what}") and line.count("\n") == 0):
                bad.append((cmd, text[:60], "another message", line[-200:], what[-200:]))
    monkeypatch.undo()
    assert not marker.exists()
    assert not guard.calls, guard.calls[:3]
    assert not bad, bad[:5]
