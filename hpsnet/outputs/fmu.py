"""FMU export: a model under a scenario as an FMI 2.0 co-simulation FMU (pythonfmu).

    hpsnet fmu MODEL --inputs SRC.PARAM[,...] --outputs SIGNAL[,...] [--scenario S] [--step H] --out X.fmu

:func:`build_fmu` writes the FMU; the slave inside is :mod:`hpsnet.outputs.fmu_slave` (the template
pythonfmu packs).  What the FMU holds and exposes:

* **Inputs** -- each named ``component.param`` (a source's value, e.g. ``drive.tau``; any numeric
  parameter of a component) becomes a real input (causality input, variability continuous).  Its
  expression is replaced by a new model parameter (``[scenarios.S.set]`` of a generated wrapper
  model that ``extends`` the user's), so the value is a parameter of the compiled system, held
  constant over each communication step (zero-order hold) and changed by the importer between
  steps.  Start value: the source's value at t = 0.
* **Outputs** -- signals named as in ``hpsnet simulate``'s CSV columns (DOFs, ``DOF.v``, node
  pressures, reactions, ``[analysis.signals]``).  FMI 2.0's *structured* naming convention
  (pythonfmu writes it) allows dotted identifiers, so ``mass.v`` stays ``mass.v``; a part of a name
  that is no identifier is quoted (``'p-1'``, an FMI Q-name); the description of every variable
  gives the hpsnet name.
* **Parameters** -- the model's ``[parameters]`` that the time-domain system uses (causality
  parameter, variability tunable, values in the unit of the component parameters that use them -- SI
  but for a few declared otherwise, e.g. rpm), applied at initialisation and, when changed between
  steps, from the next step on.
* ``resources/``: the slave module, ``hpsnet_fmu.json`` (the variables, the scenario, the model
  file), ``model/`` with the model file, the files it ``extends``, the table files it names and the
  wrapper -- the FMU never reads the user's files.  It imports hpsnet (and numpy/scipy, and any
  ``[model] libraries`` package) from the Python environment that runs it: pythonfmu FMUs run in a
  Python interpreter, which must have hpsnet installed.

Units: the inputs, the parameters and the outputs that are states (DOF: rad or m, ``.v``: per s,
pressure: Pa) carry their unit (``UnitDefinitions``; the unit of the component parameter, SI but for
a few such as rpm); derived signals and reactions none.  The
DefaultExperiment is 0 .. the scenario's t_end (1 s without one), step ``--step`` (1 ms); the
integrator's rtol is the scenario's, or the importer's tolerance when it gives one.

Zero-order hold: an input that enters the equations together with t -- a prescribed speed whose
angle is its integral, a frequency in ``sin(w*t)`` -- cannot be held piecewise constant (a change
acts as if the new value had held since t = 0); the builder detects this numerically
(:func:`_time_coupled`) and warns.

The builder compiles the wrapper model once (the derivation cache), so the FMU's initialisation on
the same machine is a cache hit (elsewhere: one derivation, seconds).  Bad input (an input or output
that does not exist, ``--out`` not ``.fmu``) is a one-line :class:`~hpsnet.core.errors.ModelError`; the
FMU is written atomically.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest

#: the slave module's name inside the FMU (``resources/<name>.py``)
SLAVE_MODULE = "hpsnet_fmu_slave"
#: the generated wrapper model's file name (next to the copied model file)
WRAPPER = "hpsnet_fmu_model.toml"
#: the default communication step of the FMU's DefaultExperiment [s]
DEFAULT_STEP = 1e-3
#: the scenario the wrapper defines when none is given
FMU_SCENARIO = "fmu"

_B_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_Q_CHARS = set("!#$%&()*+,-./:;<>=?@[]^{}|~ ")


def fmi_name(name: str) -> str:
    """An FMI 2.0 structured name for an hpsnet name: dot-separated identifiers stay as they are;
    a part that is no identifier becomes a Q-name (``'...'``, characters outside FMI's Q-char set
    replaced by ``_``)."""
    parts = []
    for part in name.split("."):
        if _B_NAME.match(part):
            parts.append(part)
        else:
            q = "".join(c if (c.isascii() and (c.isalnum() or c == "_")) or c in _Q_CHARS else "_" for c in part)
            parts.append(f"'{q}'")
    return ".".join(parts)


def _names(value, option: str) -> list[str]:
    items = value.split(",") if isinstance(value, str) else list(value or [])
    items = [str(s).strip() for s in items]
    if not items or any(not s for s in items):
        raise ModelError(f"give a comma-separated list of names, got {value!r}", where=option)
    seen = set()
    for s in items:
        if s in seen:
            raise ModelError(f"{s!r} is given twice", where=option)
        seen.add(s)
    return items


def _file_entries(obj):
    """Every non-empty ``file = "..."`` string (a table's CSV) anywhere in a parsed model file."""
    if isinstance(obj, dict):
        f = obj.get("file")
        if isinstance(f, str) and f:
            yield f
        for v in obj.values():
            yield from _file_entries(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _file_entries(v)


def _model_files(top: Path) -> tuple[list[Path], list[Path]]:
    """(the model file and the files it extends, in order; the table files any of them names:
    ``{ file = "..." }``, relative to the file that names it or to the top model's directory)."""
    from hpsnet.model.modelfile import parse_toml, read_text

    files, tables = [], []
    path, seen = top.resolve(), set()
    while path is not None and path not in seen:
        seen.add(path)
        files.append(path)
        raw = parse_toml(read_text(path), str(path))

        for f in _file_entries(raw):
            for cand in (path.parent / f, top.resolve().parent / f):
                if cand.is_file():
                    tables.append(cand.resolve())
                    break
        ext = (raw.get("model") or {}).get("extends") if isinstance(raw.get("model"), dict) else None
        path = (path.parent / ext).resolve() if isinstance(ext, str) else None
    return files, [t for t in dict.fromkeys(tables) if t not in files]


def _relocate_absolute(chain: list[Path], files: list[Path], root: Path, mdir: Path, top_copy: Path, file: str) -> None:
    """Rewrite the absolute paths the copied model files name (``extends``, table ``file``) to the
    copies', relative (``extends``: to the file naming it; a table: to the top model's directory),
    so the FMU reads its own copies only."""
    from hpsnet.model.modelfile import parse_toml

    copies = {f: mdir / f.relative_to(root) for f in files}
    for f in chain:
        dst = copies[f]
        text = dst.read_text(encoding="utf-8")
        raw = parse_toml(text, str(f))
        subst = {}
        ext = (raw.get("model") or {}).get("extends") if isinstance(raw.get("model"), dict) else None
        if isinstance(ext, str) and os.path.isabs(ext):
            target = copies.get(Path(ext).resolve())
            if target is not None:
                subst[ext] = os.path.relpath(target, dst.parent)

        for v in _file_entries(raw):
            if os.path.isabs(v) and Path(v).resolve() in copies:
                subst[v] = os.path.relpath(copies[Path(v).resolve()], top_copy.parent)
        if not subst:
            continue
        for old, new in subst.items():
            for lit in (json.dumps(old), f"'{old}'"):
                text = text.replace(lit, json.dumps(new))
        remaining = [old for old in subst if json.dumps(old) in text or f"'{old}'" in text or
                     (old == ext and (parse_toml(text, str(f)).get("model") or {}).get("extends") != subst[old])]
        if remaining:
            raise ModelError(f"cannot make the FMU self-contained: the absolute path {remaining[0]!r} in {str(f)!r} is "
                             "not a plain TOML string; write it relative to the file", file=file)
        dst.write_text(text, encoding="utf-8")


def _toml_str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)


def _source_start(run, cname: str, pname: str) -> float:
    """The SI value of ``cname.pname`` in the scenario's model: a constant, or an expression's value at
    t = 0 (0 when it cannot be evaluated there)."""
    pv = (run.params.get(cname) or {}).get(pname)
    if pv is None:
        return 0.0
    if pv.symbol is not None:
        return float(run.symbols[pv.symbol])
    if pv.constant is not None:
        return float(pv.constant)
    try:
        return float(pv.expr)
    except (TypeError, ValueError):
        pass
    try:
        import sympy as sp

        from hpsnet.core.expr import parse

        t = sp.Symbol("t")
        names = {n: sp.Float(v) for n, v in run.symbols.items()}
        names["t"] = t
        val = float(parse(pv.expr, names, where=f"{cname}.{pname}", file=run.file, t=t).subs(t, 0))
        return val if val == val and abs(val) != float("inf") else 0.0
    except (ModelError, TypeError, ValueError):
        return 0.0


def _check_inputs(run, inputs: list[str], file: str) -> list[dict]:
    """Each input ``component.param`` of the scenario's model: the component, the parameter (numeric,
    not an option or a table), its unit and start value."""
    out = []
    comps = run.components
    for name in inputs:
        cname, dot, pname = name.rpartition(".")
        if not dot or not cname or not pname:
            raise ModelError(f"input {name!r} is not COMPONENT.PARAM (e.g. a source's value: drive.tau)", file=file,
                             where="--inputs")
        if cname not in comps:
            raise ModelError(f"input {name!r}: no component {cname!r}{suggest(cname, comps)}", file=file, where="--inputs")
        cls = type(comps[cname])
        spec = cls.parameters.get(pname)
        if spec is None or getattr(spec, "table", None):
            have = [p for p, s in cls.parameters.items() if not getattr(s, "table", None)]
            raise ModelError(f"input {name!r}: component {cname!r} ({cls.type_name()}) has no numeric parameter {pname!r}"
                             f"{suggest(pname, have)}; parameters: {', '.join(have) or 'none'}", file=file, where="--inputs")
        out.append({"source": name, "component": cname, "parameter": pname, "unit": spec.unit,
                    "start": _source_start(run, cname, pname)})
    return out


def _fresh_names(n: int, taken) -> list[str]:
    out, i = [], 1
    while len(out) < n:
        cand = f"fmu_input_{i}"
        if cand not in taken:
            out.append(cand)
        i += 1
    return out


def _wrapper_text(base_name: str, scenario: str, new_scenario: bool, inputs: list[dict], outputs: list[str],
                  t_end: float) -> str:
    lines = ["# generated by `hpsnet fmu`: the user's model with the FMU's inputs as parameters (do not edit)",
             "[model]", f"extends = {_toml_str(base_name)}", "", "[parameters]"]
    for v in inputs:
        lines.append(f"{v['param']} = {v['start']!r}   # FMU input {v['source']} [{v['unit'] or '1'}]")
    lines += ["", f"[scenarios.{_toml_str(scenario)}]"]
    if new_scenario:
        lines.append(f"t_end = {t_end!r}")
        lines.append(f"description = {_toml_str('the FMU export (hpsnet fmu)')}")
    lines.append("outputs = [" + ", ".join(_toml_str(o) for o in outputs) + "]")
    lines += ["", f"[scenarios.{_toml_str(scenario)}.set]"]
    for v in inputs:
        lines.append(f"{_toml_str(v['source'])} = {_toml_str(v['param'])}")
    return "\n".join(lines) + "\n"


def _state_unit(ct, column: str) -> str:
    """The SI unit of a column that is a state (a DOF, its velocity, a node pressure), else ''."""
    from hpsnet.core.ports import KINDS

    if column not in ct.states:
        return ""
    kind = ct.state_kinds[ct.states.index(column)]
    base, _, deriv = kind.partition(".")
    pk = KINDS.get(base)
    if pk is None:
        return ""
    return pk.potential_unit + ("/s" if deriv == "v" else "")


def _time_coupled(ct, inputs: list[dict]) -> list[str]:
    """The inputs whose effect on the right-hand side changes with t (a component that integrates its
    value over time -- a prescribed speed's angle is the integral of the speed): held over a
    communication step such an input acts as if it had had its present value since t = 0.  Checked
    numerically at rest: f(t, 0; u + du) - f(t, 0; u) at two times."""
    import numpy as np

    out = []
    y = np.zeros(len(ct.states))
    base = {v["param"]: v["start"] for v in inputs}
    for v in inputs:
        du = max(1.0, abs(v["start"]))
        try:
            d = []
            for t in (0.37, 1.37):
                f = [ct.problem(ct.param_vector({**base, v["param"]: base[v["param"]] + k * du})).rhs(t, y) for k in (0, 1)]
                d.append(f[1] - f[0])
        except Exception:  # noqa: BLE001 - a diagnostic only: no warning when the probe cannot be evaluated
            continue
        scale = max(float(np.max(np.abs(d[0]))), float(np.max(np.abs(d[1]))), 1e-300)
        if np.all(np.isfinite(d[0])) and np.all(np.isfinite(d[1])) and float(np.max(np.abs(d[1] - d[0]))) > 1e-6 * scale:
            out.append(f"input {v['source']!r} enters the equations together with t (an angle u*t, an integral over "
                       "time): the FMU holds it over each step as if it had had its present value since t = 0, so a "
                       "change of its value is not the model's response to that change (a constant value is exact)")
    return out


def _relocated(exc: ModelError, file: str, where: str | None = None) -> ModelError:
    """``exc`` as an error of the user's model file (not of the generated wrapper)."""
    w = where or exc.where
    return ModelError(exc.message, file=file, where=w)


def build_fmu(model_path, inputs, outputs, out, *, scenario: str | None = None, step_size: float = DEFAULT_STEP,
              stop_time: float | None = None, use_cache: bool = True) -> dict:
    """Write an FMI 2.0 co-simulation FMU of ``model_path`` under ``scenario`` to ``out`` (``.fmu``).

    ``inputs``: ``component.param`` names (a list or a comma-separated string); ``outputs``: signal
    names of ``hpsnet simulate``'s CSV.  ``step_size``/``stop_time``: the FMU's DefaultExperiment
    (default: 1 ms and the scenario's t_end, 1 s without a scenario).  Returns a summary (the
    variables, the resources, the build time).
    """
    from hpsnet.core.output import atomic_write, check_output
    from hpsnet.model.model import load

    t0 = time.perf_counter()
    check_output(out, ("fmu",), option="--out")
    _check_step(step_size)
    ins, outs = _names(inputs, "--inputs"), _names(outputs, "--outputs")
    top = Path(os.fspath(model_path))
    model = load(top)
    run, sc_name, new_sc, t_end = _scenario_of(model, scenario)
    in_specs = _check_inputs(run, ins, model.file)
    taken = set(run.symbols) | set(run.components) | set((model.raw.get("parameters") or {}))
    for v, p in zip(in_specs, _fresh_names(len(in_specs), taken)):
        v["param"] = p
    stop = float(stop_time) if stop_time is not None else float(t_end)
    if not stop > 0:
        raise ModelError(f"the stop time must be > 0 s, got {stop!r}", where="--stop-time")
    stage = Path(tempfile.mkdtemp(prefix="hpsnet-fmu-"))
    try:
        mdir, top_copy, wrapper = _stage_files(top, stage, model.file)
        wrapper.write_text(_wrapper_text(top_copy.name, sc_name, new_sc, in_specs, outs, t_end), encoding="utf-8")
        ct = _compile_wrapper(wrapper, sc_name, in_specs, model.file, use_cache)
        warnings = _time_coupled(ct, in_specs)
        in_cfg, out_cfg, params = _variables(model, ct, in_specs)
        ident = _identifier(model.name)
        cfg = _config(model, ident, wrapper, stage, sc_name, stop, step_size, in_cfg, out_cfg, params)
        (stage / "hpsnet_fmu.json").write_text(json.dumps(cfg, indent=1), encoding="utf-8")
        script = stage / "src" / f"{SLAVE_MODULE}.py"
        script.parent.mkdir()
        shutil.copy2(Path(__file__).with_name("fmu_slave.py"), script)
        fmu_file = _pack(script, [mdir, stage / "hpsnet_fmu.json"], stage / "build" / f"{ident}.fmu")
        data = fmu_file.read_bytes()
        resources = sorted(str(p.relative_to(stage)) for p in mdir.rglob("*") if p.is_file())
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    atomic_write(out, data, option="--out")
    return {"out": os.fspath(out), "model": model.name, "file": model.file, "scenario": sc_name, "model_identifier": ident,
            "fmi_version": "2.0", "kind": "CoSimulation", "step_size": float(step_size), "stop_time": stop,
            "inputs": [{"name": v["fmi"], "source": v["source"], "start": v["start"], "unit": v["unit"]} for v in in_cfg],
            "outputs": [{"name": v["fmi"], "signal": v["signal"], "unit": v["unit"]} for v in out_cfg],
            "parameters": [{"name": v["fmi"], "hpsnet_name": v["name"], "start": v["start"], "unit": v["unit"]}
                           for v in params],
            "resources": ["hpsnet_fmu.json", f"{SLAVE_MODULE}.py"] + resources, "size_bytes": len(data),
            "warnings": warnings, "build_s": time.perf_counter() - t0}


def _check_step(step_size) -> None:
    if not (isinstance(step_size, (int, float)) and step_size > 0 and step_size < float("inf")):
        raise ModelError(f"the communication step must be a finite number > 0 s, got {step_size!r}", where="--step")


def _scenario_of(model, scenario: str | None):
    """(the model the FMU runs, its scenario's name, whether the wrapper defines that scenario, t_end)."""
    from hpsnet.analysis.timedomain import read_scenario, scenario_model, scenario_names

    if scenario is not None:
        sc = read_scenario(model.raw, scenario, model.file)
        return scenario_model(model, sc), sc.name, False, sc.t_end
    names = set(scenario_names(model.raw))
    sc_name = FMU_SCENARIO
    while sc_name in names:
        sc_name += "_"
    return model, sc_name, True, 1.0


def _stage_files(top: Path, stage: Path, file: str):
    """The model file, its extends chain and table files copied into ``stage/model`` (their relative layout
    kept, absolute references relocated); returns (that folder, the copy of the model file, the wrapper
    model's path beside it)."""
    chain, tables = _model_files(top)
    files = chain + tables
    root = Path(os.path.commonpath([str(f.parent) for f in files]))
    mdir = stage / "model"
    for f in files:
        dst = mdir / f.relative_to(root)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, dst)
    top_copy = mdir / files[0].relative_to(root)
    _relocate_absolute(chain, files, root, mdir, top_copy, file)
    wrapper = top_copy.parent / WRAPPER
    if wrapper.exists():
        raise ModelError(f"the model's directory holds a file named {WRAPPER}, the name of the FMU's wrapper model",
                         file=file)
    return mdir, top_copy, wrapper


def _compile_wrapper(wrapper: Path, sc_name: str, in_specs, file: str, use_cache: bool):
    """The compiled time-domain system of the wrapper model; its errors relocated to the user's file and options."""
    from hpsnet.analysis.timedomain import compiled

    try:
        return compiled(wrapper, sc_name, use_cache=use_cache)
    except ModelError as exc:
        if (exc.where or "").endswith("outputs") or exc.message.startswith(("unknown signal", "signal ")):
            raise _relocated(exc, file, "--outputs") from None
        if (exc.where or "").startswith(f"[scenarios.{sc_name}] set") and any(v["source"] in (exc.where or "") for v in in_specs):
            raise _relocated(exc, file, "--inputs") from None
        raise _relocated(exc, file) from None


def _variables(model, ct, in_specs):
    """The FMU's inputs, outputs and parameters (the model's [parameters] the compiled system uses, the inputs'
    own excluded); two variables of one FMI name are an error naming both."""
    used, pvec = set(ct.params), dict(zip(ct.params, ct.values))
    params = []
    for name in (model.raw.get("parameters") or {}):
        if name in used:
            unit = model.symbol_units.get(name, "")
            params.append({"name": name, "fmi": fmi_name(name), "start": float(pvec[name]), "unit": unit,
                           "description": f"[parameters] {name}" + (f" [{unit}]" if unit else "")})
    in_cfg = [{"fmi": fmi_name(v["source"]), "source": v["source"], "param": v["param"], "start": v["start"],
               "unit": v["unit"],
               "description": f"input: {v['source']}" + (f" [{v['unit']}]" if v["unit"] else "")
                              + " (held over a communication step)"} for v in in_specs]
    out_cfg = [{"fmi": fmi_name(o), "signal": o, "unit": _state_unit(ct, o),
                "description": f"signal {o} (hpsnet simulate's CSV column)"} for o in ct.columns]
    seen = {}
    for kind, lst in (("input", in_cfg), ("output", out_cfg), ("parameter", params)):
        for v in lst:
            if v["fmi"] in seen:
                raise ModelError(f"the FMU variable name {v['fmi']!r} of {kind} {v.get('source') or v.get('signal') or v['name']!r} "
                                 f"is also the name of {seen[v['fmi']]}", file=model.file,
                                 where="--outputs" if kind != "input" else "--inputs")
            seen[v["fmi"]] = f"an {kind}" if kind != "parameter" else "a [parameters] entry"
    return in_cfg, out_cfg, params


def _identifier(name: str) -> str:
    """The FMU's modelIdentifier: the model's name as a C identifier."""
    ident = re.sub(r"\W", "_", name, flags=re.ASCII) or "model"
    return ident if re.match(r"[A-Za-z_]", ident) else "m_" + ident


def _config(model, ident, wrapper, stage, sc_name, stop, step_size, in_cfg, out_cfg, params) -> dict:
    """``hpsnet_fmu.json``: what the slave (:mod:`hpsnet.outputs.fmu_slave`) reads in the FMU."""
    from hpsnet.core.version import __version__

    return {"format": 1, "hpsnet_version": __version__, "model_identifier": ident,
            "description": f"hpsnet model {model.name!r}, scenario {sc_name!r} (FMI 2.0 co-simulation)",
            "model": str(wrapper.relative_to(stage)).replace(os.sep, "/"), "scenario": sc_name,
            "stop_time": stop, "step_size": float(step_size),
            "inputs": in_cfg, "outputs": out_cfg, "parameters": params}


def _pack(script: Path, project_files: list, dest: Path) -> Path:
    """pythonfmu's builder, leaving ``sys.path`` and ``sys.modules`` as they were."""
    try:
        from pythonfmu import FmuBuilder
    except ImportError:
        raise ModelError("the FMU export needs pythonfmu (pip install 'hpsnet[interop]')", where="fmu") from None
    path0 = list(sys.path)
    had = SLAVE_MODULE in sys.modules
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        return Path(FmuBuilder.build_FMU(script, dest=dest, project_files=project_files,
                                         canHandleVariableCommunicationStepSize=True))
    except ModelError:
        raise
    except Exception as exc:  # noqa: BLE001 - pythonfmu's builder failing is reported in one line
        raise ModelError(f"pythonfmu could not build the FMU: {type(exc).__name__}: {exc}", where="fmu") from None
    finally:
        sys.path[:] = path0
        if not had:
            sys.modules.pop(SLAVE_MODULE, None)


# ============================================================================ the subcommand
def cmd_fmu(args) -> int:
    from hpsnet.core.output import dump_json, table

    info = build_fmu(args.file, args.fmu_inputs, args.fmu_outputs, args.out, scenario=args.scenario,
                     step_size=args.step if args.step is not None else DEFAULT_STEP, stop_time=args.stop_time,
                     use_cache=not args.no_cache)
    for w in info["warnings"]:
        print(f"hpsnet: warning: {w}", file=sys.stderr)
    if args.json:
        dump_json(info)
        return 0
    print(f"{info['model']}: FMI 2.0 co-simulation FMU of scenario {info['scenario']!r} -> {info['out']} "
          f"({info['size_bytes'] / 1024:.0f} KiB, built in {info['build_s']:.1f} s)")
    rows = [[v["name"], "input", f"{v['start']:.6g}", v["unit"], v["source"]] for v in info["inputs"]]
    rows += [[v["name"], "output", "", v["unit"], v["signal"]] for v in info["outputs"]]
    rows += [[v["name"], "parameter", f"{v['start']:.6g}", v["unit"], v["hpsnet_name"]] for v in info["parameters"]]
    print(table(["variable", "causality", "start", "unit", "hpsnet name"], rows))
    print(f"default experiment: 0 .. {info['stop_time']:g} s, step {info['step_size']:g} s; "
          f"resources: {', '.join(info['resources'])}")
    return 0


def register_fmu_command(add) -> None:
    """``hpsnet fmu`` (``add`` as in :mod:`hpsnet.cli.app`)."""
    p = add("fmu", cmd_fmu, "export an FMI 2.0 co-simulation FMU (pythonfmu) of the model under a scenario")
    p.add_argument("--inputs", dest="fmu_inputs", required=True, metavar="SRC.PARAM[,...]",
                   help="sources' values that become FMU inputs (held over a communication step), e.g. drive.tau")
    p.add_argument("--outputs", dest="fmu_outputs", required=True, metavar="SIGNAL[,...]",
                   help="signals (hpsnet simulate's CSV columns) that become FMU outputs")
    p.add_argument("--scenario", default=None, metavar="NAME",
                   help="a [scenarios.NAME] whose settings the FMU runs (set, replace, start, rtol, ...)")
    p.add_argument("--out", required=True, metavar="PATH.fmu", help="the FMU file to write")
    p.add_argument("--step", type=float, default=None, metavar="H",
                   help=f"the default experiment's communication step [s] (default {DEFAULT_STEP:g})")
    p.add_argument("--stop-time", type=float, default=None, metavar="T",
                   help="the default experiment's stop time [s] (default: the scenario's t_end, else 1)")
    p.set_defaults(outputs={"out": ("fmu",)})
