"""A scenario rerun over values of a parameter: the ripple of a signal vs the forcing frequency.

Thesis 4.3 (Fig 4.18): every value of the parameter (e.g. the pump speed) is one
simulation of the scenario; in a time window the ripple of the signal (e.g. the
boost force) is measured at the forcing frequency -- an expression of the
parameters (``"pump.vanes*pump.speed_rpm/60"``) or, without one, the dominant
frequency in the window or a band (:mod:`hpsnet.analysis.postprocess`).  The peak of the
amplitude over the ripple frequency is refined by a parabola through its
neighbours.  :func:`sweep_scenario` returns the rows and the peak as a plain dict
(``hpsnet sweep-scenario --json`` prints it).
"""
from __future__ import annotations

import math

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest
from .compile import compiled
from .integrate import integrate
from .result import IntegrationError
from .signals import parse_signal


def clip_window(window, t_end):
    """The time window (default 1.6-1.7 s), validated; one beyond t_end keeps its length and ends at t_end."""
    t0, t1 = (1.6, 1.7) if window is None else (float(window[0]), float(window[1]))
    if not t1 > t0 or t0 < 0:
        raise ModelError(f"--window: need 0 <= T0 < T1, got {t0:g} {t1:g}", where="--window")
    if t1 > t_end:                       # clipped to the simulated time: keep the length, end at t_end
        length = t1 - t0
        t1 = t_end
        t0 = max(0.0, t_end - length)
    return t0, t1


def sweep_one(job):
    """One simulation of the sweep -> a row (a top-level function: it runs in a subprocess with ``jobs``)."""
    from hpsnet.analysis.postprocess import dominant_frequency, ripple_amplitude

    ct, param, v, signal, window, band, fexpr = job
    pv = ct.param_vector({param: v})
    prob = ct.problem(pv)
    try:
        res = integrate(prob, ct.scenario)
    except IntegrationError as exc:
        return {"value": v, "ripple_hz": None, "ripple_rad_s": None, "amplitude": None, "error": str(exc)}
    x = res[signal]
    dom = dominant_frequency(res.t, x, window, band)
    freq = eval_frequency(fexpr, ct, pv) if fexpr is not None else None
    r = ripple_amplitude(res.t, x, window, frequency=freq, band=band)
    return {"value": v, "ripple_hz": r.frequency_hz, "ripple_rad_s": 2 * math.pi * r.frequency_hz, "amplitude": r.amplitude,
            "dominant_hz": dom.frequency_hz, "dominant_amplitude": dom.amplitude, "mean": r.mean, "wall_s": res.stats["wall_s"]}


def parse_frequency(text, ct):
    """The forcing frequency: an expression of the parameters [Hz] (e.g. "pump.vanes*pump.speed_rpm/60"), validated."""
    import sympy as sp

    ns = {n: sp.Symbol(n) for n in ct.params}
    expr = parse_signal(text, ns, "--frequency")
    if expr.has(sp.Symbol("t")):
        raise ModelError(f"--frequency {text!r} must not depend on t", where="--frequency")
    val = eval_frequency(expr, ct, ct.values)
    if not val > 0:
        raise ModelError(f"--frequency {text!r} is {val:g} Hz at the file's values; it must be > 0", where="--frequency")
    return expr


def eval_frequency(expr, ct, pv):
    """The frequency expression at the parameter vector ``pv``."""
    import sympy as sp

    sub = {sp.Symbol(n): float(x) for n, x in zip(ct.params, pv)}
    return float(sp.sympify(expr, strict=True).xreplace(sub).evalf())


def peak(rows):
    """The largest amplitude, and the parabola through it and its neighbours (amplitude vs ripple frequency)."""
    ok = [r for r in rows if r.get("amplitude") is not None]
    if not ok:
        return None
    ok.sort(key=lambda r: r["ripple_hz"])
    k = max(range(len(ok)), key=lambda i: ok[i]["amplitude"])
    pk = {key: ok[k][key] for key in ("value", "ripple_hz", "ripple_rad_s", "amplitude")}
    pk["at_edge"] = k in (0, len(ok) - 1)
    if 0 < k < len(ok) - 1:
        (x0, y0), (x1, y1), (x2, y2) = [(ok[i]["ripple_hz"], ok[i]["amplitude"]) for i in (k - 1, k, k + 1)]
        den = (x0 - x1) * (x0 - x2) * (x1 - x2)
        if den != 0:
            a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
            b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / den
            if a < 0:
                xv = -b / (2 * a)
                if x0 <= xv <= x2:
                    pk["interpolated_hz"] = xv
                    pk["interpolated_rad_s"] = 2 * math.pi * xv
    return pk


def sweep_scenario(path, scenario, param, values, *, signal="boost_force", window=None, band=None, frequency=None,
                   t_end=None, jobs=1, use_cache=True, progress=None) -> dict:
    """Simulate ``scenario`` of ``path`` once per value of ``param`` and measure the ripple of ``signal``.

    ``window`` (T0, T1) [s] (default 1.6-1.7, clipped to t_end); ``band`` (F0, F1) [Hz]: look for the
    ripple there; ``frequency``: the forcing frequency as an expression of parameters (text) -- else the
    dominant frequency in the window; ``jobs`` > 1: parallel simulations (processes); ``progress(msg)``:
    one message per simulation.  Returns ``{"model", "scenario", "param", "signal", "window", "t_end",
    "rows", "peak", "frequency", "warning", "failed"}``, one row per value (``error`` for a failed one).
    Raises :class:`~hpsnet.core.errors.ModelError` on bad arguments or when every simulation failed.
    """
    say = progress
    if t_end is not None and not t_end > 0:
        raise ModelError(f"t_end must be > 0, got {t_end:g}", file=path, where="--t-end")
    ct = compiled(path, scenario, t_end=t_end, use_cache=use_cache)
    band = _check_arguments(ct, path, param, signal, jobs, band)
    window = clip_window(window, ct.scenario.t_end)
    fexpr = parse_frequency(frequency, ct) if frequency else None
    work = [(ct, param, v, signal, window, band, fexpr) for v in values]
    if say:
        say(f"{len(values)} simulation(s) of scenario {ct.scenario.name!r} over {ct.scenario.t_end:g} s; "
            f"{signal} ripple in [{window[0]:g}, {window[1]:g}] s")
    rows = _run_all(work, jobs, param, say)
    if all(r["amplitude"] is None for r in rows):
        raise ModelError(f"every simulation of the sweep failed; first: {rows[0]['error']}", file=path)
    warning = _free_mode_warning(rows) if fexpr is None else None
    if warning and say:
        say("warning: " + warning)
    return {"model": ct.model_name, "scenario": ct.scenario.name, "param": param, "signal": signal,
            "window": list(window), "t_end": ct.scenario.t_end, "rows": rows, "peak": peak(rows),
            "frequency": frequency, "warning": warning,
            "failed": sum(r["amplitude"] is None for r in rows)}


def _check_arguments(ct, path, param, signal, jobs, band):
    """The parameter, the signal, ``jobs`` and ``band`` validated (one-line errors); the band as a tuple."""
    if param not in ct.params:
        raise ModelError(f"unknown parameter {param!r}{suggest(param, ct.params)}; give a parameter symbol "
                         f"(component.param or a [parameters] name)", file=path, where="--param")
    if signal not in ct.columns:
        raise ModelError(f"unknown signal {signal!r}{suggest(signal, ct.columns)}; signals: {', '.join(ct.columns)}",
                         file=path, where="--signal")
    if jobs < 1:
        raise ModelError(f"--jobs must be >= 1, got {jobs}", where="--jobs")
    band = tuple(band) if band else None
    if band is not None and not 0 <= band[0] < band[1]:
        raise ModelError(f"--band: need 0 <= F0 < F1, got {band[0]:g} {band[1]:g}", where="--band")
    return band


def _run_all(work, jobs, param, say):
    """The rows of the sweep in the order of ``work``: in this process, or ``jobs`` processes."""
    rows = [None] * len(work)

    def report(n, r):
        say(f"[{n + 1}/{len(work)}] {param} = {r['value']:g}: "
            + (f"ripple {r['ripple_hz']:.2f} Hz, amplitude {r['amplitude']:.4g}" if r["amplitude"] is not None else r["error"]))

    if jobs == 1 or len(work) == 1:
        for i, job in enumerate(work):
            rows[i] = sweep_one(job)
            if say:
                report(i, rows[i])
        return rows
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futs = {ex.submit(sweep_one, job): i for i, job in enumerate(work)}
        for n, fu in enumerate(as_completed(futs)):
            i = futs[fu]
            rows[i] = fu.result()
            if say:
                report(n, rows[i])
    return rows


def _free_mode_warning(rows):
    """A warning when the dominant frequency hardly changes over the sweep (a free mode, not the forcing)."""
    ok = [r for r in rows if r["amplitude"] is not None]
    if len(ok) < 3:
        return None
    fs = [r["ripple_hz"] for r in ok]
    if max(fs) - min(fs) < 0.02 * (sum(fs) / len(fs)):
        return (f"the dominant frequency hardly changes over the sweep ({min(fs):.2f}-{max(fs):.2f} Hz): it is a free "
                f"mode of the model rather than the forcing; give the forcing frequency with --frequency EXPR "
                f"(e.g. \"pump.vanes*pump.speed_rpm/60\") or a --band")
    return None
