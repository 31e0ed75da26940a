"""``hpsnet study``: tolerance Monte Carlo and global sensitivity studies (see :mod:`hpsnet.analysis.study`).

    hpsnet study STUDY.toml [--workers N | --scheduler tcp://HOST:PORT] [--out DIR] [--resume]
                            [--json] [--plot PATH.png] [--quiet]
"""
from __future__ import annotations

import sys

from hpsnet.core.errors import ModelError


def cmd_study(args) -> int:
    from hpsnet.core.output import dump_json, table
    from hpsnet.analysis.study.run import StudyInterrupted, run_study

    if args.workers is not None and args.scheduler is not None:
        raise ModelError("give --workers N or --scheduler tcp://HOST:PORT, not both")
    if args.plot and not args.plot.lower().endswith((".png", ".svg", ".pdf")):
        raise ModelError(f"--plot must end in .png, .svg or .pdf, got {args.plot!r}", where="--plot")
    if args.no_cache:                 # re-derive: the derivations are made here, before any worker starts
        import os

        os.environ["HPSNET_NO_CACHE"] = "1"
    try:
        run = run_study(args.file, workers=args.workers, scheduler=args.scheduler, out=args.out, resume=args.resume,
                        progress=not (args.quiet or args.json), chunk=args.chunk)
    except StudyInterrupted as exc:
        print(f"hpsnet: study interrupted: {exc.done} of {exc.total} samples are in {exc.out}; "
              f"finish with: hpsnet study {args.file} --out {exc.out} --resume", file=sys.stderr, flush=True)
        raise
    if args.plot:
        from hpsnet.outputs.study_plots import plot_study

        plot_study(args.plot, run.summary, run.study, run.dists, run.columns, run.nominal, run.X, run.Y, run.status)
    s = run.summary
    if args.json:
        dump_json(run.as_json())
        return 0
    st = s["study"]
    print(f"{st['name']}: {st['analysis']} study of {st['model']} ({st['method']}, {run.samples} samples, seed {st['seed']}), "
          f"varying {', '.join(run.names)}")
    rows = []
    for c, o in s["outputs"].items():
        nom = s["nominal"].get(c)
        rows.append([c, "-" if nom is None else nom] + ["-" if o[k] is None else o[k] for k in ("mean", "std", "q05", "q50", "q95")]
                    + [o["n"], f"{100 * o['failed_fraction']:.1f}%" if o["failed_fraction"] is not None else "-"])
    print()
    print(table(["output", "nominal", "mean", "std", "q05", "q50", "q95", "n", "failed"], rows))
    _print_sensitivity(s, run.names)
    where = "in this process" if run.workers == 0 else f"on {run.workers} worker{'s' if run.workers != 1 else ''}"
    print(f"\n{run.samples} samples ({run.failed} failed; {run.computed} computed now) in {run.wall_s:.1f} s {where}; "
          f"written {run.out / 'samples.csv'}, {run.out / 'summary.json'}")
    if args.plot:
        print(f"plots drawn to {args.plot}")
    return 0


def _print_sensitivity(s: dict, names: list[str]) -> None:
    from hpsnet.core.output import table
    from hpsnet.analysis.study.summary import ranking

    sens = s.get("sensitivity")
    method = s["study"]["method"]
    outs = list(s["outputs"])
    if sens is not None:
        key = "ST" if method == "sobol" else "mu_star"
        head = "Sobol total-order indices ST (SALib)" if method == "sobol" else "Morris mu* (SALib)"
        chunk = 8
        for c0 in range(0, len(names), chunk):
            cols = names[c0:c0 + chunk]
            rows = []
            for o in outs:
                if o in sens:
                    rows.append([o] + [("-" if sens[o][p][key] is None else float(sens[o][p][key])) for p in cols])
            if rows:
                print()
                print(table(["output"] + cols, rows, title=head if c0 == 0 else None))
        for o, why in (s.get("sensitivity_skipped") or {}).items():
            print(f"  {o}: no indices ({why})")
        return
    rows = []
    for o in outs:
        r = ranking(s, o)[:3]
        if r:
            rows.append([o, ", ".join(f"{p} ({v:.2f})" for p, v in r)])
    if rows:
        print()
        print(table(["output", "most influential (|Spearman rho|)"], rows))


def register(add) -> None:
    p = add("study", cmd_study, "tolerance Monte Carlo / global sensitivity study of a model (study file: see hpsnet.analysis.study)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="local worker processes (default: the CPU count)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="run on this dask.distributed scheduler instead")
    p.add_argument("--out", default=None, metavar="DIR", help="output directory (default ./STEM.study)")
    p.add_argument("--resume", action="store_true", help="finish an interrupted study in DIR (the same study file)")
    p.add_argument("--plot", default=None, metavar="PATH.png", help="histograms, scatter plots, Sobol ST bars")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--chunk", type=int, default=None, metavar="N", help=argparse_suppress())
    p.set_defaults(outputs={"out": "dir"})     # checked before any work (hpsnet.core.output.check_output_dir)
    for a in p._actions:              # the positional is the study file, not a model file
        if a.dest == "file":
            a.help = "study file (TOML; see hpsnet.analysis.study)"


def argparse_suppress():
    import argparse

    return argparse.SUPPRESS
