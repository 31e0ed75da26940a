"""Plain-text tables and JSON output shared by the CLI commands."""
from __future__ import annotations

import json
import math
import os
import sys
import tempfile


def table(headers: list[str], rows: list[list], *, title: str | None = None) -> str:
    cells = [[_fmt(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    # numbers right-aligned, text left-aligned (the first column is always a label)
    numeric = [i > 0 and all(isinstance(r[i], (int, float)) for r in rows) for i in range(len(headers))]
    out = []
    if title:
        out.append(title)
    out.append("  ".join(h.rjust(w) if num else h.ljust(w) for h, w, num in zip(headers, widths, numeric)).rstrip())
    out.append("  ".join("-" * w for w in widths))
    for r in cells:
        out.append("  ".join(c.rjust(w) if num else c.ljust(w) for c, w, num in zip(r, widths, numeric)).rstrip())
    return "\n".join(out)


def _fmt(c) -> str:
    if isinstance(c, float):
        if c == 0:
            return "0"
        if math.isnan(c):
            return "nan"
        a = abs(c)
        return f"{c:.6g}" if 1e-3 <= a < 1e6 else f"{c:.4e}"
    return str(c)


def dump_json(obj, fh=None) -> None:
    fh = fh or sys.stdout
    json.dump(obj, fh, indent=2, allow_nan=False, default=_default)
    fh.write("\n")


def _default(o):
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def atomic_write(path: str, data: bytes | str) -> None:
    """Write a file so that it is either complete or absent (temp file + rename)."""
    d = os.path.dirname(os.path.abspath(path)) or "."
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".hpsnet.", suffix=os.path.splitext(path)[1])
    try:
        with os.fdopen(fd, "wb" if isinstance(data, bytes) else "w") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
