"""Plain-text tables and JSON output shared by the CLI commands."""
from __future__ import annotations

import json
import math
import os
import stat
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


#: the image formats every ``--plot`` / ``--map`` writes (matplotlib's, by the file's extension)
PLOT_FORMATS = ("png", "pdf", "svg")


def _extension(path: str) -> str:
    base = os.path.basename(path)
    return base.rsplit(".", 1)[-1].lower() if "." in base.strip(".") else ""


def check_output(path, formats=(), *, option: str = "--out") -> str:
    """Check an output file before any work starts; returns its format (the extension, lower case).

    The path names a file (not an existing directory, not a device), its extension is one of
    ``formats`` (empty: any), and its directory exists, is a directory and is writable (probed by
    creating and removing a temporary file there).  Anything wrong: a one-line
    :class:`~hpsnet.core.errors.ModelError` naming ``option``.
    """
    from .errors import ModelError

    path = os.fspath(path)
    if not path or not path.strip():
        raise ModelError("the output path is empty", where=option)
    if "\0" in path:
        raise ModelError(f"{path!r} is not a valid path", where=option)
    ext = _extension(path)
    d = path
    if formats and ext not in formats:
        listed = ", ".join(formats)
        got = f"'.{ext}'" if ext else "no extension"
        raise ModelError(f"{path!r}: unknown output format ({got}); this option writes {listed}", where=option)
    try:
        if os.path.isdir(path):
            raise ModelError(f"{path!r} is a directory; give a file name", where=option)
        if os.path.lexists(path) and not os.path.isfile(path):
            raise ModelError(f"{path!r} exists and is not a regular file", where=option)
        d = os.path.dirname(os.path.abspath(path))
        if not os.path.exists(d):
            raise ModelError(f"{path!r}: the directory {d!r} does not exist", where=option)
        if not os.path.isdir(d):
            raise ModelError(f"{path!r}: {_first_file(d)!r} is a file, not a directory", where=option)
        fd, probe = tempfile.mkstemp(dir=d, prefix=".hpsnet-probe.")
        os.close(fd)
        os.unlink(probe)
    except ModelError:
        raise
    except OSError as exc:
        raise ModelError(f"{path!r}: cannot create a file in {d!r}: {exc.strerror or exc}", where=option) from None
    except ValueError as exc:          # e.g. an embedded NUL byte
        raise ModelError(f"{path!r} is not a valid path ({exc})", where=option) from None
    return ext


def check_output_dir(path, *, option: str = "--out") -> None:
    """Check an output directory before any work starts: an existing directory, or one that can be
    created (its nearest existing ancestor is a writable directory)."""
    from .errors import ModelError

    path = os.fspath(path)
    if not path or not path.strip():
        raise ModelError("the output directory is empty", where=option)
    d = path
    try:
        d = os.path.abspath(path)
        if os.path.exists(d) and not os.path.isdir(d):
            raise ModelError(f"{path!r} exists and is not a directory", where=option)
        while not os.path.exists(d):
            d = os.path.dirname(d)
        if not os.path.isdir(d):
            raise ModelError(f"{path!r}: {d!r} is a file, not a directory", where=option)
        fd, probe = tempfile.mkstemp(dir=d, prefix=".hpsnet-probe.")
        os.close(fd)
        os.unlink(probe)
    except ModelError:
        raise
    except OSError as exc:
        raise ModelError(f"{path!r}: cannot create a file in {d!r}: {exc.strerror or exc}", where=option) from None
    except ValueError as exc:
        raise ModelError(f"{path!r} is not a valid path ({exc})", where=option) from None


def _first_file(d: str) -> str:
    """The ancestor of ``d`` (or ``d``) that exists as a non-directory."""
    while d and not os.path.exists(d):
        d = os.path.dirname(d)
    return d


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class AtomicFile:
    """An output file that is either complete or absent: a temporary file in the target's directory
    (``fd``, open for writing; missing parent directories created), made the file by :meth:`commit`
    (``os.replace``) or removed by :meth:`abort`.  It has the mode a plain ``open`` would give
    (0o666 minus the umask; an existing file keeps its mode).  Any OS error is a one-line
    :class:`~hpsnet.core.errors.ModelError` naming the path (the temporary file removed)."""

    def __init__(self, path, *, option: str | None = None):
        self.path, self.option = os.fspath(path), option
        self.target = os.path.realpath(self.path) if os.path.islink(self.path) else self.path
        self.tmp, self.fd = None, None
        try:
            if os.path.isdir(self.target):
                raise IsADirectoryError(21, "Is a directory")
            d = os.path.dirname(os.path.abspath(self.target)) or "."
            os.makedirs(d, exist_ok=True)
            try:
                mode = stat.S_IMODE(os.stat(self.target).st_mode)
            except FileNotFoundError:
                mode = 0o666 & ~_umask()
            self.fd, self.tmp = tempfile.mkstemp(dir=d, prefix=".hpsnet.", suffix=os.path.splitext(self.target)[1])
            os.fchmod(self.fd, mode)
        except OSError as exc:
            if self.fd is not None:
                os.close(self.fd)
            self.abort()
            raise self.error(exc) from None

    def error(self, exc):
        from .errors import ModelError

        text = exc if isinstance(exc, str) else (exc.strerror or str(exc))
        return ModelError(f"cannot write {self.path!r}: {text}", where=self.option)

    def commit(self) -> None:
        """Make the written temporary file the target (``fd`` must be closed)."""
        try:
            os.replace(self.tmp, self.target)
            self.tmp = None
        except OSError as exc:
            self.abort()
            raise self.error(exc) from None

    def abort(self) -> None:
        if self.tmp is not None:
            try:
                os.unlink(self.tmp)
            except OSError:
                pass
            self.tmp = None


def atomic_write(path: str, data: bytes | str, *, option: str | None = None) -> None:
    """The one writer of every output file: either complete or absent (:class:`AtomicFile`)."""
    out = AtomicFile(path, option=option)
    try:
        with os.fdopen(out.fd, "wb" if isinstance(data, bytes) else "w",
                       **({} if isinstance(data, bytes) else {"encoding": "utf-8"})) as fh:
            fh.write(data)
    except OSError as exc:
        out.abort()
        raise out.error(exc) from None
    except BaseException:
        out.abort()
        raise
    out.commit()
