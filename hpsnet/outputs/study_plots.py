"""``--plot``: one figure of a study's results.

* Histograms of the outputs (up to 12, those that vary), the nominal value marked (red line);
* scatter plots of each of up to four outputs against its most influential parameter (Sobol ST,
  Morris μ*, else |Spearman ρ|), the nominal point marked;
* for ``method = "sobol"``: bar charts of SALib's total-order indices ST (with S1 and the
  confidence intervals) per parameter, for up to four outputs.
"""
from __future__ import annotations

import math

import numpy as np

MAX_HIST = 12
MAX_SCATTER = 4
MAX_BARS = 4


def _varying(columns, Y):
    from hpsnet.analysis.study.summary import varies

    return [j for j in range(len(columns)) if varies(Y[:, j])]


def plot_study(path, summary, study, dists, columns, nominal, X, Y, status) -> None:
    from hpsnet.outputs.plots import pyplot, save
    from hpsnet.analysis.study.summary import ranking

    plt = pyplot()
    names = [d.name for d in dists]
    hist = _varying(columns, Y)[:MAX_HIST]
    ranked = [(j, ranking(summary, columns[j])) for j in _varying(columns, Y)]
    ranked = [(j, r) for j, r in ranked if r]
    if summary.get("sensitivity") and study.method == "sobol":
        ranked.sort(key=lambda jr: -jr[1][0][1])
    scatter = ranked[:MAX_SCATTER]
    bars = [j for j, _ in ranked[:MAX_BARS]] if study.method == "sobol" and summary.get("sensitivity") else []
    ncol = max(1, min(4, max(len(hist), len(scatter), len(bars))))
    rows_h = max(1, math.ceil(len(hist) / ncol)) if hist else 0
    rows = rows_h + (1 if scatter else 0) + (1 if bars else 0)
    rows = max(rows, 1)
    fig = plt.figure(figsize=(4.0 * ncol, 3.0 * rows))
    k = 1
    for n, j in enumerate(hist):
        ax = fig.add_subplot(rows, ncol, k + n)
        y = Y[:, j]
        y = y[np.isfinite(y)]
        ax.hist(y, bins=min(40, max(5, int(math.sqrt(y.size)))), color="#4a7ab5", alpha=0.85)
        nom = nominal[j] if j < len(nominal) else None
        if nom is not None and np.isfinite(nom):
            ax.axvline(nom, color="r", lw=1.5, label="nominal")
        ax.set_title(columns[j], fontsize=9)
        ax.tick_params(labelsize=7)
        if n == 0:
            ax.legend(fontsize=7)
    k = rows_h * ncol + 1
    for n, (j, r) in enumerate(scatter):
        ax = fig.add_subplot(rows, ncol, k + n)
        p = r[0][0]
        i = names.index(p)
        ok = np.isfinite(Y[:, j])
        ax.plot(X[ok, i], Y[ok, j], ".", ms=3, alpha=0.6)
        nom = nominal[j] if j < len(nominal) else None
        if nom is not None and np.isfinite(nom) and np.isfinite(dists[i].nominal):
            ax.plot([dists[i].nominal], [nom], "r*", ms=10)
        ax.set_xlabel(f"{p} [{dists[i].unit or 'SI'}]", fontsize=8)
        ax.set_ylabel(columns[j], fontsize=8)
        ax.set_title(f"{columns[j]} vs {p} ({r[0][1]:.2f})", fontsize=8)
        ax.tick_params(labelsize=7)
    if scatter:
        k += ncol
    for n, j in enumerate(bars):
        ax = fig.add_subplot(rows, ncol, k + n)
        s = summary["sensitivity"][columns[j]]
        st = [s[p]["ST"] or 0.0 for p in names]
        stc = [s[p]["ST_conf"] or 0.0 for p in names]
        s1 = [s[p]["S1"] or 0.0 for p in names]
        xs = np.arange(len(names))
        ax.bar(xs - 0.2, st, 0.4, yerr=stc, label="ST", color="#c0504d", capsize=2)
        ax.bar(xs + 0.2, s1, 0.4, label="S1", color="#9bbb59")
        ax.set_xticks(xs)
        ax.set_xticklabels(names, rotation=60, fontsize=7, ha="right")
        ax.set_title(f"Sobol indices: {columns[j]}", fontsize=8)
        ax.tick_params(labelsize=7)
        if n == 0:
            ax.legend(fontsize=7)
    st = summary["study"]
    fig.suptitle(f"{st['name']}: {st['analysis']} study ({st['method']}, {st['n_samples']} samples, "
                 f"{st['failed']} failed)", fontsize=10)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)
