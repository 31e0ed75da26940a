"""``[analysis.reductions.NAME]``: a simplification of a layout that an analysis needs, stated in
the file (``remove`` = components taken out, ``connect`` = extra connections)."""
from __future__ import annotations

import copy
import hashlib

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest


def reduced(model, name: str):
    """The model as reduced by ``[analysis.reductions.NAME]``: ``remove`` = components taken out
    (their ports drop out of the connections), ``connect`` = extra connections (lists of ports).

    This is how a layout states a simplification an analysis needs -- e.g. the thesis's
    chapter-5 circuit, which keeps only the high-pressure line (the low-pressure side at tank
    pressure) -- without a second model file.  The reduced model is built by the loader
    (:meth:`hpsnet.model.model.Model.rebuild`: validated as a file is, cached).
    """
    table = ((model.raw.get("analysis") or {}).get("reductions") or {})
    if name not in table:
        raise model.error(f"unknown reduction {name!r}{suggest(name, table)}; the model defines: {', '.join(table) or 'none'} "
                          "([analysis.reductions.NAME] remove = [...], connect = [[...], ...])")
    where = f"[analysis.reductions.{name}]"
    remove, connect = _reduction_spec(model, table[name], where)
    raw = copy.deepcopy(model.raw)
    for c in remove:
        raw["components"].pop(c)
    conns = []
    for conn in raw.get("connections", []):
        ports = [p for p in conn.get("ports", []) if p.split(".")[0] not in remove]
        if len(ports) >= 2:
            conns.append({"ports": ports})
    conns += [{"ports": list(extra)} for extra in connect]
    raw["connections"] = merge_connections(conns)
    try:
        digest = hashlib.sha256(f"{model.digest}\0reduction\0{name}".encode()).hexdigest()
        return model.rebuild(raw, digest)
    except ModelError as exc:
        raise exc.located(file=model.file, where=where)


def _reduction_spec(model, spec, where: str) -> tuple[list, list]:
    """(remove, connect) of a reduction table, checked."""
    if not isinstance(spec, dict) or set(spec) - {"remove", "connect", "description"}:
        raise model.error("keys: remove = [components], connect = [[ports], ...], description", where=where)
    remove = spec.get("remove", [])
    for c in remove:
        if c not in model.components:
            raise model.error(f"remove: no component {c!r}{suggest(c, model.components)}", where=where)
    connect = spec.get("connect", [])
    for extra in connect:
        if not isinstance(extra, list) or len(extra) < 2:
            raise model.error("connect entries are lists of at least two ports", where=where)
    return remove, connect


def merge_connections(conns: list[dict]) -> list[dict]:
    """Connections sharing a port merged into one (a reduction's ``connect`` joins ports to nodes that
    exist: in a file, a port in two connections is an error)."""
    out: list[list] = []
    for conn in conns:
        if not all(isinstance(p, str) for p in conn["ports"]):
            out.append(list(conn["ports"]))        # the loader reports it
            continue
        ports = list(dict.fromkeys(conn["ports"]))
        hit = [k for k, group in enumerate(out) if set(ports) & {g for g in group if isinstance(g, str)}]
        for k in reversed(hit):
            ports = [p for p in out.pop(k) if p not in ports] + ports
        out.append(ports)
    return [{"ports": p} for p in out]
