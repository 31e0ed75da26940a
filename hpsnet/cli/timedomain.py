"""``hpsnet simulate``: time-domain simulation of a model file under a scenario.

    hpsnet simulate FILE --scenario NAME [--t-end T] [--sample-rate HZ] [--kernel python|compiled]
                    [--out PATH.csv|.npz] [--plot PATH.png] [--json]

The result has a column per DOF (angle/displacement under its name, velocity
as ``NAME.v``), per hydraulic node pressure (node id), per reaction of a
prescribed node and per derived signal (see :mod:`hpsnet.analysis.timedomain`).  A CSV is
written by a second process while the integration runs (:mod:`hpsnet.analysis.timedomain.stream`) and
appears, complete, when the run ends; an npz is written at the end.  On an
integration failure what was computed is written to ``PATH.partial.csv``
(complete up to the time reached) and the command exits with 2; on Ctrl-C or SIGTERM during the
integration nothing is written and it exits with 130.
"""
from __future__ import annotations

import math
import sys

from . import common as cli_common
from hpsnet.core.errors import ModelError
from .common import progress_printer as _say


def cmd_simulate(args) -> int:
    """The stages: the compiled system under the scenario with the command line's overrides (checked
    before any work), the run (the CSV written as it goes), the plot, the JSON or the table."""
    ct, sc = _simulation_setup(args)
    res = _run_simulation(args, ct, sc)
    if args.plot:
        from hpsnet.outputs.plots_time import plot_result

        plot_result(res, sc, args.plot, title=f"{ct.model_name}: scenario {sc.name}")
    if args.json:
        from hpsnet.core.output import dump_json

        out = {"model": ct.model_name, "scenario": sc.name, "t_end": sc.t_end, "samples": int(res.t.size),
               "columns": res.columns, **res.summary(list(sc.signals)), "stats": res.stats}
        if args.out:
            out["out"] = args.out
        dump_json(out)
        return 0
    _print_simulation(args, ct, sc, res)
    return 0


def _simulation_setup(args):
    """(CompiledTime, Scenario) with --method and --sample-rate applied; the output grid's size and the
    plot's panels checked before any work."""
    from hpsnet.analysis.timedomain import compiled
    from hpsnet.analysis.timedomain.integrate import check_grid, choose_kernel

    if args.t_end is not None and not args.t_end > 0:
        raise ModelError(f"t_end must be > 0, got {args.t_end:g}", file=args.file, where="--t-end")
    if args.sample_rate is not None and not args.sample_rate > 0:
        raise ModelError(f"the sample rate must be > 0 Hz, got {args.sample_rate:g}", file=args.file, where="--sample-rate")
    ct = compiled(args.file, args.scenario, t_end=args.t_end, use_cache=not args.no_cache)
    sc = ct.scenario
    if args.method:
        sc.method = args.method
    if args.sample_rate is not None:
        sc.sample_rate = float(args.sample_rate)
    check_grid(ct, sc)                      # before any work: the output grid fits in memory ...
    choose_kernel(args.kernel, None, sc.method)     # ... the kernel asked for can run here
    if args.plot:                           # ... and the panels name signals of the result
        from hpsnet.outputs.plots_time import check_panels

        check_panels(sc, ct.columns, file=args.file)
    return ct, sc


def _csv_sink(args, ct, sc):
    """A CSV written by a second process while the run goes on (timedomain.stream), else None (an npz,
    no --out, or no writer process: written at the end)."""
    from hpsnet.analysis.timedomain import stream
    from hpsnet.analysis.timedomain.integrate import check_grid

    if not (args.out and not str(args.out).endswith(".npz") and stream.available()):
        return None
    try:
        return stream.CSVStream(args.out, ct.columns, check_grid(ct, sc), option="--out")
    except OSError:                         # no writer process (fork refused)
        return None


def _run_simulation(args, ct, sc):
    """The integration with the --out file written (streamed or at the end); on a failure the partial
    result goes to PATH.partial.csv and the error says so; on an interruption nothing is left."""
    from hpsnet.analysis.timedomain import IntegrationError, integrate, partial_path, stream

    say = _say(not args.quiet)
    prob = ct.problem()
    progress = say if sc.t_end > 0 else None
    sink = _csv_sink(args, ct, sc)
    try:
        with stream.terminate_as_interrupt():
            res = integrate(prob, sc, progress=progress, sink=sink, kernel=args.kernel)
    except IntegrationError as exc:
        if sink is not None:
            sink.abort()
        if exc.partial is not None and args.out:
            pp = partial_path(args.out)
            exc.partial.write(pp)
            exc.message += f" (partial results up to t = {exc.t_reached:.6g} s written to {pp})"
            exc.args = (exc._text(),)
        raise
    except BaseException:
        if sink is not None:
            sink.abort()
        raise
    if sink is not None:
        sink.close()
    elif args.out:
        res.write(args.out)
    return res


def _print_simulation(args, ct, sc, res) -> None:
    """The readable summary: what ran, and the final, min and max of the signals."""
    from hpsnet.core.output import table

    st = res.stats
    print(f"{ct.model_name}: scenario {sc.name!r}{' -- ' + sc.description if sc.description else ''}")
    kernel = f", {st['kernel']} kernel" if st.get("kernel") else ""
    print(f"simulated {sc.t_end:g} s in {st['wall_s']:.2f} s ({st['method']}{kernel}, {st['steps']} steps, "
          f"{st['nfev']} RHS / {st['njev']} Jacobian evaluations, {st['n_states']} states"
          + (f", {st['n_algebraic']} algebraic" if st["n_algebraic"] else "") + ")")
    names = list(sc.signals) or res.columns[: min(len(res.columns), 8)]
    rows = []
    for c in names:
        if c in res.columns:
            v = res[c]
            rows.append([c, float(v[-1]), float(v.min()), float(v.max())])
    print(table(["signal", "final", "min", "max"], rows))
    if args.out:
        print(f"written {args.out} ({res.t.size} samples, {len(res.columns)} signals)")


def _register_simulate(add) -> None:
    p = add("simulate", cmd_simulate, "time-domain simulation of the nonlinear network under a scenario")
    p.set_defaults(exit_fast=True)          # it leaves nothing open at its end (hpsnet.cli.app.entry)
    p.add_argument("--scenario", required=True, metavar="NAME", help="a [scenarios.NAME] of the model file")
    p.add_argument("--t-end", type=float, default=None, metavar="T", help="simulated time [s] (overrides the scenario's t_end)")
    p.add_argument("--out", metavar="PATH.csv|.npz", help="write the signals (header t,<signal>,...)")
    p.add_argument("--plot", metavar="PATH.png", help="draw the scenario's panels")
    p.add_argument("--method", choices=("Rodas", "Radau", "BDF", "LSODA"), default=None, help="integrator (default: the scenario's, else Rodas)")
    p.add_argument("--kernel", choices=("python", "compiled"), default=None,
                   help="RODAS4 in numpy (python) or compiled with the model's kernels by numba (compiled; the "
                        "'compiled' extra); default: compiled where numba is installed, else python")
    p.add_argument("--sample-rate", type=float, default=None, metavar="HZ",
                   help="output grid [Hz] (overrides the scenario's sample_rate; default 20000)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(outputs={"out": ("csv", "npz")})


# =========================================================================== post-processing subcommands
# (sweep-scenario, linearise -- thesis 4.3: Fig 4.18; the valve characteristic and the stability map are the
# steering layer's, a plugin: hpsnet.core.plugins)
def _values_list(args):
    """The parameter values of --values v1,v2,... or --range A:B:N (numbers, SI of the parameter)."""
    import numpy as np

    if (args.values is None) == (args.range is None):
        raise ModelError("give exactly one of --values v1,v2,... or --range A:B:N", where="--values/--range")
    if args.values is not None:
        items = [s.strip() for s in args.values.split(",") if s.strip()]
        if not items:
            raise ModelError(f"--values is empty ({args.values!r}); give v1,v2,...", where="--values")
        try:
            return [float(s) for s in items]
        except ValueError:
            raise ModelError(f"--values must be numbers separated by commas, got {args.values!r}", where="--values") from None
    parts = args.range.split(":")
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        if len(parts) != 3:
            raise ValueError
    except (ValueError, IndexError):
        raise ModelError(f"--range must be A:B:N (N an integer), got {args.range!r}", where="--range") from None
    if n < 1:
        raise ModelError(f"--range: N must be >= 1, got {n}", where="--range")
    return [float(v) for v in np.linspace(a, b, n)]


def cmd_sweep_scenario(args) -> int:
    from hpsnet.core.output import dump_json, table
    from hpsnet.analysis.timedomain.sweep import sweep_scenario

    values = _values_list(args)
    res = sweep_scenario(args.file, args.scenario, args.param, values, signal=args.signal, window=args.window,
                         band=args.band, frequency=args.frequency, t_end=args.t_end, jobs=args.jobs,
                         use_cache=not args.no_cache, progress=_say(not args.quiet))
    rows, peak, window, warning = res["rows"], res["peak"], res["window"], res["warning"]
    if args.plot:
        from hpsnet.outputs.plots_time import plot_sweep

        plot_sweep(rows, peak, args.plot, title=f"{res['model']}: scenario {res['scenario']}, {args.signal} ripple "
                   f"[{window[0]:g}, {window[1]:g}] s vs {args.param}")
    if args.json:
        dump_json(res)
        return 0
    trows = [[r["value"], r["ripple_hz"] if r["ripple_hz"] is not None else "failed",
              r["ripple_rad_s"] if r["ripple_rad_s"] is not None else "", r["amplitude"] if r["amplitude"] is not None else ""]
             for r in rows]
    print(table([args.param, "ripple [Hz]", "ripple [rad/s]", f"{args.signal} amplitude"], trows,
                title=f"{res['model']}: scenario {res['scenario']!r}, ripple of {args.signal} in [{window[0]:g}, {window[1]:g}] s"))
    if peak:
        extra = (f"; parabola: {peak['interpolated_hz']:.2f} Hz ({peak['interpolated_rad_s']:.1f} rad/s)"
                 if "interpolated_hz" in peak else (" (at the edge of the sweep)" if peak["at_edge"] else ""))
        print(f"\npeak: {args.param} = {peak['value']:g}, ripple {peak['ripple_hz']:.2f} Hz ({peak['ripple_rad_s']:.1f} rad/s), "
              f"amplitude {peak['amplitude']:.4g}{extra}")
    for r in rows:
        if r["amplitude"] is None:
            print(f"failed at {args.param} = {r['value']:g}: {r['error']}")
    if warning:
        print(f"warning: {warning}")
    if args.plot:
        print(f"written {args.plot}")
    return 0



# --------------------------------------------------------------------------- linearisation
def cmd_linearise(args) -> int:
    """The stages: the state to linearise at (a simulated one or a static point), the eigenvalues of
    the Jacobian there, the state space written (--export), the JSON or the table."""
    import numpy as np

    from hpsnet.analysis.linearise import band_max, eigenvalues, modes
    from hpsnet.core.output import dump_json

    ct, prob, y, t, where = _linearisation_point(args)
    lam = eigenvalues(prob.jac(t, y))
    shown = [r for r in modes(lam) if args.fmax is None or r["frequency_hz"] <= args.fmax]
    bm = band_max(lam, (args.band[0], args.band[1]))
    out_sig = prob.outputs(np.array([t]), y[:, None])[:, 0]
    sig = {s: float(out_sig[ct.columns.index(s)]) for s in ct.scenario.signals if s in ct.columns}
    big = float(np.max(np.abs(lam))) if lam.size else 1.0
    n_unst = int(np.sum(lam.real > 1e-9 * max(big, 1.0)))
    if getattr(args, "export", None):                # the state space A, B, C, D at this state (hpsnet.analysis.linearise)
        from hpsnet.analysis.linearise import export_state_space

        export_state_space(args.file, args.scenario, ct, y, t, args.export, where=where, use_cache=not args.no_cache)
    if args.json:
        dump_json({"model": ct.model_name, "at": where, "t": t, "n_states": prob.n, "eigenvalues": shown,
                   "unstable": n_unst, "signals": sig,
                   "band_hz": list(args.band),
                   "band_max": ({"re": bm.real, "im": bm.imag, "frequency_hz": bm.imag / (2 * math.pi),
                                 "damping_ratio": -bm.real / abs(bm)} if bm is not None else None),
                   "states": dict(zip(ct.states, map(float, y))) if args.states else None})
        return 0
    _print_linearise(args, ct, prob, where, shown, n_unst, bm, sig)
    return 0


def _linearisation_point(args):
    """(CompiledTime, Problem, y, t, where): the simulated state at --at T of --scenario, or the static
    point at one operating input (--input NAME=VALUE, --sliding)."""
    from hpsnet.analysis.linearise import input_map, state_at, static_state, time_problem
    from hpsnet.model.inputs import single
    from hpsnet.model.model import as_model

    if args.at is not None and args.scenario is None:
        raise ModelError("--at needs --scenario (the simulation that gives the state)", where="--at")
    if args.at is not None and args.inputs:
        raise ModelError("give either --scenario/--at (state from a simulation) or --input (static point), not both",
                         where="--input")
    if args.at is not None:
        if not args.at >= 0:
            raise ModelError(f"--at must be >= 0, got {args.at:g}", where="--at")
        ct, prob = time_problem(args.file, args.scenario, use_cache=not args.no_cache)
        sc = ct.scenario
        y = state_at(prob, sc, args.at, progress=_say(not args.quiet))
        t = float(args.at)
        return ct, prob, y, t, f"scenario {sc.name!r} at t = {t:g} s"
    model = as_model(args.file)
    given = cli_common.inputs(args, model)           # {name: SI}, units from the inputs' port kinds
    if len(given) > 1:
        raise ModelError(f"a static point takes one operating input, got {len(given)} ({', '.join(given)})", where="--input")
    decl = single(model, next(iter(given), None))
    phi = given.get(decl.name, 0.0)
    ct, prob = time_problem(args.file, args.scenario, use_cache=not args.no_cache)
    imap = input_map(args.file, ct, name=decl.name)
    y = static_state(prob, imap, phi, sliding=args.sliding or 0.0)
    value = f"{math.degrees(phi):.4g} deg" if decl.unit == "rad" else f"{phi:.4g} {decl.unit}"
    where = f"static point, {decl.name} {value}" + (f", sliding {args.sliding:g}" if args.sliding else "")
    return ct, prob, y, 0.0, where


def _print_linearise(args, ct, prob, where, shown, n_unst, bm, sig) -> None:
    """The readable eigenvalue table, the unstable count, the band's least damped root and the signals."""
    from hpsnet.core.output import table

    trows = [[i + 1, r["frequency_hz"], r["re"], r["im"], r["damping_ratio"] if r["damping_ratio"] is not None else ""]
             for i, r in enumerate(shown)]
    print(table(["#", "f [Hz]", "Re [1/s]", "Im [rad/s]", "damping"], trows,
                title=f"{ct.model_name}: eigenvalues of the linearised time-domain model ({prob.n} states), {where}"))
    print(f"\n{n_unst} eigenvalue(s) with positive real part" +
          (f"; in {args.band[0]:g}-{args.band[1]:g} Hz the least damped: {bm.real:.4g} ± {bm.imag:.4g}j "
           f"({bm.imag / (2 * math.pi):.3f} Hz)" if bm is not None else ""))
    if sig:
        print("signals: " + ", ".join(f"{k} = {v:.6g}" for k, v in sig.items()))
    if getattr(args, "export", None):
        print(f"written {args.export} (A, B, C, D, states, inputs, outputs)")


def register(add) -> None:
    _register_simulate(add)
    p = add("sweep-scenario", cmd_sweep_scenario, "rerun a scenario over values of a parameter; ripple amplitude vs frequency (Fig 4.18)")
    p.add_argument("--scenario", required=True, metavar="NAME")
    p.add_argument("--param", required=True, metavar="PARAM", help="a parameter symbol, e.g. pump.speed_rpm (value in its unit as stored)")
    p.add_argument("--values", default=None, metavar="v1,v2,...")
    p.add_argument("--range", default=None, metavar="A:B:N", help="N values from A to B")
    p.add_argument("--window", nargs=2, type=float, default=None, metavar=("T0", "T1"), help="time window [s] (default 1.6 1.7, clipped to t_end)")
    p.add_argument("--signal", default="boost_force", help="signal whose ripple is measured (default boost_force)")
    p.add_argument("--band", nargs=2, type=float, default=None, metavar=("F0", "F1"), help="look for the ripple in this band [Hz] (default: the dominant frequency)")
    p.add_argument("--frequency", default=None, metavar="EXPR", help="the forcing frequency [Hz] as an expression of parameters, "
                   "e.g. \"pump.vanes*pump.speed_rpm/60\" (default: the dominant frequency measured in the window)")
    p.add_argument("--t-end", type=float, default=None, metavar="T")
    p.add_argument("--jobs", type=int, default=1, help="parallel simulations (processes)")
    p.add_argument("--plot", metavar="PATH.png")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p = add("linearise", cmd_linearise, "eigenvalues of the time-domain model linearised at a simulated state or a static point")
    p.add_argument("--scenario", default=None, metavar="NAME")
    p.add_argument("--at", type=float, default=None, metavar="T", help="linearise at the simulated state at time T [s]")
    cli_common.add_inputs(p)        # instead: the static point at this operating input (--input NAME=VALUE, --twist V)
    p.add_argument("--sliding", type=float, default=0.0, metavar="V", help="static point: rigid-body sliding speed of the fastest DOF")
    p.add_argument("--band", nargs=2, type=float, default=(5.0, 50.0), metavar=("F0", "F1"))
    p.add_argument("--fmax", type=float, default=None, metavar="HZ", help="list eigenvalues up to this frequency")
    p.add_argument("--states", action="store_true", help="--json: include the state vector")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--export", metavar="SS.npz|SS.mat", default=None,
                   help="write the state space A, B, C, D with states, inputs (the sources' values) and outputs (simulate's columns)")
    p.set_defaults(outputs={"export": ("npz", "mat")})
