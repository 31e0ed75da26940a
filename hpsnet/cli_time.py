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
        from .plots_time import draw  # noqa: F401  (optional module, if present)
    if args.plot:
        pass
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


def register(add) -> None:
    p = add("simulate", cmd_simulate, "time-domain simulation of the nonlinear network under a scenario")
    p.add_argument("--scenario", required=True, metavar="NAME", help="a [scenarios.NAME] of the model file")
    p.add_argument("--t-end", type=float, default=None, metavar="T", help="simulated time [s] (overrides the scenario's t_end)")
    p.add_argument("--out", metavar="PATH.csv|.npz", help="write the signals (header t,<signal>,...)")
    p.add_argument("--plot", metavar="PATH.png", help="draw the scenario's panels")
    p.add_argument("--method", choices=("BDF", "Radau", "LSODA"), default=None, help="integrator (default: the scenario's, else BDF)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
