"""The initial state of a simulation, and the per-state scales of the default tolerances.

``start = "steady"`` (the default) puts the hydraulic and component-variable
states at their steady state at t = 0 with the mechanics at rest
(:func:`steady_hydraulics`: a determined solve, :mod:`hpsnet.assembly.steady` -- states without a
restoring equation are pinned and reported, never guessed); ``start = "rest"`` starts every
state at zero.  A
scenario's ``initial`` values are applied on top.  :func:`state_scales` gives the
magnitude of each state (its kind's typical size, or its start value) from which
the default absolute tolerances ``atol_i = rtol·scale_i`` are made.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hpsnet.core.errors import ModelError
from .validate import check_initial

if TYPE_CHECKING:
    from .compile import CompiledTime
    from .problem import Problem
    from .scenario import Scenario


#: typical magnitudes per state kind, used for the default absolute tolerances (atol_i = rtol·scale_i)
_KIND_SCALE = {"rot": 1e-2, "rot.v": 1e-1, "trans": 1e-4, "trans.v": 1e-3, "hyd": 1e5}


def state_scales(ct: CompiledTime, y0: np.ndarray) -> np.ndarray:
    """Per-state magnitudes: max(|y0_i|, the typical size of its kind); for the hydraulic
    pressures at least a tenth of the largest start pressure, for component variables their
    group's largest start value (1 when all are zero)."""
    n = len(y0)
    s = np.ones(n)
    groups = {}
    for i, k in enumerate(ct.state_kinds):
        groups.setdefault(k, []).append(i)
    for k, idx in groups.items():
        mx = float(np.max(np.abs(y0[idx]))) if idx else 0.0
        base = _KIND_SCALE.get(k)
        if base is None:        # component variables: the group's own magnitude at the start
            base = mx if mx > 0 else 1.0
        if k == "hyd":
            base = max(base, 0.1 * mx)
        for i in idx:
            s[i] = max(abs(y0[i]), base)
    return s


def initial_state(prob: Problem, sc: Scenario) -> np.ndarray:
    """The state at t = 0: zero, the scenario's ``initial`` values, and -- with ``start = "steady"``
    -- the hydraulic and component-variable states at their steady state with the mechanics held
    (:func:`steady_hydraulics`).  What the steady solve pinned is in ``prob.initial_report``."""
    ct = prob.ct
    n = len(ct.states)
    y0 = np.zeros(n)
    ns = {nm: i for i, nm in enumerate(ct.states)}
    check_initial(sc, ct.states, ct.file)
    for k, v in sc.initial.items():
        y0[ns[k]] = v
    hidx = np.arange(2 * ct.n_mech, n)
    prob.initial_report = None
    if sc.start == "steady" and hidx.size:
        try:
            y0 = steady_hydraulics(prob, y0, hidx)
        except ModelError as exc:
            raise ModelError(f"{exc.message} -- at t = 0, to start from (or use start = \"rest\")", file=ct.file,
                             where=f"[scenarios.{sc.name}]") from None
        for k, v in sc.initial.items():
            y0[ns[k]] = v
    return y0


def steady_hydraulics(prob: Problem, y0, hidx):
    """The non-mechanical states (and algebraic unknowns) at steady state with the mechanics held at
    ``y0``'s positions and velocities, at t = 0: b_h(y) = 0, g(y, z) = 0.

    Solved by :func:`hpsnet.assembly.steady.solve`: a state whose own equation vanishes identically there (a
    friction bristle at rest: it has no restoring equation) is pinned to its value in ``y0`` --
    zero, or the scenario's ``initial`` -- and reported in ``prob.initial_report``; the rest is a
    square, full-rank Newton solve (never a least-squares guess).
    """
    from hpsnet.assembly.steady import SteadyStateError, solve

    ct = prob.ct
    nm = prob.nm
    bidx = np.arange(nm, len(ct.states) - nm)   # rows of b that belong to the non-mechanical states
    na = prob.na

    def split(x):
        y = y0.copy()
        y[hidx] = x[: hidx.size]
        return prob._pl + [0.0] + y.tolist() + list(x[hidx.size:])

    def F(x):
        args = split(x)
        out = [prob._b(args)[0][:, 0][bidx]]
        if na:
            out.append(prob._g(args)[0][:, 0])
        return np.concatenate(out)

    def J(x):
        by, bz, gy, gz = prob._jac(split(x))
        top = [ct.dense("b_y", by)[np.ix_(bidx, hidx)]]
        if na:
            top.append(ct.dense("b_z", bz)[bidx])
        rows_ = [np.hstack(top)]
        if na:
            rows_.append(np.hstack([ct.dense("g_y", gy)[:, hidx], ct.dense("g_z", gz)]))
        return np.vstack(rows_)

    x0 = np.concatenate([y0[hidx], prob.z])
    kinds = [ct.state_kinds[i] for i in hidx] + ["alg"] * na
    probe = x0 + np.array([0.37 * _KIND_SCALE.get(k, 1e-3) for k in kinds])
    names = [ct.states[i] for i in hidx] + list(ct.algebraic)
    eq_names = [f"d/dt {ct.states[i]}" for i in hidx] + [f"algebraic equation of {a}" for a in ct.algebraic]
    try:
        x, report = solve(F, J, x0, names=names, eq_names=eq_names, probe=probe)
    except SteadyStateError as exc:
        raise ModelError(f"no steady state of the hydraulics with the mechanics held: {exc}", file=ct.file) from None
    prob.initial_report = report.as_dict()
    y = y0.copy()
    y[hidx] = x[: hidx.size]
    prob.z = x[hidx.size:].copy()
    return y
