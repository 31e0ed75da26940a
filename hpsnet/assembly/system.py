"""Compiled (numeric) forms of a model, derived once and cached.

:func:`mechanical` returns a :class:`CompiledMechanical`: DOF names,
parameter names and SI values, and generated functions for M, C, K and their
derivatives with respect to every parameter.  On a warm cache it reads the
model from the cache (:func:`hpsnet.model.model.load`): no pint, no sympy.  The parameter values
are the model's (its single store); the compiled functions take them as a vector.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hpsnet.core import cache
from .codegen import GeneratedFunctions, generate
from hpsnet.core.errors import ModelError


@dataclass
class CompiledMechanical(GeneratedFunctions):
    file: str
    model_name: str
    dofs: list[str]
    kinds: list[str]
    names: list[str]                  # parameter names (symbols), model order
    values: np.ndarray                # SI values
    units: dict[str, str]
    sources: dict[str, str]           # generated code
    condensed: list[str] = field(default_factory=list)
    _fns: dict = field(default_factory=dict, repr=False, compare=False)

    def param_vector(self, values=None) -> np.ndarray:
        """The parameter vector: file values, updated from a dict or an array."""
        if values is None:
            return self.values
        if isinstance(values, dict):
            p = self.values.copy()
            for k, v in values.items():
                try:
                    p[self.names.index(k)] = v
                except ValueError:
                    raise ModelError(f"unknown parameter {k!r}; parameters: {', '.join(self.names)}", file=self.file) from None
            return p
        return np.asarray(values, dtype=float)

    def matrices(self, values=None):
        """(M, C, K) as numpy arrays at the file's (or given) parameter values."""
        return self._fn("mck")(self.param_vector(values))

    def derivatives(self, values=None):
        """(dM, dC, dK), each of shape (n_params, n, n): ∂/∂p_j of M, C, K."""
        return self._fn("dmck")(self.param_vector(values))

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ModelError(f"unknown parameter {name!r}; parameters: {', '.join(self.names)}", file=self.file) from None


def symbolic(path_or_model):
    """(Model, MechanicalSystem) -- the symbolic derivation, cached as a pickle."""
    from .mechanics import assemble
    from hpsnet.model.model import as_model

    model = as_model(path_or_model)
    return model, cache.cached(model, "mechanical-symbolic", lambda: assemble(model))


def mechanical(path_or_model, *, use_cache: bool = True) -> CompiledMechanical:
    """The compiled mechanical system of a model (a loaded Model or a file path; cached)."""
    from hpsnet.model.model import as_model

    model = as_model(path_or_model)

    def build():
        from .mechanics import assemble

        sysm = assemble(model)
        if use_cache:
            cache.cached(model, "mechanical-symbolic", lambda: sysm)
        return compile_mechanical(sysm, model.file, model.symbol_units)

    cm = cache.cached(model, "mechanical-compiled", build, use_cache=use_cache)
    cm.file = model.file
    cm.values = np.array([model.symbols[n] for n in cm.names], dtype=float)
    return cm


def compile_mechanical(sysm, file: str, units: dict[str, str]) -> CompiledMechanical:
    M, C, K = sysm.M, sysm.C, sysm.K
    params = sysm.params
    src = {"mck": generate("mck", params, [M, C, K])}
    from .symbolic import param_derivatives

    dM, dC, dK = (param_derivatives(X, params) for X in (M, C, K))
    if params:
        src["dmck"] = generate("dmck", params, [dM, dC, dK])
    else:
        src["dmck"] = "def dmck(p):\n    import numpy\n    return (numpy.zeros((0,%d,%d)),)*3\n" % (M.shape[0], M.shape[0])
    return CompiledMechanical(
        file=file,
        model_name=sysm.model_name,
        dofs=list(sysm.dofs),
        kinds=list(sysm.kinds),
        names=[p.name for p in params],
        values=np.array([sysm.values[p.name] for p in params], dtype=float),
        units={p.name: units.get(p.name, "") for p in params},
        sources=src,
        condensed=list(sysm.condensed),
    )
