"""Plots of the time-domain commands (matplotlib, an optional extra): simulation panels and
the scenario sweep.  Files are written atomically."""
from __future__ import annotations

from hpsnet.core.errors import ModelError
from .plots import pyplot, save


def default_panels(res, sc) -> list[list[str]]:
    """The scenario's ``plot`` panels, else one panel per derived signal (else the first DOFs)."""
    if sc.plot:
        return sc.plot
    if sc.signals:
        return [[s] for s in sc.signals if s in res.columns][:6]
    return [[c] for c in res.columns[:4]]


def check_panels(sc, columns, file=None) -> list[list[str]]:
    """The panels :func:`plot_result` draws for a result with ``columns``; an unknown signal is an error
    (``hpsnet simulate`` checks this before the run)."""
    from types import SimpleNamespace

    columns = list(columns)
    panels = default_panels(SimpleNamespace(columns=columns), sc)
    for panel in panels:
        for name in panel:
            if name not in columns:
                raise ModelError(f"unknown signal {name!r} in a plot panel; signals: {', '.join(columns)}",
                                 file=file, where=f"[scenarios.{sc.name}] plot")
    if not panels:
        raise ModelError("nothing to plot: the result has no signals", file=file, where=f"[scenarios.{sc.name}] plot")
    return panels


def plot_result(res, sc, path, title=""):
    """Stacked time panels (thesis Figs 4.12-4.14 style), written atomically (110 dpi, the format of the extension)."""
    plt = pyplot()
    panels = check_panels(sc, res.columns)
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.2 * len(panels) + 0.6), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        for k, name in enumerate(panel):
            ax.plot(res.t, res[name], ("-" if k == 0 else "--"), lw=1.0, label=name)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    try:
        save(fig, path, tight=False)
    finally:
        plt.close(fig)


def plot_sweep(rows, peak, path, title=""):
    """Ripple amplitude vs the pressure-ripple frequency of a scenario sweep (thesis Fig 4.18), the peak marked."""
    plt = pyplot()
    ok = sorted((r for r in rows if r["amplitude"] is not None), key=lambda r: r["ripple_rad_s"])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot([r["ripple_rad_s"] for r in ok], [r["amplitude"] for r in ok], "o-", lw=1.2)
    if peak:
        ax.axvline(peak.get("interpolated_rad_s", peak["ripple_rad_s"]), color="r", lw=0.8, ls="--",
                   label=f"peak {peak.get('interpolated_hz', peak['ripple_hz']):.1f} Hz")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel("pressure-ripple frequency [rad/s]")
    ax.set_ylabel("ripple amplitude")
    ax.grid(True, alpha=0.3)
    sec = ax.secondary_xaxis("top", functions=(lambda w: w / 6.283185307179586, lambda f: f * 6.283185307179586))
    sec.set_xlabel("[Hz]")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)
