"""The statistics of a study and SALib's sensitivity indices.

``summary.json``::

    {"study": {...what ran...}, "complete": true,
     "nominal": {OUTPUT: value at the nominal parameters},
     "outputs": {OUTPUT: {"mean", "std", "q05", "q50", "q95", "failed_fraction", "n"}},
     "sensitivity": {OUTPUT: {PARAM: {"S1", "S1_conf", "ST", "ST_conf"}}}      # method = "sobol"
     "sensitivity": {OUTPUT: {PARAM: {"mu_star", "sigma"}}}                    # method = "morris"
     "influence":   {OUTPUT: {PARAM: Spearman rank correlation}}               # the other methods

The statistics are over the samples with a value for the output (``std`` with ddof = 1;
quantiles by :func:`numpy.quantile`, linear; ``n`` of them: an ok sample may have no value, such as
the frequency of a shudder not detected); ``failed_fraction`` is the fraction of samples that failed.  Sobol' indices
are :func:`SALib.analyze.sobol.analyze` on the outputs in SALib's sample order (with
``seed`` = the study's seed for its bootstrap confidence intervals); Morris's are
:func:`SALib.analyze.morris.analyze` on the unit-space trajectories (μ* and σ of the elementary effects per
unit of the parameter's normalised range).  SALib needs every sample: an output with a missing value
gets no indices and is listed in ``"sensitivity_skipped"`` with the reason.  Null stands for
"no value" everywhere (JSON has no NaN).
"""
from __future__ import annotations

import math
import warnings

import numpy as np


#: an output whose spread is below this fraction of its size is constant (rounding noise, not an effect)
REL_NOISE = 1e-9


def varies(y: np.ndarray) -> bool:
    """Whether the values with a value (finite) differ by more than rounding noise."""
    y = np.asarray(y, float)
    y = y[np.isfinite(y)]
    if y.size < 2:
        return False
    return float(np.ptp(y)) > REL_NOISE * max(float(np.max(np.abs(y))), 1e-300)


def output_stats(y: np.ndarray, failed: np.ndarray | None = None) -> dict:
    """mean/std/quantiles over the samples with a value; ``failed_fraction``: the samples that failed;
    ``n``: how many values the statistics are over (a sample can be ok and still have no value for an
    output: the frequency of a shudder that was not detected, a root the sample does not have)."""
    y = np.asarray(y, float)
    ok = np.isfinite(y)
    n, k = y.size, int(np.count_nonzero(ok))
    nf = int(np.count_nonzero(failed)) if failed is not None else n - k
    out = {"mean": None, "std": None, "q05": None, "q50": None, "q95": None,
           "failed_fraction": (nf / n) if n else None, "n": k}
    if k:
        v = y[ok]
        with np.errstate(all="ignore"):
            q = np.quantile(v, [0.05, 0.5, 0.95])
            out.update(mean=_f(np.mean(v)), std=_f(np.std(v, ddof=1)) if k > 1 else 0.0,
                       q05=_f(q[0]), q50=_f(q[1]), q95=_f(q[2]))
    return out


def _f(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def sensitivity(method: str, names: list[str], columns: list[str], U: np.ndarray, Y: np.ndarray, *, seed: int,
                second_order: bool = False, levels: int = 4) -> tuple[dict, dict]:
    """(sensitivity, skipped) for sobol/morris by SALib."""
    from .sampling import salib_problem_names

    problem = salib_problem_names(names)
    sens, skipped = {}, {}
    for j, c in enumerate(columns):
        y = Y[:, j]
        bad = int(np.count_nonzero(~np.isfinite(y)))
        if bad:
            skipped[c] = f"{bad} of {y.size} samples have no value"
            continue
        if not varies(y):
            skipped[c] = "the output is the same in every sample (within rounding)"
            continue
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            if method == "sobol":
                from SALib.analyze import sobol as salib_sobol

                S = salib_sobol.analyze(problem, y, calc_second_order=second_order, seed=seed, print_to_console=False)
                sens[c] = {n: {"S1": _f(S["S1"][i]), "S1_conf": _f(S["S1_conf"][i]), "ST": _f(S["ST"][i]),
                               "ST_conf": _f(S["ST_conf"][i])} for i, n in enumerate(names)}
            else:
                from SALib.analyze import morris as salib_morris

                S = salib_morris.analyze(problem, U, y, num_levels=levels, seed=seed, print_to_console=False)
                sens[c] = {n: {"mu_star": _f(S["mu_star"][i]), "sigma": _f(S["sigma"][i])} for i, n in enumerate(names)}
    return sens, skipped


def _rank(a: np.ndarray) -> np.ndarray:
    """Ranks 1..n, ties given their average rank (as scipy.stats.rankdata; scipy.stats costs ~2 s to import)."""
    n = a.size
    sorter = np.argsort(a, kind="mergesort")
    inv = np.empty(n, np.intp)
    inv[sorter] = np.arange(n)
    s = a[sorter]
    obs = np.r_[True, s[1:] != s[:-1]]
    dense = obs.cumsum()[inv]
    count = np.r_[np.nonzero(obs)[0], n]
    return 0.5 * (count[dense] + count[dense - 1] + 1)


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    rx, ry = _rank(np.asarray(x, float)), _rank(np.asarray(y, float))
    rx -= rx.mean()
    ry -= ry.mean()
    den = math.sqrt(float(np.dot(rx, rx)) * float(np.dot(ry, ry)))
    return float(np.dot(rx, ry)) / den if den > 0 else math.nan


def influence(names: list[str], columns: list[str], X: np.ndarray, Y: np.ndarray) -> dict:
    """Spearman rank correlation of each output with each parameter (over the samples with a value)."""
    out = {}
    for j, c in enumerate(columns):
        y = Y[:, j]
        ok = np.isfinite(y)
        if np.count_nonzero(ok) < 3 or not varies(y):
            continue
        row = {}
        for i, n in enumerate(names):
            x = X[ok, i]
            row[n] = _f(spearman(x, y[ok])) if np.ptp(x) > 0 else None
        out[c] = row
    return out


def summarize(study, dists, columns, nominal, design, Y: np.ndarray, status: list[str], *, complete: bool = True) -> dict:
    names = [d.name for d in dists]
    n = design.n
    failed = np.array([s == "failed" for s in status], bool)
    summary = {
        "study": {"file": study.file, "name": study.name, "model": study.model, "analysis": study.analysis,
                  "method": study.method, "samples_setting": study.samples, "seed": study.seed, "n_samples": n,
                  "parameters": {d.name: d.as_json() for d in dists}},
        "complete": bool(complete),
        "nominal": {c: _f(v) for c, v in zip(columns, nominal)},
        "outputs": {c: output_stats(Y[:, j], failed) for j, c in enumerate(columns)},
    }
    summary["study"]["ok"] = int(sum(1 for s in status if s == "ok"))
    summary["study"]["failed"] = int(sum(1 for s in status if s == "failed"))
    if not complete:
        return summary
    if study.method in ("sobol", "morris"):
        sens, skipped = sensitivity(study.method, names, columns, design.U, Y, seed=study.seed,
                                    second_order=study.second_order, levels=study.levels)
        summary["sensitivity"] = sens
        if skipped:
            summary["sensitivity_skipped"] = skipped
    else:
        summary["influence"] = influence(names, columns, design.X, Y)
    return summary


def ranking(summary: dict, output: str) -> list[tuple[str, float]]:
    """The parameters by influence on ``output``: Sobol ST, Morris μ*, or |Spearman ρ|, largest first."""
    s = (summary.get("sensitivity") or {}).get(output)
    if s is not None:
        key = "ST" if summary["study"]["method"] == "sobol" else "mu_star"
        items = [(p, v.get(key)) for p, v in s.items()]
    else:
        items = [(p, None if v is None else abs(v)) for p, v in ((summary.get("influence") or {}).get(output) or {}).items()]
    items = [(p, float(v)) for p, v in items if v is not None and math.isfinite(v)]
    return sorted(items, key=lambda kv: -kv[1])
