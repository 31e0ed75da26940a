"""Characteristic-matrix providers for the frequency-domain analyses.

A provider gives, for 1-D arrays of complex s, the characteristic matrix
``T(s, p=None)`` whose determinant vanishes at the system's eigenvalues,
``dT(s, p=None)`` = ∂T/∂s, ``dT_dp(s, p=None, only=None)`` = ∂T/∂p_j, the
parameter ``names``/``values``, the ``unknowns`` and which of them are
``mechanical`` DOFs.  The built-in form:

* ``network``  -- the physically consistent coupled problem from the graph
  (:mod:`hpsnet.assembly.frequency`), the default; with ``subsystem="hydraulic"`` the same
  network with the mechanical DOFs held fixed.

Plugins add forms (``FORMS`` of an ``hpsnet.plugins`` entry point, :mod:`hpsnet.core.plugins`),
e.g. an application's published form of the coupled problem.

The operating point is fixed by the model's operating inputs (:mod:`hpsnet.model.inputs`): its
``[analysis.operating_point]`` table, overridden by ``inputs``.
"""
from __future__ import annotations

import numpy as np

from hpsnet.core.errors import ModelError


class NetworkProvider:
    def __init__(self, cn):
        self.cn = cn
        self.file = cn.file
        self.names = list(cn.names)
        self.values = cn.values.copy()
        self.unknowns = list(cn.unknowns)
        self.mechanical = [u for u, k in zip(cn.unknowns, cn.kinds) if k == "mech"]

    def _at(self, p):
        if p is None:
            p = self.values
        p = np.asarray(p, float)
        if not np.array_equal(p, self.cn.values):
            self.cn.set_operating_point(values=p)
        return p

    def unscale(self, v):
        """A null vector of the equilibrated T in physical units (undo the column scaling)."""
        return v if self.cn.col_scale is None else v * self.cn.col_scale

    def T(self, s, p=None):
        self._at(p)
        return self.cn.T(s)

    def dT(self, s, p=None):
        self._at(p)
        return self.cn.dT(s)

    def dT_dp(self, s, p=None, only=None):
        self._at(p)
        D = self.cn.dT_dp(s)
        if only is not None:
            out = np.zeros_like(D)
            out[:, only] = D[:, only]
            return out
        return D


def default_inputs(path) -> dict:
    """The operating inputs of a model (file path or loaded Model) in SI: its
    ``[analysis.operating_point]`` table, each value in the unit of the declared input's port
    kind (``twist = "0.5 deg"`` on a valve's rotational ports -> rad); an undeclared name is an error."""
    from hpsnet.model.inputs import from_model
    from hpsnet.model.model import as_model

    return from_model(as_model(path))


def network_form(model, *, subsystem="coupled", inputs=None, options=None, use_cache=True, reduction=None):
    """The built-in ``network`` form (``options``: none)."""
    from .frequency import network

    return NetworkProvider(network(model, subsystem, inputs, use_cache=use_cache, reduction=reduction))


def forms() -> dict:
    """``{name: factory}`` of the built-in form and the plugins' forms."""
    from hpsnet.core.plugins import forms as plugin_forms

    return {"network": network_form, **{k: f for k, (_, f) in plugin_forms().items()}}


def provider(path, *, form: str = "network", subsystem: str = "coupled", inputs: dict | None = None, options=None,
             use_cache=True, reduction=None):
    """The provider of a model (file path or loaded Model) in ``form``.

    ``inputs``: operating inputs ``{name: SI value}`` over the model's ``[analysis.operating_point]``;
    ``options``: the form's options (a plugin form reads its own; on the command line, the parsed arguments).
    """
    from hpsnet.model.inputs import resolve
    from hpsnet.model.model import as_model

    model = as_model(path)
    given = {**default_inputs(model), **resolve(model, inputs, origin="inputs")}
    factories = {"network": network_form} if form == "network" else forms()
    if form not in factories:
        raise ModelError(f"unknown form {form!r}; forms: {', '.join(factories)}", file=model.file)
    if subsystem not in ("coupled", "hydraulic"):
        raise ModelError(f"unknown subsystem {subsystem!r}; use 'coupled' or 'hydraulic'", file=model.file)
    return factories[form](model, subsystem=subsystem, inputs=given, options=options, use_cache=use_cache,
                           reduction=reduction)
