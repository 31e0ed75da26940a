"""``hpsnet simulate``: time-domain simulation of a model file under a scenario.

    hpsnet simulate FILE --scenario NAME [--t-end T] [--out PATH.csv|.npz] [--plot PATH.png] [--json]

The result has a column per DOF (angle/displacement under its name, velocity
as ``NAME.v``), per hydraulic node pressure (node id), per reaction of a
prescribed node and per derived signal (see :mod:`hpsnet.timedomain`).  On an
integration failure what was computed is written to ``PATH.partial.csv``
(complete up to the time reached) and the command exits with 2.
"""
from __future__ import annotations

import sys

from .errors import ModelError


def _say(enabled):
    if not enabled:
        return None

    def say(msg):
        print(f"[hpsnet] {msg}", file=sys.stderr, flush=True)

    return say


def cmd_simulate(args) -> int:
    from .report import dump_json, table
    from .timedomain import IntegrationError, compiled, integrate, partial_path

    if args.t_end is not None and not args.t_end > 0:
        raise ModelError(f"t_end must be > 0, got {args.t_end:g}", file=args.file, where="--t-end")
    if args.out and not args.out.endswith((".csv", ".npz")):
        raise ModelError(f"--out must end in .csv or .npz, got {args.out!r}", where="--out")
    say = _say(not args.quiet)
    ct = compiled(args.file, args.scenario, t_end=args.t_end, use_cache=not args.no_cache)
    sc = ct.scenario
    if args.method:
        sc.method = args.method
    prob = ct.problem()
    progress = say if sc.t_end > 0 else None
    try:
        res = integrate(prob, sc, progress=progress)
    except IntegrationError as exc:
        if exc.partial is not None and args.out:
            pp = partial_path(args.out)
            exc.partial.write(pp)
            exc.message += f" (partial results up to t = {exc.t_reached:.6g} s written to {pp})"
            exc.args = (exc._text(),)
        raise
    if args.out:
        res.write(args.out)
    if args.plot:
        plot_result(res, sc, args.plot, title=f"{ct.model_name}: scenario {sc.name}")
    derived = list(sc.signals)
    if args.json:
        out = {"model": ct.model_name, "scenario": sc.name, "t_end": sc.t_end, "samples": int(res.t.size),
               "columns": res.columns, **res.summary(derived), "stats": res.stats}
        if args.out:
            out["out"] = args.out
        dump_json(out)
        return 0
    print(f"{ct.model_name}: scenario {sc.name!r}{' -- ' + sc.description if sc.description else ''}")
    print(f"simulated {sc.t_end:g} s in {res.stats['wall_s']:.2f} s ({res.stats['method']}, {res.stats['steps']} steps, "
          f"{res.stats['nfev']} RHS / {res.stats['njev']} Jacobian evaluations, {res.stats['n_states']} states"
          + (f", {res.stats['n_algebraic']} algebraic" if res.stats["n_algebraic"] else "") + ")")
    names = derived or res.columns[: min(len(res.columns), 8)]
    rows = []
    for c in names:
        if c in res.columns:
            v = res[c]
            rows.append([c, float(v[-1]), float(v.min()), float(v.max())])
    print(table(["signal", "final", "min", "max"], rows))
    if args.out:
        print(f"written {args.out} ({res.t.size} samples, {len(res.columns)} signals)")
    return 0


def default_panels(res, sc) -> list[list[str]]:
    """The scenario's ``plot`` panels, else one panel per derived signal (else the first DOFs)."""
    if sc.plot:
        return sc.plot
    if sc.signals:
        return [[s] for s in sc.signals if s in res.columns][:6]
    return [[c] for c in res.columns[:4]]


def plot_result(res, sc, path, title=""):
    """Stacked time panels (thesis Figs 4.12-4.14 style), written atomically."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .report import atomic_write

    panels = default_panels(res, sc)
    for panel in panels:
        for name in panel:
            if name not in res.columns:
                raise ModelError(f"unknown signal {name!r} in a plot panel; signals: {', '.join(res.columns)}",
                                 where=f"[scenarios.{sc.name}] plot")
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.2 * len(panels) + 0.6), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        for k, name in enumerate(panel):
            ax.plot(res.t, res[name], ("-" if k == 0 else "--"), lw=1.0, label=name)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def _register_simulate(add) -> None:
    p = add("simulate", cmd_simulate, "time-domain simulation of the nonlinear network under a scenario")
    p.add_argument("--scenario", required=True, metavar="NAME", help="a [scenarios.NAME] of the model file")
    p.add_argument("--t-end", type=float, default=None, metavar="T", help="simulated time [s] (overrides the scenario's t_end)")
    p.add_argument("--out", metavar="PATH.csv|.npz", help="write the signals (header t,<signal>,...)")
    p.add_argument("--plot", metavar="PATH.png", help="draw the scenario's panels")
    p.add_argument("--method", choices=("Rodas", "Radau", "BDF", "LSODA"), default=None, help="integrator (default: the scenario's, else Rodas)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


# =========================================================================== post-processing subcommands
# (sweep-scenario, valve, linearise, stability -- thesis 4.3: Figs 4.15, 4.18; shudder prediction)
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


def _window(args, t_end):
    t0, t1 = (1.6, 1.7) if args.window is None else (float(args.window[0]), float(args.window[1]))
    if not t1 > t0 or t0 < 0:
        raise ModelError(f"--window: need 0 <= T0 < T1, got {t0:g} {t1:g}", where="--window")
    if t1 > t_end:                       # clipped to the simulated time: keep the length, end at t_end
        length = t1 - t0
        t1 = t_end
        t0 = max(0.0, t_end - length)
    return t0, t1


def _sweep_one(job):
    """Worker: one simulation of the sweep -> a row (runs in a subprocess with --jobs)."""
    import math

    from .postprocess import ripple_amplitude
    from .timedomain import IntegrationError, integrate

    from .postprocess import dominant_frequency

    ct, param, v, signal, window, band, fexpr = job
    pv = ct.param_vector({param: v})
    prob = ct.problem(pv)
    try:
        res = integrate(prob, ct.scenario)
    except IntegrationError as exc:
        return {"value": v, "ripple_hz": None, "ripple_rad_s": None, "amplitude": None, "error": str(exc)}
    x = res[signal]
    dom = dominant_frequency(res.t, x, window, band)
    freq = _eval_frequency(fexpr, ct, pv) if fexpr is not None else None
    r = ripple_amplitude(res.t, x, window, frequency=freq, band=band)
    return {"value": v, "ripple_hz": r.frequency_hz, "ripple_rad_s": 2 * math.pi * r.frequency_hz, "amplitude": r.amplitude,
            "dominant_hz": dom.frequency_hz, "dominant_amplitude": dom.amplitude, "mean": r.mean, "wall_s": res.stats["wall_s"]}


def _parse_frequency(text, ct):
    """--frequency: an expression of the parameters [Hz] (e.g. "pump.vanes*pump.speed_rpm/60"), validated."""
    import sympy as sp

    from .timedomain import parse_signal

    ns = {n: sp.Symbol(n) for n in ct.params}
    expr = parse_signal(text, ns, "--frequency")
    if expr.has(sp.Symbol("t")):
        raise ModelError(f"--frequency {text!r} must not depend on t", where="--frequency")
    val = _eval_frequency(expr, ct, ct.values)
    if not val > 0:
        raise ModelError(f"--frequency {text!r} is {val:g} Hz at the file's values; it must be > 0", where="--frequency")
    return expr


def _eval_frequency(expr, ct, pv):
    import sympy as sp

    sub = {sp.Symbol(n): float(x) for n, x in zip(ct.params, pv)}
    return float(sp.sympify(expr).xreplace(sub).evalf())


def _peak(rows):
    """The largest amplitude, and the parabola through it and its neighbours (amplitude vs ripple frequency)."""
    import math

    ok = [r for r in rows if r.get("amplitude") is not None]
    if not ok:
        return None
    ok.sort(key=lambda r: r["ripple_hz"])
    k = max(range(len(ok)), key=lambda i: ok[i]["amplitude"])
    pk = {key: ok[k][key] for key in ("value", "ripple_hz", "ripple_rad_s", "amplitude")}
    pk["at_edge"] = k in (0, len(ok) - 1)
    if 0 < k < len(ok) - 1:
        (x0, y0), (x1, y1), (x2, y2) = [(ok[i]["ripple_hz"], ok[i]["amplitude"]) for i in (k - 1, k, k + 1)]
        den = (x0 - x1) * (x0 - x2) * (x1 - x2)
        if den != 0:
            a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
            b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / den
            if a < 0:
                xv = -b / (2 * a)
                if x0 <= xv <= x2:
                    pk["interpolated_hz"] = xv
                    pk["interpolated_rad_s"] = 2 * math.pi * xv
    return pk


def cmd_sweep_scenario(args) -> int:
    from .report import dump_json, table
    from .timedomain import _suggest, compiled

    say = _say(not args.quiet)
    values = _values_list(args)
    if args.t_end is not None and not args.t_end > 0:
        raise ModelError(f"t_end must be > 0, got {args.t_end:g}", file=args.file, where="--t-end")
    ct = compiled(args.file, args.scenario, t_end=args.t_end, use_cache=not args.no_cache)
    if args.param not in ct.params:
        raise ModelError(f"unknown parameter {args.param!r}{_suggest(args.param, ct.params)}; give a parameter symbol "
                         f"(component.param or a [parameters] name)", file=args.file, where="--param")
    if args.signal not in ct.columns:
        raise ModelError(f"unknown signal {args.signal!r}{_suggest(args.signal, ct.columns)}; signals: {', '.join(ct.columns)}",
                         file=args.file, where="--signal")
    if args.jobs < 1:
        raise ModelError(f"--jobs must be >= 1, got {args.jobs}", where="--jobs")
    band = tuple(args.band) if args.band else None
    if band is not None and not 0 <= band[0] < band[1]:
        raise ModelError(f"--band: need 0 <= F0 < F1, got {band[0]:g} {band[1]:g}", where="--band")
    window = _window(args, ct.scenario.t_end)
    fexpr = _parse_frequency(args.frequency, ct) if args.frequency else None
    jobs = [(ct, args.param, v, args.signal, window, band, fexpr) for v in values]
    rows = [None] * len(jobs)
    if say:
        say(f"{len(values)} simulation(s) of scenario {ct.scenario.name!r} over {ct.scenario.t_end:g} s; "
            f"{args.signal} ripple in [{window[0]:g}, {window[1]:g}] s")
    if args.jobs == 1 or len(jobs) == 1:
        for i, job in enumerate(jobs):
            rows[i] = _sweep_one(job)
            if say:
                r = rows[i]
                say(f"[{i + 1}/{len(jobs)}] {args.param} = {r['value']:g}: "
                    + (f"ripple {r['ripple_hz']:.2f} Hz, amplitude {r['amplitude']:.4g}" if r["amplitude"] is not None else r["error"]))
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=args.jobs) as ex:
            futs = {ex.submit(_sweep_one, job): i for i, job in enumerate(jobs)}
            for n, fu in enumerate(as_completed(futs)):
                i = futs[fu]
                rows[i] = fu.result()
                if say:
                    r = rows[i]
                    say(f"[{n + 1}/{len(jobs)}] {args.param} = {r['value']:g}: "
                        + (f"ripple {r['ripple_hz']:.2f} Hz, amplitude {r['amplitude']:.4g}" if r["amplitude"] is not None else r["error"]))
    if all(r["amplitude"] is None for r in rows):
        raise ModelError(f"every simulation of the sweep failed; first: {rows[0]['error']}", file=args.file)
    peak = _peak(rows)
    warning = None
    ok = [r for r in rows if r["amplitude"] is not None]
    if fexpr is None and len(ok) >= 3:
        fs = [r["ripple_hz"] for r in ok]
        if max(fs) - min(fs) < 0.02 * (sum(fs) / len(fs)):
            warning = (f"the dominant frequency hardly changes over the sweep ({min(fs):.2f}-{max(fs):.2f} Hz): it is a free "
                       f"mode of the model rather than the forcing; give the forcing frequency with --frequency EXPR "
                       f"(e.g. \"pump.vanes*pump.speed_rpm/60\") or a --band")
            if say:
                say("warning: " + warning)
    if args.plot:
        _plot_sweep(rows, peak, args.plot, title=f"{ct.model_name}: scenario {ct.scenario.name}, {args.signal} ripple "
                    f"[{window[0]:g}, {window[1]:g}] s vs {args.param}")
    if args.json:
        dump_json({"model": ct.model_name, "scenario": ct.scenario.name, "param": args.param, "signal": args.signal,
                   "window": list(window), "t_end": ct.scenario.t_end, "rows": rows, "peak": peak,
                   "frequency": args.frequency, "warning": warning,
                   "failed": sum(r["amplitude"] is None for r in rows)})
        return 0
    trows = [[r["value"], r["ripple_hz"] if r["ripple_hz"] is not None else "failed",
              r["ripple_rad_s"] if r["ripple_rad_s"] is not None else "", r["amplitude"] if r["amplitude"] is not None else ""]
             for r in rows]
    print(table([args.param, "ripple [Hz]", "ripple [rad/s]", f"{args.signal} amplitude"], trows,
                title=f"{ct.model_name}: scenario {ct.scenario.name!r}, ripple of {args.signal} in [{window[0]:g}, {window[1]:g}] s"))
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


def _plot_sweep(rows, peak, path, title=""):
    from .plots import pyplot, save

    plt = pyplot()
    ok = sorted((r for r in rows if r["amplitude"] is not None), key=lambda r: r["ripple_rad_s"])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot([r["ripple_rad_s"] for r in ok], [r["amplitude"] for r in ok], "o-", lw=1.2)
    if peak:
        ax.axvline(peak.get("interpolated_rad_s", peak["ripple_rad_s"]), color="r", lw=0.8, ls="--",
                   label=f"peak {peak.get('interpolated_hz', peak['ripple_hz']):.1f} Hz")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel("pressure-ripple frequency [rad/s]")
    ax.set_ylabel("ripple amplitude")
    ax.grid(True, alpha=0.3)
    sec = ax.secondary_xaxis("top", functions=(lambda w: w / 6.283185307179586, lambda f: f * 6.283185307179586))
    sec.set_xlabel("[Hz]")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)


# --------------------------------------------------------------------------- valve characteristic
def cmd_valve(args) -> int:
    import numpy as np

    from .linearise import valve_characteristic
    from .report import dump_json, table

    say = _say(not args.quiet)
    res = valve_characteristic(args.file, twist_max=args.twist_max, points=args.points, use_cache=not args.no_cache, progress=say)
    if res["missing"] and say:
        say(f"not declared in [analysis.signals]: {', '.join(res['missing'])}"
            + (" (steering_torque: the torque through the component whose twist is the operating input, e.g. "
               "steering_torque = \"K_B*(valve.spool - valve.sleeve)\" -- needed for the boost curve)"
               if "steering_torque" in res["missing"] else ""))
    if args.plot:
        _plot_valve(res, args.plot)
    if args.json:
        dump_json(res)
        return 0
    from .linearise import SIGNALS_VALVE

    sig = [s for s in SIGNALS_VALVE if s in res["signals"]] or list(res["signals"])
    head = ["twist [deg]"] + [f"{s}" + (" [MPa]" if s.endswith("pressure") else "") for s in sig]
    rows = []
    for i, tw in enumerate(res["twist_deg"]):
        rows.append([tw] + [res["signals"][s][i] / (1e6 if s.endswith("pressure") else 1.0) for s in sig])
    print(table(head, rows, title=f"{res['model']}: quasi-static valve characteristic (cylinder blocked, steady hydraulics)"))
    if res["boost_curve"] is None:
        print("\nno boost curve: declare steering_torque in [analysis.signals]")
    if args.plot:
        print(f"written {args.plot}")
    del np
    return 0


def _plot_valve(res, path):
    import numpy as np

    from .plots import pyplot, save

    plt = pyplot()
    bc = res["boost_curve"]
    n = 2 if bc is not None and bc.get("cylinder_pressure") is not None else 1
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4), squeeze=False)
    ax = axes[0, 0]
    tw = np.asarray(res["twist_deg"])
    if "cylinder_pressure" in res["signals"]:
        ax.plot(tw, np.asarray(res["signals"]["cylinder_pressure"]) / 1e6, "-", lw=1.5, label="cylinder_pressure")
    else:
        for k, v in res["pressures"].items():
            ax.plot(tw, np.asarray(v) / 1e6, lw=1.0, label=k)
    ax.set_xlabel("twist [deg]")
    ax.set_ylabel("pressure [MPa]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{res['model']}: valve characteristic (Fig 4.15 view)", fontsize=9)
    if n == 2:
        ax = axes[0, 1]
        ax.plot(bc["steering_torque"], np.asarray(bc["cylinder_pressure"]) / 1e6, "-", lw=1.5)
        ax.set_xlabel("steering torque [N m]")
        ax.set_ylabel("cylinder pressure [MPa]")
        ax.grid(True, alpha=0.3)
        ax.set_title("boost curve", fontsize=9)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)


# --------------------------------------------------------------------------- linearisation / stability
def cmd_linearise(args) -> int:
    import math

    import numpy as np

    from .linearise import band_max, eigenvalues, input_map, modes, state_at, static_state, time_problem
    from .report import dump_json, table

    say = _say(not args.quiet)
    if args.at is not None and args.scenario is None:
        raise ModelError("--at needs --scenario (the simulation that gives the state)", where="--at")
    if args.at is not None and args.twist is not None:
        raise ModelError("give either --scenario/--at (state from a simulation) or --twist (static point), not both",
                         where="--twist")
    if args.at is not None:
        if not args.at >= 0:
            raise ModelError(f"--at must be >= 0, got {args.at:g}", where="--at")
        ct, prob = time_problem(args.file, args.scenario, use_cache=not args.no_cache)
        sc = ct.scenario
        y = state_at(prob, sc, args.at, progress=say)
        t = float(args.at)
        where = f"scenario {sc.name!r} at t = {t:g} s"
    else:
        from .linearise import _parse_angle

        ct, prob = time_problem(args.file, args.scenario, use_cache=not args.no_cache)
        phi = _parse_angle(args.twist if args.twist is not None else 0.0, "--twist")
        imap = input_map(args.file, ct)
        y = static_state(prob, imap, phi, sliding=args.sliding or 0.0)
        t = 0.0
        where = f"static point, twist {math.degrees(phi):.4g} deg" + (f", sliding {args.sliding:g}" if args.sliding else "")
    J = prob.jac(t, y)
    lam = eigenvalues(J)
    rows = modes(lam)
    fmax = args.fmax
    shown = [r for r in rows if fmax is None or r["frequency_hz"] <= fmax]
    bm = band_max(lam, (args.band[0], args.band[1]))
    out_sig = prob.outputs(np.array([t]), y[:, None])[:, 0]
    sig = {s: float(out_sig[ct.columns.index(s)]) for s in ct.scenario.signals if s in ct.columns}
    big = float(np.max(np.abs(lam))) if lam.size else 1.0
    n_unst = int(np.sum(lam.real > 1e-9 * max(big, 1.0)))
    if args.json:
        dump_json({"model": ct.model_name, "at": where, "t": t, "n_states": prob.n, "eigenvalues": shown,
                   "unstable": n_unst, "signals": sig,
                   "band_hz": list(args.band),
                   "band_max": ({"re": bm.real, "im": bm.imag, "frequency_hz": bm.imag / (2 * math.pi),
                                 "damping_ratio": -bm.real / abs(bm)} if bm is not None else None),
                   "states": dict(zip(ct.states, map(float, y))) if args.states else None})
        return 0
    trows = [[i + 1, r["frequency_hz"], r["re"], r["im"], r["damping_ratio"] if r["damping_ratio"] is not None else ""]
             for i, r in enumerate(shown)]
    print(table(["#", "f [Hz]", "Re [1/s]", "Im [rad/s]", "damping"], trows,
                title=f"{ct.model_name}: eigenvalues of the linearised time-domain model ({prob.n} states), {where}"))
    print(f"\n{n_unst} eigenvalue(s) with positive real part" +
          (f"; in {args.band[0]:g}-{args.band[1]:g} Hz the least damped: {bm.real:.4g} ± {bm.imag:.4g}j "
           f"({bm.imag / (2 * math.pi):.3f} Hz)" if bm is not None else ""))
    if sig:
        print("signals: " + ", ".join(f"{k} = {v:.6g}" for k, v in sig.items()))
    return 0


def cmd_stability(args) -> int:
    from .linearise import stability_map
    from .report import dump_json, table

    say = _say(not args.quiet)
    band = (args.band[0], args.band[1])
    if not 0 <= band[0] < band[1]:
        raise ModelError(f"--band: need 0 <= F0 < F1, got {band[0]:g} {band[1]:g}", where="--band")
    res = stability_map(args.file, twist_max=args.twist_max, points=args.points, sliding=args.sliding or 0.0, band=band,
                        use_cache=not args.no_cache, progress=say)
    if args.plot:
        _plot_stability(res, args.plot)
    if args.json:
        dump_json(res)
        return 0
    extra = [s for s in ("steering_torque", "cylinder_pressure") if res["points"] and s in res["points"][0]]
    head = ["twist [deg]"] + extra + ["max Re [1/s]", "f [Hz]", "damping", "least damped (any f)"]
    rows = []
    for r in res["points"]:
        la = r.get("least_damped_any")
        rows.append([r["twist_deg"]] + [r[s] for s in extra] +
                    ([r["max_re"], r["frequency_hz"], r["damping_ratio"]] if r["max_re"] is not None else ["-", "-", "-"]) +
                    [f"{la['re']:.4g} 1/s at {la['frequency_hz']:.2f} Hz" if la else "-"])
    mode = f"sliding at {res['sliding']:g} (rigid-body motion, fastest DOF)" if res["sliding"] else "mechanism at rest"
    print(table(head, rows, title=f"{res['model']}: stability map, least-damped eigenvalue in {band[0]:g}-{band[1]:g} Hz, {mode}"))
    on = res["onset"]
    if on is None:
        print("\nno zero crossing of max Re in the band: no shudder predicted up to the largest twist")
    else:
        print(f"\npredicted shudder onset: twist {on['twist_deg']:.4g} deg"
              + (f" at {on['frequency_hz']:.2f} Hz" if on.get("frequency_hz") is not None else "")
              + (f", steering torque {on['steering_torque']:.3g} N m" if "steering_torque" in on else "")
              + (f" ({on['note']})" if "note" in on else ""))
    if args.plot:
        print(f"written {args.plot}")
    return 0


def _plot_stability(res, path):
    from .plots import pyplot, save

    plt = pyplot()
    pts = [r for r in res["points"] if r["max_re"] is not None]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a1.plot([r["twist_deg"] for r in pts], [r["max_re"] for r in pts], "o-", ms=3)
    a1.axhline(0, color="k", lw=0.6)
    if res["onset"]:
        a1.axvline(res["onset"]["twist_deg"], color="r", ls="--", lw=0.8, label=f"onset {res['onset']['twist_deg']:.3g} deg")
        a1.legend(fontsize=8)
    a1.set_ylabel("max Re(λ) [1/s]")
    a1.grid(True, alpha=0.3)
    a1.set_title(f"{res['model']}: stability map ({res['band_hz'][0]:g}-{res['band_hz'][1]:g} Hz)"
                 + (f", sliding {res['sliding']:g}" if res["sliding"] else ", at rest"), fontsize=9)
    a2.plot([r["twist_deg"] for r in pts], [r["frequency_hz"] for r in pts], "o-", ms=3)
    a2.set_ylabel("f [Hz]")
    a2.set_xlabel("twist [deg]")
    a2.grid(True, alpha=0.3)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)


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
    p = add("valve", cmd_valve, "quasi-static valve characteristic: cylinder pressure vs twist, boost curve (Fig 4.15)")
    p.add_argument("--twist-max", default="3deg", help="largest twist (a number in rad or a quantity, default 3deg)")
    p.add_argument("--points", type=int, default=61)
    p.add_argument("--plot", metavar="PATH.png")
    p.add_argument("--quiet", action="store_true")
    p = add("linearise", cmd_linearise, "eigenvalues of the time-domain model linearised at a simulated state or a static point")
    p.add_argument("--scenario", default=None, metavar="NAME")
    p.add_argument("--at", type=float, default=None, metavar="T", help="linearise at the simulated state at time T [s]")
    p.add_argument("--twist", default=None, help="instead: the static point at this twist (rad or quantity)")
    p.add_argument("--sliding", type=float, default=0.0, metavar="V", help="static point: rigid-body sliding speed of the fastest DOF")
    p.add_argument("--band", nargs=2, type=float, default=(5.0, 50.0), metavar=("F0", "F1"))
    p.add_argument("--fmax", type=float, default=None, metavar="HZ", help="list eigenvalues up to this frequency")
    p.add_argument("--states", action="store_true", help="--json: include the state vector")
    p.add_argument("--quiet", action="store_true")
    p = add("stability", cmd_stability, "stability map over twist: max Re of the eigenvalues in 5-50 Hz, predicted shudder onset")
    p.add_argument("--twist-max", default="3deg")
    p.add_argument("--points", type=int, default=31)
    p.add_argument("--sliding", type=float, default=0.0, metavar="V", help="friction contacts sliding: rigid-body motion with its fastest DOF at V")
    p.add_argument("--band", nargs=2, type=float, default=(5.0, 50.0), metavar=("F0", "F1"))
    p.add_argument("--plot", metavar="PATH.png")
    p.add_argument("--quiet", action="store_true")
