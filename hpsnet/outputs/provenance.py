"""The provenance comments of a model file: the TOML comments next to each entry, read with tomlkit
(tomllib drops them), following a ``[model] extends`` chain -- what the HTML report shows beside each
parameter value."""
from __future__ import annotations

from pathlib import Path


def _comment_text(raw: str) -> str:
    return raw.strip().lstrip("#").strip()


def _walk_body(body, on_key, intro: list[str] | None = None) -> None:
    """Walk a tomlkit table body: ``on_key(key, item, note_lines, heading_lines)`` for every key.

    Comment lines right above a key are its note; a comment block after a blank line is a heading
    (printed as a group row); the block before a table's first key goes to ``intro``."""
    from tomlkit.items import Comment, Whitespace

    block: list[str] = []
    blank_before = False
    seen_key = False
    for key, item in body:
        if key is None:
            if isinstance(item, Comment):
                if not block and not seen_key and intro is None:
                    blank_before = True
                block.append(_comment_text(item.as_string()))
            elif isinstance(item, Whitespace):
                if block:                    # a block followed by a blank line: a heading of what follows
                    blank_before = True
                elif "\n" in item.as_string():
                    blank_before = True
            continue
        k = str(getattr(key, "key", key))
        note, heading = [], []
        if block:
            if not seen_key and intro is not None:
                intro.extend(block)
            elif blank_before:
                heading = block
            else:
                note = block
        on_key(k, item, note, heading)
        block, blank_before, seen_key = [], False, True


def provenance(path) -> dict:
    """The comments of a model file (and of its ``[model] extends`` bases; the file's own win):

    ``{"symbols": {symbol: {"text", "comment", "note", "heading"}}, "intro": [lines],
    "components": {name: comment}}`` -- ``symbol`` as the model names it (``K_B``,
    ``pump.flow``, ``fluid.density``); ``text`` the value as written."""
    import tomlkit

    out = {"symbols": {}, "intro": [], "components": {}, "order": []}
    chain, p, seen = [], Path(path), set()
    while p is not None and p.resolve() not in seen and p.is_file():
        seen.add(p.resolve())
        try:
            doc = tomlkit.parse(p.read_text(encoding="utf-8"))
        except Exception:          # tomllib accepted the file; a tomlkit quirk only loses the comments
            break
        chain.append(doc)
        ext = (doc.get("model") or {}).get("extends")
        p = (p.parent / str(ext)) if isinstance(ext, str) else None
    for doc in reversed(chain):        # base first, the file last (its comments win)
        _collect(doc, out)
    return out


def _text_of(item) -> str:
    try:
        v = item.unwrap()
    except Exception:
        v = str(item)
    return v if isinstance(v, str) else str(item.as_string()).strip()


def _collect(doc, out) -> None:
    intro: list[str] = []
    first = not out["intro"]

    def record(prefix):
        def on_key(k, item, note, heading):
            sym = prefix + k
            if hasattr(item, "trivia"):
                com = _comment_text(item.trivia.comment or "")
            else:
                com = ""
            if isinstance(item, dict):        # a sub-table (e.g. a lookup table value): no text
                text = "(table)"
            else:
                text = _text_of(item)
            prev = out["symbols"].get(sym, {})
            out["symbols"][sym] = {"text": text, "comment": com or prev.get("comment", ""),
                                   "note": note or prev.get("note", []), "heading": heading or prev.get("heading", [])}
            if sym not in out["order"]:
                out["order"].append(sym)
        return on_key

    par = doc.get("parameters")
    if par is not None and hasattr(par, "value"):
        _walk_body(par.value.body, record(""), intro)
        if first and intro:
            out["intro"] = intro
    fl = doc.get("fluid")
    if fl is not None and hasattr(fl, "value"):
        _walk_body(fl.value.body, record("fluid."))
    comps = doc.get("components")
    if comps is not None and hasattr(comps, "value"):
        for name, tbl in comps.items():
            if not hasattr(tbl, "value"):
                continue
            com = _comment_text(getattr(getattr(tbl, "trivia", None), "comment", "") or "")
            if com:
                out["components"][str(name)] = com
            _walk_body(tbl.value.body, record(f"{name}."))
