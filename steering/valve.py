"""The quasi-static valve characteristic of a steering model (``hpsnet valve``; thesis Fig 4.15).

For valve twists φ in [−φ_max, φ_max]: the static operating point of the time-domain model at
that twist (:func:`hpsnet.analysis.linearise.static_state`: mechanism at rest, the cylinder blocked,
steady hydraulics), and there the declared signals of the valve characteristic and every
hydraulic pressure.  The twist is the operating input the valve declares
(``operating_inputs = {"twist": ("spool", "sleeve")}``); the signals are the model's
``[analysis.signals]`` named in :data:`SIGNALS_VALVE`.

Families (``hpsnet valve FILE --family 'NAME=V1,V2,...'``, thesis Fig 6.11): the characteristic of
each variant ``Model.variant(set={NAME: value})`` -- any ``[parameters]`` name (or
``component.param``), the values quantities converted with the parameter's unit or SI numbers
(:func:`valve_family`).
"""
from __future__ import annotations

import numpy as np

from hpsnet.core.errors import ModelError
from hpsnet.model.model import as_model

#: the operating input the steering valve declares (spool − sleeve)
VALVE_INPUT = "twist"

#: the signals of the valve characteristic (declared by the model's [analysis.signals])
SIGNALS_VALVE = ("cylinder_pressure", "boost_force", "steering_torque")


def angle(text, where) -> float:
    """An angle from a number (rad) or a quantity (``"3deg"``)."""
    from hpsnet.core.units import to_si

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
    from hpsnet.analysis.linearise import input_map, static_state, time_problem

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
    from hpsnet.outputs.plots import pyplot, save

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


# --------------------------------------------------------------------------- families (issue 12, thesis Fig 6.11)
def parse_family(text) -> tuple[str, list[str]]:
    """``'NAME=V1,V2,...'`` -> (NAME, [V1, V2, ...]) (the values as written)."""
    where = "--family"
    if not isinstance(text, str) or "=" not in text:
        raise ModelError(f"expected NAME=V1,V2,... (e.g. 'vehicle_speed=0 km/h,50 km/h'), got {text!r}", where=where)
    name, _, rest = text.partition("=")
    name = name.strip()
    values = [v.strip() for v in rest.split(",")]
    if not name:
        raise ModelError(f"no parameter name before '=' in {text!r}", where=where)
    if not values or any(not v for v in values):
        raise ModelError(f"an empty value in {rest!r} (give V1,V2,... separated by commas)", where=where)
    return name, values


def family_value(model, name, text) -> tuple[object, float]:
    """(the value to set, its SI value) for the family member ``text`` of the parameter ``name``:
    a number is SI, anything else a quantity converted with the parameter's unit."""
    from hpsnet.core.units import to_si

    where = f"--family {name}={text}"
    params = model.raw.get("parameters") or {}
    unit = model.symbol_units.get(name)
    if unit is None:
        if name in params:
            raise ModelError(f"model parameter {name!r} is used by no component: a family over it changes nothing", file=model.file,
                             where=where)
        model.variant(set={name: text}, origin="--family")      # raises the loader's message (unknown name, suggestions)
        raise ModelError(f"{name!r} is not a parameter of the model", file=model.file, where=where)
    try:
        value = float(text)
    except ValueError:
        value = None
    try:
        if value is not None:
            si = to_si(value, unit, what=where)
            return si, si
        return text, to_si(text, unit, what=where)
    except ModelError as exc:
        raise exc.located(file=model.file) from None


def _at_torque(torque, y, T):
    """y at the steering torques T on the branch twist >= 0 of one boost curve (linear interpolation; nan outside)."""
    torque, y = np.asarray(torque, float), np.asarray(y, float)
    k = torque >= 0
    t, v = torque[k], y[k]
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    return np.interp(T, t, v, left=np.nan, right=np.nan)


def torque_points(members, torques=None) -> np.ndarray:
    """The steering torques of the family's summary table: given, or 0.5 N*m steps up to the smallest
    largest torque of the members."""
    if torques is not None:
        return np.asarray(torques, float)
    tmax = min(max(m["steering_torque"]) for m in members)
    step = 0.5 if tmax >= 1.5 else tmax / 4
    return np.round(np.arange(step, tmax + 1e-9 * tmax, step), 12)


def valve_family(path, family, *, twist_max="3deg", points=61, use_cache=True, progress=None, torques=None) -> dict:
    """The valve characteristic of each model variant ``Model.variant(set={NAME: value})`` of the family
    ``'NAME=V1,V2,...'`` (thesis Fig 6.11: the family of boost curves over vehicle speed).

    Every value is converted (and every variant built and validated) before the first characteristic is
    computed.  Returns ``{"model", "parameter", "unit", "twist_deg", "family": [{"parameter", "value"
    (SI), "label", "steering_torque", "cylinder_pressure", "boost_force"}, ...], "at_torque": [...]}``
    with the arrays as in ``valve --json``'s ``boost_curve``; ``at_torque`` interpolates each curve
    (twist >= 0) at a few steering torques."""
    model = as_model(path)
    name, texts = parse_family(family)
    values = [family_value(model, name, t) for t in texts]
    variants = [model.variant(set={name: v}, origin=f"--family {name}={t}") for (v, _), t in zip(values, texts)]
    members, grid = [], None
    for k, (var, (_, si), text) in enumerate(zip(variants, values, texts)):
        if progress is not None:
            progress(f"family member {k + 1}/{len(texts)}: {name} = {text}")
        try:
            res = valve_characteristic(var, twist_max=twist_max, points=points, use_cache=use_cache, input_name=VALVE_INPUT)
        except ModelError as exc:
            raise ModelError(f"{name} = {text}: {exc.message}", file=model.file, where=exc.where) from None
        bc = res["boost_curve"]
        if bc is None or bc.get("cylinder_pressure") is None:
            miss = ", ".join(s for s in SIGNALS_VALVE if s in res["missing"])
            raise ModelError(f"a boost-curve family needs {miss} in [analysis.signals]", file=model.file, where="--family")
        grid = res["twist_deg"]
        members.append({"parameter": name, "value": si, "label": text, "steering_torque": bc["steering_torque"],
                        "cylinder_pressure": bc["cylinder_pressure"], "boost_force": bc["boost_force"]})
    T = torque_points(members, torques)
    at = [{"steering_torque": float(t),
           "cylinder_pressure": [float(_at_torque(m["steering_torque"], m["cylinder_pressure"], t)) for m in members],
           "boost_force": [float(_at_torque(m["steering_torque"], m["boost_force"], t)) if m["boost_force"] is not None else None
                           for m in members]} for t in T]
    return {"model": model.name, "parameter": name, "unit": model.symbol_units.get(name, ""), "twist_deg": grid,
            "family": members, "at_torque": at}


def plot_family(res, path):
    """The family of boost curves: cylinder pressure against steering torque, one curve per value
    (thesis Fig 6.11 view, twist >= 0), and the boost force against the torque."""
    from hpsnet.outputs.plots import pyplot, save

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), squeeze=False)
    a0, a1 = axes[0]
    for m in res["family"]:
        T = np.asarray(m["steering_torque"], float)
        k = T >= 0
        a0.plot(T[k], np.asarray(m["cylinder_pressure"], float)[k] / 1e6, lw=1.5, label=f"{m['parameter']} = {m['label']}")
        if m["boost_force"] is not None:
            a1.plot(T, np.asarray(m["boost_force"], float) / 1e3, lw=1.2, label=m["label"])
    a0.set_xlabel("steering torque [N m]")
    a0.set_ylabel("cylinder pressure [MPa]")
    a0.set_title(f"{res['model']}: family of boost curves (Fig 6.11 view)", fontsize=9)
    a1.set_xlabel("steering torque [N m]")
    a1.set_ylabel("boost force [kN]")
    a1.set_title("boost force", fontsize=9)
    for ax in (a0, a1):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)
