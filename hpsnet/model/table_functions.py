"""The sympy side of lookup tables (:mod:`hpsnet.core.tables`): module-level Function classes.

A table appears in equations as an application of one of these classes; the table is named by
its key (a ``sympy.core.symbol.Str``: no free symbol), so expressions pickle (the cached
derivations) and differentiate:

* ``TableFn(key, nu, x)``: d^nu N/dx^nu (x) of a 1-D table; d/dx -> ``TableFn(key, nu + 1, x)``;
* ``TableFn2(key, nux, nuy, x, y)``: the partial derivatives of a 2-D table;
* ``TableRecipIntegral(key, x)``: G(x) = ∫_0^x dξ/N(ξ); d/dx -> 1/N(x);
* ``TableRecipIntegralInverse(key, phi)``: G⁻¹(phi); d/dphi -> N(G⁻¹(phi)).

Generated code calls ``_tables[key].ev(x, nu)`` (and ``ev2``, ``recip_integral``,
``recip_integral_inverse``), ``_tables`` being the mapping :func:`hpsnet.assembly.codegen.compile_source`
provides.  ``hpsnet equations`` prints ``gear.ratio(x)``, ``gear.ratio'(x)``, ``∫1/gear.ratio(x)``.

A component sees a table parameter as a :class:`TableHandle` (``self.ratio(x)``); a table
parameter given as a plain number is a :class:`ConstantHandle` (a model symbol).
"""
from __future__ import annotations

import sympy as sp
from sympy.core.function import ArgumentIndexError
from sympy.core.symbol import Str

from hpsnet.core.tables import Table, registered


def _table(key) -> Table | None:
    return registered(str(key))


def _shown(key) -> str:
    return str(key).split("#", 1)[0]


def _num(e):
    """A Python float of a numeric sympy expression, else None."""
    try:
        if e.is_number:
            v = complex(e.evalf())
            return v.real
    except (TypeError, ValueError):
        pass
    return None


def _primes(n: int) -> str:
    return "'" * n if n <= 3 else f"^({n})"


class _TableBase(sp.Function):
    is_real = True

    def _latex(self, printer):
        text = self._sympystr(printer)
        head, _, rest = text.partition("(")
        return r"\operatorname{%s}\left(%s\right)" % (head.replace("_", r"\_"), rest[:-1])

    def _numpycode(self, printer):
        return self._pythoncode(printer)

    def _eval_is_finite(self):
        return True


class TableFn(_TableBase):
    """d^nu N / dx^nu (x) of a 1-D table: args ``(Str key, Integer nu, x)``."""

    nargs = 3

    def _eval_derivative(self, s):
        key, nu, x = self.args
        dx = x.diff(s)
        return TableFn(key, nu + 1, x) * dx if dx != 0 else sp.S.Zero

    def fdiff(self, argindex=3):
        if argindex != 3:
            raise ArgumentIndexError(self, argindex)
        key, nu, x = self.args
        return TableFn(key, nu + 1, x)

    def _eval_evalf(self, prec):
        key, nu, x = self.args
        t, v = _table(key), _num(x)
        if t is None or v is None:
            return None
        return sp.Float(t.ev(v, int(nu)), prec)

    def _sympystr(self, printer):
        key, nu, x = self.args
        return f"{_shown(key)}{_primes(int(nu))}({printer._print(x)})"

    def _pythoncode(self, printer):
        key, nu, x = self.args
        return f"_tables[{str(key)!r}].ev({printer._print(x)}, {int(nu)})"


class TableFn2(_TableBase):
    """∂^(nux+nuy) N / ∂x^nux ∂x2^nuy of a 2-D table: args ``(Str key, nux, nuy, x, y)``."""

    nargs = 5

    def _eval_derivative(self, s):
        key, nx, ny, x, y = self.args
        out = sp.S.Zero
        dx, dy = x.diff(s), y.diff(s)
        if dx != 0:
            out += TableFn2(key, nx + 1, ny, x, y) * dx
        if dy != 0:
            out += TableFn2(key, nx, ny + 1, x, y) * dy
        return out

    def fdiff(self, argindex=4):
        key, nx, ny, x, y = self.args
        if argindex == 4:
            return TableFn2(key, nx + 1, ny, x, y)
        if argindex == 5:
            return TableFn2(key, nx, ny + 1, x, y)
        raise ArgumentIndexError(self, argindex)

    def _eval_evalf(self, prec):
        key, nx, ny, x, y = self.args
        t, vx, vy = _table(key), _num(x), _num(y)
        if t is None or vx is None or vy is None:
            return None
        return sp.Float(t.ev2(vx, vy, int(nx), int(ny)), prec)

    def _sympystr(self, printer):
        key, nx, ny, x, y = self.args
        d = "" if (nx, ny) == (0, 0) else "_" + "x" * int(nx) + "y" * int(ny)
        return f"{_shown(key)}{d}({printer._print(x)}, {printer._print(y)})"

    def _pythoncode(self, printer):
        key, nx, ny, x, y = self.args
        return f"_tables[{str(key)!r}].ev2({printer._print(x)}, {printer._print(y)}, {int(nx)}, {int(ny)})"


class TableRecipIntegral(_TableBase):
    """G(x) = ∫_0^x dξ / N(ξ) of a 1-D table: args ``(Str key, x)``; G'(x) = 1/N(x)."""

    nargs = 2

    def _eval_derivative(self, s):
        key, x = self.args
        dx = x.diff(s)
        return dx / TableFn(key, sp.S.Zero, x) if dx != 0 else sp.S.Zero

    def fdiff(self, argindex=2):
        if argindex != 2:
            raise ArgumentIndexError(self, argindex)
        key, x = self.args
        return 1 / TableFn(key, sp.S.Zero, x)

    def _eval_evalf(self, prec):
        key, x = self.args
        t, v = _table(key), _num(x)
        if t is None or v is None:
            return None
        return sp.Float(t.recip_integral(v), prec)

    def _sympystr(self, printer):
        key, x = self.args
        return f"int(1/{_shown(key)})({printer._print(x)})"

    def _pythoncode(self, printer):
        key, x = self.args
        return f"_tables[{str(key)!r}].recip_integral({printer._print(x)})"


class TableRecipIntegralInverse(_TableBase):
    """G⁻¹(phi) for G = ∫_0^x dξ / N(ξ) of a 1-D table: args ``(Str key, phi)``; d/dphi = N(G⁻¹(phi))."""

    nargs = 2

    def _eval_derivative(self, s):
        key, phi = self.args
        d = phi.diff(s)
        return TableFn(key, sp.S.Zero, self) * d if d != 0 else sp.S.Zero

    def fdiff(self, argindex=2):
        if argindex != 2:
            raise ArgumentIndexError(self, argindex)
        key, _ = self.args
        return TableFn(key, sp.S.Zero, self)

    def _eval_evalf(self, prec):
        key, phi = self.args
        t, v = _table(key), _num(phi)
        if t is None or v is None:
            return None
        return sp.Float(t.recip_integral_inverse(v), prec)

    def _sympystr(self, printer):
        key, phi = self.args
        return f"inv_int(1/{_shown(key)})({printer._print(phi)})"

    def _pythoncode(self, printer):
        key, phi = self.args
        return f"_tables[{str(key)!r}].recip_integral_inverse({printer._print(phi)})"


TABLE_FUNCTIONS = (TableFn, TableFn2, TableRecipIntegral, TableRecipIntegralInverse)


# =========================================================================== component side
def _expr(a):
    """A table's argument as a sympy expression: numbers and expressions only (``strict``: a string is
    refused, never parsed -- component code passes potentials, not text from a model file)."""
    return sp.sympify(a, strict=True)


class TableHandle:
    """What ``self.<param>`` is for a table parameter while ``equations`` run: call it with sympy
    expressions (SI) -- ``self.ratio(x)``, ``self.area(twist, speed)``."""

    def __init__(self, table: Table):
        self.table = table
        self.key = Str(table.key)
        self.name = table.name
        self.ndim = table.ndim

    def __call__(self, *args):
        if len(args) != self.ndim:
            raise TypeError(f"table {self.name} takes {self.ndim} argument(s), got {len(args)}")
        args = [_expr(a) for a in args]
        if self.ndim == 1:
            return TableFn(self.key, sp.S.Zero, args[0])
        return TableFn2(self.key, sp.S.Zero, sp.S.Zero, args[0], args[1])

    def derivative(self, *nu):
        """``self.ratio.derivative(1)(x)`` = N'(x) (2-D: ``derivative(1, 0)``)."""
        def f(*args):
            e = self(*args)
            return TableFn(self.key, sp.Integer(nu[0]), e.args[2]) if self.ndim == 1 else \
                TableFn2(self.key, sp.Integer(nu[0]), sp.Integer(nu[1]), *e.args[3:])
        return f

    def _recip(self, reciprocal: bool, what: str):
        if self.ndim != 1:
            from hpsnet.core.errors import ModelError

            raise ModelError(f"{what} is defined for 1-D tables only", where=f"table {self.name}")
        if not reciprocal:
            raise NotImplementedError("only the integral of the reciprocal (reciprocal=True) is implemented")
        self.table._recip_prep()           # checks (no zero of N) when the equations are written

    def integral(self, reciprocal: bool = True):
        """``G = self.ratio.integral(reciprocal=True)``; ``G(x)`` = ∫_0^x dξ / N(ξ), G' = 1/N."""
        self._recip(reciprocal, "the integral")
        return lambda x: TableRecipIntegral(self.key, _expr(x))

    def inverse_integral(self, reciprocal: bool = True):
        """``H = self.ratio.inverse_integral(reciprocal=True)``; ``H(phi)`` = G⁻¹(phi), H' = N(H)."""
        self._recip(reciprocal, "the inverse integral")
        return lambda phi: TableRecipIntegralInverse(self.key, _expr(phi))

    def __repr__(self) -> str:
        return f"<table {self.name}>"


class ConstantHandle:
    """A table parameter given as a plain number: a constant table (its value a model symbol, or a
    number for a default)."""

    def __init__(self, value, name: str, ndim: int):
        self.value = value
        self.name = name
        self.ndim = ndim
        self.table = None

    def __call__(self, *args):
        if len(args) != self.ndim:
            raise TypeError(f"table {self.name} takes {self.ndim} argument(s), got {len(args)}")
        return self.value

    def derivative(self, *nu):
        return lambda *args: self.value if not any(nu) else sp.S.Zero

    def integral(self, reciprocal: bool = True):
        if not reciprocal:
            raise NotImplementedError("only the integral of the reciprocal (reciprocal=True) is implemented")
        return lambda x: _expr(x) / self.value

    def inverse_integral(self, reciprocal: bool = True):
        if not reciprocal:
            raise NotImplementedError("only the integral of the reciprocal (reciprocal=True) is implemented")
        return lambda phi: _expr(phi) * self.value

    def __repr__(self) -> str:
        return f"<constant table {self.name} = {self.value}>"
