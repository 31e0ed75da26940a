"""Reading model files: bytes to TOML tables, ``[model] extends`` resolved.

A variant file (``[model] extends = "base.toml"``, relative to the file) overrides its
base's tables key by key (a component table with another ``type``, or with ``inherit = false``,
replaces the base's whole -- the way to drop a base key, e.g. a pump's ``flow`` for its
``displacement``; a lookup table's ``file`` stays relative to the file that names it); :func:`resolve_extends` returns the merged table and the texts of
the file and its ancestors (their joined bytes are the model's content digest).  Nothing is
evaluated: TOML is data.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from hpsnet.core.errors import ModelError


def read_text(path: Path) -> str:
    from hpsnet.core.files import read_bytes

    try:
        data = read_bytes(path)
    except FileNotFoundError:
        raise ModelError("no such model file", file=str(path)) from None
    except OSError as exc:
        raise ModelError(f"cannot read: {exc.strerror or exc}", file=str(path)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ModelError("not a UTF-8 text file", file=str(path)) from None


def parse_toml(text: str, fname: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"malformed TOML: {exc}", file=fname) from None


def merge_tables(base: dict, child: dict) -> dict:
    """Child tables override the base key by key (recursively); arrays and values replace."""
    out = dict(base)
    for k, v in child.items():
        out[k] = merge_tables(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def resolve_extends(path: Path, text: str, seen=()) -> tuple[dict, list[str]]:
    """(raw table with ``[model] extends`` resolved, texts of the file and its ancestors)."""
    raw = parse_toml(text, str(path))
    ext = (raw.get("model") or {}).get("extends") if isinstance(raw.get("model"), dict) else None
    replaced = _pop_inherit(raw, str(path), variant=ext is not None)
    if ext is None:
        return raw, [text]
    if not isinstance(ext, str):
        raise ModelError("[model] extends must be the path of the base model file", file=str(path))
    base_path = (path.parent / ext).resolve()
    if base_path in seen:
        raise ModelError(f"[model] extends {ext!r} makes a cycle", file=str(path))
    try:
        base_raw, texts = resolve_extends(base_path, read_text(base_path), seen + (path.resolve(),))
    except ModelError as exc:
        raise exc.located(file=str(path), where=f"[model] extends = {ext!r}")
    if base_path.parent != path.resolve().parent:
        base_raw = _rebase_table_files(base_raw, base_path.parent, path.resolve().parent)
    merged = merge_tables(base_raw, raw)
    # a component table that changes the base's ``type`` replaces it (the base's parameters are its type's)
    comps, base_comps = raw.get("components"), base_raw.get("components")
    if isinstance(comps, dict) and isinstance(base_comps, dict):
        for cname, table in comps.items():
            btab = base_comps.get(cname)
            if isinstance(table, dict) and isinstance(btab, dict) and (
                    cname in replaced or ("type" in table and table["type"] != btab.get("type"))):
                merged["components"][cname] = table
    merged["model"] = dict(merged.get("model", {}))
    merged["model"].pop("extends", None)
    return merged, texts + [text]


def _pop_inherit(raw: dict, fname: str, *, variant: bool) -> set:
    """Remove the components' ``inherit`` keys; the names of those with ``inherit = false``."""
    out = set()
    comps = raw.get("components")
    for cname, table in (comps.items() if isinstance(comps, dict) else ()):
        if not (isinstance(table, dict) and "inherit" in table):
            continue
        flag = table.pop("inherit")
        where = f"component {cname!r}: inherit"
        if not isinstance(flag, bool):
            raise ModelError(f"must be true or false, got {flag!r}", file=fname, where=where)
        if not variant:
            raise ModelError("applies to a variant file only (one with [model] extends)", file=fname, where=where)
        if not flag:
            out.add(cname)
    return out


def _rebase_table_files(raw: dict, base_dir: Path, child_dir: Path) -> dict:
    """The base's component tables with their table files (``{ file = "x.csv" }``, relative to
    the base's directory) made relative to the extending file's directory, where loading reads them."""
    import os

    comps = raw.get("components")
    if not isinstance(comps, dict):
        return raw
    out = dict(raw)
    out["components"] = new = {}
    for cname, table in comps.items():
        if isinstance(table, dict):
            table = dict(table)
            for k, v in table.items():
                if isinstance(v, dict) and isinstance(v.get("file"), str) and not os.path.isabs(v["file"]):
                    table[k] = {**v, "file": os.path.relpath(base_dir / v["file"], child_dir)}
        new[cname] = table
    return out
