"""``hpsnet check``: the verdict on a model file.

    hpsnet check FILE [--json] [--quiet] [--no-cache]

Everything any command reads from the file is validated by the loader
(:func:`hpsnet.model.validate.validate_file`); ``check`` adds the time-domain names of every scenario
(:mod:`hpsnet.analysis.timedomain.validate`), the mechanical DOFs and, with hydraulics, the operating
point and the small-signal network.
"""
from __future__ import annotations

from hpsnet.core.output import dump_json
from .common import print_notes
from .common import progress_printer as _progress


def cmd_check(args) -> int:
    """Validate a model file: everything any command reads from it (:func:`hpsnet.model.validate.validate_file`,
    run by the loader), the time-domain names of every scenario (:mod:`hpsnet.analysis.timedomain.validate`),
    the mechanical DOFs if it has mechanical nodes and, with hydraulic nodes, the structure (every node has a
    path to a pressure reference), the operating point at the model's operating inputs and the small-signal
    network the frequency-domain commands use."""
    from hpsnet.model.model import load

    model = load(args.file)
    mech = [n for n in model.nodes if model.node_kind[n].mechanical]
    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    out = {"file": str(args.file), "model": model.name, "ok": True, "parameters": len(model.symbols) - len(model.free),
           "dofs": [], "condensed": [], "hydraulic_nodes": hyd}
    if mech:
        from hpsnet.assembly.system import mechanical

        cm = mechanical(model, use_cache=not args.no_cache)
        out["dofs"], out["condensed"] = list(cm.dofs), list(cm.condensed)
    if hyd:
        from hpsnet.assembly.characteristic import default_inputs
        from hpsnet.assembly.frequency import network

        cn = network(model, "coupled", default_inputs(model), use_cache=not args.no_cache)
        out["unknowns"] = list(cn.unknowns)
        out["operating_inputs"] = {k: float(v) for k, v in cn.op.inputs.items()}
        out["operating_point"] = {k: float(v) for k, v in cn.op.as_dict().items() if k in hyd}
    out.update(_check_file_parts(model, args))
    from hpsnet.assembly.notes import linear_notes

    notes = linear_notes(model, cn.op if hyd else None)
    if notes:
        out["notes"] = notes
    if args.json:
        dump_json(out)
        return 0
    print(f"{args.file}: OK -- {_check_text(out, hyd)}")
    print_notes(notes)
    return 0


def _check_file_parts(model, args) -> dict:
    """What the file adds to the network: its free parameters, reductions and scenarios (each derived in
    the time domain for the names only the derivation decides; the model as written too, when it has signals)."""
    from hpsnet.analysis.timedomain.validate import check_scenario

    say = _progress(not (args.json or args.quiet))
    scenarios = list(model.checked.get("scenarios", ()))
    for name in ([None] if model.checked.get("signals") else []) + scenarios:
        check_scenario(model, name, use_cache=not args.no_cache, progress=say)
    return {"free_parameters": list(model.free), "reductions": list(model.checked.get("reductions", ())),
            "signals": list(model.checked.get("signals", ())), "scenarios": scenarios}


def _check_text(out: dict, hyd) -> str:
    n = len(out["dofs"])
    text = (f"{n} DOFs ({', '.join(out['dofs'])})" if n else "no mechanical DOFs") + f", {out['parameters']} parameters"
    if out["free_parameters"]:
        text += f" (and {len(out['free_parameters'])} bound to no component parameter: {', '.join(out['free_parameters'])})"
    if out["condensed"]:
        text += f"; condensed massless nodes: {', '.join(out['condensed'])}"
    if hyd:
        inp = ", ".join(f"{k} = {v:g}" for k, v in out["operating_inputs"].items())
        text += (f"; {len(hyd)} hydraulic nodes, {len(out['unknowns'])} small-signal unknowns, operating point solved"
                 + (f" at {inp} (SI)" if inp else ""))
    if out["scenarios"]:
        text += f"; scenarios {', '.join(out['scenarios'])}"
    if out["reductions"]:
        text += f"; reductions {', '.join(out['reductions'])}"
    return text
