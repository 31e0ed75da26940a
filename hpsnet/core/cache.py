"""A small on-disk cache of derived results, keyed by model text and code version.

A derivation (symbolic assembly, code generation) is stored under the model's
content digest (the file and the files it extends, plus a variant's or a
reduction's changes) and ``sha256(source of hpsnet and of the component
libraries the model uses)``, so editing either re-derives, and nothing else does.
:func:`cached` is the one get-or-build-and-put sequence every derivation uses.  Entries are
pickles written atomically (temporary file + rename).  Location:
``$HPSNET_CACHE_DIR``, else ``$XDG_CACHE_HOME/hpsnet``, else ``~/.cache/hpsnet``;
``HPSNET_NO_CACHE=1`` disables it.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import pickle
import tempfile
from functools import lru_cache
from pathlib import Path


def cache_dir() -> Path:
    d = os.environ.get("HPSNET_CACHE_DIR")
    if d:
        return Path(d)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "hpsnet"


def enabled() -> bool:
    return os.environ.get("HPSNET_NO_CACHE", "") not in ("1", "true", "yes")


@lru_cache(maxsize=8)
def code_version(libraries: tuple[str, ...] = ("hpsnet.components",)) -> str:
    """Hash of the Python sources of hpsnet and the component libraries."""
    h = hashlib.sha256()
    roots = [Path(__file__).parent]
    for lib in libraries:
        try:
            spec = importlib.util.find_spec(lib)
        except (ImportError, ValueError):          # a missing parent package: the loader reports it
            spec = None
        if spec and spec.submodule_search_locations:
            roots.extend(Path(p) for p in spec.submodule_search_locations)
    for root in roots:
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def key(model_text: bytes, libraries: tuple[str, ...] = ("hpsnet.components",)) -> str:
    return key_for_digest(hashlib.sha256(model_text).hexdigest(), libraries)


def key_for_digest(digest: str, libraries: tuple[str, ...] = ("hpsnet.components",)) -> str:
    """The cache key of a model's content digest (hex) under the current code."""
    return digest[:24] + "-" + code_version(tuple(libraries))


def lookup(model, name: str):
    """The stored derivation ``name`` of ``model``, or ``None``."""
    return get(key_for_digest(model.digest, model.libraries), name)


def cached(model, name: str, build, *, use_cache: bool = True):
    """``build()``'s result for ``model``, through the cache: keyed on the model's content digest
    (the file, the files it extends, a variant's or reduction's changes) and the source of hpsnet
    and of every component library the model uses.  ``name`` tells the derivations of one model
    apart.  A hit is returned as it was stored; the caller sets run-time fields (the file name)."""
    k = key_for_digest(model.digest, model.libraries)
    if use_cache:
        hit = get(k, name)
        if hit is not None:
            return hit
    obj = build()
    if use_cache:
        put(k, name, obj)
    return obj


def get(k: str, name: str):
    if not enabled():
        return None
    f = cache_dir() / k / f"{name}.pkl"
    try:
        with open(f, "rb") as fh:
            return pickle.load(fh)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
        return None


def put(k: str, name: str, obj) -> None:
    if not enabled():
        return
    put_bytes(cache_dir() / k / f"{name}.pkl", pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


def put_bytes(path: Path, data: bytes) -> None:
    """Write a cache file atomically (temporary file + rename); a cache that cannot be written is not an error."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
        tmp = None
    except OSError:
        pass
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
