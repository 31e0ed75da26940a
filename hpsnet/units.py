"""Units: parsing parameter values with pint and checking their dimension.

A parameter value in a model file is a bare number (meaning SI), a string
with a unit (``"0.03 kg*m^2"``, ``"1.04e-4 m/deg"``), or the name of a
model-level parameter.  Values are converted to SI magnitudes.  Angles are
dimensionless in pint, so ``N*m/rad`` and ``N*m`` agree, while ``N/m`` given to
a rotational spring is rejected.
"""
from __future__ import annotations

from functools import lru_cache

from .errors import ModelError


@lru_cache(maxsize=1)
def registry():
    import pint

    # cache_folder: pint caches its parsed definition files (1.2 s -> ~0.1 s per start)
    try:
        ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True, cache_folder=":auto:")
    except Exception:  # an unwritable cache folder must not stop us
        ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    return ureg


@lru_cache(maxsize=256)
def unit_quantity(spec: str):
    """One ``spec`` (``""``: dimensionless) as a pint Quantity, e.g. to compare dimensions."""
    ureg = registry()
    return ureg.Quantity(1.0, spec if spec else "dimensionless")


def dimension_text(spec: str) -> str:
    q = unit_quantity(spec)
    d = q.dimensionality
    return str(d) if str(d) != "dimensionless" else "dimensionless"


def to_si(value, unit: str, *, what: str) -> float:
    """Convert ``value`` (number or string with unit) to the SI magnitude of ``unit``.

    Raises :class:`ModelError` naming ``what`` if the value does not parse or
    has the wrong dimension.
    """
    if isinstance(value, bool):
        raise ModelError(f"expected a number with unit {unit!r}, got a boolean", where=what)
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        raise ModelError(f"expected a number or a string with a unit, got {type(value).__name__}", where=what)
    import pint

    ureg = registry()
    try:
        q = ureg.Quantity(value.strip())
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError) as exc:
        raise ModelError(f"cannot read {value!r} as a quantity: {exc}", where=what) from None
    except Exception as exc:  # pint raises a variety of errors on garbage
        raise ModelError(f"cannot read {value!r} as a quantity ({exc})", where=what) from None
    target = unit_quantity(unit)
    if not isinstance(q, ureg.Quantity):
        q = ureg.Quantity(float(q), "dimensionless")
    if q.dimensionality != target.dimensionality:
        raise ModelError(
            f"{value!r} has dimension {q.dimensionality}, expected {unit!r} ({target.dimensionality})",
            where=what,
        )
    si = q.to_base_units().magnitude
    base = target.to_base_units().magnitude  # e.g. deg-based target units (not used today)
    return float(si / base)
