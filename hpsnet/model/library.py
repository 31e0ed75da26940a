"""Resolving component type names (``"rotational.Inertia"``) to classes.

Types are looked up in library packages -- by default ``hpsnet.components``, shipped with
hpsnet (the repository's folder ``components/``); a model may add its own packages with
``[model] libraries = ["mypkg"]``.  The core imports them by name only, so it
never depends on any particular component.
"""
from __future__ import annotations

import difflib
import importlib
import inspect
import pkgutil
from functools import lru_cache

from .component import Component
from hpsnet.core.errors import ModelError

DEFAULT_LIBRARIES = ("hpsnet.components",)


@lru_cache(maxsize=None)
def _module(package: str, module: str):
    return importlib.import_module(f"{package}.{module}")


def check_package(package: str) -> None:
    """A one-line ModelError unless ``package`` (a ``[model] libraries`` entry) imports as a package."""
    where = "[model] libraries"
    try:
        pkg = importlib.import_module(package)
    except ModuleNotFoundError as exc:
        raise ModelError(f"library {package!r} cannot be imported: no module named {exc.name!r} "
                         "(install it, or put its folder on PYTHONPATH)", where=where) from None
    except Exception as exc:  # noqa: BLE001 - the user's code failed to import: say so in one line
        raise ModelError(f"library {package!r} failed to import: {exc.__class__.__name__}: {exc}", where=where) from None
    if not hasattr(pkg, "__path__"):
        raise ModelError(f"library {package!r} is a module, not a package (a folder of component modules)", where=where)


@lru_cache(maxsize=None)
def available(libraries: tuple[str, ...] = DEFAULT_LIBRARIES) -> tuple[str, ...]:
    """All type names the libraries offer, e.g. ``('rotational.Inertia', ...)``."""
    names = []
    for package in libraries:
        pkg = importlib.import_module(package)
        for info in pkgutil.iter_modules(pkg.__path__):
            if info.name.startswith("_"):
                continue
            mod = _module(package, info.name)
            for cname, obj in vars(mod).items():
                if inspect.isclass(obj) and issubclass(obj, Component) and obj is not Component and obj.__module__ == mod.__name__:
                    names.append(f"{info.name}.{cname}")
    return tuple(sorted(names))


def resolve(type_name: str, libraries: tuple[str, ...] = DEFAULT_LIBRARIES) -> type[Component]:
    """The component class for ``type_name``; a ModelError with suggestions if unknown."""
    if isinstance(type_name, str) and type_name.count(".") == 1 and not type_name.startswith("_"):
        mod_name, cls_name = type_name.split(".")
        for package in libraries:
            try:
                mod = _module(package, mod_name)
            except ModuleNotFoundError as exc:
                if exc.name not in (f"{package}.{mod_name}", package):
                    raise
                continue
            cls = getattr(mod, cls_name, None)
            if inspect.isclass(cls) and issubclass(cls, Component):
                return cls
    known = available(libraries)
    close = difflib.get_close_matches(str(type_name), known, n=3, cutoff=0.5)
    if not close:  # also try matching the class name alone (user forgot the module)
        by_cls = {k.split(".")[1].lower(): k for k in known}
        close = [by_cls[c] for c in difflib.get_close_matches(str(type_name).split(".")[-1].lower(), list(by_cls), n=3, cutoff=0.6)]
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else f"; known types: {', '.join(known)}"
    raise ModelError(f"unknown component type {type_name!r}{hint}")
