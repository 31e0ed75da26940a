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


def register(add) -> None:
    p = add("simulate", cmd_simulate, "time-domain simulation of the nonlinear network under a scenario")
    p.add_argument("--scenario", required=True, metavar="NAME", help="a [scenarios.NAME] of the model file")
    p.add_argument("--t-end", type=float, default=None, metavar="T", help="simulated time [s] (overrides the scenario's t_end)")
    p.add_argument("--out", metavar="PATH.csv|.npz", help="write the signals (header t,<signal>,...)")
    p.add_argument("--plot", metavar="PATH.png", help="draw the scenario's panels")
    p.add_argument("--method", choices=("BDF", "Radau", "LSODA"), default=None, help="integrator (default: the scenario's, else BDF)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
