"""Characteristic-matrix providers for the frequency-domain analyses.

A provider gives, for 1-D arrays of complex s, the characteristic matrix
``T(s, p=None)`` whose determinant vanishes at the system's eigenvalues,
``dT(s, p=None)`` = ∂T/∂s, ``dT_dp(s, p=None, only=None)`` = ∂T/∂p_j, the
parameter ``names``/``values``, the ``unknowns`` and which of them are
``mechanical`` DOFs.  Three exist:

* ``network``  -- the physically consistent coupled problem from the graph
  (:mod:`hpsnet.frequency`), the default;
* ``hydraulic`` -- the same network with the mechanical DOFs held fixed (the
  thesis's G(s), Table 5.1);
* ``thesis``   -- J(λ) − λI of eq 5.32 with S1–S4 (:mod:`hpsnet.thesis`).
"""
from __future__ import annotations

import numpy as np

from .errors import ModelError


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
    """Operating inputs declared by the model file: ``[analysis.operating_point] twist = "0.5 deg"``."""
    import tomllib

    from .units import to_si

    try:
        raw = tomllib.loads(open(path, encoding="utf-8").read())
    except (OSError, tomllib.TOMLDecodeError):
        return {}      # the loader reports these properly
    table = (raw.get("analysis") or {}).get("operating_point") or {}
    if not isinstance(table, dict):
        raise ModelError("[analysis.operating_point] must be a table of inputs, e.g. twist = \"0.5 deg\"", file=str(path))
    out = {}
    for k, v in table.items():
        try:
            out[k] = to_si(v, "rad" if k == "twist" else "", what=f"[analysis.operating_point] {k}")
        except ModelError as exc:
            raise exc.located(file=str(path))
    return out


def provider(path, *, form: str = "network", subsystem: str = "coupled", twist=None, thesis_opts=None, use_cache=True,
             reduction=None):
    """The provider for a model file (operating inputs from the file unless given)."""
    if twist is None:
        twist = default_inputs(path).get("twist")
    if form not in ("network", "thesis"):
        raise ModelError(f"unknown form {form!r}; use 'network' or 'thesis'", file=str(path))
    if subsystem not in ("coupled", "hydraulic"):
        raise ModelError(f"unknown subsystem {subsystem!r}; use 'coupled' or 'hydraulic'", file=str(path))
    if form == "thesis":
        if subsystem == "hydraulic":
            raise ModelError("the thesis form is the coupled system; for the hydraulic subsystem use --form network --subsystem hydraulic", file=str(path))
        from .thesis import thesis_form

        return thesis_form(path, thesis_opts, twist=twist, use_cache=use_cache)
    from .frequency import network

    return NetworkProvider(network(path, subsystem, twist=twist, use_cache=use_cache, reduction=reduction))
