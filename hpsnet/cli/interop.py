"""Subcommands that carry a model into other tools (SPEC section 9, "Interop").

* ``hpsnet frf MODEL --input SOURCE.PARAM --output SIGNAL --freq LO:HI:N`` -- frequency responses
  (:mod:`hpsnet.analysis.frf`);
* ``hpsnet fmu MODEL --inputs ... --outputs ... --out X.fmu`` -- an FMI 2.0 co-simulation FMU
  (:mod:`hpsnet.outputs.fmu`);
* ``hpsnet report MODEL --out report.html`` -- one self-contained HTML page (:mod:`hpsnet.outputs.htmlreport`).

The state-space export is an option of ``linearise`` (:mod:`hpsnet.cli.timedomain`, :mod:`hpsnet.analysis.linearise`).
"""
from __future__ import annotations

from hpsnet.core.errors import ModelError
from .report import register as register_report
from hpsnet.outputs.fmu import register_fmu_command


# --------------------------------------------------------------------------- frf (hpsnet.analysis.frf)
def cmd_frf(args) -> int:
    from hpsnet.analysis.frf import frf, parse_freq
    from hpsnet.model.inputs import parse_assignments, resolve
    from hpsnet.model.model import as_model
    from hpsnet.core.output import dump_json, table

    f = parse_freq(args.freq)
    model = as_model(args.file)
    operating = resolve(model, parse_assignments(args.inputs), origin="--operating") if args.inputs else None
    res = frf(model, args.frf_input, args.frf_output, f, lumped=args.lumped, scenario=args.scenario, at=args.at,
              operating=operating, sliding=args.sliding, use_cache=not args.no_cache)
    if args.plot:
        bode(res, args.plot)
    if args.json:
        dump_json(res.as_json())
        return 0
    mag, ph = res.magnitude, res.phase_deg
    n = f.size
    k_peak = int(mag.argmax())
    step = max(1, -(-n // 40))               # at most ~40 rows; the peak's row always shown
    idx = sorted(set(range(0, n, step)) | {n - 1, k_peak})
    rows = [[float(f[k]), float(mag[k]), float(ph[k]), float(res.re[k]), float(res.im[k])] + (["peak"] if k == k_peak else [""])
            for k in idx]
    how = "exact network form" if res.method == "network" else "linearised time-domain model (--lumped)"
    print(table(["f [Hz]", "|H|", "phase [deg]", "Re", "Im", ""], rows,
                title=f"{res.model}: {res.output} / {res.input} [SI], {how}, {res.where}"
                      + (f" ({len(idx)} of {n} frequencies)" if len(idx) < n else "")))
    pk = res.peak()
    extra = f"; parabola {pk['interpolated_hz']:.6g} Hz" if "interpolated_hz" in pk else (" (at the edge of the range)" if pk["at_edge"] else "")
    print(f"\npeak |H| = {pk['magnitude']:.6g} at {pk['frequency_hz']:.6g} Hz{extra}")
    if args.plot:
        print(f"written {args.plot}")
    return 0


def bode(res, path: str) -> None:
    """Bode plot of an :class:`hpsnet.analysis.frf.FRFResult`: magnitude (log-log) and phase."""
    import numpy as np

    from hpsnet.outputs.plots import pyplot, save

    plt = pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    f = res.frequency_hz
    logx = f.size > 1 and f.min() > 0 and f.max() / f.min() > 20
    mag = res.magnitude
    a1.plot(f, mag, color="C0", lw=1.4)
    if np.all(mag > 0):
        a1.set_yscale("log")
    a1.set_ylabel(f"|{res.output} / {res.input}|")
    a1.grid(True, which="both", lw=0.3)
    pk = res.peak()
    a1.axvline(pk.get("interpolated_hz", pk["frequency_hz"]), color="C3", lw=0.8, ls="--",
               label=f"peak {pk.get('interpolated_hz', pk['frequency_hz']):.5g} Hz")
    a1.legend(fontsize=8)
    a2.plot(f, res.phase_deg, color="C1", lw=1.4)
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [Hz]")
    a2.grid(True, which="both", lw=0.3)
    if logx:
        a2.set_xscale("log")
    how = "exact network form" if res.method == "network" else "linearised time-domain model"
    fig.suptitle(f"{res.model}: {res.output} / {res.input} ({how})", fontsize=10)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)


def register_frf(add) -> None:
    p = add("frf", cmd_frf, "frequency response from a source's value to a signal (exact network form, or --lumped)")
    p.add_argument("--input", dest="frf_input", required=True, metavar="SOURCE.PARAM",
                   help="a source's value, component.param (e.g. driver.tau, a pump's flow); the response is per unit of it (SI)")
    p.add_argument("--output", dest="frf_output", required=True, metavar="SIGNAL",
                   help="a DOF (or DOF.v), a node pressure (node id or component.port), a component variable or an "
                        "[analysis.signals] name")
    p.add_argument("--freq", required=True, metavar="LO:HI:N",
                   help="N frequencies [Hz] log-spaced from LO to HI (LO > 0); lin:LO:HI:N for linear spacing")
    p.add_argument("--lumped", action="store_true",
                   help="from the linearised time-domain model C(jωI−A)⁻¹B+D (lines in lumped segments) instead of the "
                        "exact network form")
    p.add_argument("--scenario", default=None, metavar="S", help="apply the scenario's model changes (and with --at its state)")
    p.add_argument("--at", type=float, default=None, metavar="T",
                   help="--lumped: linearise at the state of the scenario's simulation at time T [s]")
    p.add_argument("--operating", dest="inputs", action="append", default=None, metavar="NAME=VALUE",
                   help="an operating input at the operating point (e.g. twist=0.5deg), over the model's "
                        "[analysis.operating_point]; repeatable")
    p.add_argument("--sliding", type=float, default=0.0, metavar="V",
                   help="--lumped static point: rigid-body sliding speed of the fastest DOF (as hpsnet linearise)")
    p.add_argument("--plot", metavar="PATH.png", help="Bode plot (magnitude and phase)")


def register(add) -> None:
    """Register the interop subcommands (``add`` as in :mod:`hpsnet.cli.app`)."""
    register_frf(add)
    register_report(add)            # hpsnet report (hpsnet.outputs.htmlreport)
    register_fmu_command(add)       # hpsnet fmu (hpsnet.outputs.fmu)
