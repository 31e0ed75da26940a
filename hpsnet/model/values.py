"""How a loaded model holds its parameters: the binding of each component parameter
(:class:`ParamValue`) and a component's read-only view of the model's single value store
(:class:`ComponentValues`)."""
from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
IDENT_DOTTED = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class ParamValue:
    """How a component parameter is bound after loading -- never its value twice.

    ``symbol``: the name of the model symbol it is (``"K_B"``, ``"torsion_bar.k"``,
    ``"fluid.density"``), whose SI value lives only in ``Model.symbols``;
    ``constant``: the SI value of a default the file does not give (not a symbol);
    ``expr``: the text of an expression of t (sources); ``table``: the key of a lookup table in
    ``Model.tables`` (``"gear.ratio"``).  Exactly one is set.  ``of``: for a parameter that is
    not declared a table but is given as one, the names of its arguments (model parameters, or
    ``t`` for a source's expression).
    """

    symbol: str | None
    constant: float | None = None
    expr: str | None = None
    table: str | None = None
    of: tuple | None = None


class ComponentValues(Mapping):
    """A component's parameter values and options, read through the model's single store.

    ``comp.values["k"]`` is ``Model.symbols[symbol]`` for a given parameter, the default for
    an omitted one, ``None`` for an expression; options are held here (they are no symbols).
    """

    def __init__(self, symbols: dict, params: dict, options: dict, tables: dict | None = None):
        self._symbols, self._params, self._options = symbols, params, options
        self._tables = tables if tables is not None else {}

    def __getitem__(self, key):
        if key in self._options:
            return self._options[key]
        pv = self._params[key]
        if pv.symbol is not None:
            return self._symbols[pv.symbol]
        if pv.of and "t" not in pv.of:          # a table of model parameters: its value at theirs
            return float(self._tables[pv.table](*[self._symbols[n] for n in pv.of]))
        return pv.constant

    def __iter__(self):
        yield from self._params
        yield from (k for k in self._options if k not in self._params)

    def __len__(self):
        return len(self._params) + len([k for k in self._options if k not in self._params])
