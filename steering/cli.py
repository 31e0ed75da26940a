"""The steering layer's subcommands and the thesis form's options (registered through
:mod:`hpsnet.steering.plugin`; see :mod:`hpsnet.core.plugins`).

    hpsnet valve FILE [--twist-max 3deg] [--points 61] [--family 'NAME=V1,V2,...'] [--plot PATH.png] [--json]
    hpsnet stability FILE [--twist-max 3deg] [--points 31] [--sliding V] [--band F0 F1] [--plot PATH.png] [--json]
    hpsnet coupling FILE [--latex] [--json] [--s1 ...] [--s2 ...] [--c1 ...] [--no-pu-row]
    hpsnet roots|shape|sweep FILE --form thesis [--s1 mass|literal] [--s2 rod|relative] [--c1 5.24|list] [--no-pu-row]

Cheap to import (the plugin loads it with the command line): the analyses are imported by
the commands.
"""
from __future__ import annotations

import sys
from hpsnet.cli.common import progress_printer as _say

# --------------------------------------------------------------------------- the thesis form's options
def form_arguments(parser) -> None:
    """The options of the thesis form (on every subcommand that takes ``--form``, and ``coupling``)."""
    parser.add_argument("--s1", choices=("mass", "literal"), default="mass", help="thesis form: M^-1 on S1 (units) or as printed")
    parser.add_argument("--s2", choices=("rod", "relative"), default="rod", help="thesis form: S2 on the rack velocity (printed) or rack - housing")
    parser.add_argument("--c1", choices=("5.24", "list"), default="5.24", help="thesis form: C1 from eq 5.24 or from the list after 5.31")
    parser.add_argument("--no-pu-row", action="store_true", help="thesis form: drop the spurious P_U state (slip 8)")


# --------------------------------------------------------------------------- coupling
def cmd_coupling(args) -> int:
    import sympy as sp

    from hpsnet.assembly.characteristic import default_inputs
    from hpsnet.cli.common import inputs
    from hpsnet.model.model import as_model
    from hpsnet.core.output import dump_json

    from .thesis import form

    model = as_model(args.file)
    tf = form(model, inputs={**default_inputs(model), **inputs(args, model)}, options=args, use_cache=not args.no_cache,
              reduction=args.reduce)
    blocks, defs, zdefs = tf.symbolic_blocks()
    pr = sp.latex if args.latex else sp.sstr      # one line per definition (pretty-printing misaligns multi-line ones)
    if args.json:
        dump_json({k: [[str(e) for e in row] for row in v.tolist()] for k, v in blocks.items()} | {"definitions": {str(k): str(v) for k, v in defs.items()}})
        return 0
    print(f"# {args.file}: coupling blocks of the thesis form (eq 5.32); DOFs: {', '.join(tf.dofs)}")
    print(f"# options: s1={tf.opts.s1}, s2={tf.opts.s2}, c1={tf.opts.c1}, P_U row {'kept' if tf.opts.pu_row else 'dropped'}")
    for k, v in blocks.items():
        print(f"\n{k} =")
        print(sp.latex(v) if args.latex else sp.pretty(v, use_unicode=True, wrap_line=False))
    print("\nwhere")
    for k, v in defs.items():
        print(f"  {pr(k)} = {pr(v)}" if not args.latex else f"  {sp.latex(k)} = {sp.latex(v)}")
    for k, v in zdefs.items():
        print(f"  {pr(k)} = {pr(v)}" if not args.latex else f"  {sp.latex(k)} = {sp.latex(v)}")
    print("and T = [[T11, T12], [T21, T22]] is the transfer matrix of the hydraulic chain between "
          f"the pump and the chamber (eq 5.14), computed from the network at each λ.")
    return 0


# --------------------------------------------------------------------------- valve characteristic
def cmd_valve(args) -> int:
    from hpsnet.core.output import dump_json, table

    from .valve import SIGNALS_VALVE, plot_valve, valve_characteristic

    say = _say(not args.quiet)
    if args.family is not None:
        return _valve_family(args, say)
    res = valve_characteristic(args.file, twist_max=args.twist_max, points=args.points, use_cache=not args.no_cache, progress=say)
    if res["missing"] and say:
        say(f"not declared in [analysis.signals]: {', '.join(res['missing'])}"
            + (" (steering_torque: the torque through the component whose twist is the operating input, e.g. "
               "steering_torque = \"K_B*(valve.spool - valve.sleeve)\" -- needed for the boost curve)"
               if "steering_torque" in res["missing"] else ""))
    if args.plot:
        plot_valve(res, args.plot)
    if args.json:
        dump_json(res)
        return 0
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
    return 0


def _valve_family(args, say) -> int:
    """``hpsnet valve FILE --family 'NAME=V1,V2,...'``: the family of boost curves (thesis Fig 6.11)."""
    from hpsnet.core.output import dump_json, table

    from .valve import plot_family, valve_family

    res = valve_family(args.file, args.family, twist_max=args.twist_max, points=args.points, use_cache=not args.no_cache,
                       progress=say)
    if args.plot:
        plot_family(res, args.plot)
    if args.json:
        dump_json(res)
        return 0
    unit = res["unit"]
    labels = [f"{m['label']}" for m in res["family"]]
    print(f"{res['model']}: family of boost curves over {res['parameter']}"
          + (f" [{unit}]" if unit else "") + " (quasi-static, cylinder blocked, steady hydraulics)")
    print("  " + ", ".join(f"{m['label']} = {m['value']:.6g} (SI)" for m in res["family"]))
    head = ["steering torque [N m]"] + [f"p [MPa] {lab}" for lab in labels]
    rows = [[a["steering_torque"]] + [p / 1e6 for p in a["cylinder_pressure"]] for a in res["at_torque"]]
    print()
    print(table(head, rows, title="cylinder pressure at steering torques (twist >= 0, interpolated on the curve)"))
    if all(m["boost_force"] is not None for m in res["family"]):
        head = ["steering torque [N m]"] + [f"F [N] {lab}" for lab in labels]
        rows = [[a["steering_torque"]] + list(a["boost_force"]) for a in res["at_torque"]]
        print()
        print(table(head, rows, title="boost force at steering torques"))
    if args.plot:
        print(f"written {args.plot}")
    return 0


# --------------------------------------------------------------------------- stability map
def cmd_stability(args) -> int:
    from hpsnet.core.errors import ModelError
    from hpsnet.core.output import dump_json, table

    from .stability import plot_stability, stability_map

    say = _say(not args.quiet)
    band = (args.band[0], args.band[1])
    if not 0 <= band[0] < band[1]:
        raise ModelError(f"--band: need 0 <= F0 < F1, got {band[0]:g} {band[1]:g}", where="--band")
    res = stability_map(args.file, twist_max=args.twist_max, points=args.points, sliding=args.sliding or 0.0, band=band,
                        use_cache=not args.no_cache, progress=say)
    if args.plot:
        plot_stability(res, args.plot)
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
    if res.get("stopped"):
        st = res["stopped"]
        print(f"the map ends at twist {st['twist_deg']:.4g} deg: {st['reason']}")
    if args.plot:
        print(f"written {args.plot}")
    return 0


# --------------------------------------------------------------------------- registration
def register_cli(add, common) -> None:
    """The plugin hook: ``add`` is the core's subcommand factory, ``common`` :mod:`hpsnet.cli.common`."""
    p = add("valve", cmd_valve, "quasi-static valve characteristic: cylinder pressure vs twist, boost curve (Fig 4.15)")
    p.add_argument("--twist-max", default="3deg", help="largest twist (a number in rad or a quantity, default 3deg)")
    p.add_argument("--points", type=int, default=61)
    p.add_argument("--family", metavar="NAME=V1,V2,...", default=None,
                   help="the characteristic of each variant with the parameter NAME set to V1, V2, ... (quantities or SI "
                        "numbers): the family of boost curves (thesis Fig 6.11, e.g. 'vehicle_speed=0 km/h,50 km/h')")
    p.add_argument("--plot", metavar="PATH.png")
    p.add_argument("--quiet", action="store_true")
    p = add("stability", cmd_stability, "stability map over twist: max Re of the eigenvalues in 5-50 Hz, predicted shudder onset")
    p.add_argument("--twist-max", default="3deg")
    p.add_argument("--points", type=int, default=31)
    p.add_argument("--sliding", type=float, default=0.0, metavar="V", help="friction contacts sliding: rigid-body motion with its fastest DOF at V")
    p.add_argument("--band", nargs=2, type=float, default=(5.0, 50.0), metavar=("F0", "F1"))
    p.add_argument("--plot", metavar="PATH.png")
    p.add_argument("--quiet", action="store_true")
    p = add("coupling", cmd_coupling, "the coupling blocks S1-S4 of the thesis form, symbolically")
    p.add_argument("--latex", action="store_true")
    common.add_inputs(p)
    p.add_argument("--reduce", metavar="NAME", default=None, help="(the thesis form applies the reduction of [analysis.thesis_form])")
    form_arguments(p)
    p.add_argument("--progress", action="store_true", help="(no effect; accepted like the other frequency-domain commands)")
