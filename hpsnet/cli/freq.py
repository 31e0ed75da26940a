"""Frequency-domain subcommands: roots, shape, sweep (forms: the built-in network, and plugins')."""
from __future__ import annotations

import sys

import numpy as np

from . import common as cli_common
from hpsnet.core.errors import ModelError
from hpsnet.analysis.roots.window import search
from hpsnet.core.output import dump_json, table

TWO_PI = 2.0 * np.pi


def _say(args):
    if getattr(args, "json", False) and not getattr(args, "progress", False):
        return None
    return lambda m: print(f"[hpsnet] {m}", file=sys.stderr, flush=True)


def _provider(args):
    from hpsnet.assembly.characteristic import provider
    from hpsnet.model.model import as_model

    model = as_model(args.file)
    return provider(model, form=args.form, subsystem=getattr(args, "subsystem", "coupled"), inputs=cli_common.inputs(args, model),
                    options=args, use_cache=not args.no_cache, reduction=args.reduce)


def _rect(args):
    re0, re1 = args.re
    im0, im1 = args.im
    if not (re0 < re1 and im0 < im1):
        raise ModelError(f"the rectangle Re [{re0:g}, {re1:g}] x Im [{im0:g}, {im1:g}] has no area or reversed bounds; "
                         "give --re MIN MAX --im MIN MAX with MIN < MAX")
    return (re0, re1, im0, im1)


# --------------------------------------------------------------------------- roots
def cmd_roots(args) -> int:
    rect = _rect(args)
    prov = _provider(args)
    res = search(prov, rect, _say(args), max_roots=args.max_roots)
    roots = res.pairs() if args.pairs else res.roots
    resid = {complex(r): float(x) for r, x in zip(res.roots, res.residuals)}
    rows = [{"re": float(r.real), "im": float(r.imag), "frequency_hz": float(abs(r.imag) / TWO_PI), "residual": resid.get(complex(r), float("nan"))}
            for r in roots]
    if args.map:
        _map(prov, rect, res.roots, args.map, title=f"{args.file}: log10|det T(λ)| ({args.form} form, {getattr(args, 'subsystem', 'coupled')})")
    notes = cli_common.provider_notes(prov)
    if args.json:
        dump_json({"roots": rows, "count": int(res.count), "evaluations": int(res.evaluations), **({"notes": notes} if notes else {})})
        return 0
    tab = [[i + 1, r["re"], r["im"], r["frequency_hz"], f"{r['residual']:.1e}"] for i, r in enumerate(rows)]
    print(table(["#", "Re λ [1/s]", "Im λ [rad/s]", "f [Hz]", "residual"], tab,
                title=f"{args.file}: {args.form} form, {getattr(args, 'subsystem', 'coupled')}: roots of det T(λ) in "
                      f"Re [{rect[0]:g}, {rect[1]:g}] x Im [{rect[2]:g}, {rect[3]:g}]"))
    print(f"\ncertified count (argument principle): {res.count}; located {len(res.roots)}; {res.evaluations} evaluations"
          + ("; conjugate pairs shown once" if args.pairs else ""))
    cli_common.print_notes(notes)
    if args.map:
        print(f"map drawn to {args.map}")
    return 0


def _map(prov, rect, roots, path, title=""):
    from hpsnet.outputs.plots import det_map, pyplot, save

    fig = det_map(prov.T, rect, roots, title=title)
    save(fig, path)
    pyplot().close(fig)


# --------------------------------------------------------------------------- shape
def cmd_shape(args) -> int:
    from hpsnet.analysis.eigen import newton, root_sensitivity, shape

    prov = _provider(args)
    lam0 = complex(args.root[0], args.root[1])
    lam, ok = newton(prov, lam0)
    if not ok or abs(lam - lam0) > 0.05 * max(1.0, abs(lam0)):
        raise ModelError(f"no root of det T near {lam0}: Newton went to {lam:.6g} ({'converged' if ok else 'did not converge'}); "
                         "give a root from 'hpsnet roots'")
    out = shape(prov, lam, prov.unknowns, prov.mechanical)
    try:
        d = root_sensitivity(prov, lam)
        p = prov.values
        out["sensitivity"] = {n: {"dre_dp": float(v.real), "dim_dp": float(v.imag), "normalised_im": float((v * p[j]).imag / lam.imag) if lam.imag else 0.0}
                              for j, (n, v) in enumerate(zip(prov.names, d))}
    except ModelError:
        pass
    if args.plot:
        _plot_shape(out, args.plot, args.file)
    if args.json:
        dump_json(out)
        return 0
    print(f"{args.file}: root λ = {lam.real:.6g} {lam.imag:+.6g}j ({abs(lam.imag) / TWO_PI:.4f} Hz), "
          f"σ_min/σ_max = {out['sigma_ratio']:.1e}, dominant: {out.get('dominant', '-')}")
    if "mechanical" in out:
        rows = [[d, v["abs"], float(np.degrees(np.angle(v["re"] + 1j * v["im"])))] for d, v in out["mechanical"].items()]
        print()
        print(table(["DOF", "|amplitude| (unit max)", "phase [deg]"], rows, title="mechanical part"))
    hyd = [[u, v["abs"], float(np.degrees(np.angle(v["re"] + 1j * v["im"])))] for u, v in out["other"].items() if not u.endswith(".v")]
    if hyd:
        print()
        print(table(["unknown", "|amplitude| (per unit of the dominant DOF)", "phase [deg]"], hyd, title="hydraulic part (pressures [Pa], flows [m^3/s])"))
    if "sensitivity" in out:
        top = sorted(out["sensitivity"].items(), key=lambda kv: -abs(kv[1]["normalised_im"]))[:8]
        print()
        print(table(["parameter", "dRe/dp", "dIm/dp", "(p/Im)·dIm/dp"], [[n, v["dre_dp"], v["dim_dp"], v["normalised_im"]] for n, v in top],
                    title="root sensitivities (largest)"))
    return 0


def _plot_shape(out, path, title):
    from hpsnet.outputs.plots import pyplot, save

    plt = pyplot()
    if "mechanical" not in out:
        raise ModelError("no mechanical DOFs to draw")
    names = list(out["mechanical"])
    vals = [out["mechanical"][d]["abs"] * np.sign(out["mechanical"][d]["re"] or 1.0) for d in names]
    fig, ax = plt.subplots(figsize=(7, 3))
    x = np.arange(len(names))
    ax.vlines(x, 0, vals, lw=2)
    ax.plot(x, vals, "o", ms=3)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=70, fontsize=7)
    ax.set_title(f"{title}: mode shape at {out['frequency_hz']:.2f} Hz (λ = {out['root'][0]:.4g}{out['root'][1]:+.5g}j)", fontsize=8)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)


# --------------------------------------------------------------------------- sweep
def _factors(spec: str):
    try:
        a, b, n = spec.split(":")
        a, b, n = float(a), float(b), int(n)
    except ValueError:
        raise ModelError(f"--factors {spec!r}: use FROM:TO:COUNT, e.g. 0.7:1.3:7") from None
    if n < 2 or not a > 0 or not b > a:
        raise ModelError(f"--factors {spec!r}: need 0 < FROM < TO and COUNT >= 2")
    f = np.linspace(a, b, n)
    return [float(round(x, 12)) for x in f]


def cmd_sweep(args) -> int:
    from hpsnet.analysis.eigen import continuation

    prov = _provider(args)
    if args.param not in prov.names:
        import difflib

        close = difflib.get_close_matches(args.param, prov.names, n=1)
        lower = {n.lower(): n for n in prov.names}
        if args.param.lower() in lower:           # a case-only typo
            close = [lower[args.param.lower()]]
        raise ModelError(f"unknown parameter {args.param!r}" + (f"; did you mean {close[0]!r}?" if close else f"; parameters: {', '.join(prov.names)}"), file=args.file)
    factors = _factors(args.factors)
    if 1.0 not in factors:
        factors = sorted(set(factors) | {1.0})
    rect = _rect(args)
    say = _say(args)
    res = search(prov, rect, say, max_roots=args.max_roots)
    roots = res.pairs()
    roots = roots[roots.imag > 0] if len(roots) else roots
    if say:
        say(f"{len(roots)} roots at factor 1; following them over {len(factors)} factors of {args.param}")
    tr = continuation(prov, roots, prov.names.index(args.param), factors)
    if args.json:
        dump_json({"param": args.param, "factors": tr.factors,
                   "roots": [[{"re": float(z.real), "im": float(z.imag)} for z in row] for row in tr.roots],
                   "steps": tr.steps})
        return 0
    head = ["#"] + [f"{f:g}" for f in tr.factors]
    rows = [[i + 1] + [f"{z.real:.2f} ± {z.imag:.2f}j" for z in row] for i, row in enumerate(tr.roots)]
    print(table(head, rows, title=f"{args.file}: roots vs factor on {args.param} ({args.form} form); roots followed by continuation"))
    return 0


def register(add) -> None:
    def common(p):
        cli_common.add_inputs(p)
        p.add_argument("--reduce", metavar="NAME", default=None, help="analyse the model as reduced by [analysis.reductions.NAME]")
        cli_common.add_form(p)      # plugins add their forms' options (hpsnet.core.plugins)
        p.add_argument("--progress", action="store_true", help="progress on stderr even with --json")

    p = add("roots", cmd_roots, "certified roots of the characteristic function in a rectangle of the complex plane")
    p.add_argument("--re", nargs=2, type=float, metavar=("MIN", "MAX"), required=True)
    p.add_argument("--im", nargs=2, type=float, metavar=("MIN", "MAX"), required=True)
    p.add_argument("--subsystem", choices=("coupled", "hydraulic"), default="coupled")
    p.add_argument("--pairs", action="store_true", help="report conjugate pairs once (Im >= 0)")
    p.add_argument("--map", metavar="PATH.png", help="draw log|det| over the rectangle with the roots marked")
    p.add_argument("--max-roots", type=int, default=200, metavar="N", help="refuse rectangles holding more roots (default 200)")
    common(p)
    p = add("shape", cmd_shape, "mode shape (mechanical DOFs and hydraulic pressures) and sensitivities at a root")
    p.add_argument("--root", nargs=2, type=float, metavar=("RE", "IM"), required=True)
    p.add_argument("--subsystem", choices=("coupled", "hydraulic"), default="coupled")
    p.add_argument("--plot", metavar="PATH.png")
    common(p)
    p = add("sweep", cmd_sweep, "roots against factors on a parameter, followed by continuation (Tables 5.3/5.4)")
    p.add_argument("--param", required=True)
    p.add_argument("--factors", default="0.7:1.3:7", help="FROM:TO:COUNT (default 0.7:1.3:7)")
    p.add_argument("--re", nargs=2, type=float, default=(-200.0, 1.0), metavar=("MIN", "MAX"))
    p.add_argument("--im", nargs=2, type=float, default=(1.0, 3500.0), metavar=("MIN", "MAX"))
    p.add_argument("--max-roots", type=int, default=200, metavar="N", help="refuse rectangles holding more roots (default 200)")
    common(p)
