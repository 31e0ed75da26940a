"""Scenarios: the ``[scenarios.NAME]`` tables of a model file, validated.

The keys are listed in :mod:`hpsnet.analysis.timedomain`.  A :class:`Scenario` also carries
the derived signals, model-wide (``[analysis.signals]``) merged with the
scenario's own (see :mod:`hpsnet.analysis.timedomain.signals`).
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


def _model_signals(raw) -> dict:
    out = {}
    an = raw.get("analysis", {})
    if isinstance(an, dict) and isinstance(an.get("signals"), dict):
        out.update(an["signals"])
    if isinstance(raw.get("signals"), dict):   # accepted too, should the loader allow a [signals] section
        out.update(raw["signals"])
    return out


def scenario_names(raw) -> list[str]:
    """The names of the ``[scenarios.NAME]`` tables of a raw model dict."""
    sc = raw.get("scenarios", {})
    return [k for k, v in sc.items() if isinstance(v, dict)] if isinstance(sc, dict) else []


def read_scenario(raw: dict, name: str | None, file: str | None = None, *, t_end: float | None = None) -> Scenario:
    """Validate ``[scenarios.NAME]`` (``name=None``: an empty default scenario, t_end required)."""
    names = scenario_names(raw)
    if name is None:
        tab = {}
        name = "default"
        where = "simulation"
    else:
        if name not in names:
            hint = suggest(name, names)
            raise ModelError(f"unknown scenario {name!r}{hint}; scenarios: {', '.join(names) or 'none (add [scenarios.NAME])'}",
                             file=file, where="--scenario")
        tab = raw["scenarios"][name]
        where = f"[scenarios.{name}]"
    for k in tab:
        if k not in SCENARIO_KEYS:
            raise ModelError(f"unknown key {k!r}{suggest(k, SCENARIO_KEYS)}; keys: {', '.join(SCENARIO_KEYS)}", file=file, where=where)

    def num(key, default, *, positive=True):
        v = tab.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ModelError(f"{key} must be a number, got {v!r}", file=file, where=f"{where} {key}")
        try:
            v = float(v)
        except OverflowError:           # a TOML integer beyond the float range
            v = math.inf
        if key in tab and not math.isfinite(v):
            raise ModelError(f"{key} must be a finite number, got {v!r}", file=file, where=f"{where} {key}")
        if positive and not v > 0:
            raise ModelError(f"{key} must be > 0, got {v:g}", file=file, where=f"{where} {key}")
        return v

    if t_end is None:
        if "t_end" not in tab:
            raise ModelError("t_end is missing (the simulated time in s)", file=file, where=where)
        te = num("t_end", None)
    else:
        if not (isinstance(t_end, (int, float)) and t_end > 0 and math.isfinite(t_end)):
            raise ModelError(f"t_end must be a finite number > 0, got {t_end:g}", file=file, where="--t-end")
        te = float(t_end)
        if "t_end" in tab:
            num("t_end", None)
    sc = Scenario(name=name, t_end=te, description=str(tab.get("description", "")))
    sset = tab.get("set", {})
    if not isinstance(sset, dict):
        raise ModelError("set must be a table { \"component.param\" = value, ... }", file=file, where=f"{where} set")
    sc.set = dict(sset)
    rep = tab.get("replace", {})
    if not isinstance(rep, dict) or not all(isinstance(v, dict) and "type" in v for v in rep.values()):
        raise ModelError("replace must be a table of component tables: [scenarios.NAME.replace.COMPONENT] type = ...",
                         file=file, where=f"{where} replace")
    for cname in rep:
        if cname not in (raw.get("components") or {}):
            raise ModelError(f"replace: no component {cname!r} in the model{suggest(cname, list(raw.get('components') or {}))}",
                             file=file, where=f"{where} replace")
    sc.replace = {k: dict(v) for k, v in rep.items()}
    outs = tab.get("outputs")
    if outs is not None:
        if not isinstance(outs, list) or not all(isinstance(o, str) for o in outs):
            raise ModelError("outputs must be a list of signal names", file=file, where=f"{where} outputs")
        sc.outputs = list(outs)
    sc.rtol = num("rtol", DEFAULT_RTOL)
    if "atol" in tab:
        sc.atol = num("atol", None)
    sc.sample_rate = num("sample_rate", DEFAULT_SAMPLE_RATE)
    sc.max_step = num("max_step", math.inf)
    m = tab.get("method", "Rodas")
    if m not in SOLVERS:
        raise ModelError(f"method must be one of {', '.join(SOLVERS)}, got {m!r}", file=file, where=f"{where} method")
    sc.method = m
    st = tab.get("start", "steady")
    if st not in ("steady", "rest"):
        raise ModelError(f"start must be 'steady' or 'rest', got {st!r}", file=file, where=f"{where} start")
    sc.start = st
    ini = tab.get("initial", {})
    if not isinstance(ini, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in ini.values()):
        raise ModelError("initial must be a table { \"state\" = number (SI), ... }", file=file, where=f"{where} initial")
    for k, v in ini.items():
        if not (abs(v) <= 1e200 if isinstance(v, float) else abs(v) <= 10 ** 200):
            raise ModelError(f"must be a finite number of magnitude at most 1e200, got {v!r}", file=file,
                             where=f"{where} initial {k!r}")
    sc.initial = {k: float(v) for k, v in ini.items()}
    sigs = _model_signals(raw)
    own = tab.get("signals", {})
    if not isinstance(own, dict):
        raise ModelError("signals must be a table { name = \"expression\" }", file=file, where=f"{where} signals")
    sigs.update(own)
    for k, v in sigs.items():
        if not isinstance(v, str):
            raise ModelError(f"signal {k!r} must be an expression (a string), got {v!r}", file=file, where=f"signals {k!r}")
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", k):
            raise ModelError(f"signal name {k!r} is not an identifier", file=file, where=f"signals {k!r}")
    sc.signals = sigs
    plot = tab.get("plot")
    if plot is not None:
        if not (isinstance(plot, list) and all(isinstance(p, list) and all(isinstance(s, str) for s in p) for p in plot)):
            raise ModelError("plot must be a list of panels, each a list of signal names", file=file, where=f"{where} plot")
        sc.plot = plot
    return sc
