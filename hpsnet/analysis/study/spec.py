"""The study file (TOML): parsed and checked into a :class:`Study`.

Everything wrong with the file is a :class:`~hpsnet.core.errors.ModelError` naming the study file and
the key at fault (the CLI prints it on one line and exits 2).  What needs the compiled model
(tolerances about the analysis's nominal values, the bounds of the parameters, the signals a metric
reads) is checked by :mod:`hpsnet.analysis.study.sampling` and :mod:`hpsnet.analysis.study.analyses` once the model
is loaded; this module needs only the TOML.
"""
from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest

ANALYSES = ("modal", "roots", "simulate")
METHODS = ("monte_carlo", "latin_hypercube", "sobol", "morris", "grid")
DISTRIBUTIONS = ("uniform", "normal", "tolerance")

STUDY_KEYS = ("model", "analysis", "method", "samples", "seed", "vary", "chunk", "second_order", "levels",
              "description", "name", "roots", "simulate", "modal")
ROOTS_KEYS = ("re", "im", "form", "subsystem", "inputs", "reduce")
SIMULATE_KEYS = ("scenario", "metrics", "t_end", "shudder_signal", "shudder_band", "growth_window")
MODAL_KEYS = ()

#: the metrics of ``analysis = "simulate"``: ``shudder``, ``shudder:SIGNAL``, ``onset:SIGNAL``, ``KIND:SIGNAL``
#: and ``KIND:SIGNAL@T0:T1`` (a time window in s) with KIND one of these
SIGNAL_METRICS = ("max", "min", "final", "mean")
#: the columns of ``onset:SIGNAL`` (prefixed with ``SIGNAL_``): the keys of :func:`hpsnet.analysis.postprocess.oscillation_onset`
ONSET_COLUMNS = ("onset_s", "reach_s", "peak", "start", "frequency_hz", "level")
_METRIC = re.compile(r"^(?P<kind>[A-Za-z_]+)(?::(?P<signal>[^@\s]+)(?:@(?P<t0>[^:\s]+):(?P<t1>[^:\s]+))?)?$")
_PERCENT = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*%\s*$")


@dataclass
class Vary:
    """One ``[study.vary]`` entry as written (values still as given: quantities or SI numbers)."""

    name: str                 # as in the file: a [parameters] name or component.param
    kind: str                 # uniform | normal | tolerance
    args: tuple               # uniform: (lo, hi); normal: (mean, sd); tolerance: (fraction,)
    truncate: bool = False
    symbol: str | None = None  # the model symbol it sets (filled in by resolve_names)


@dataclass
class Metric:
    """A metric of the simulate analysis."""

    text: str                 # as written
    kind: str                 # shudder | onset | max | min | final | mean
    signal: str | None        # None for "shudder": the study's shudder_signal
    window: tuple | None = None

    def columns(self, shudder_signal: str) -> list[str]:
        if self.kind == "shudder":
            pre = "shudder" if self.signal is None else f"shudder_{self.signal}"
            return [f"{pre}_detected", f"{pre}_frequency_hz", f"{pre}_growth", f"{pre}_onset_s"]
        if self.kind == "onset":
            return [f"{self.signal}_{c}" for c in ONSET_COLUMNS]
        name = f"{self.kind}_{self.signal}"
        if self.window is not None:
            name += f"_{self.window[0]:g}_{self.window[1]:g}"
        return [name]


@dataclass
class Study:
    file: str
    model: str                # resolved path of the model file
    analysis: str
    method: str
    samples: int
    seed: int
    vary: list[Vary]
    digest: str               # sha256 of the study file's bytes
    chunk: int | None = None
    second_order: bool = False
    levels: int = 4
    name: str = ""
    description: str = ""
    roots: dict = field(default_factory=dict)
    simulate: dict = field(default_factory=dict)
    metrics: list[Metric] = field(default_factory=list)

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.vary]

    def error(self, message: str, where: str | None = None) -> ModelError:
        return ModelError(message, file=self.file, where=where)


def _table(raw, key, where, file):
    t = raw.get(key, {})
    if not isinstance(t, dict):
        raise ModelError(f"[{where}] must be a table", file=file)
    return t


def _check_keys(table: dict, allowed, where: str, file: str) -> None:
    for k in table:
        if k not in allowed:
            raise ModelError(f"unknown key {k!r}{suggest(k, allowed)}; keys: {', '.join(allowed)}", file=file, where=f"[{where}]")


def _int(v, where, file, lo=None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ModelError(f"expected a whole number, got {v!r}", file=file, where=where)
    if lo is not None and v < lo:
        raise ModelError(f"must be at least {lo}, got {v}", file=file, where=where)
    return int(v)


def _pair(v, where, file) -> tuple[float, float]:
    if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise ModelError(f"expected two numbers [MIN, MAX], got {v!r}", file=file, where=where)
    a, b = float(v[0]), float(v[1])
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise ModelError(f"[{a:g}, {b:g}] is empty or reversed: give [MIN, MAX] with MIN < MAX", file=file, where=where)
    return a, b


def parse_percent(text, where, file) -> float:
    """``"5 %"`` -> 0.05."""
    m = _PERCENT.match(text) if isinstance(text, str) else None
    if m is None:
        raise ModelError(f"a tolerance is a percentage such as \"5 %\", got {text!r}", file=file, where=where)
    frac = float(m.group(1)) / 100.0
    if not frac > 0:
        raise ModelError(f"a tolerance must be > 0 %, got {text!r}", file=file, where=where)
    return frac


def _vary(name, spec, file) -> Vary:
    where = f"[study.vary] {name}"
    if not isinstance(spec, dict):
        raise ModelError("expected an inline table such as { uniform = [LO, HI] }, { normal = [MEAN, SD] } or "
                         "{ tolerance = \"5 %\" }", file=file, where=where)
    kinds = [k for k in spec if k in DISTRIBUTIONS]
    for k in spec:
        if k not in DISTRIBUTIONS + ("truncate",):
            raise ModelError(f"unknown key {k!r}{suggest(k, DISTRIBUTIONS + ('truncate',))}; a distribution is one of "
                             f"{', '.join(DISTRIBUTIONS)} (normal may add truncate = true)", file=file, where=where)
    if len(kinds) != 1:
        raise ModelError(f"give exactly one distribution ({', '.join(DISTRIBUTIONS)}), got {len(kinds)}", file=file, where=where)
    kind = kinds[0]
    trunc = spec.get("truncate", False)
    if not isinstance(trunc, bool):
        raise ModelError(f"truncate must be true or false, got {trunc!r}", file=file, where=where)
    if trunc and kind != "normal":
        raise ModelError(f"truncate applies to a normal distribution, not to {kind}", file=file, where=where)
    val = spec[kind]
    if kind == "tolerance":
        return Vary(name, kind, (parse_percent(val, where, file),))
    if not (isinstance(val, list) and len(val) == 2 and all(isinstance(x, (int, float, str)) and not isinstance(x, bool) for x in val)):
        what = "[LO, HI]" if kind == "uniform" else "[MEAN, STANDARD_DEVIATION]"
        raise ModelError(f"{kind} takes two values {what} (quantities such as \"85 N*m/rad\" or SI numbers), got {val!r}",
                         file=file, where=where)
    return Vary(name, kind, tuple(val), truncate=trunc)


def _flatten(table: dict, prefix: str = ""):
    """``[study.vary]`` entries; an unquoted dotted key (``pump.flow = {...}``) is a nested table in TOML."""
    keys = DISTRIBUTIONS + ("truncate",)
    for name, spec in table.items():
        full = f"{prefix}{name}"
        if isinstance(spec, dict) and spec and not any(k in keys for k in spec) and all(isinstance(v, dict) for v in spec.values()):
            yield from _flatten(spec, full + ".")
        else:
            yield full, spec


def _metric(text, file) -> Metric:
    where = "[study.simulate] metrics"
    m = _METRIC.match(text) if isinstance(text, str) else None
    allowed = ["shudder", "shudder:SIGNAL", "onset:SIGNAL"] + [f"{k}:SIGNAL" for k in SIGNAL_METRICS] + \
        ["max:SIGNAL@T0:T1 (a window in s)"]
    if m is None:
        raise ModelError(f"cannot read metric {text!r}; metrics of the simulate analysis: {', '.join(allowed)}", file=file, where=where)
    kind, sig = m.group("kind"), m.group("signal")
    if kind not in ("shudder", "onset") + SIGNAL_METRICS:
        raise ModelError(f"unknown metric {kind!r}{suggest(kind, ('shudder', 'onset') + SIGNAL_METRICS)} for the simulate analysis; "
                         f"metrics: {', '.join(allowed)}", file=file, where=where)
    if kind != "shudder" and sig is None:
        raise ModelError(f"metric {text!r} names no signal: write {kind}:SIGNAL (e.g. {kind}:twist_angle)", file=file, where=where)
    window = None
    if m.group("t0") is not None:
        if kind == "shudder":
            raise ModelError(f"metric {text!r}: shudder takes no window (set [study.simulate] growth_window)", file=file, where=where)
        if kind == "onset":
            raise ModelError(f"metric {text!r}: onset takes no window", file=file, where=where)
        try:
            window = (float(m.group("t0")), float(m.group("t1")))
        except ValueError:
            raise ModelError(f"metric {text!r}: the window must be two times in s, e.g. max:{sig}@1.0:2.0", file=file, where=where) from None
        if not window[0] < window[1] or window[0] < 0:
            raise ModelError(f"metric {text!r}: the window [{window[0]:g}, {window[1]:g}] s is empty, reversed or negative",
                             file=file, where=where)
    return Metric(text, kind, sig, window)


def load_study(path) -> Study:
    """Read and check a study file (see :mod:`hpsnet.analysis.study`)."""
    path = Path(path)
    file = str(path)
    raw, data = _read_toml(path, file)
    st = raw["study"]
    model, analysis, method = _subject(st, path, file)
    samples, seed, chunk, so, levels = _sampling(st, method, file)
    vary_t = _table(st, "vary", "study.vary", file)
    if not vary_t:
        raise ModelError("[study.vary] is empty: name at least one parameter to vary, e.g. K_B = { tolerance = \"5 %\" }",
                         file=file, where="[study.vary]")
    vary = [_vary(n, s, file) for n, s in _flatten(vary_t)]
    for other in ("roots", "simulate", "modal"):
        if other in st and other != analysis:
            raise ModelError(f"[study.{other}] is for analysis = \"{other}\", but the analysis is {analysis!r}", file=file)
    out = Study(file=file, model=str(model), analysis=analysis, method=method, samples=samples, seed=seed, vary=vary,
                digest=hashlib.sha256(data).hexdigest(), chunk=chunk, second_order=so, levels=levels,
                name=str(st.get("name", path.stem)), description=str(st.get("description", "")))
    if analysis == "roots":
        out.roots = _roots_settings(st, file)
    elif analysis == "simulate":
        out.simulate, out.metrics = _simulate_settings(st, file)
    elif analysis == "modal":
        _check_keys(_table(st, "modal", "study.modal", file), MODAL_KEYS, "study.modal", file)
    return out


def _read_toml(path: Path, file: str) -> tuple[dict, bytes]:
    """(the study file's tables, its bytes); it has a [study] table and nothing else."""
    from hpsnet.core.files import read_bytes

    try:
        data = read_bytes(path)
    except FileNotFoundError:
        raise ModelError("no such study file", file=file) from None
    except OSError as exc:
        raise ModelError(f"cannot read: {exc.strerror or exc}", file=file) from None
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ModelError("not a UTF-8 text file", file=file) from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"malformed TOML: {exc}", file=file) from None
    if "study" not in raw or not isinstance(raw["study"], dict):
        raise ModelError("a study file has a [study] table (model, analysis, method, samples, seed, [study.vary])", file=file)
    for k in raw:
        if k != "study":
            raise ModelError(f"unknown table [{k}]; a study file has only [study] and its sub-tables", file=file)
    _check_keys(raw["study"], STUDY_KEYS, "study", file)
    return raw, data


def _subject(st: dict, path: Path, file: str) -> tuple[Path, str, str]:
    """(the model file's resolved path, the analysis, the sampling method)."""
    if "model" not in st or not isinstance(st["model"], str) or not st["model"]:
        raise ModelError("[study] model: give the model file, relative to the study file", file=file)
    model = (path.parent / st["model"]).resolve()
    if not model.exists():
        raise ModelError(f"no such model file {st['model']!r} (looked for {model})", file=file, where="[study] model")
    analysis = st.get("analysis")
    if analysis not in ANALYSES:
        raise ModelError(f"unknown analysis {analysis!r}{suggest(str(analysis), ANALYSES)}; analyses: {', '.join(ANALYSES)}",
                         file=file, where="[study] analysis")
    method = st.get("method", "monte_carlo")
    if method not in METHODS:
        raise ModelError(f"unknown method {method!r}{suggest(str(method), METHODS)}; methods: {', '.join(METHODS)}",
                         file=file, where="[study] method")
    return model, analysis, method


def _sampling(st: dict, method: str, file: str) -> tuple[int, int, int | None, bool, int]:
    """(samples, seed, chunk, second_order, levels), each checked against the method."""
    if "samples" not in st:
        raise ModelError("[study] samples: give the number of samples (sobol/morris: SALib's base N; grid: points per axis)", file=file)
    samples = _int(st["samples"], "[study] samples", file, lo=2 if method == "grid" else 1)
    seed = _int(st.get("seed", 0), "[study] seed", file, lo=0)
    chunk = _int(st["chunk"], "[study] chunk", file, lo=1) if "chunk" in st else None
    so = st.get("second_order", False)
    if not isinstance(so, bool):
        raise ModelError(f"second_order must be true or false, got {so!r}", file=file, where="[study] second_order")
    levels = _int(st.get("levels", 4), "[study] levels", file, lo=2)
    if "second_order" in st and method != "sobol":
        raise ModelError("second_order applies to method = \"sobol\"", file=file, where="[study] second_order")
    if "levels" in st and method != "morris":
        raise ModelError("levels applies to method = \"morris\"", file=file, where="[study] levels")
    return samples, seed, chunk, so, levels


def _roots_settings(st: dict, file: str) -> dict:
    """``[study.roots]``: the window, form, subsystem, operating inputs and reduction."""
    rt = _table(st, "roots", "study.roots", file)
    _check_keys(rt, ROOTS_KEYS, "study.roots", file)
    for k in ("re", "im"):
        if k not in rt:
            raise ModelError(f"[study.roots] {k}: give the window, e.g. re = [-200, 1], im = [1, 3500]", file=file)
    inputs = rt.get("inputs", {})
    if not isinstance(inputs, dict):
        raise ModelError("inputs: a table of operating inputs, e.g. inputs = { twist = \"0.5 deg\" }", file=file,
                         where="[study.roots] inputs")
    inputs = dict(inputs)
    for k, v in inputs.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise ModelError(f"input {k!r}: a number (SI) or a quantity, got {v!r}", file=file, where="[study.roots] inputs")
    out = {"re": _pair(rt["re"], "[study.roots] re", file), "im": _pair(rt["im"], "[study.roots] im", file),
           "form": rt.get("form", "network"), "subsystem": rt.get("subsystem", "coupled"),
           "inputs": inputs, "reduce": rt.get("reduce")}
    if not isinstance(out["form"], str):
        raise ModelError(f"form: the name of a form (network, or a plugin's), got {out['form']!r}", file=file,
                         where="[study.roots] form")
    if out["subsystem"] not in ("coupled", "hydraulic"):
        raise ModelError(f"unknown subsystem {out['subsystem']!r}; use 'coupled' or 'hydraulic'", file=file,
                         where="[study.roots] subsystem")
    if out["reduce"] is not None and not isinstance(out["reduce"], str):
        raise ModelError("reduce: the name of an [analysis.reductions.NAME] of the model", file=file, where="[study.roots] reduce")
    return out


def _simulate_settings(st: dict, file: str) -> tuple[dict, list[Metric]]:
    """``[study.simulate]``: the scenario and its settings, and the metrics."""
    sm = _table(st, "simulate", "study.simulate", file)
    _check_keys(sm, SIMULATE_KEYS, "study.simulate", file)
    if not isinstance(sm.get("scenario"), str):
        raise ModelError("[study.simulate] scenario: name a [scenarios.NAME] of the model", file=file)
    metrics = _metrics(sm, file)
    t_end = sm.get("t_end")
    if t_end is not None and (isinstance(t_end, bool) or not isinstance(t_end, (int, float)) or not t_end > 0):
        raise ModelError(f"t_end must be a time > 0 s, got {t_end!r}", file=file, where="[study.simulate] t_end")
    sig = sm.get("shudder_signal", "boost_force")
    if not isinstance(sig, str):
        raise ModelError("shudder_signal: the name of a signal", file=file, where="[study.simulate] shudder_signal")
    out = {"scenario": sm["scenario"], "t_end": None if t_end is None else float(t_end), "shudder_signal": sig,
           "shudder_band": _pair(sm["shudder_band"], "[study.simulate] shudder_band", file) if "shudder_band" in sm else (10.0, 40.0),
           "growth_window": _pair(sm["growth_window"], "[study.simulate] growth_window", file) if "growth_window" in sm else None}
    # onset:SIGNAL: the shudder band if the file gives one, else hpsnet.analysis.postprocess.oscillation_onset's (15, 30) Hz
    out["onset_band"] = out["shudder_band"] if "shudder_band" in sm else (15.0, 30.0)
    return out, metrics


def _metrics(sm: dict, file: str) -> list[Metric]:
    metrics = sm.get("metrics")
    if not isinstance(metrics, list) or not metrics:
        raise ModelError("[study.simulate] metrics: give a list such as [\"shudder\", \"max:twist_angle\"]", file=file)
    out = [_metric(m, file) for m in metrics]
    seen = set()
    for mt in out:
        if mt.text in seen:
            raise ModelError(f"metric {mt.text!r} is listed twice", file=file, where="[study.simulate] metrics")
        seen.add(mt.text)
    return out


def resolve_names(study: Study, model) -> None:
    """Fill in each entry's model symbol: a ``[parameters]`` name (bound by a component or not), a
    literal ``component.param``, a ``component.param`` bound to a ``[parameters]`` name or to the
    ``[fluid]`` table (that symbol), or ``fluid.property``.  Unknown names are errors whose list of
    valid names holds only names a study can vary."""
    seen = {}
    for v in study.vary:
        where = f"[study.vary] {v.name}"
        sym = v.name if v.name in model.symbols else _component_symbol(study, model, v.name, where)
        if sym in seen:
            raise study.error(f"{v.name!r} and {seen[sym]!r} are the same parameter ({sym})", where=where)
        seen[sym] = v.name
        v.symbol = sym


def _component_symbol(study: Study, model, name: str, where: str) -> str:
    """The symbol ``component.param`` is bound to (or an error saying why it cannot be varied)."""
    cname, dot, pname = name.partition(".")
    if dot and cname in model.components:
        pv = model.params.get(cname, {}).get(pname)
        comp = model.components[cname]
        if pv is None:
            raise study.error(f"component {cname!r} ({comp.type_name()}) has no parameter {pname!r}"
                              f"{suggest(pname, model.params.get(cname, {}))}", where=where)
        if pv.symbol is None:
            what = ("an expression of t" if pv.expr is not None else "a lookup table" if pv.table is not None
                    else "a default the file does not give")
            raise study.error(f"{name} is {what}, not a parameter of the model file; give it in the file to vary it",
                              where=where)
        return pv.symbol
    names = [n for n in model.symbols if "." not in n]
    raise study.error(f"unknown parameter {name!r}{suggest(name, list(model.symbols))}; vary a [parameters] name "
                      f"({', '.join(names) or 'the model has none'}), component.param or fluid.property", where=where)
