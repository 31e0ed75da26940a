"""Model updating: fit free parameters so natural frequencies match targets.

Least squares on the log-frequency errors, in log-parameter space with bounds
(scipy.optimize.least_squares, trust-region reflective), with the analytic
Jacobian ∂ln f_i/∂ln p_j = (p_j/f_i)·∂f_i/∂p_j from the symbolic ∂M/∂p, ∂K/∂p
(see :mod:`hpsnet.analysis.modal`) -- no finite differences.

Mode pairing is by shape: the initial pairing assigns model modes to targets
(Hungarian assignment on frequency distance, with a penalty when a target
names a dominant DOF the mode does not have); afterwards each target follows
its mode by the modal assurance criterion (MAC) against the shape it had at
the previous evaluation, so modes that cross in frequency keep their targets.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares, linear_sum_assignment

from hpsnet.core.errors import ModelError
from .modal import analyse, frequency_sensitivities, mac


@dataclass
class Target:
    frequency_hz: float
    dominant: tuple[str, ...] = ()
    weight: float = 1.0
    label: str = ""


def read_targets(path: str, dofs: list[str]) -> list[Target]:
    """Targets file (JSON): a list of frequencies, or {"modes": [{"frequency_hz" | "f": .., "dominant": name or [names], "weight": ..}]},
    or {"frequencies_hz": [...]}.  0 Hz (rigid) entries are ignored."""
    from hpsnet.core.files import read_bytes

    try:
        data = json.loads(read_bytes(path).decode("utf-8"))
    except FileNotFoundError:
        raise ModelError("no such targets file", file=path) from None
    except OSError as exc:
        raise ModelError(f"cannot read: {exc.strerror or exc}", file=path) from None
    except UnicodeDecodeError:
        raise ModelError("not a UTF-8 text file", file=path) from None
    except json.JSONDecodeError as exc:
        raise ModelError(f"malformed JSON: {exc}", file=path) from None
    items = data
    if isinstance(data, dict):
        items = data.get("modes", data.get("frequencies_hz"))
    if not isinstance(items, list) or not items:
        raise ModelError("expected a list of frequencies or {\"modes\": [{\"frequency_hz\": .., \"dominant\": ..}, ...]}", file=path)
    out = []
    for i, it in enumerate(items):
        if isinstance(it, (int, float)):
            f, dom, w, lab = float(it), (), 1.0, ""
        elif isinstance(it, dict):
            f = it.get("frequency_hz", it.get("f"))
            if not isinstance(f, (int, float)):
                raise ModelError(f"target #{i + 1} has no numeric 'frequency_hz'", file=path)
            dom = it.get("dominant", ())
            dom = (dom,) if isinstance(dom, str) else tuple(dom)
            for d in dom:
                if d not in dofs:
                    raise ModelError(f"target #{i + 1}: dominant {d!r} is not a DOF of the model; DOFs: {', '.join(dofs)}", file=path)
            w = float(it.get("weight", 1.0))
            lab = str(it.get("label", ""))
        else:
            raise ModelError(f"target #{i + 1} is neither a number nor an object", file=path)
        if f > 0:
            out.append(Target(float(f), dom, w, lab))
    return out


@dataclass
class CalibrationResult:
    names: list[str]
    values: dict[str, float]
    initial: dict[str, float]
    targets: list[Target]
    model_hz: np.ndarray
    model_dominant: list[str]
    cost: float
    nfev: int
    success: bool
    message: str

    def rows(self):
        for t, f, d in zip(self.targets, self.model_hz, self.model_dominant):
            yield {
                "target_hz": t.frequency_hz,
                "model_hz": float(f),
                "error_rel": float(f / t.frequency_hz - 1.0),
                "target_dominant": list(t.dominant),
                "model_dominant": d,
                "dominant_match": (not t.dominant) or d in t.dominant,
            }

    def as_json(self) -> dict:
        return {
            "parameters": self.values,
            "initial": self.initial,
            "modes": list(self.rows()),
            "max_error_rel": float(max(abs(r["error_rel"]) for r in self.rows())),
            "dominant_matches": sum(1 for r in self.rows() if r["dominant_match"] and r["target_dominant"]),
            "dominant_targets": sum(1 for t in self.targets if t.dominant),
            "cost": self.cost,
            "evaluations": self.nfev,
            "success": self.success,
            "message": self.message,
        }


def _initial_pairing(modes, targets) -> np.ndarray:
    idx = np.where(~modes.rigid)[0]
    if len(idx) < len(targets):
        raise ModelError(f"{len(targets)} targets but the model has only {len(idx)} non-rigid modes")
    f = modes.frequencies_hz[idx]
    cost = np.zeros((len(targets), len(idx)))
    for a, t in enumerate(targets):
        cost[a] = np.abs(np.log(f / t.frequency_hz))
        if t.dominant:
            # the dominant DOF only breaks near-ties (a 5 % frequency gap outweighs it)
            cost[a] += np.array([0.0 if modes.dominant(k) in t.dominant else 0.05 for k in idx])
    r, c = linear_sum_assignment(cost)
    pair = np.empty(len(targets), dtype=int)
    pair[r] = idx[c]
    return pair


def calibrate(cm, targets: list[Target], free: dict[str, tuple[float, float]], *, max_nfev: int = 200,
              starts: int = 1, seed: int = 0, progress=None) -> CalibrationResult:
    """Fit the parameters in ``free`` ({name: (lo, hi)}) of the compiled system ``cm``: a least-squares fit of
    the log frequencies in the log parameters (trf with the analytic Jacobian), from the model's values and
    ``starts - 1`` random points in the bounds; the best fit has the fewest dominant-DOF mismatches, then the
    least cost."""
    fit = _Fit(cm, targets, free)
    rng = np.random.default_rng(seed)
    best = None
    for k in range(max(1, starts)):
        sol, modes, pair = fit.run(fit.z0 if k == 0 else rng.uniform(fit.lo, fit.hi), max_nfev)
        doms = [modes.dominant(i) for i in pair]
        miss = sum(1 for t, d in zip(targets, doms) if t.dominant and d not in t.dominant)
        score = (miss, sol.cost)
        if progress:
            progress(f"start {k + 1}/{starts}: cost {sol.cost:.3e}, dominant mismatches {miss}")
        if best is None or score < best[0]:
            best = (score, sol, modes, pair, doms)
    _, sol, modes, pair, doms = best
    return CalibrationResult(
        names=fit.names,
        values=dict(zip(fit.names, np.exp(sol.x).tolist())),
        initial=dict(zip(fit.names, fit.p0.tolist())),
        targets=targets,
        model_hz=modes.frequencies_hz[pair],
        model_dominant=doms,
        cost=float(sol.cost),
        nfev=int(sol.nfev),
        success=bool(sol.success),
        message=str(sol.message),
    )


class _Fit:
    """The least-squares problem in z = log(p) of the free parameters, with bounds checked."""

    def __init__(self, cm, targets: list[Target], free: dict):
        self.cm, self.targets, self.names = cm, targets, list(free)
        self.jidx = [cm.index(n) for n in self.names]
        self.p_base = cm.param_vector().copy()
        self.lo = np.log(np.array([free[n][0] for n in self.names]))
        self.hi = np.log(np.array([free[n][1] for n in self.names]))
        for n, a, b in zip(self.names, self.lo, self.hi):
            if not a < b:
                raise ModelError(f"bounds of {n!r} are empty or reversed")
        self.p0 = self.p_base[self.jidx]
        if np.any(self.p0 <= 0):
            bad = [n for n, v in zip(self.names, self.p0) if v <= 0]
            raise ModelError(f"free parameters must be positive to fit in log space: {', '.join(bad)}")
        self.z0 = np.clip(np.log(self.p0), self.lo, self.hi)
        self.w = np.sqrt(np.array([t.weight for t in targets]))
        self.ft = np.array([t.frequency_hz for t in targets])

    def full(self, z):
        p = self.p_base.copy()
        p[self.jidx] = np.exp(z)
        return p

    def modes(self, z):
        p = self.full(z)
        M, C, K = self.cm.matrices(p)
        return p, analyse(M, C, K, self.cm.dofs)

    def run(self, zstart, max_nfev: int):
        """One fit from ``zstart``: (scipy's solution, the modes at it, the mode paired with each target)."""
        track = _Tracking(self, zstart)
        sol = least_squares(track.fun, zstart, jac=track.jac, bounds=(self.lo, self.hi), method="trf", x_scale="jac",
                            max_nfev=max_nfev, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        _, modes, pair = track.evaluate(sol.x)
        return sol, modes, pair


class _Tracking:
    """Residuals and Jacobian of one fit, each target following its mode from step to step (MAC against the
    last step's shapes; frequency proximity breaks the ties that veering modes create)."""

    def __init__(self, fit: _Fit, zstart):
        self.fit = fit
        _, modes = fit.modes(zstart)
        self.pair = _initial_pairing(modes, fit.targets)
        self.ref = modes.shapes[:, self.pair].copy()
        self.f = modes.frequencies_hz[self.pair].copy()
        self.cache = {}

    def evaluate(self, z):
        p, modes = self.fit.modes(z)
        cand = np.where(~modes.rigid)[0]
        m = mac(self.ref, modes.shapes[:, cand])
        fr = np.abs(np.log(modes.frequencies_hz[cand][None, :] / self.f[:, None]))
        r_, c_ = linear_sum_assignment((1.0 - m) + 0.5 * fr)
        pair = np.empty(len(self.fit.targets), dtype=int)
        pair[r_] = cand[c_]
        self.pair, self.ref, self.f = pair, modes.shapes[:, pair].copy(), modes.frequencies_hz[pair].copy()
        return p, modes, pair

    def fun(self, z):
        p, modes, pair = self.evaluate(z)
        self.cache.update(z=z.copy(), p=p, modes=modes, pair=pair)
        return self.fit.w * np.log(modes.frequencies_hz[pair] / self.fit.ft)

    def jac(self, z):
        if "z" not in self.cache or not np.array_equal(self.cache["z"], z):
            self.fun(z)
        p, modes, pair = self.cache["p"], self.cache["modes"], self.cache["pair"]
        jidx = self.fit.jidx
        dM, dC, dK = self.fit.cm.derivatives(p)
        df = frequency_sensitivities(modes, dM[jidx], dK[jidx])
        f = modes.frequencies_hz
        return self.fit.w[:, None] * df[pair] / f[pair][:, None] * p[jidx][None, :]


def write_model(src: str, dst: str, values: dict[str, float], units: dict[str, str], note: str) -> None:
    """Copy model file ``src`` to ``dst`` with parameter values replaced, comments kept (tomlkit), atomically."""
    import tomlkit

    doc = tomlkit.parse(Path(src).read_text())
    for name, value in values.items():
        unit = units.get(name, "")
        text = f"{value:.6g} {unit}".strip() if unit else float(f"{value:.6g}")
        # a variant file ([model] extends) may not have the table yet: create it
        if "." in name:
            comp, par = name.split(".", 1)
            if "components" not in doc:
                doc["components"] = tomlkit.table(is_super_table=True)
            if comp not in doc["components"]:
                doc["components"][comp] = tomlkit.table()
            tbl = doc["components"][comp]
        else:
            if "parameters" not in doc:
                doc["parameters"] = tomlkit.table()
            tbl = doc["parameters"]
            par = name
        old = tbl.get(par)
        tbl[par] = text
        item = tbl.item(par) if hasattr(tbl, "item") else None
        if item is not None:
            com = getattr(getattr(old, "trivia", None), "comment", "") if old is not None else ""
            com = com.lstrip("# ").strip() if com else ""
            # keep a provenance comment that already says it is calibrated; otherwise say so
            tag = com if "calibrated" in com else (f"{com}; {note}" if com else note)
            item.comment(tag)
    from hpsnet.core.output import atomic_write

    atomic_write(dst, tomlkit.dumps(doc), option="--out")
