"""Reading model files: bytes to TOML tables, ``[model] extends`` resolved.

A variant file (``[model] extends = "base.toml"``, relative to the file) overrides its
base's tables key by key; :func:`resolve_extends` returns the merged table and the texts of
the file and its ancestors (their joined bytes are the model's content digest).  Nothing is
evaluated: TOML is data.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from .errors import ModelError


def read_text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ModelError("no such model file", file=str(path)) from None
    except OSError as exc:
        raise ModelError(f"cannot read: {exc.strerror}", file=str(path)) from None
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
    merged = merge_tables(base_raw, raw)
    merged["model"] = dict(merged.get("model", {}))
    merged["model"].pop("extends", None)
    return merged, texts + [text]
