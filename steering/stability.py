"""The stability map of a steering model over the valve twist (``hpsnet stability``).

At static operating points over twists 0..φ_max (at rest, or with the mechanism's rigid-body
motion sliding at a given speed -- :func:`hpsnet.analysis.linearise.static_state`), the eigenvalues of
the linearised time-domain model; per point the least-damped one with |Im λ|/2π in a band
(default 5-50 Hz) and the signals of :data:`SIGNALS_STABILITY`.  The twist at which its real
part crosses zero is the *predicted shudder onset*.

Why this predicts shudder: the smoothed Coulomb friction F0·tanh(β·v) linearises to a viscous
damper F0·β·sech²(β·v).  At rest that is F0·β -- with β = 1000 a huge damper (50 N·m tyre friction
-> 5e4 N·m·s/rad) that freezes the patch/wheel modes; while sliding (β·v ≫ 1) it is practically
nil.  Shudder is a self-excited oscillation during steering, i.e. while sliding: the valve's
pressure gain ∂p/∂φ, closed through the servo loop (twist -> pressure -> boost -> rack -> pinion
-> twist) with the fluid and hose compliance in it, adds phase-lagged stiffness that can push a
~20 Hz mechanical mode's real part positive.  The gain grows with the twist (the area curves
steepen towards φ_key), hence the map over twist: the twist at which max Re(λ) in 5-50 Hz
crosses zero is the *predicted shudder onset* -- the twist a fast steering input reaches earlier
than a slow one (thesis Figs 4.13/4.14).  At rest the map shows the (stable) dissipative case.
"""
from __future__ import annotations

import math

import numpy as np

from hpsnet.core.errors import ModelError
from hpsnet.model.model import as_model
from hpsnet.analysis.linearise import DEFAULT_BAND

from .valve import VALVE_INPUT, twist_grid

#: the signals reported per point and at the onset (those the model declares)
SIGNALS_STABILITY = ("steering_torque", "cylinder_pressure", "boost_force")


def stability_map(path, *, twist_max="3deg", points=31, sliding=0.0, band=DEFAULT_BAND, use_cache=True,
                  progress=None, values=None, input_name=VALVE_INPUT) -> dict:
    """max Re(λ) with |Im λ|/2π in ``band`` against twist (0..twist_max), and the zero crossing."""
    from hpsnet.analysis.linearise import band_max, input_map, linearise_state, rigid_mode, static_state, time_problem

    path = as_model(path)          # loaded once, used twice
    ct, prob = time_problem(path, None, use_cache=use_cache, values=values)
    grid = twist_grid(twist_max, points, symmetric=False)
    sliding = float(sliding or 0.0)
    if sliding < 0:
        raise ModelError(f"--sliding must be >= 0, got {sliding:g}", where="--sliding")
    imap = input_map(path, ct, name=input_name)
    rmode = None
    if sliding:
        y0 = np.zeros(prob.n)
        y0[:prob.nm] = imap.positions(0.0)
        rmode = rigid_mode(prob, y0)
    sig = [s for s in SIGNALS_STABILITY if s in ct.columns]
    rows = []
    guess = None
    stopped = None
    for k, phi in enumerate(grid):
        try:
            y = static_state(prob, imap, phi, sliding=sliding, guess=guess, rmode=rmode)
        except ModelError as exc:
            # past this twist the valve has shut the pump's path (no relief valve in the model): the
            # static pressure has no finite value -- the map ends here rather than report a guess
            stopped = {"twist_rad": float(phi), "twist_deg": float(np.rad2deg(phi)), "reason": exc.message}
            if progress is not None:
                progress(f"twist {np.rad2deg(phi):.3f} deg: no steady state, the map ends here ({exc.message})")
            break
        guess = y
        _, lam = linearise_state(prob, y)
        z = band_max(lam, band)
        outs = prob.outputs(np.zeros(1), y[:, None])[:, 0]
        row = {"twist_rad": float(phi), "twist_deg": float(np.rad2deg(phi)),
               "max_re": float(z.real) if z is not None else None,
               "frequency_hz": float(z.imag / (2 * math.pi)) if z is not None else None,
               "damping_ratio": float(-z.real / abs(z)) if z is not None else None,
               "unstable_total": int(np.sum(lam.real > 1e-9 * max(1.0, float(np.max(np.abs(lam))))))}
        big = float(np.max(np.abs(lam))) if lam.size else 1.0
        osc = lam[(lam.imag > 0) & (np.abs(lam) > 1e-7 * big)]
        if osc.size:
            w = complex(osc[int(np.argmax(osc.real))])
            row["least_damped_any"] = {"re": w.real, "frequency_hz": w.imag / (2 * math.pi), "damping_ratio": -w.real / abs(w)}
        for s_ in sig:
            row[s_] = float(outs[ct.columns.index(s_)])
        rows.append(row)
        if progress is not None:
            progress(f"twist {np.rad2deg(phi):.3f} deg: max Re = {row['max_re']} 1/s"
                     + (f" at {row['frequency_hz']:.2f} Hz" if row["frequency_hz"] is not None else ""))
    onset = None
    for a, b in zip(rows, rows[1:]):
        if a["max_re"] is None or b["max_re"] is None:
            continue
        if a["max_re"] <= 0 < b["max_re"]:
            w = a["max_re"] / (a["max_re"] - b["max_re"])
            onset = {"twist_rad": a["twist_rad"] + w * (b["twist_rad"] - a["twist_rad"])}
            onset["twist_deg"] = float(np.rad2deg(onset["twist_rad"]))
            onset["frequency_hz"] = a["frequency_hz"] + w * (b["frequency_hz"] - a["frequency_hz"])
            for s in sig:
                onset[s] = a[s] + w * (b[s] - a[s])
            break
    if onset is None and rows and rows[0]["max_re"] is not None and rows[0]["max_re"] > 0:
        onset = {"twist_rad": 0.0, "twist_deg": 0.0, "frequency_hz": rows[0]["frequency_hz"], "note": "unstable from zero twist"}
    return {"model": ct.model_name, "sliding": sliding, "band_hz": list(band), "n_states": prob.n, "points": rows, "onset": onset,
            "stopped": stopped}


def plot_stability(res, path):
    """The stability map: max Re of the eigenvalues in the band, and their frequency, over the twist."""
    from hpsnet.outputs.plots import pyplot, save

    plt = pyplot()
    pts = [r for r in res["points"] if r["max_re"] is not None]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a1.plot([r["twist_deg"] for r in pts], [r["max_re"] for r in pts], "o-", ms=3)
    a1.axhline(0, color="k", lw=0.6)
    if res["onset"]:
        a1.axvline(res["onset"]["twist_deg"], color="r", ls="--", lw=0.8, label=f"onset {res['onset']['twist_deg']:.3g} deg")
        a1.legend(fontsize=8)
    a1.set_ylabel("max Re(λ) [1/s]")
    a1.grid(True, alpha=0.3)
    a1.set_title(f"{res['model']}: stability map ({res['band_hz'][0]:g}-{res['band_hz'][1]:g} Hz)"
                 + (f", sliding {res['sliding']:g}" if res["sliding"] else ", at rest"), fontsize=9)
    a2.plot([r["twist_deg"] for r in pts], [r["frequency_hz"] for r in pts], "o-", ms=3)
    a2.set_ylabel("f [Hz]")
    a2.set_xlabel("twist [deg]")
    a2.grid(True, alpha=0.3)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)
