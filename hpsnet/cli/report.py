"""``hpsnet report MODEL --out report.html``: the subcommand over :mod:`hpsnet.outputs.htmlreport`."""
from __future__ import annotations

from hpsnet.core.errors import ModelError
from hpsnet.core.output import table
from hpsnet.outputs.htmlreport import DEFAULT_IM, DEFAULT_RE, build

from . import common as cli_common


def cmd_report(args) -> int:
    from hpsnet.core.output import atomic_write, dump_json
    from hpsnet.model.model import as_model

    _check_rect(args)
    say = cli_common.progress_printer(not args.quiet)
    model = as_model(args.file)
    text, sections = build(model, scenarios=args.scenario or (), rect=(*args.re, *args.im), t_end=args.t_end,
                           frf_input=args.frf_input, frf_output=args.frf_output, frf_freq=args.frf_freq,
                           inputs=cli_common.inputs(args, model), max_roots=args.max_roots, use_cache=not args.no_cache,
                           progress=say)
    atomic_write(args.out, text, option="--out")
    if say:
        say(f"report: written {args.out} ({len(text.encode('utf-8')) / 1024:.0f} kB)")
    if args.json:
        dump_json({"out": args.out, "bytes": len(text.encode("utf-8")),
                   "sections": [{"key": s.key, "title": s.title, "status": s.status, "note": s.note} for s in sections]})
        return 0
    print(table(["section", "status", "note"], [[s.title, s.status, s.note] for s in sections],
                title=f"{model.name}: report written to {args.out}"))
    return 0


def _check_rect(args) -> None:
    if not (args.re[0] < args.re[1] and args.im[0] < args.im[1]):
        raise ModelError(f"the rectangle Re [{args.re[0]:g}, {args.re[1]:g}] x Im [{args.im[0]:g}, {args.im[1]:g}] has no "
                         "area or reversed bounds; give --re MIN MAX --im MIN MAX with MIN < MAX", where="--re/--im")


def register(add) -> None:
    """Register ``hpsnet report`` (``add`` as in :mod:`hpsnet.cli.app`)."""
    p = add("report", cmd_report, "one self-contained HTML page: model summary, modes, certified roots, "
                                  "scenario time plots and a frequency response")
    p.add_argument("--out", required=True, metavar="REPORT.html", help="the HTML file to write")
    p.add_argument("--scenario", action="append", default=None, metavar="NAME",
                   help="a [scenarios.NAME] to simulate and plot (repeatable; default: none)")
    p.add_argument("--t-end", type=float, default=None, metavar="T", help="simulated time [s] of every scenario")
    p.add_argument("--re", nargs=2, type=float, default=DEFAULT_RE, metavar=("MIN", "MAX"),
                   help=f"root-search rectangle, real part [1/s] (default {DEFAULT_RE[0]:g} {DEFAULT_RE[1]:g})")
    p.add_argument("--im", nargs=2, type=float, default=DEFAULT_IM, metavar=("MIN", "MAX"),
                   help=f"root-search rectangle, imaginary part [rad/s] (default {DEFAULT_IM[0]:g} {DEFAULT_IM[1]:g})")
    p.add_argument("--max-roots", type=int, default=200, metavar="N", help="refuse rectangles holding more roots (default 200)")
    p.add_argument("--frf-input", default=None, metavar="SOURCE.PARAM",
                   help="input of the frequency response (default: the first source's expression value)")
    p.add_argument("--frf-output", default=None, metavar="SIGNAL",
                   help="output of the frequency response (default: the first [analysis.signals] name, else the first DOF)")
    p.add_argument("--frf-freq", default=None, metavar="LO:HI:N",
                   help="frequencies [Hz] of the response, log-spaced (default 0.5 Hz to the rectangle's Im max, 300 points)")
    cli_common.add_inputs(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(outputs={"out": ("html", "htm")})
