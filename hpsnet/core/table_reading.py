"""Reading a model file's lookup-table entry: inline arrays or a CSV file next to the model, units
converted to SI with pint, every problem a one-line :class:`~hpsnet.core.errors.ModelError` naming the
file and the parameter (see :func:`from_spec`)."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .errors import ModelError
from .tables import EXTRAPOLATIONS, INTERPOLATIONS_1D, INTERPOLATIONS_2D, Table

KEYS_1D = {"x", "y", "x_unit", "unit", "interpolation", "extrapolation", "file", "description"}
KEYS_2D = KEYS_1D | {"x2", "x2_unit"}


def _convert(values, given_unit: str | None, si_unit: str, what: str, error):
    """Array ``values`` in ``given_unit`` as SI magnitudes of ``si_unit`` (pint; dimension checked)."""
    arr = np.asarray(values, dtype=float)
    if given_unit is None or given_unit.strip() == si_unit.strip():
        return arr
    if not isinstance(given_unit, str):
        raise error(f"{what} must be a unit string, got {given_unit!r}")
    from .quantity_text import check_quantity_text
    from .units import registry, unit_quantity

    check_quantity_text(given_unit, what=what)
    ureg = registry()
    try:
        q = ureg.Quantity(arr, given_unit.strip() or "dimensionless")
    except Exception as exc:
        raise error(f"{what} = {given_unit!r} is not a unit ({exc})") from None
    target = unit_quantity(si_unit)
    if q.dimensionality != target.dimensionality:
        raise error(f"{what} = {given_unit!r} has dimension {q.dimensionality}, expected {si_unit!r} "
                    f"({target.dimensionality})")
    try:
        out = np.asarray(q.to_base_units().magnitude, float) / float(target.to_base_units().magnitude)
    except Exception as exc:
        raise error(f"{what} = {given_unit!r}: cannot convert ({exc})") from None
    return out


def _numbers(seq, what: str, error, *, nested: bool = False):
    """A TOML array of numbers (or of arrays of numbers) as floats, with a one-line error otherwise."""
    if not isinstance(seq, list):
        raise error(f"{what} must be an array of numbers, got {type(seq).__name__}")
    out = []
    for i, v in enumerate(seq):
        if nested:
            out.append(_numbers(v, f"{what}[{i}]", error))
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise error(f"{what}[{i}] = {v!r} is not a number")
        try:
            out.append(float(v))
        except OverflowError:
            raise error(f"{what}[{i}] is not a finite number") from None
    return out


def _read_csv(path: Path, shown: str, ndim: int, error):
    """(axes, values) of a CSV table: 1-D two columns x, y (an optional header row of labels);
    2-D the first row the x2 axis after a label cell, the first column the x axis.  ``#`` lines
    are comments."""
    from .files import read_bytes

    try:
        text = read_bytes(path).decode("utf-8-sig")
    except FileNotFoundError:
        raise error(f"table file {shown!r} does not exist") from None
    except IsADirectoryError:
        raise error(f"table file {shown!r} is a directory") from None
    except OSError as exc:
        raise error(f"cannot read table file {shown!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise error(f"table file {shown!r} is not UTF-8 text") from None
    rows = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), 1):
        cells = [c.strip() for c in row]
        if not cells or all(c == "" for c in cells) or cells[0].startswith("#"):
            continue
        rows.append((lineno, cells))
    if not rows:
        raise error(f"table file {shown!r} has no rows")

    def num(lineno, col, cell):
        try:
            v = float(cell)
        except ValueError:
            raise error(f"{shown} line {lineno}, column {col}: {cell!r} is not a number") from None
        return v

    def is_num(cell):
        try:
            float(cell)
            return True
        except ValueError:
            return False

    if ndim == 1:
        if not any(is_num(c) for c in rows[0][1]):
            rows = rows[1:]            # a header row of labels
        xs, ys = [], []
        for lineno, cells in rows:
            if len(cells) != 2:
                raise error(f"{shown} line {lineno}: expected 2 columns (x, y), got {len(cells)}")
            xs.append(num(lineno, 1, cells[0]))
            ys.append(num(lineno, 2, cells[1]))
        return [xs], ys
    lineno, head = rows[0]
    x2 = [num(lineno, k + 2, c) for k, c in enumerate(head[1:])]
    xs, vals = [], []
    for lineno, cells in rows[1:]:
        if len(cells) != len(head):
            raise error(f"{shown} line {lineno}: expected {len(head)} columns (x and {len(x2)} values), got {len(cells)}")
        xs.append(num(lineno, 1, cells[0]))
        vals.append([num(lineno, k + 2, c) for k, c in enumerate(cells[1:])])
    return [xs, x2], vals


def table_files(spec) -> list[str]:
    """The CSV file a table entry names (``[]`` for an inline table)."""
    if isinstance(spec, dict) and isinstance(spec.get("file"), str):
        return [spec["file"]]
    return []


def from_spec(spec: dict, *, name: str, axis_units: tuple, unit: str, base_dir: Path, file: str | None,
              where: str) -> Table:
    """A :class:`Table` from a model-file entry (inline arrays or ``file = "....csv"``).

    ``axis_units``/``unit``: the SI units the component declares; ``x_unit``, ``x2_unit`` and
    ``unit`` in the entry say what the numbers are in (default: those SI units).  Every problem
    is a one-line :class:`ModelError` at ``file``/``where``.
    """
    ndim = len(axis_units)

    def error(msg):
        return ModelError(msg, file=file, where=where)

    allowed = KEYS_1D if ndim == 1 else KEYS_2D
    for k in spec:
        if k not in allowed:
            from .names import suggest

            extra = " (x2 and x2_unit are for a 2-D table; this parameter is a 1-D table)" if k in KEYS_2D else ""
            raise error(f"unknown table key {k!r}{suggest(k, allowed)}{extra}; keys: {', '.join(sorted(allowed))}")
    for k in ("interpolation", "extrapolation", "x_unit", "x2_unit", "unit", "file", "description"):
        if k in spec and not isinstance(spec[k], str):
            raise error(f"table key {k!r} must be a string, got {spec[k]!r}")
    interp = spec.get("interpolation", "linear")
    allowed_i = INTERPOLATIONS_1D if ndim == 1 else INTERPOLATIONS_2D
    if interp not in allowed_i:
        raise error(f"unknown interpolation {interp!r} for a {ndim}-D table; one of {', '.join(allowed_i)}")
    extrap = spec.get("extrapolation", "hold")
    if extrap not in EXTRAPOLATIONS:
        raise error(f"unknown extrapolation {extrap!r}; one of {', '.join(EXTRAPOLATIONS)}")
    axis_keys = ["x", "x2"][:ndim]
    source = file or ""
    if "file" in spec:
        both = [k for k in axis_keys + ["y"] if k in spec]
        if both:
            raise error(f"give the table either as file = ... or inline ({', '.join(axis_keys)}, y), not both ({', '.join(both)})")
        rel = spec["file"]
        path = (base_dir / rel)
        axes, values = _read_csv(path, rel, ndim, error)
        source = str(path)
    else:
        missing = [k for k in axis_keys + ["y"] if k not in spec]
        if missing:
            need = "x, x2 and y" if ndim == 2 else "x and y"
            raise error(f"a {ndim}-D table needs {need} (or file = \"....csv\"); missing {', '.join(missing)}")
        axes = [_numbers(spec[k], k, error) for k in axis_keys]
        values = _numbers(spec["y"], "y", error, nested=(ndim == 2))
        if ndim == 2:
            lens = {len(r) for r in values}
            if len(values) != len(axes[0]) or lens != {len(axes[1])}:
                raise error(f"sizes do not match: y must have {len(axes[0])} rows (len(x)) of {len(axes[1])} values "
                            f"(len(x2)), got {len(values)} rows of {', '.join(str(n) for n in sorted(lens)) or '0'}")
    if ndim == 1 and len(values) != len(axes[0]):
        raise error(f"sizes do not match: {len(axes[0])} x values, {len(values)} y values")
    unit_keys = ["x_unit", "x2_unit"][:ndim]
    axes_si = [_convert(a, spec.get(uk), au, uk, error) for a, uk, au in zip(axes, unit_keys, axis_units)]
    values_si = _convert(values, spec.get("unit"), unit, "unit", error)
    try:
        return Table(name, axes_si, values_si, interpolation=interp, extrapolation=extrap,
                     axis_units=axis_units, unit=unit, source=source, where=where)
    except ModelError as exc:
        raise ModelError(exc.message, file=file, where=where) from None


def check_values(values, what: str, error):
    """Magnitudes within what hpsnet computes with (as for plain parameters)."""
    from .units import MAX_MAGNITUDE, MIN_MAGNITUDE

    a = np.abs(np.asarray(values, float))
    bad = (a > MAX_MAGNITUDE) | ((a > 0) & (a < MIN_MAGNITUDE))
    if bad.any():
        raise error(f"{what} has a value outside the magnitudes hpsnet computes with "
                    f"({MIN_MAGNITUDE:g} to {MAX_MAGNITUDE:g}, or 0)")
