"""hpsnet: acausal component networks for hydraulic power steering systems.

The core (this package) knows ports, variables, parameters, equations, graphs,
code generation and analyses -- never a particular component.  The component
library lives in ``hpsnet.components`` (the folder ``components/``); layouts are TOML files
(``models/``).

Typical use::

    from hpsnet import load, mechanical
    cm = mechanical("models/hps_typical.toml")   # compiled, cached
    M, C, K = cm.matrices()
"""
from .core.errors import AnalysisError, ModelError  # noqa: F401
from .core.version import __version__  # noqa: F401


def load(path):
    """Load and validate a model file (see :mod:`hpsnet.model.model`)."""
    from .model.model import load as _load

    return _load(path)


def mechanical(path, *, use_cache: bool = True):
    """The compiled mechanical system of a model file (see :mod:`hpsnet.assembly.system`)."""
    from .assembly.system import mechanical as _m

    return _m(path, use_cache=use_cache)


def __getattr__(name):
    """``hpsnet.linearise(path, ...)``: the module :mod:`hpsnet.analysis.linearise`, callable (:func:`hpsnet.analysis.linearise.linearise`)."""
    if name == "linearise":
        import sys

        from .analysis.linearise import linearise as _entry  # noqa: F401  (imports the submodule; it is callable)

        return sys.modules[__name__ + ".analysis.linearise"]
    raise AttributeError(f"module 'hpsnet' has no attribute {name!r}")
