"""The quasi-static valve characteristic of a steering model (``hpsnet valve``; thesis Fig 4.15).

For valve twists φ in [−φ_max, φ_max]: the static operating point of the time-domain model at
that twist (:func:`hpsnet.linearise.static_state`: mechanism at rest, the cylinder blocked,
steady hydraulics), and there the declared signals of the valve characteristic and every
hydraulic pressure.  The twist is the operating input the valve declares
(``operating_inputs = {"twist": ("spool", "sleeve")}``); the signals are the model's
``[analysis.signals]`` named in :data:`SIGNALS_VALVE`.
"""
from __future__ import annotations

import numpy as np

from hpsnet.errors import ModelError
from hpsnet.model import as_model

#: the operating input the steering valve declares (spool − sleeve)
VALVE_INPUT = "twist"

#: the signals of the valve characteristic (declared by the model's [analysis.signals])
SIGNALS_VALVE = ("cylinder_pressure", "boost_force", "steering_torque")


def angle(text, where) -> float:
    """An angle from a number (rad) or a quantity (``"3deg"``)."""
    from hpsnet.units import to_si

    if isinstance(text, (int, float)):
        return float(text)
    try:
        return float(text)
    except ValueError:
        return to_si(str(text), "rad", what=where)


def twist_grid(twist_max, points, *, symmetric):
    """``points`` twists over [−twist_max, twist_max] (``symmetric``) or [0, twist_max], in rad."""
    tm = angle(twist_max, "--twist-max")
    if not tm > 0:
        raise ModelError(f"--twist-max must be > 0, got {tm:g} rad", where="--twist-max")
    if not (isinstance(points, int) and points >= 2):
        raise ModelError(f"--points must be an integer >= 2, got {points!r}", where="--points")
    return np.linspace(-tm if symmetric else 0.0, tm, points)


def valve_characteristic(path, *, twist_max="3deg", points=61, use_cache=True, progress=None,
                         input_name=VALVE_INPUT) -> dict:
    """Quasi-static valve characteristic: the declared signals and all hydraulic pressures at the
    steady state (cylinder blocked) for twists in [−twist_max, twist_max]."""
    from hpsnet.linearise import input_map, static_state, time_problem

    path = as_model(path)          # loaded once, used twice
    ct, prob = time_problem(path, None, use_cache=use_cache)
    grid = twist_grid(twist_max, points, symmetric=True)
    imap = input_map(path, ct, name=input_name)
    hyd_cols = [c for c, k in zip(ct.states[2 * ct.n_mech:], ct.state_kinds[2 * ct.n_mech:]) if k == "hyd" and c in ct.columns]
    sig = [s for s in ct.scenario.signals if s in ct.columns]
    # sweep outwards from 0 so that every Newton solve starts next to a solution
    order = np.argsort(np.abs(grid), kind="stable")
    Y = np.zeros((prob.n, grid.size))
    prev = {1: None, -1: None}
    for k, i in enumerate(order):
        side = 1 if grid[i] >= 0 else -1
        guess = prev[side] if prev[side] is not None else prev[-side]
        try:
            y = static_state(prob, imap, grid[i], guess=guess)
        except ModelError as exc:
            raise ModelError(f"no steady state at twist {grid[i]:.6g} rad: {exc.message}", file=ct.file) from None
        Y[:, i] = y
        prev[side] = y
        if side == 1 and grid[i] == 0:
            prev[-1] = y
        if progress is not None and (k + 1) % 10 == 0:
            progress(f"{k + 1}/{grid.size} static points")
    out = prob.outputs(np.zeros(grid.size), Y)
    col = {c: out[j] for j, c in enumerate(ct.columns)}
    res = {"model": ct.model_name, "twist_rad": grid.tolist(), "twist_deg": np.rad2deg(grid).tolist(),
           "signals": {s: col[s].tolist() for s in sig},
           "pressures": {c: col[c].tolist() for c in hyd_cols},
           "missing": [s for s in SIGNALS_VALVE if s not in sig]}
    if "steering_torque" in sig:
        press = "cylinder_pressure" if "cylinder_pressure" in sig else None
        res["boost_curve"] = {"steering_torque": col["steering_torque"].tolist(),
                              "cylinder_pressure": col[press].tolist() if press else None,
                              "boost_force": col["boost_force"].tolist() if "boost_force" in sig else None}
    else:
        res["boost_curve"] = None
    return res


def plot_valve(res, path):
    """The quasi-static valve characteristic (thesis Fig 4.15 view) and, when declared, the boost curve."""
    from hpsnet.plots import pyplot, save

    plt = pyplot()
    bc = res["boost_curve"]
    n = 2 if bc is not None and bc.get("cylinder_pressure") is not None else 1
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4), squeeze=False)
    ax = axes[0, 0]
    tw = np.asarray(res["twist_deg"])
    if "cylinder_pressure" in res["signals"]:
        ax.plot(tw, np.asarray(res["signals"]["cylinder_pressure"]) / 1e6, "-", lw=1.5, label="cylinder_pressure")
    else:
        for k, v in res["pressures"].items():
            ax.plot(tw, np.asarray(v) / 1e6, lw=1.0, label=k)
    ax.set_xlabel("twist [deg]")
    ax.set_ylabel("pressure [MPa]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{res['model']}: valve characteristic (Fig 4.15 view)", fontsize=9)
    if n == 2:
        ax = axes[0, 1]
        ax.plot(bc["steering_torque"], np.asarray(bc["cylinder_pressure"]) / 1e6, "-", lw=1.5)
        ax.set_xlabel("steering torque [N m]")
        ax.set_ylabel("cylinder pressure [MPa]")
        ax.grid(True, alpha=0.3)
        ax.set_title("boost curve", fontsize=9)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)
