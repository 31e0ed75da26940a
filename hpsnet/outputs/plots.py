"""Plots (matplotlib, an optional extra).  Files are written atomically."""
from __future__ import annotations

import io

from hpsnet.core.errors import ModelError
from hpsnet.core.output import PLOT_FORMATS, atomic_write, check_output


def pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ModelError("plots need matplotlib: pip install 'hpsnet[plots]'") from None
    return plt


def save(fig, path: str, *, tight: bool = True) -> None:
    """Draw ``fig`` to ``path`` in the format its extension names (:data:`~hpsnet.core.output.PLOT_FORMATS`)."""
    fmt = check_output(path, PLOT_FORMATS, option="--plot")
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110, **({"bbox_inches": "tight"} if tight else {}))
    atomic_write(path, buf.getvalue())


def det_map(T, rect, roots, *, grid=(160, 400), title="", figsize=(6, 8)):
    """The figure of ``log10 |det T(λ)|`` over ``rect = (re0, re1, im0, im1)``, each row relative to its
    median, with the ``roots`` marked (``hpsnet roots --map``, the HTML report).  ``T``: λ array ->
    stack of matrices."""
    import numpy as np

    plt = pyplot()
    re0, re1, im0, im1 = rect
    X, Y = np.meshgrid(np.linspace(re0, re1, grid[0]), np.linspace(im0, im1, grid[1]))
    s = (X + 1j * Y).ravel()
    out = np.empty(s.size)
    for k in range(0, s.size, 4000):
        _, ld = np.linalg.slogdet(T(s[k:k + 4000]))
        out[k:k + 4000] = ld / np.log(10)
    Z = out.reshape(X.shape)
    # |det T| grows by tens of decades along Im λ (the network's polynomial degree), which hides the
    # roots' dips: each row (one Im λ) is shown relative to its median, so a root is a local minimum
    Z = Z - np.median(Z, axis=1, keepdims=True)
    fig, ax = plt.subplots(figsize=figsize)
    m = ax.pcolormesh(X, Y, Z, shading="auto", cmap="viridis", vmin=max(float(Z.min()), -6.0), vmax=min(float(Z.max()), 3.0))
    fig.colorbar(m, ax=ax, label="log10 |det T|, relative to the median at the same Im λ")
    r = np.asarray(roots)
    if r.size:
        ax.plot(r.real, r.imag, "r+", ms=10, mew=1.5, label=f"{len(r)} certified roots")
        ax.legend(loc="upper left", fontsize=8)
    ax.set_xlabel("Re λ [1/s]")
    ax.set_ylabel("Im λ [rad/s]")
    ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return fig


def mode_shapes(modes, path: str, title: str = "") -> None:
    """One panel per mode: the unit-max mode shape as vertical lines on the DOFs (thesis Figs 4.1–4.11)."""
    plt = pyplot()
    import numpy as np

    n = len(modes.omega2)
    cols = 3
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.6 * rows), squeeze=False)
    x = np.arange(len(modes.dofs))
    for k in range(rows * cols):
        ax = axes[k // cols][k % cols]
        if k >= n:
            ax.axis("off")
            continue
        phi = modes.shapes[:, k]
        ax.vlines(x, 0, phi, color="C0", lw=2)
        ax.plot(x, phi, "o", color="C0", ms=3)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylim(-1.15, 1.15)
        f = modes.frequencies_hz[k]
        z = modes.damping_ratios[k]
        lab = "rigid body (0 Hz)" if modes.rigid[k] else f"{f:.2f} Hz, ζ={z:.3g}"
        ax.set_title(f"mode {k + 1}: {lab}\ndominant: {modes.dominant(k)}", fontsize=8)
        ax.set_xticks(x)
        ax.set_xticklabels(modes.dofs, rotation=70, fontsize=6)
        ax.tick_params(axis="y", labelsize=6)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)
