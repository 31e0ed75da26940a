"""Compiled (numeric) forms of a model, derived once and cached.

:func:`mechanical` returns a :class:`CompiledMechanical`: DOF names,
parameter names and SI values, and generated functions for M, C, K and their
derivatives with respect to every parameter.  On a warm cache it reads the
model file only to hash it: no TOML parsing, no pint, no sympy.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import cache
from .codegen import GeneratedFunctions, generate
from .errors import ModelError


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


def _read(path) -> bytes:
    """The bytes the derivation depends on (the file and the files it extends): the cache key."""
    from .model import source_bytes

    return source_bytes(path)


def symbolic(path):
    """(Model, MechanicalSystem) -- the symbolic derivation, cached as a pickle."""
    from .mechanics import assemble
    from .model import load

    text = _read(path)
    k = cache.key(text)
    model = load(path)
    hit = cache.get(k, "mechanical-symbolic")
    if hit is not None:
        return model, hit
    sysm = assemble(model)
    cache.put(k, "mechanical-symbolic", sysm)
    return model, sysm


def mechanical(path, *, use_cache: bool = True) -> CompiledMechanical:
    """The compiled mechanical system of a model file (cached)."""
    text = _read(path)
    k = cache.key(text)
    if use_cache:
        hit = cache.get(k, "mechanical-compiled")
        if hit is not None:
            hit.file = str(path)
            return hit
    from .mechanics import assemble
    from .model import load

    model = load(path)
    sysm = assemble(model)
    cm = compile_mechanical(sysm, str(path), model.symbol_units)
    if use_cache:
        cache.put(k, "mechanical-symbolic", sysm)
        cache.put(k, "mechanical-compiled", cm)
    return cm


def compile_mechanical(sysm, file: str, units: dict[str, str]) -> CompiledMechanical:
    M, C, K = sysm.M, sysm.C, sysm.K
    params = sysm.params
    src = {"mck": generate("mck", params, [M, C, K])}
    from .mechanics import param_derivatives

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
