"""Scenarios: the ``[scenarios.NAME]`` tables of a model file, read and checked (data only).

The keys are listed in :mod:`hpsnet.analysis.timedomain`.  A :class:`Scenario` also carries
the derived signals, model-wide (``[analysis.signals]``) merged with the scenario's own (see
:mod:`hpsnet.analysis.timedomain.signals`).  What a scenario's names mean (signals, states,
plot panels) is checked against the model by :mod:`hpsnet.model.validate` and, where the
time-domain derivation is needed, by :mod:`hpsnet.analysis.timedomain.validate`.
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest

SCENARIO_KEYS = ("t_end", "description", "set", "replace", "outputs", "rtol", "atol", "sample_rate", "method", "max_step",
                 "start", "initial", "signals", "plot")
METHODS = ("BDF", "Radau", "LSODA")          # the scipy.integrate solvers
SOLVERS = ("Rodas",) + METHODS               # every accepted ``method`` (Rodas: hpsnet's own, the default)
DEFAULT_SAMPLE_RATE = 20000.0
DEFAULT_RTOL = 1e-5
_SIGNAL_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class Scenario:
    name: str
    t_end: float
    description: str = ""
    set: dict = field(default_factory=dict)
    outputs: list | None = None
    rtol: float = DEFAULT_RTOL
    atol: float | None = None
    sample_rate: float = DEFAULT_SAMPLE_RATE
    method: str = "Rodas"
    max_step: float = math.inf
    start: str = "steady"
    initial: dict = field(default_factory=dict)
    signals: dict = field(default_factory=dict)     # merged: model-wide then scenario
    plot: list | None = None
    replace: dict = field(default_factory=dict)     # component name -> replacement component table

    def structure_key(self) -> str:
        """What the derivation depends on (beyond the model text)."""
        d = {"set": self.set, "signals": self.signals, "outputs": self.outputs, "replace": self.replace}
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


def model_signals(raw) -> dict:
    """The model-wide signals: ``[analysis.signals]`` (name -> text, as written)."""
    out = {}
    an = raw.get("analysis", {})
    if isinstance(an, dict) and isinstance(an.get("signals"), dict):
        out.update(an["signals"])
    if isinstance(raw.get("signals"), dict):   # accepted too, should the loader allow a [signals] section
        out.update(raw["signals"])
    return out


def scenario_model(model, sc: Scenario):
    """The model as the scenario runs it: its ``set`` and ``replace`` applied by
    :meth:`hpsnet.model.model.Model.variant`, validated exactly as the file is."""
    return model.variant(set=sc.set, replace=sc.replace, origin=f"[scenarios.{sc.name}]")


def scenario_names(raw) -> list[str]:
    """The names of the ``[scenarios.NAME]`` tables of a raw model dict."""
    sc = raw.get("scenarios", {})
    return [k for k, v in sc.items() if isinstance(v, dict)] if isinstance(sc, dict) else []


class _Reader:
    """One scenario table's values, each checked with an error naming the file and the key."""

    def __init__(self, tab: dict, file: str | None, where: str):
        self.tab, self.file, self.where = tab, file, where

    def error(self, message: str, key: str | None = None) -> ModelError:
        return ModelError(message, file=self.file, where=f"{self.where} {key}" if key else self.where)

    def num(self, key, default, *, positive=True) -> float:
        v = self.tab.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(f"{key} must be a number, got {v!r}", key)
        try:
            v = float(v)
        except OverflowError:           # a TOML integer beyond the float range
            v = math.inf
        if key in self.tab and not math.isfinite(v):
            raise self.error(f"{key} must be a finite number, got {v!r}", key)
        if positive and not v > 0:
            raise self.error(f"{key} must be > 0, got {v:g}", key)
        return v


def read_scenario(raw: dict, name: str | None, file: str | None = None, *, t_end: float | None = None) -> Scenario:
    """Validate ``[scenarios.NAME]`` (``name=None``: an empty default scenario, t_end required)."""
    name, tab, where = _scenario_table(raw, name, file)
    r = _Reader(tab, file, where)
    sc = Scenario(name=name, t_end=_t_end(r, t_end, file), description=str(tab.get("description", "")))
    sc.set, sc.replace = _set_replace(r, raw)
    outs = tab.get("outputs")
    if outs is not None:
        if not isinstance(outs, list) or not all(isinstance(o, str) for o in outs):
            raise r.error("outputs must be a list of signal names", "outputs")
        sc.outputs = list(outs)
    _solver(r, sc)
    sc.initial = _initial(r)
    sc.signals = _signals(r, raw)
    plot = tab.get("plot")
    if plot is not None:
        if not (isinstance(plot, list) and all(isinstance(p, list) and all(isinstance(s, str) for s in p) for p in plot)):
            raise r.error("plot must be a list of panels, each a list of signal names", "plot")
        sc.plot = plot
    return sc


def _scenario_table(raw: dict, name: str | None, file: str | None) -> tuple[str, dict, str]:
    """(name, table, where) of the scenario; its keys checked."""
    if name is None:
        tab, name, where = {}, "default", "simulation"
    else:
        names = scenario_names(raw)
        if name not in names:
            raise ModelError(f"unknown scenario {name!r}{suggest(name, names)}; scenarios: "
                             f"{', '.join(names) or 'none (add [scenarios.NAME])'}", file=file, where="--scenario")
        tab, where = raw["scenarios"][name], f"[scenarios.{name}]"
    for k in tab:
        if k not in SCENARIO_KEYS:
            raise ModelError(f"unknown key {k!r}{suggest(k, SCENARIO_KEYS)}; keys: {', '.join(SCENARIO_KEYS)}", file=file, where=where)
    return name, tab, where


def _t_end(r: _Reader, t_end: float | None, file: str | None) -> float:
    """The simulated time: the scenario's, or ``t_end`` (``--t-end``) over it (the scenario's still checked)."""
    if t_end is None:
        if "t_end" not in r.tab:
            raise r.error("t_end is missing (the simulated time in s)")
        return r.num("t_end", None)
    if not (isinstance(t_end, (int, float)) and t_end > 0 and math.isfinite(t_end)):
        raise ModelError(f"t_end must be a finite number > 0, got {t_end:g}", file=file, where="--t-end")
    if "t_end" in r.tab:
        r.num("t_end", None)
    return float(t_end)


def _set_replace(r: _Reader, raw: dict) -> tuple[dict, dict]:
    sset = r.tab.get("set", {})
    if not isinstance(sset, dict):
        raise r.error("set must be a table { \"component.param\" = value, ... }", "set")
    rep = r.tab.get("replace", {})
    if not isinstance(rep, dict) or not all(isinstance(v, dict) and "type" in v for v in rep.values()):
        raise r.error("replace must be a table of component tables: [scenarios.NAME.replace.COMPONENT] type = ...", "replace")
    comps = list(raw.get("components") or {})
    for cname in rep:
        if cname not in comps:
            raise r.error(f"replace: no component {cname!r} in the model{suggest(cname, comps)}", "replace")
    return dict(sset), {k: dict(v) for k, v in rep.items()}


def _solver(r: _Reader, sc: Scenario) -> None:
    """Tolerances, output grid, step limit, method and start of the integration."""
    sc.rtol = r.num("rtol", DEFAULT_RTOL)
    if "atol" in r.tab:
        sc.atol = r.num("atol", None)
    sc.sample_rate = r.num("sample_rate", DEFAULT_SAMPLE_RATE)
    sc.max_step = r.num("max_step", math.inf)
    m = r.tab.get("method", "Rodas")
    if m not in SOLVERS:
        raise r.error(f"method must be one of {', '.join(SOLVERS)}, got {m!r}", "method")
    sc.method = m
    st = r.tab.get("start", "steady")
    if st not in ("steady", "rest"):
        raise r.error(f"start must be 'steady' or 'rest', got {st!r}", "start")
    sc.start = st


def _initial(r: _Reader) -> dict:
    ini = r.tab.get("initial", {})
    if not isinstance(ini, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in ini.values()):
        raise r.error("initial must be a table { \"state\" = number (SI), ... }", "initial")
    for k, v in ini.items():
        if not (abs(v) <= 1e200 if isinstance(v, float) else abs(v) <= 10 ** 200):
            raise r.error(f"must be a finite number of magnitude at most 1e200, got {v!r}", f"initial {k!r}")
    return {k: float(v) for k, v in ini.items()}


def _signals(r: _Reader, raw: dict) -> dict:
    """The model-wide signals with the scenario's own over them (texts, checked to be strings)."""
    sigs = model_signals(raw)
    own = r.tab.get("signals", {})
    if not isinstance(own, dict):
        raise r.error("signals must be a table { name = \"expression\" }", "signals")
    sigs.update(own)
    for k, v in sigs.items():
        if not isinstance(v, str):
            raise ModelError(f"signal {k!r} must be an expression (a string), got {v!r}", file=r.file, where=f"signals {k!r}")
        if not _SIGNAL_NAME.match(k):
            raise ModelError(f"signal name {k!r} is not an identifier", file=r.file, where=f"signals {k!r}")
    return sigs
