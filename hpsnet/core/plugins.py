"""Plugins: application layers that extend hpsnet without the core naming them.

A plugin is a module named by an entry point of the group ``hpsnet.plugins``; in its
``pyproject.toml``::

    [project.entry-points."hpsnet.plugins"]
    steering = "hpsnet.steering.plugin"

The module may define any of:

``register_cli(add, common)``
    add subcommands.  ``add(name, fn, help, file=True)`` is the core's subcommand factory (a
    positional model ``file`` unless ``file=False``, ``--json``, ``--no-cache``; ``fn(args)``
    runs the command and returns the exit code); ``common`` is :mod:`hpsnet.cli.common`, the
    core's shared options (``common.add_inputs(parser)``: ``--input NAME=VALUE``, ...).
``FORMS = {name: factory}``
    characteristic-matrix forms beside the built-in ``"network"`` (``hpsnet roots/shape/sweep
    --form NAME``, :func:`hpsnet.assembly.characteristic.provider`).  ``factory(model, *, subsystem,
    inputs, options, use_cache, reduction)`` returns a provider (see
    :mod:`hpsnet.assembly.characteristic`); ``inputs`` are the operating inputs in SI, ``options`` the
    form's options -- on the command line the parsed arguments.
``form_arguments(parser)``
    the command-line options of the plugin's forms, added to every subcommand that takes
    ``--form``.
``BENCHMARKS = {key: value}``
    what ``hpsnet bench`` compares against (hand-written baselines), looked up by key
    (:func:`benchmarks`): ``"matrices"`` -- ``make(param_names) -> build(p) -> (M, C, K)``;
    ``"rhs"`` -- ``make(params, states, p) -> f(t, y)``; ``"time_signals"`` -- the signals
    the time-domain accuracy comparison is taken over.  A maker raises ``KeyError`` or
    ``ValueError`` when the benchmarked model is not the one it was written for.

Plugins are loaded on first use, once per process: a command that needs none (``hpsnet
modal``) never scans the entry points.  A plugin module should be cheap to import (no numpy,
sympy or pint at module level).  A plugin that cannot be imported, or that defines a form
another one defines, is an error naming it (:class:`PluginError`) -- it is never skipped.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from types import ModuleType
from typing import Any

from .errors import ModelError

GROUP = "hpsnet.plugins"
BUILTIN_FORMS = ("network",)


class PluginError(ModelError):
    """A plugin that cannot be loaded or contradicts another (the message names it)."""


@dataclass(frozen=True)
class Plugin:
    name: str            # the entry point's name
    target: str          # what it points to ("hpsnet.steering.plugin")
    module: ModuleType

    def hook(self, attr: str, default: Any = None) -> Any:
        return getattr(self.module, attr, default)


def discover() -> list:
    """The entry points of the group ``hpsnet.plugins`` (installed distributions' metadata)."""
    from importlib.metadata import entry_points

    return sorted(entry_points(group=GROUP), key=lambda ep: ep.name)


def load_entry_points(eps) -> tuple[Plugin, ...]:
    """Import the plugin modules of ``eps``; the first that fails is a :class:`PluginError`."""
    out = []
    for ep in eps:
        try:
            mod = ep.load()
        except Exception as exc:  # noqa: BLE001 - re-raised as an error naming the plugin
            msg = " ".join(f"{type(exc).__name__}: {exc}".split())
            raise PluginError(f"plugin {ep.name!r} ({GROUP} entry point {ep.value!r}) cannot be loaded: {msg}") from exc
        if not isinstance(mod, ModuleType):
            raise PluginError(f"plugin {ep.name!r} ({GROUP} entry point {ep.value!r}) must name a module, "
                              f"got {type(mod).__name__}")
        out.append(Plugin(ep.name, ep.value, mod))
    return tuple(out)


@lru_cache(maxsize=1)
def load() -> tuple[Plugin, ...]:
    """The installed plugins, imported (once per process; ``load.cache_clear()`` rescans)."""
    return load_entry_points(discover())


def forms() -> dict[str, tuple[Plugin, Any]]:
    """``{form name: (plugin, factory)}`` of every plugin's ``FORMS``."""
    out: dict[str, tuple[Plugin, Any]] = {}
    for pl in load():
        for name, factory in (pl.hook("FORMS") or {}).items():
            if name in BUILTIN_FORMS:
                raise PluginError(f"plugin {pl.name!r} defines the form {name!r}, which is built in")
            if name in out:
                raise PluginError(f"plugins {out[name][0].name!r} and {pl.name!r} both define the form {name!r}")
            if not callable(factory):
                raise PluginError(f"plugin {pl.name!r}: FORMS[{name!r}] is not callable")
            out[name] = (pl, factory)
    return out


def form_names() -> tuple[str, ...]:
    """The built-in forms and the plugins' (``--form`` choices)."""
    return BUILTIN_FORMS + tuple(forms())


def benchmarks(key: str) -> list[tuple[Plugin, Any]]:
    """``[(plugin, value)]`` for ``key`` of every plugin's ``BENCHMARKS`` (in plugin-name order)."""
    return [(pl, (pl.hook("BENCHMARKS") or {})[key]) for pl in load() if key in (pl.hook("BENCHMARKS") or {})]


def baseline(key: str, *args):
    """The first baseline the plugins register under ``key`` (``BENCHMARKS``) that fits the
    benchmarked model, made with ``args`` (its maker raises KeyError/ValueError if it does not fit); else None."""
    for _plugin, make in benchmarks(key):
        try:
            return make(*args)
        except (KeyError, ValueError):
            continue
    return None
