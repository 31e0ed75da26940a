"""The ``hpsnet`` command line.  Every analysis is a subcommand with a readable
table by default and ``--json`` for machines.  Bad input: a one-line message
naming the file/component/port/parameter, exit code 2, no traceback."""
from __future__ import annotations

import argparse
import re
import sys

from .check import cmd_check
from .freq import register as register_frequency_commands
from .interop import register as register_interop_commands
from .study import register as register_study_commands
from .timedomain import register as register_time_commands
from hpsnet.core.errors import ModelError
from hpsnet.core.output import dump_json, table
from .common import print_notes


def _progress(enabled: bool):
    if not enabled:
        return None

    def say(msg: str) -> None:
        print(f"[hpsnet] {msg}", file=sys.stderr, flush=True)

    return say


# --------------------------------------------------------------------------- matrices
def cmd_matrices(args) -> int:
    from hpsnet.assembly.system import mechanical

    cm = mechanical(args.file, use_cache=not args.no_cache)
    M, C, K = cm.matrices()
    if args.json:
        dump_json({"dofs": cm.dofs, "M": M.tolist(), "C": C.tolist(), "K": K.tolist()})
        return 0
    import numpy as np

    np.set_printoptions(linewidth=200, precision=4)
    print(f"{cm.model_name}: {len(cm.dofs)} DOFs ({', '.join(cm.dofs)}), SI units")
    for name, A in (("M", M), ("C", C), ("K", K)):
        rows = [[d] + [float(v) for v in A[i]] for i, d in enumerate(cm.dofs)]
        print()
        print(table([name] + [str(j + 1) for j in range(len(cm.dofs))], rows))
    return 0


# --------------------------------------------------------------------------- modal
def cmd_modal(args) -> int:
    from hpsnet.analysis.modal import analyse
    from hpsnet.assembly.system import mechanical

    if getattr(args, "at", None):
        return _modal_at(args)
    from hpsnet.model.model import as_model
    from hpsnet.analysis.modal import configuration

    model = as_model(args.file)
    cm = mechanical(model, use_cache=not args.no_cache)
    M, C, K = cm.matrices()
    modes = analyse(M, C, K, cm.dofs)
    from hpsnet.assembly.notes import linear_notes

    notes = linear_notes(model)
    if args.plot:
        from hpsnet.outputs.plots import mode_shapes

        mode_shapes(modes, args.plot, title=f"{cm.model_name}: mechanical mode shapes (unit max)")
    if args.json:
        keys = ("frequency_hz", "damping_ratio", "dominant", "shape", "energy")   # the documented contract
        out = modes.as_json()["modes"]
        dump_json({"modes": out if args.details else [{k: m[k] for k in keys} for m in out], **({"notes": notes} if notes else {})})
        return 0
    rows = []
    for k, m in enumerate(modes.as_json()["modes"]):
        top = sorted(m["energy"].items(), key=lambda kv: -kv[1])[:2]
        rows.append([k + 1, m["frequency_hz"], m["damped_frequency_hz"], m["damping_ratio"], m["dominant"],
                     ", ".join(f"{d} {100 * e:.0f}%" for d, e in top)])
    print(table(["mode", "f [Hz]", "f_damped [Hz]", "zeta", "dominant", "kinetic energy"], rows,
                title=f"{cm.model_name}: {len(cm.dofs)} DOFs, modes of the mechanical subsystem"))
    cc = configuration(model, use_cache=not args.no_cache)
    if cc.dependent:
        print(f"configuration-dependent constraint ({', '.join(cc.components)}): linearised at u = 0 (every DOF at 0, "
              "unloaded); --at DOF=VALUE linearises about another configuration")
    print_notes(notes)
    if args.plot:
        print(f"mode shapes drawn to {args.plot}")
    return 0


def _modal_at(args) -> int:
    """``modal --at DOF=VALUE|DOF=LO:HI:N``: modes about static configurations (hpsnet.analysis.modal.modal_at)."""
    import numpy as np

    from hpsnet.analysis.modal import modal_at

    if args.plot:
        from hpsnet.core.output import PLOT_FORMATS, check_output

        check_output(args.plot, PLOT_FORMATS, option="--plot")
    r = modal_at(args.file, args.at, use_cache=not args.no_cache)
    dof, res = r["dof"], r["results"]
    keys = ("frequency_hz", "damping_ratio", "dominant", "shape", "energy")
    if args.plot:
        _plot_modal_sweep(r, args.plot)
    if args.json:
        at = []
        for x in res:
            ms = x["modes"].as_json()["modes"]
            at.append({"dof": dof, "value": x["value"], "modes": ms if args.details else [{k: m[k] for k in keys} for m in ms],
                       "geometric_stiffness": x["geometric"], "static": x["static"], "holding": x["holding"]})
        dump_json({"at": at})
        return 0
    geo = max((x["geometric"] for x in res), default=0.0)
    if not r["dependent"]:
        note = "every constraint is linear: the modes do not depend on the configuration"
    elif geo > 1e-12:
        note = (f"linearised about the static configuration ({', '.join(r['components'])}: configuration-dependent); "
                f"the configuration is LOADED: the geometric stiffness of the static load is included "
                f"(max |K_geo|/|K_el| = {geo:.3g})")
    elif any(x["holding"] for x in res):
        note = (f"linearised about the static configuration ({', '.join(r['components'])}: configuration-dependent); "
                f"the load that holds {dof} does not act through the configuration-dependent constraint: no geometric stiffness")
    else:
        note = (f"linearised about the static configuration ({', '.join(r['components'])}: configuration-dependent); "
                "unloaded (springs relaxed): no geometric stiffness")
    f = np.array([x["modes"].frequencies_hz for x in res])
    nm = f.shape[1]
    dom = [res[len(res) // 2]["modes"].dominant(k) for k in range(nm)]
    cols = [f"{dof} [{r['unit']}]"] + [f"f{k + 1} [Hz]" for k in range(nm)]
    rows = [[x["value"]] + [float(v) for v in f[i]] for i, x in enumerate(res)]
    print(table(cols, rows, title=f"{r['model_name']}: modes about the static configurations with {dof} held at each value"))
    print("dominant DOF at the middle value: " + ", ".join(f"f{k + 1} {d}" for k, d in enumerate(dom)))
    print(note)
    if args.plot:
        print(f"frequencies against {dof} drawn to {args.plot}")
    return 0


def _plot_modal_sweep(r, path) -> None:
    import numpy as np

    from hpsnet.outputs.plots import pyplot, save

    plt = pyplot()
    res = r["results"]
    x = np.array([v["value"] for v in res])
    f = np.array([v["modes"].frequencies_hz for v in res])
    mid = res[len(res) // 2]["modes"]
    fig, ax = plt.subplots(figsize=(7, 5))
    for k in range(f.shape[1]):
        if np.all(f[:, k] == 0):
            continue
        ax.plot(x, f[:, k], "-o" if len(x) < 30 else "-", ms=3, label=f"f{k + 1} ({mid.dominant(k)})")
    ax.set_xlabel(f"{r['dof']} [{r['unit']}]")
    ax.set_ylabel("natural frequency [Hz]")
    ax.set_yscale("log")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=6, ncol=2)
    ax.set_title(f"{r['model_name']}: natural frequencies against {r['dof']}", fontsize=9)
    save(fig, path)
    plt.close(fig)


# --------------------------------------------------------------------------- equations
def cmd_equations(args) -> int:
    from hpsnet.analysis.equations import equations, render

    if args.json:
        dump_json(equations(args.file, latex=args.latex))
        return 0
    print(render(args.file, latex=args.latex))
    return 0


# --------------------------------------------------------------------------- sensitivity
def cmd_sensitivity(args) -> int:
    import numpy as np

    from hpsnet.analysis.modal import analyse, frequency_sensitivities
    from hpsnet.assembly.system import mechanical

    cm = mechanical(args.file, use_cache=not args.no_cache)
    M, C, K = cm.matrices()
    modes = analyse(M, C, K, cm.dofs)
    dM, dC, dK = cm.derivatives()
    df = frequency_sensitivities(modes, dM, dK)
    f = modes.frequencies_hz
    p = cm.values
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(f[:, None] > 0, df * p[None, :] / f[:, None], 0.0)
    if args.json:
        dump_json({
            "parameters": cm.names,
            "values": cm.values.tolist(),
            "modes": [{"frequency_hz": float(f[k]), "dominant": modes.dominant(k),
                       "df_dp": dict(zip(cm.names, df[k].tolist())),
                       "normalised": dict(zip(cm.names, rel[k].tolist()))} for k in range(len(f))],
        })
        return 0
    keep = [j for j in range(len(cm.names)) if np.any(np.abs(rel[:, j]) > args.threshold)]
    print(f"{cm.model_name}: normalised sensitivities (p/f)·∂f/∂p -- a 1 % change of p changes f by this many %;"
          f" parameters with every |entry| ≤ {args.threshold} omitted ({len(cm.names) - len(keep)} of {len(cm.names)})")
    chunk = 8
    for c0 in range(0, len(keep), chunk):
        cols = keep[c0:c0 + chunk]
        rows = [[f"{f[k]:.2f} Hz"] + [float(round(rel[k, j], 4)) for j in cols] for k in range(len(f)) if f[k] > 0]
        print()
        print(table(["mode"] + [cm.names[j] for j in cols], rows))
    return 0


# --------------------------------------------------------------------------- calibrate
def _parse_free(spec: str, cm) -> dict:
    free = {}
    for item in [s for s in spec.split(",") if s.strip()]:
        name, _, rng = item.strip().partition("=")
        j = cm.index(name)
        v = float(cm.values[j])
        if rng:
            try:
                lo, hi = (float(x) for x in rng.split(":"))
            except ValueError:
                raise ModelError(f"--free {item!r}: bounds must be NAME=LO:HI") from None
        else:
            lo, hi = v / 10.0, v * 10.0
        free[name] = (lo, hi)
    if not free:
        raise ModelError("--free names no parameter")
    return free


def cmd_calibrate(args) -> int:
    from hpsnet.analysis.calibrate import calibrate, read_targets, write_model
    from hpsnet.assembly.system import mechanical

    cm = mechanical(args.file, use_cache=not args.no_cache)
    targets = read_targets(args.targets, cm.dofs)
    free = _parse_free(args.free, cm)
    res = calibrate(cm, targets, free, starts=args.starts, seed=args.seed, progress=_progress(not args.json))
    if args.out:
        cmd = f"hpsnet calibrate {args.file} --targets {args.targets} --free {args.free}" + (f" --starts {args.starts}" if args.starts > 1 else "")
        write_model(args.file, args.out, res.values, {n: cm.units.get(n, "") for n in res.values}, note=f"calibrated: {cmd}")
    if args.json:
        dump_json(res.as_json())
        return 0
    rows = [[n, res.initial[n], res.values[n], cm.units.get(n, ""), f"{free[n][0]:g}..{free[n][1]:g}"] for n in res.names]
    print(table(["parameter", "initial", "calibrated", "unit", "bounds"], rows, title="calibrated parameters"))
    print()
    rows = [[i + 1, r["target_hz"], r["model_hz"], f"{100 * r['error_rel']:+.4f}%", "/".join(r["target_dominant"]) or "-",
             r["model_dominant"], "yes" if r["dominant_match"] else "NO"] for i, r in enumerate(res.rows())]
    print(table(["#", "target [Hz]", "model [Hz]", "error", "target dominant", "model dominant", "match"], rows))
    j = res.as_json()
    print(f"\nmax |error| {100 * j['max_error_rel']:.4g} %, dominant DOF matches {j['dominant_matches']}/{j['dominant_targets']}, "
          f"{res.nfev} evaluations ({res.message})")
    if args.out:
        print(f"written {args.out}")
    return 0


# --------------------------------------------------------------------------- components
def cmd_components(args) -> int:
    from hpsnet.model import library

    rows = []
    for name in library.available():
        cls = library.resolve(name)
        ports = ", ".join(f"{p}({k.name})" for p, k in cls.ports.items())
        pars = ", ".join(f"{p}[{s.unit}]" + (f"(table of {', '.join(u or '1' for u in s.table)})" if s.table else "")
                         + ("" if s.default is None else "=" + str(s.default)) for p, s in cls.parameters.items())
        rows.append([name, ports, pars])
    if args.json:
        dump_json([{"type": r[0], "ports": r[1], "parameters": r[2]} for r in rows])
    else:
        print(table(["type", "ports", "parameters [unit](table of axis units)=default"], rows))
    return 0


def cmd_bench(args) -> int:
    from .bench import run

    res = run(args, progress=_progress(not args.json))
    if args.json:
        dump_json(res)
    return 0


def build_parser(*, plugins: bool = True) -> argparse.ArgumentParser:
    """The ``hpsnet`` parser: the core's subcommands and, with ``plugins``, the plugins' (:mod:`hpsnet.core.plugins`)."""
    ap, sub, add = _core_parser()
    if plugins:
        _extend(sub, add)
    return ap


def _core_parser():
    ap = argparse.ArgumentParser(prog="hpsnet", description="hydraulic power steering networks: modal, frequency-domain and time-domain analysis")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    def add(name, fn, help_, file=True):
        p = sub.add_parser(name, help=help_, description=help_)
        if file:
            p.add_argument("file", help="model file (TOML)")
        p.add_argument("--json", action="store_true", help="machine-readable output")
        p.add_argument("--no-cache", action="store_true", help="re-derive even if a cached derivation exists")
        p.set_defaults(fn=fn)
        return p

    p = add("check", cmd_check, "validate a model file: everything any command reads from it -- components, tables, "
            "scenarios, signals, reductions -- its DOFs and, with hydraulics, its operating point and network")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add("matrices", cmd_matrices, "mass, damping and stiffness matrices at the file's parameter values (SI)")
    p = add("modal", cmd_modal, "natural frequencies, damping ratios, mode shapes, energy fractions")
    p.add_argument("--plot", metavar="PATH.png", help="draw the mode shapes (with --at: the frequencies against the DOF)")
    p.add_argument("--details", action="store_true", help="--json: add damped frequency, eigenvalue and a rigid-mode flag")
    p.add_argument("--at", metavar="DOF=VALUE|DOF=LO:HI:N", help="linearise about the static configuration with DOF at "
                   "VALUE (SI), or at N values from LO to HI (configuration-dependent constraints, e.g. a variable-ratio gear)")
    p = add("equations", cmd_equations, "the equations of motion, symbolically, per DOF")
    p.add_argument("--latex", action="store_true", help="LaTeX instead of plain text")
    p = add("sensitivity", cmd_sensitivity, "analytic d f_i / d p_j of every mode to every parameter")
    p.add_argument("--threshold", type=float, default=1e-4, help="hide parameters whose normalised sensitivities are all below this")
    p = add("calibrate", cmd_calibrate, "fit free parameters so the natural frequencies match targets")
    p.add_argument("--targets", required=True, metavar="T.json", help="target frequencies (and dominant DOFs)")
    p.add_argument("--free", required=True, metavar="p1,p2=LO:HI,...", help="parameters to fit, optional bounds (default value/10..value*10)")
    p.add_argument("--out", metavar="NEW.toml", help="write the calibrated model (comments kept)")
    p.add_argument("--starts", type=int, default=1, help="multi-start: number of starting points (first = file values)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(outputs={"out": ("toml",)})
    add("components", cmd_components, "list the component library", file=False)
    # analyses that live in their own modules register their subcommands here
    register_frequency_commands(add)
    register_time_commands(add)
    register_study_commands(add)
    register_interop_commands(add)
    p = add("bench", cmd_bench, "benchmarks (derivation, modal, generated code vs hand-written)", file=False)
    p.add_argument("--model", default=None, help="model to benchmark (default: bundled hps_typical)")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--scaling", action="store_true", help="also measure how the cold derivation grows with the model "
                   "(keys derive.chain_160_over_20 and derive.pipes_20_over_4; one to two minutes)")
    return ap, sub, add


def _extend(sub, add) -> None:
    """Add the plugins' forms (choices and options of every ``--form``) and subcommands."""
    from . import common as cli_common
    from hpsnet.core.plugins import forms, load

    form_parsers = [p for p in dict.fromkeys(sub.choices.values()) if getattr(p, "form_action", None) is not None]
    names = list(forms())
    plugins = load()
    for p in form_parsers:
        p.form_action.choices.extend(n for n in names if n not in p.form_action.choices)
        for pl in plugins:
            hook = pl.hook("form_arguments")
            if hook is not None:
                hook(p)
    for pl in plugins:
        hook = pl.hook("register_cli")
        if hook is not None:
            hook(add, cli_common)


def _needs_plugins(argv, sub) -> bool:
    """Whether parsing ``argv`` needs the plugins: help, a command the core does not have, or one
    that takes ``--form`` (the plugins' forms and their options)."""
    cmd = next((a for a in argv if not a.startswith("-")), None)
    if cmd is None or cmd not in sub.choices:
        return True
    return getattr(sub.choices[cmd], "form_action", None) is not None


#: an option value that is a negative number (any notation, a unit may follow: ``-1e9``, ``-.5``,
#: ``-3deg``, ``-inf``) -- argparse alone reads ``-1e9`` as an option
_NEGATIVE = re.compile(r"^-(\.?\d|inf\b|infinity\b|nan\b)", re.IGNORECASE)


def _protect_negative_numbers(argv: list[str]) -> tuple[list[str], set[str]]:
    """``argv`` with every negative number prefixed by a space (argparse then takes it as a value;
    ``float`` ignores the space), and the set of protected texts (see :func:`_unprotect`)."""
    out, protected = [], set()
    for a in argv:
        if a == "--":
            out.append(a)
            continue
        if _NEGATIVE.match(a):
            protected.add(a)
            out.append(" " + a)
        else:
            out.append(a)
    return out, protected


def _unprotect(args, protected: set[str]) -> None:
    """Undo :func:`_protect_negative_numbers` on the parsed string values."""
    if not protected:
        return

    def fix(v):
        if isinstance(v, str):                  # the value, or an action's text ending in it ("twist= -1deg")
            for p in protected:
                if v.endswith(" " + p):
                    return v[: -len(p) - 1] + p
            return v
        if isinstance(v, list):
            return [fix(x) for x in v]
        if isinstance(v, tuple):
            return tuple(fix(x) for x in v)
        return v

    for k, v in vars(args).items():
        setattr(args, k, fix(v))


def _check_numbers(args) -> None:
    """Every number option is finite (argparse's ``float`` reads ``inf`` and ``nan``)."""
    import math

    for k, v in vars(args).items():
        vals = v if isinstance(v, (list, tuple)) else [v]
        for x in vals:
            if isinstance(x, float) and not math.isfinite(x):
                raise ModelError(f"must be a finite number, got {x!r}", where="--" + k.replace("_", "-"))


def _check_outputs(args) -> None:
    """Every output path of the command checked before any work (:func:`hpsnet.core.output.check_output`):
    the command's declared ``outputs`` (``{dest: formats | "dir"}``), and ``--plot``/``--map`` images."""
    from hpsnet.core.output import PLOT_FORMATS, check_output, check_output_dir

    spec = dict(getattr(args, "outputs", None) or {})
    for dest in ("plot", "map"):
        spec.setdefault(dest, PLOT_FORMATS)
    for dest, formats in spec.items():
        path = getattr(args, dest, None)
        if path is None:
            continue
        option = "--" + dest.replace("_", "-")
        if formats == "dir":
            check_output_dir(path, option=option)
        else:
            check_output(path, formats, option=option)


def _run(args) -> int:
    """The command, its output paths checked first; NumPy's floating-point warnings are not printed
    (a problem they announce is reported as the one-line error, or is harmless)."""
    import warnings

    _check_numbers(args)
    _check_outputs(args)
    import numpy as np

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            with np.errstate(all="ignore"):
                return int(args.fn(args) or 0)
        except (OverflowError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError) as exc:
            # the generated code of a model evaluated where its values leave the float range, or a
            # factorisation of the matrices made of them: the values are beyond what the analysis handles
            what = "a linear-algebra step failed" if isinstance(exc, np.linalg.LinAlgError) else \
                "a computation left the range of floating point"
            raise ModelError(f"{what} ({type(exc).__name__}: {exc}); the model's values or state are too "
                             "extreme for this analysis", file=getattr(args, "file", None)) from None


def _one_line(text: str) -> str:
    """``text`` with control characters and line or paragraph separators escaped (a message quoting
    the user's input stays on one line)."""
    import unicodedata

    out = []
    for ch in str(text):
        if ch == "\t":
            out.append(" ")
        elif unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp", "Cs"):
            out.append(ascii(ch)[1:-1])
        else:
            out.append(ch)
    return "".join(out)


def _error(exc) -> int:
    print(f"hpsnet: error: {_one_line(exc)}", file=sys.stderr)
    return 2


def entry() -> None:
    """The program (the ``hpsnet`` script and ``python -m hpsnet``): :func:`main`, then the exit.

    A command that leaves nothing open at its end (``set_defaults(exit_fast=True)``: ``simulate``,
    whose files are complete and closed, its writer process reaped) exits with ``os._exit`` once
    stdout and stderr are flushed, skipping the interpreter's teardown of numpy, scipy and the
    compiled model: ~0.05 s, a seventh of what a warm ``simulate`` spends besides integrating."""
    import os

    code, fast = _main(None)
    if fast:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except (BrokenPipeError, OSError):
            pass
        os._exit(code)
    sys.exit(code)


def main(argv=None) -> int:
    """``hpsnet ARGV...`` in this process: the exit code (0, 2 for a user error, 130 interrupted)."""
    return _main(argv)[0]


def _main(argv):
    code, args = _dispatch(argv)
    return code, bool(getattr(args, "exit_fast", False))


def _dispatch(argv):
    argv = list(sys.argv[1:] if argv is None else argv)
    ap, sub, add = _core_parser()
    try:
        if _needs_plugins(argv, sub):        # lazily: `hpsnet modal` never scans the entry points
            _extend(sub, add)
    except ModelError as exc:
        return _error(exc), None
    argv, protected = _protect_negative_numbers(argv)
    args = ap.parse_args(argv)
    _unprotect(args, protected)
    if not getattr(args, "fn", None):
        ap.print_help()
        return 2, args
    try:
        return _run(args), args
    except ModelError as exc:
        return _error(exc), args
    except KeyboardInterrupt:
        print("hpsnet: interrupted", file=sys.stderr)
        return 130, args
    except BrokenPipeError:
        return 0, args
    except OSError as exc:               # a file the command reads or writes: one line, never a traceback
        return _error(f"{str(exc.filename) + ': ' if exc.filename else ''}{exc.strerror or exc}"), args


if __name__ == "__main__":  # pragma: no cover
    entry()
