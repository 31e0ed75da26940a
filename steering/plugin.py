"""The ``hpsnet.plugins`` entry point of the steering layer (see :mod:`hpsnet.core.plugins`).

Cheap to import: the forms, baselines and commands import their modules when used.
"""
from __future__ import annotations

from .cli import form_arguments, register_cli  # noqa: F401  (plugin hooks)


def _thesis_form(model, **kw):
    from .thesis import form

    return form(model, **kw)


def _hand_matrices(param_names):
    from .baselines.hand_hps_typical import make_builder

    return make_builder(param_names)


def _hand_rhs(params, states, p):
    from .baselines.hand_rhs_hps import make_rhs

    return make_rhs(params, states, p)


#: characteristic forms beside the core's "network"
FORMS = {"thesis": _thesis_form}

#: what ``hpsnet bench`` compares against: hand-written M, C, K and f(t, y) of hps_typical, and the
#: signals over which the time-domain runs are compared
BENCHMARKS = {
    "matrices": _hand_matrices,
    "rhs": _hand_rhs,
    "time_signals": ("twist_angle", "boost_force", "cylinder_pressure"),
}
