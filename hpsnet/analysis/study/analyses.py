"""What one sample computes: the evaluators of the three analyses.

An evaluator is built once, in the main process, from the model's compiled (cached) forms at the
nominal parameter vector; it is pickled (the compiled forms pickle as their generated source, see
:class:`hpsnet.assembly.codegen.GeneratedFunctions`) and sent to the workers, each of which unpickles and
compiles it once (:mod:`hpsnet.analysis.study.worker`).  A sample overrides the varied entries of the
nominal parameter vector -- no model is rebuilt, nothing is re-derived.

* :class:`ModalEvaluator` -- ``M, C, K`` of :func:`hpsnet.assembly.system.mechanical` at the sample's vector,
  the undamped modes (:func:`hpsnet.analysis.modal.undamped`, the part of :func:`hpsnet.analysis.modal.analyse` that
  gives the frequencies): ``f1 … fN``, the ascending natural frequencies of the non-rigid modes [Hz]
  (N of the nominal model; a sample with more rigid modes leaves the last ones empty).
* :class:`RootsEvaluator` -- the certified roots (:func:`hpsnet.analysis.roots.find_roots`) of the provider
  (:func:`hpsnet.assembly.characteristic.provider`, as ``hpsnet roots``/``hpsnet sweep`` use it) at the sample's
  vector, in the window of ``[study.roots]``: ``count`` (the certified count) and, for each root K of
  the nominal model (ascending Im, then Re), ``rK_re``/``rK_im``: the sample's root assigned to it by
  :func:`scipy.optimize.linear_sum_assignment` on the distances |λ_nominal − λ_sample| (empty when the
  sample has fewer roots than the nominal model).
* :class:`SimulateEvaluator` -- the time-domain model compiled once under the scenario
  (:func:`hpsnet.analysis.timedomain.compiled`), integrated at the sample's vector
  (:func:`hpsnet.analysis.timedomain.integrate`); the metrics of :func:`simulate_metrics`.

A sample whose values are past a parameter's bound, or whose analysis raises (a solver failure, no
operating point, no convergence), is ``failed`` with the message; the study goes on.
"""
from __future__ import annotations

import math

import numpy as np

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest

TWO_PI = 2.0 * math.pi


class Evaluator:
    """Base: the nominal parameter vector and which entries the study varies."""

    analysis = ""
    #: True: :meth:`setup` does not evaluate the nominal model (it returns None) -- it costs as much as a
    #: sample, so the run sends it to the workers as the first task
    deferred_nominal = False
    #: False: the evaluator keeps state between samples (it is correct, but not shared by threads)
    thread_safe = True

    def __init__(self, params: list[str], p0: np.ndarray):
        self.params = list(params)
        self.p0 = np.asarray(p0, float).copy()
        self.idx = np.zeros(0, int)
        self.dists = []
        self.columns: list[str] = []
        self.int_columns: set[str] = set()

    # -- set-up (main process) -----------------------------------------------------------------
    def nominal_values(self) -> dict:
        return dict(zip(self.params, self.p0.tolist()))

    def bind(self, study, dists) -> None:
        """Which entries of the parameter vector the varied parameters are."""
        idx = []
        for d in dists:
            try:
                idx.append(self.params.index(d.symbol))
            except ValueError:
                raise study.error(f"{d.symbol} is not a parameter of the {self.analysis} analysis of this model"
                                  f"{suggest(d.symbol, self.params)}", where=f"[study.vary] {d.name}") from None
        self.idx = np.array(idx, int)
        self.dists = list(dists)

    def setup(self) -> list:
        """Evaluate the nominal model, fix the output columns; returns the nominal outputs."""
        raise NotImplementedError

    def state(self) -> dict:
        """What :meth:`setup` fixed, JSON-ready (stored in DIR/study.json for ``--resume``)."""
        return {"columns": list(self.columns), "int_columns": sorted(self.int_columns)}

    def restore(self, state: dict) -> None:
        self.columns = list(state.get("columns", self.columns))
        self.int_columns = set(state.get("int_columns", self.int_columns))

    # -- per worker ------------------------------------------------------------------------------
    def prepare(self) -> None:
        """Compile the generated functions in this process (once)."""

    def vector(self, x) -> np.ndarray:
        p = self.p0.copy()
        p[self.idx] = x
        return p

    def compute(self, p: np.ndarray) -> list:
        raise NotImplementedError

    def run(self, x) -> tuple[str, str, list]:
        """(status, message, outputs) of one sample; never raises for a failing sample."""
        x = np.asarray(x, float)
        for d, v in zip(self.dists, x):
            msg = d.violates(float(v))
            if msg:
                return "failed", msg, [math.nan] * len(self.columns)
        try:
            with np.errstate(all="ignore"):
                out = self.compute(self.vector(x))
        except (KeyboardInterrupt, SystemExit):
            raise
        except ModelError as exc:
            return "failed", _one_line(exc.message if not exc.where else f"{exc.where}: {exc.message}"), [math.nan] * len(self.columns)
        except Exception as exc:  # noqa: BLE001 - a failing sample is recorded, the study goes on
            return "failed", _one_line(f"{type(exc).__name__}: {exc}"), [math.nan] * len(self.columns)
        out = [float(v) for v in out]
        if len(out) != len(self.columns):  # pragma: no cover - an evaluator bug
            raise RuntimeError(f"{len(out)} outputs for {len(self.columns)} columns")
        return "ok", "", out


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


# --------------------------------------------------------------------------------------- modal
class ModalEvaluator(Evaluator):
    analysis = "modal"

    def __init__(self, model):
        from hpsnet.assembly.system import mechanical

        cm = mechanical(model)
        super().__init__(cm.names, cm.values)
        cm.sources = {"mck": cm.sources["mck"]}     # only M, C, K travel to the workers
        cm._fns = {}
        self.cm = cm
        self.dofs = list(cm.dofs)
        self.n_modes = 0

    def frequencies(self, p):
        from hpsnet.analysis.modal import undamped

        M, C, K = self.cm.matrices(p)
        if not (np.all(np.isfinite(M)) and np.all(np.isfinite(K))):
            raise ModelError("M or K has non-finite entries at these values")
        w2, _, rigid = undamped(M, K)
        return np.sqrt(np.maximum(w2[~rigid], 0.0)) / TWO_PI

    def setup(self):
        f = self.frequencies(self.p0)
        self.n_modes = len(f)
        self.columns = [f"f{k + 1}" for k in range(self.n_modes)]
        return f.tolist()

    def state(self):
        return {**super().state(), "n_modes": self.n_modes}

    def restore(self, state):
        super().restore(state)
        self.n_modes = int(state.get("n_modes", len(self.columns)))

    def prepare(self):
        self.cm._fn("mck")

    def compute(self, p):
        f = self.frequencies(p)
        out = np.full(self.n_modes, np.nan)
        k = min(len(f), self.n_modes)
        out[:k] = f[:k]
        return out


# --------------------------------------------------------------------------------------- roots
class RootsEvaluator(Evaluator):
    analysis = "roots"
    thread_safe = False           # the provider re-solves the operating point in place

    def __init__(self, model_path, opts: dict):
        from hpsnet.assembly.characteristic import provider

        kw = {"form": opts.get("form", "network"), "subsystem": opts.get("subsystem", "coupled"),
              "reduction": opts.get("reduce")}
        if opts.get("inputs"):
            kw["inputs"] = dict(opts["inputs"])
        prov = provider(model_path, **kw)
        super().__init__(prov.names, prov.values)
        self.prov = prov
        self.rect = (*opts["re"], *opts["im"])
        self.nominal_roots = np.zeros(0, complex)

    def roots(self, p):
        from hpsnet.analysis.roots import RootSearchError, find_roots

        prov = self.prov
        try:
            res = find_roots(lambda s: prov.T(s, p), lambda s: prov.dT(s, p), self.rect, max_roots=200)
        except RootSearchError as exc:
            raise ModelError(str(exc)) from None
        r = np.asarray(res.roots, complex)
        order = np.lexsort((r.real, r.imag))
        return int(res.count), r[order]

    def setup(self):
        count, r = self.roots(self.p0)
        self.nominal_roots = r
        self.columns = ["count"] + [c for k in range(len(r)) for c in (f"r{k + 1}_re", f"r{k + 1}_im")]
        self.int_columns = {"count"}
        return [float(count)] + [v for z in r for v in (z.real, z.imag)]

    def state(self):
        return {**super().state(), "nominal_roots": [[z.real, z.imag] for z in self.nominal_roots]}

    def restore(self, state):
        super().restore(state)
        self.nominal_roots = np.array([complex(a, b) for a, b in state.get("nominal_roots", [])], complex)

    def compute(self, p):
        from scipy.optimize import linear_sum_assignment

        count, r = self.roots(p)
        nom = self.nominal_roots
        out = np.full(2 * len(nom), np.nan)
        if len(r) and len(nom):
            cost = np.abs(nom[:, None] - r[None, :])
            rows, cols = linear_sum_assignment(cost)
            for i, j in zip(rows, cols):
                out[2 * i], out[2 * i + 1] = r[j].real, r[j].imag
        return [float(count)] + out.tolist()


# --------------------------------------------------------------------------------------- simulate
class SimulateEvaluator(Evaluator):
    analysis = "simulate"
    deferred_nominal = True

    def __init__(self, model_path, opts: dict, metrics, file: str):
        from hpsnet.analysis import timedomain as td

        ct = td.compiled(model_path, opts["scenario"], t_end=opts.get("t_end"))
        super().__init__(ct.params, ct.values)
        self.ct = ct
        self.metrics = list(metrics)
        self.opts = dict(opts)
        sc = ct.scenario
        self.t_end = float(sc.t_end)
        gw = opts.get("growth_window")
        self.growth_window = tuple(gw) if gw is not None else (0.5 * self.t_end, self.t_end)
        for m in self.metrics:
            sig = m.signal if m.kind != "shudder" else (m.signal or opts["shudder_signal"])
            if sig not in ct.columns:
                raise ModelError(f"metric {m.text!r}: no signal {sig!r} in scenario {sc.name!r}{suggest(sig, ct.columns)}; "
                                 f"signals: {', '.join(ct.columns)}", file=file, where="[study.simulate] metrics")
            if m.kind == "onset" and not self.t_end > 1.0:
                raise ModelError(f"metric {m.text!r}: the signal's level is its median over 1-2 s, and the run ends at "
                                 f"{self.t_end:g} s", file=file, where="[study.simulate] metrics")
            if m.window is not None and m.window[1] > self.t_end + 1e-12:
                raise ModelError(f"metric {m.text!r}: the window ends after the run ({self.t_end:g} s)", file=file,
                                 where="[study.simulate] metrics")
        if not (0 <= self.growth_window[0] < self.growth_window[1] <= self.t_end + 1e-12):
            raise ModelError(f"growth_window [{self.growth_window[0]:g}, {self.growth_window[1]:g}] s is not within the run "
                             f"[0, {self.t_end:g}] s", file=file, where="[study.simulate] growth_window")
        self.columns = [c for m in self.metrics for c in m.columns(opts["shudder_signal"])]
        self.int_columns = {c for c in self.columns if c.endswith("_detected")}

    def setup(self):
        return None                     # deferred: the nominal run is a task

    def prepare(self):
        from hpsnet.analysis.timedomain.integrate import prepare_kernel

        # compiles the generated kernels, and the compiled integrator (numba) where it is used: once per worker
        prepare_kernel(self.ct.problem(self.p0), self.ct.scenario)

    def compute(self, p):
        from hpsnet.analysis import timedomain as td

        res = td.integrate(self.ct.problem(p), self.ct.scenario)
        return simulate_metrics(res, self.metrics, self.opts["shudder_signal"], tuple(self.opts["shudder_band"]),
                                self.growth_window, tuple(self.opts.get("onset_band", (15.0, 30.0))))


# --------------------------------------------------------------------------------------- metrics
def shudder_growth(t, x, band, window, *, env_window=0.1) -> float:
    """The growth rate [1/s] of the oscillation of ``x`` in ``band`` over the time ``window``: the
    least-squares slope of ln(envelope) against t (:func:`hpsnet.analysis.postprocess.envelope_growth` of
    :func:`hpsnet.analysis.postprocess.band_envelope`, the envelope of :func:`hpsnet.analysis.postprocess.shudder`) where
    the centred moving average is defined (half an envelope window in from the ends of the record):
    > 0 a growing oscillation (e^(σt) with σ the rate), < 0 a decaying one.  NaN if the window holds
    fewer than ten envelope points or the envelope vanishes."""
    from hpsnet.analysis.postprocess import band_envelope, envelope_growth

    g = envelope_growth(t, band_envelope(t, x, band, env_window), window)
    return math.nan if g is None else g


def _value(v) -> float:
    return math.nan if v is None else float(v)


def simulate_metrics(res, metrics, shudder_signal: str, band=(10.0, 40.0), growth_window=None,
                     onset_band=(15.0, 30.0)) -> list[float]:
    """The metric values of one simulation result (the columns of :meth:`Metric.columns`, in order).

    * ``shudder`` (``shudder:SIGNAL``): :func:`hpsnet.analysis.postprocess.shudder` of the signal (default
      ``boost_force``) in ``shudder_band`` -- ``shudder_detected`` (1/0), ``shudder_frequency_hz`` and
      ``shudder_onset_s`` (empty when nothing is detected), ``shudder_growth``
      (:func:`shudder_growth` over ``growth_window``, default the second half of the run);
    * ``onset:SIGNAL``: :func:`hpsnet.analysis.postprocess.oscillation_onset` of the signal with its defaults
      (level over 1-2 s, onset/reach at 5 %/10 % of the level after 0.3 s) in ``onset_band`` --
      ``SIGNAL_onset_s``, ``SIGNAL_reach_s``, ``SIGNAL_peak``, ``SIGNAL_start``,
      ``SIGNAL_frequency_hz``, ``SIGNAL_level`` (empty where it gives None);
    * ``max``/``min``/``mean``/``final`` ``:SIGNAL`` (``@T0:T1``: over that window of t; ``final`` is
      the last sample in it).
    """
    from hpsnet.analysis.postprocess import oscillation_onset, shudder
    from .spec import ONSET_COLUMNS

    t = res.t
    out = []
    gw = growth_window if growth_window is not None else (0.5 * t[-1], t[-1])
    for m in metrics:
        if m.kind == "shudder":
            x = res[m.signal or shudder_signal]
            s = shudder(t, x, band)
            det = bool(s["detected"])
            out += [1.0 if det else 0.0,
                    float(s["frequency_hz"]) if det else math.nan,
                    shudder_growth(t, x, band, gw),
                    float(s["onset_s"]) if det else math.nan]
            continue
        if m.kind == "onset":
            o = oscillation_onset(t, res[m.signal], band=onset_band)
            out += [_value(o[k]) for k in ONSET_COLUMNS]
            continue
        x = res[m.signal]
        if m.window is not None:
            sel = (t >= m.window[0] - 1e-12) & (t <= m.window[1] + 1e-12)
            x = x[sel]
            if x.size == 0:
                out.append(math.nan)
                continue
        if m.kind == "max":
            out.append(float(np.max(x)))
        elif m.kind == "min":
            out.append(float(np.min(x)))
        elif m.kind == "mean":
            out.append(float(np.mean(x)))
        else:
            out.append(float(x[-1]))
    return out


def make_evaluator(study, model) -> Evaluator:
    if study.analysis == "modal":
        return ModalEvaluator(model)
    if study.analysis == "roots":
        try:
            return RootsEvaluator(study.model, study.roots)
        except ModelError as exc:
            raise exc.located(file=study.file, where="[study.roots]")
    try:
        return SimulateEvaluator(study.model, study.simulate, study.metrics, study.file)
    except ModelError as exc:
        raise exc.located(file=study.file, where="[study.simulate]")
