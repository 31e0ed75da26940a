"""Lookup tables given in a model file: loaded and checked (:func:`load_table`), the arguments of a
parameter given as a table that its component does not declare one (:func:`table_arguments`), and
the contents of the CSV files the tables name, for the model's digest (:func:`table_file_texts`)."""
from __future__ import annotations

import hashlib
from pathlib import Path

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest
from hpsnet.core.units import to_si, unit_quantity


def load_table(val: dict, key: str, axis_units: tuple, spec, fname: str, where: str):
    """The :class:`hpsnet.core.tables.Table` a parameter's TOML table gives, its values checked finite and
    within the parameter's bounds (one-line errors naming the file and the parameter)."""
    from hpsnet.core.table_reading import check_values, from_spec

    tab = from_spec(val, name=key, axis_units=axis_units, unit=spec.unit, base_dir=Path(fname).parent,
                    file=fname, where=where)
    try:
        check_values(tab.values, "y", lambda m: ModelError(m, file=fname, where=where))
        tab.check_bounds(positive=spec.positive, nonnegative=spec.nonnegative)
    except ModelError as exc:
        raise ModelError(exc.message, file=fname, where=where) from None
    return tab


def table_arguments(val: dict, spec, pname: str, store, where: str, pwhere: str) -> tuple[tuple, tuple]:
    """(argument names, SI axis units) of a parameter that is not declared a table but is given as
    one: ``of = "NAME"`` (or two names, a 2-D table) of ``[parameters]`` entries, or ``t`` (the
    default for a source's expression).  The model parameters an axis names become symbols of
    ``store`` (:class:`hpsnet.model.build.Store`) with the SI unit of the axis's ``x_unit``/``x2_unit``."""
    mparams_raw = store.mparams_raw
    of = val.get("of", "t" if spec.expression else None)
    if of is None:
        raise ModelError(f"a table for {pname!r} (not declared a table by its component) needs of = \"NAME\", the "
                         f"[parameters] entry it is a table of ({', '.join(mparams_raw) or 'the model has no [parameters]'})",
                         where=pwhere)
    names = [of] if isinstance(of, str) else of
    if not isinstance(names, list) or not 1 <= len(names) <= 2 or not all(isinstance(n, str) for n in names):
        raise ModelError(f"of must name one or two model parameters, got {of!r}", where=pwhere)
    axis_units = []
    for n, uk in zip(names, ("x_unit", "x2_unit")):
        n = n.strip()
        if n == "t":
            if not spec.expression:
                raise ModelError(f"{pname!r} is a constant parameter: a table of t is for a source's expression", where=pwhere)
            axis_units.append("s")
            continue
        if n not in mparams_raw:
            raise ModelError(f"of = {n!r} is not a model parameter{suggest(n, mparams_raw)}; [parameters]: "
                             f"{', '.join(mparams_raw) or 'none'}", where=pwhere)
        axis_units.append(_axis_symbol(val, n, uk, store, where, pwhere))
    return tuple(n.strip() for n in names), tuple(axis_units)


def _axis_symbol(val: dict, n: str, uk: str, store, where: str, pwhere: str) -> str:
    """The SI unit of the axis ``uk`` of a table of the model parameter ``n``, which becomes a symbol."""
    from hpsnet.core.units import registry

    xu = val.get(uk)
    if not isinstance(xu, str):
        raise ModelError(f"give {uk} = \"...\": the unit of the axis {n!r}", where=pwhere)
    try:
        q = unit_quantity(xu.strip())
        au = f"{q.to_base_units().units:~}"
        registry().Quantity(1.0, au)
    except Exception:
        raise ModelError(f"{uk} = {xu!r} is not a unit", where=pwhere) from None
    prev = store.model_param_unit.get(n)
    if prev and unit_quantity(prev[0]).dimensionality != unit_quantity(au).dimensionality:
        raise ModelError(f"model parameter {n!r} is used with unit {au!r} here and {prev[0]!r} by {prev[1]}", where=pwhere)
    if n not in store.symbols:
        store.symbols[n] = to_si(store.mparams_raw[n], au, what=f"{pwhere}: of = {n!r} (from [parameters])")
        store.symbol_units[n] = au
    store.model_param_unit.setdefault(n, (au, where))
    return au


def table_file_texts(components, base_dir: Path) -> list[str]:
    """The contents of the CSV files the component tables name (relative to ``base_dir``), for
    the model's digest: editing a table file re-derives.  A file that cannot be read contributes
    a marker (loading reports it)."""
    from hpsnet.core.files import read_bytes
    from hpsnet.core.table_reading import table_files

    out = []
    if not isinstance(components, dict):
        return out
    for cname, table in components.items():
        if not isinstance(table, dict):
            continue
        for pname, val in table.items():
            for rel in table_files(val):
                try:
                    data = read_bytes(base_dir / rel)
                    out.append(f"table {cname}.{pname} {rel}\0" + hashlib.sha256(data).hexdigest())
                except OSError:
                    out.append(f"table {cname}.{pname} {rel}\0unreadable")
    return out
