"""``scipy.linalg.lapack`` for the integrators, without the ~0.1 s of numpy submodules its import drags in.

``import scipy.linalg`` (scipy 1.17) runs ``array_api_compat``'s ``clone_module("numpy")``, which
calls ``hasattr(numpy, name)`` for every name in ``dir(numpy)`` -- and so imports numpy's lazily
loaded ``numpy.f2py`` (with ``charset_normalizer``), ``numpy.testing``, ``numpy.ma``, ... : ~0.1 s
of a warm ``hpsnet simulate`` whose integration takes ~0.6 s, for modules it does not use.
Before that import, :func:`lapack` registers them as the standard library's
:class:`importlib.util.LazyLoader` modules: the name exists, the module's code runs on its first
attribute access -- so anyone who does use them gets the real module, transparently.  A module
already imported is left alone.
"""
from __future__ import annotations

import importlib.util
import sys

#: numpy's lazily loaded submodules that ``array_api_compat`` touches and the integrators never use
_DEFERRED = ("numpy.f2py", "numpy.testing", "numpy.ma", "numpy.random", "numpy.polynomial", "numpy.char")


def _defer(name: str) -> None:
    if name in sys.modules:
        return
    parent, _, child = name.rpartition(".")
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):           # pragma: no cover - an unusual numpy
        return
    if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
        return                                  # pragma: no cover
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    setattr(sys.modules[parent], child, module)   # numpy.__getattr__ would re-import it otherwise


def lapack():
    """``scipy.linalg.lapack`` (imported on the first call)."""
    mod = sys.modules.get("scipy.linalg.lapack")
    if mod is None:
        if "scipy.linalg" not in sys.modules:
            for name in _DEFERRED:
                _defer(name)
        from scipy.linalg import lapack as mod
    return mod
