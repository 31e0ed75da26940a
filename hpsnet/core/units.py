"""Units: parsing parameter values with pint and checking their dimension.

A parameter value in a model file is a bare number (meaning SI), a string
with a unit (``"0.03 kg*m^2"``, ``"1.04e-4 m/deg"``), or the name of a
model-level parameter.  Values are converted to SI magnitudes.  Angles are
dimensionless in pint, so ``N*m/rad`` and ``N*m`` agree, while ``N/m`` given to
a rotational spring is rejected.
"""
from __future__ import annotations

import math
from functools import lru_cache

from .errors import ModelError
from .quantity_text import check_quantity_text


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


#: the largest and the smallest non-zero SI magnitude a value may have.  Beyond them a double-precision
#: analysis loses all precision (a product of two such values over- or underflows, an eigenproblem
#: mixing 1e300 and 1e-300 has no correct digit), so they are refused where the file is read.
MAX_MAGNITUDE = 1e200
MIN_MAGNITUDE = 1e-200


def check_finite(value: float, *, what: str | None, text=None) -> float:
    """``value`` if it is finite and 0 or of magnitude within [MIN_MAGNITUDE, MAX_MAGNITUDE];
    else a :class:`ModelError` naming ``what`` (``text``: the value as written)."""
    shown = repr(text[:60] + "..." if len(text) > 60 else text) if isinstance(text, str) else f"{value:.6g}"
    if not math.isfinite(value):
        raise ModelError(f"{shown} is not a finite number", where=what)
    a = abs(value)
    if a > MAX_MAGNITUDE or 0 < a < MIN_MAGNITUDE:
        si = f" is {value:.4g} in SI," if isinstance(text, str) else " is"
        raise ModelError(f"{shown}{si} outside the magnitudes hpsnet computes with "
                         f"({MIN_MAGNITUDE:g} to {MAX_MAGNITUDE:g}, or 0)", where=what)
    return value


def to_si(value, unit: str, *, what: str) -> float:
    """Convert ``value`` (number or string with unit) to the SI magnitude of ``unit``.

    Raises :class:`ModelError` naming ``what`` if the value does not parse, has the wrong
    dimension, or is not finite or beyond the magnitudes of :func:`check_finite`.
    """
    if isinstance(value, bool):
        raise ModelError(f"expected a number with unit {unit!r}, got a boolean", where=what)
    if isinstance(value, (int, float)):
        try:
            v = float(value)
        except OverflowError:                  # a TOML integer beyond the float range
            raise ModelError(f"an integer of {len(str(abs(value)))} digits is not a finite number", where=what) from None
        return check_finite(v, what=what, text=value)
    if not isinstance(value, str):
        raise ModelError(f"expected a number or a string with a unit, got {type(value).__name__}", where=what)
    # pint runs no code, but it computes 9**9**9 exactly and some of its patterns are quadratic in the length
    check_quantity_text(value, what=what)
    import pint

    ureg = registry()
    try:
        q = ureg.Quantity(value.strip())
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError) as exc:
        raise ModelError(f"cannot read {value!r} as a quantity: {exc}", where=what) from None
    except Exception as exc:  # pint raises a variety of errors on garbage
        raise ModelError(f"cannot read {value!r} as a quantity ({exc})", where=what) from None
    target = unit_quantity(unit)
    try:
        if not isinstance(q, ureg.Quantity):
            q = ureg.Quantity(float(q), "dimensionless")
        mag = q.magnitude
        if not isinstance(mag, (int, float)) or isinstance(mag, bool):
            raise ModelError(f"cannot read {value!r} as a quantity (its magnitude is not a number)", where=what)
        check_finite(float(mag), what=what, text=value)
        if q.dimensionality != target.dimensionality:
            raise ModelError(
                f"{value!r} has dimension {q.dimensionality}, expected {unit!r} ({target.dimensionality})",
                where=what,
            )
        si = q.to_base_units().magnitude
        base = target.to_base_units().magnitude  # e.g. deg-based target units (not used today)
        out = float(si / base)
    except ModelError:
        raise
    except Exception as exc:  # overflow in a conversion, a complex magnitude, ...
        raise ModelError(f"cannot read {value!r} as a quantity ({exc})", where=what) from None
    return check_finite(out, what=what, text=value)


def quantity_si(value, *, what: str) -> tuple[float, str]:
    """``(SI magnitude, unit)`` of a value whose unit is its own (a ``[parameters]`` entry no component
    binds): a bare number is SI with no known unit (``""``); a quantity string is converted to SI base
    units -- the unit returned is the text's own when it is coherent SI (``"2 N*m"`` -> ``(2.0, "N * m")``),
    else the base units (``"1200 rpm"`` -> ``(125.66..., "rad / s")``).  Errors as :func:`to_si`."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ModelError(f"expected a quantity (a string with a unit) or a number (SI), got {type(value).__name__} "
                         f"{value!r}"[:200], where=what)
    if not isinstance(value, str):
        return to_si(value, "", what=what), ""
    check_quantity_text(value, what=what)
    ureg = registry()
    try:
        q = ureg.Quantity(value.strip())
        unit = "" if not isinstance(q, ureg.Quantity) else f"{q.units:~}"
        base = unit_quantity(unit).to_base_units() if unit else None
    except Exception as exc:  # pint raises a variety of errors on garbage
        raise ModelError(f"cannot read {value!r} as a quantity ({exc})", where=what) from None
    if base is not None and base.magnitude != 1.0:
        unit = f"{base.units:~}"
    return to_si(value, unit, what=what), unit
