"""``hpsnet bench`` part for the time-domain engine (issue 4, "Benchmarks").

On the benchmark model's scenario ``rate_3`` (steering wheel at 3 rad/s, pump ripple on):

* ``rhs``: µs per right-hand-side evaluation f(t, y) -- the generated code
  (:meth:`hpsnet.analysis.timedomain.problem.Problem.rhs`) vs a hand-written numpy right-hand side a
  plugin registers (``BENCHMARKS["rhs"]``, :mod:`hpsnet.core.plugins`; the steering layer's
  ``steering/baselines/hand_rhs_hps.py``) when one fits the model (same state, same
  parameters; ``max_rel_diff`` is their largest relative difference there);
* ``simulate``: ``stiff_s`` -- wall time of the whole 2 s run with the default stiff
  solver and the analytic Jacobian (compiled system from the cache, output sampling
  included); ``rk4_s`` -- fixed-step classical RK4 at h = 1e-5 s (the thesis-style
  step) on the same model, timed on the first ``RK4_SPAN`` s and scaled to the full
  span (stated in the output); ``max_dev_rel`` -- the largest deviation between the
  two over that same first span, relative to each signal's range there, over the signals a
  plugin names (``BENCHMARKS["time_signals"]``; else the scenario's declared signals) and
  every DOF (``worst`` names it).
* ``end_to_end``: a fresh ``hpsnet simulate MODEL --scenario rate_3 --out F --json`` process
  with the derivation cached (interpreter start, imports, loading, the initial state,
  integration, output sampling and writing), best of ``repeat``: ``csv_s`` / ``npz_s`` its wall
  time writing a CSV / an npz; ``integration_s`` the integration's own wall time as the run
  reports it (``stats.wall_s``: the steps only, without the solver's set-up ``setup_*_s`` --
  importing LAPACK, the band ordering -- and the output sampled during the run ``output_*_s``);
  ``ratio_csv`` / ``ratio_npz`` = end to end / integration, ``overhead_*_s`` their difference,
  ``floor_s`` a process that imports numpy and stops (:func:`end_to_end`).

* ``simulate.compiled_speedup``: the integration time (``stats.wall_s``) of ``rate_3`` on the python
  kernel over the compiled one (numba), runs interleaved in one process, best of ``repeat`` each;
  ``simulate.kernels``: the same for the bench's model, hps_kinematic ``rate_3`` and
  ``models/friction_chain.toml`` (with both kernels' steps, ``final_max_rel`` and ``max_dev``, the
  largest deviation relative to each signal's range); ``simulate.compile``: what a fresh
  ``simulate --kernel compiled`` spends on the kernel with an empty numba cache (``cold_s``) and again
  (``warm_s``), and numba's import (:func:`kernel_speedup`, :func:`compile_cost`).

  RK4 at the thesis's 1e-5 s is UNSTABLE on this model: the valve-node pressures decay
  at ~6e5 1/s and RK4's real stability interval is |h·λ| ≤ 2.785.  So ``rk4_s`` and
  ``max_dev_rel`` use the largest stable step 2.5/ρ(J) (ρ the spectral radius of the
  Jacobian at the start), and ``rk4_thesis_step`` reports the 1e-5 s run as measured.
"""
from __future__ import annotations

import math
import time
import timeit
from pathlib import Path

import numpy as np

SCENARIO = "rate_3"
RK4_STEP = 1e-5
RK4_SPAN = 0.2
#: the layouts whose integration time the kernels are compared on (beside the bench's model), by scenario
KERNEL_MODELS = (("hps_kinematic.toml", "rate_3"), ("friction_chain.toml", "run"))


def _best(fn, repeat: int, number: int) -> float:
    return min(timeit.repeat(fn, repeat=repeat, number=number)) / number


def max_dev_rel(a, b, names) -> tuple[float, str]:
    """max |a − b| / range(b) over the named signals of two Results on the same grid."""
    n = min(a.t.size, b.t.size)
    worst, which = 0.0, ""
    for c in names:
        if c not in a.columns or c not in b.columns:
            continue
        x, y = a[c][:n], b[c][:n]
        rng = float(np.max(y) - np.min(y))
        if rng <= 0:
            continue
        d = float(np.max(np.abs(x - y))) / rng
        if d > worst:
            worst, which = d, c
    return worst, which


def end_to_end(model, repeat: int, say) -> dict:
    """Fresh ``hpsnet simulate`` processes (cache warm): wall time against the integration's own.

    Warm means hpsnet's cache and Python's bytecode cache: the processes run with
    ``PYTHONPYCACHEPREFIX`` in a temporary directory and without ``PYTHONDONTWRITEBYTECODE`` (which
    would recompile hpsnet's modules in every process, ~0.1 s, where a user's installation has them
    compiled).  ``floor_s`` is the same kind of process running ``import numpy`` only: what no
    change to hpsnet can remove."""
    import json
    import os
    import subprocess
    import sys
    import tempfile

    out = {"scenario": SCENARIO}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPYCACHEPREFIX=os.path.join(tmp, "pycache"))
        env.pop("PYTHONDONTWRITEBYTECODE", None)

        def run(cmd):
            return subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)

        for ext in ("csv", "npz"):
            path = os.path.join(tmp, f"run.{ext}")
            cmd = [sys.executable, "-m", "hpsnet", "simulate", str(model), "--scenario", SCENARIO, "--out", path, "--json"]
            run(cmd)                                 # the caches are warm after this one
            best, stats = None, None
            for _ in range(max(1, repeat)):
                t0 = time.perf_counter()
                done = run(cmd)
                wall = time.perf_counter() - t0
                if best is None or wall < best:
                    best, stats = wall, json.loads(done.stdout)["stats"]
            integ = float(stats["wall_s"])
            out[f"{ext}_s"] = best
            out[f"integration_{ext}_s"] = integ
            out[f"ratio_{ext}"] = best / integ
            out[f"overhead_{ext}_s"] = best - integ
            out[f"setup_{ext}_s"] = float(stats.get("setup_s", 0.0))
            out[f"output_{ext}_s"] = float(stats.get("output_s", 0.0))
            say(f"time domain: end to end ({ext}) {best:.2f} s, integration {integ:.2f} s")
        floor = []
        for _ in range(max(1, repeat)):
            t0 = time.perf_counter()
            run([sys.executable, "-c", "import numpy"])
            floor.append(time.perf_counter() - t0)
        out["floor_s"] = min(floor)
    out["integration_s"] = out["integration_csv_s"]
    return out


def bench(res: dict, model, repeat: int, say) -> None:
    """The time-domain block of ``hpsnet bench``: the right-hand side, the stiff run against RK4, and
    warm ``simulate`` processes end to end (the module docstring says what each key measures)."""
    from hpsnet.analysis import timedomain as td
    from hpsnet.analysis.timedomain.initial import state_scales

    say(f"time domain: compiling {SCENARIO}")
    try:
        ct = td.compiled(model, SCENARIO)
    except Exception as exc:  # noqa: BLE001 - a model without the scenario: nothing to benchmark
        say(f"time domain: skipped ({exc})")
        return
    sc = ct.scenario
    prob = ct.problem()
    y0 = td.initial_state(prob, sc)
    rng = np.random.default_rng(0)
    y = y0 + 0.1 * state_scales(ct, y0) * rng.standard_normal(y0.size)
    res["rhs"], rhs_row = _bench_rhs(ct, prob, y, 0.123, repeat)
    say(f"time domain: {SCENARIO} over {sc.t_end:g} s, {sc.method} (stiff, analytic Jacobian)")
    t0 = time.perf_counter()
    stiff = td.integrate(ct.problem(), sc)
    stiff_s = time.perf_counter() - t0
    res["simulate"] = _bench_rk4(ct, sc, prob, y0, stiff, stiff_s, say)
    res["simulate"].update(_bench_kernels(model, repeat, say))
    say("time domain: end to end (fresh `hpsnet simulate` processes)")
    e2e = res["end_to_end"] = end_to_end(model, min(repeat, 3), say)
    rows = res.setdefault("_rows", [])
    if rhs_row:
        rows.append(rhs_row)
    rows.extend(_rows(sc, stiff, res["simulate"], e2e))
    rows.extend(_kernel_rows(res["simulate"]))


def _bench_rhs(ct, prob, y, t, repeat):
    """µs per f(t, y): the generated code vs a plugin's hand-written right-hand side when one fits the
    model (same state, same parameters); and the table row (None without a hand-written one)."""
    from hpsnet.core.plugins import baseline

    hand = baseline("rhs", ct.params, ct.states, prob.p)      # a plugin's hand-written f(t, y), if one fits
    n_calls = 3000
    g_us = _best(lambda: prob.rhs(t, y), repeat, n_calls) * 1e6
    rhs = {"generated_us": g_us, "hand_us": None}
    if hand is None:
        return rhs, None
    fg, fh = prob.rhs(t, y), hand(t, y)
    rhs["max_rel_diff"] = float(np.max(np.abs(fg - fh) / np.maximum(np.abs(fh), 1e-300 + np.max(np.abs(fh)) * 1e-12)))
    h_us = _best(lambda: hand(t, y), repeat, n_calls) * 1e6
    rhs["hand_us"] = h_us
    rhs["ratio_generated_over_hand"] = g_us / h_us
    return rhs, ["time domain: f(t, y) generated / hand-written", f"{g_us:.1f} / {h_us:.1f} µs = {g_us / h_us:.2f}", "≤ 1"]


def _bench_rk4(ct, sc, prob, y0, stiff, stiff_s, say) -> dict:
    """The ``simulate`` block: the stiff run against fixed-step RK4 at the thesis's step and at the
    largest step RK4 is stable at (each over the first RK4_SPAN s, scaled to the run)."""
    import copy

    from hpsnet.analysis import timedomain as td
    from hpsnet.core.plugins import benchmarks

    span = min(RK4_SPAN, sc.t_end)
    named = [v for _, v in benchmarks("time_signals")]
    names = list(named[0] if named else sc.signals) + list(ct.dofs)

    def rk4(h):
        sc_rk = copy.copy(sc)
        sc_rk.t_end = span
        t0 = time.perf_counter()
        r = td.integrate(ct.problem(), sc_rk, rk4_step=h)
        return r, time.perf_counter() - t0

    # RK4's stability interval on the negative real axis is |h·λ| <= 2.785: take 2.5/ρ(J)
    J = prob.jac(0.0, y0)
    J = J.toarray() if hasattr(J, "toarray") else np.asarray(J)
    rho = float(np.max(np.abs(np.linalg.eigvals(J))))
    h_stable = min(RK4_STEP, 2.5 / rho)
    h_stable = float(f"{h_stable:.1g}") if h_stable < RK4_STEP else RK4_STEP
    say(f"time domain: RK4 at the thesis step h = {RK4_STEP:g} s and at the stable step h = {h_stable:g} s "
        f"(spectral radius {rho:.3g} 1/s), each over the first {span:g} s, scaled to {sc.t_end:g} s")
    rk_t, rk_t_meas = rk4(RK4_STEP)
    dev_t, worst_t = max_dev_rel(stiff, rk_t, names)
    rk, rk_meas = rk4(h_stable)
    dev, worst = max_dev_rel(stiff, rk, names)
    scale = sc.t_end / span
    rk_s = rk_meas * scale
    return {
        "scenario": SCENARIO, "t_end": sc.t_end, "method": stiff.stats["method"], "rtol": sc.rtol,
        "stiff_s": stiff_s, "stiff_steps": int(stiff.stats["steps"]), "stiff_nfev": int(stiff.stats["nfev"]),
        "rk4_s": rk_s, "rk4_step": h_stable, "rk4_measured": {"t_end": span, "s": rk_meas, "steps": int(rk.stats["steps"]), "scaled_by": scale},
        "speedup": rk_s / stiff_s, "max_dev_rel": dev, "worst": worst, "compared_over_s": span,
        "rk4_thesis_step": {"h": RK4_STEP, "s": rk_t_meas * scale, "max_dev_rel": dev_t, "worst": worst_t,
                            "stable": bool(RK4_STEP * rho <= 2.785)},
        "jacobian_spectral_radius": rho,
        "signals": names,
    }


def _rows(sc, stiff, sim: dict, e2e: dict) -> list:
    """The readable table's rows of the time-domain block."""
    stiff_s, rk_s, rho = sim["stiff_s"], sim["rk4_s"], sim["jacobian_spectral_radius"]
    thesis, meas = sim["rk4_thesis_step"], sim["rk4_measured"]
    span, h_stable = meas["t_end"], sim["rk4_step"]
    return [
        [f"time domain: {SCENARIO} {sc.t_end:g} s, {stiff.stats['method']} + analytic Jacobian",
         f"{stiff_s:.2f} s wall, {stiff.stats['steps']} steps, {stiff.stats['nfev']} f", "≤ 2 s"],
        [f"time domain: RK4 h = {RK4_STEP:g} s (thesis step), scaled from {span:g} s",
         f"{thesis['s']:.1f} s; deviation {thesis['max_dev_rel']:.2g} ({thesis['worst']}): "
         + ("stable" if RK4_STEP * rho <= 2.785 else f"UNSTABLE (h·ρ = {RK4_STEP * rho:.2g} > 2.785)"), ""],
        [f"time domain: RK4 h = {h_stable:g} s (largest stable), scaled from {span:g} s", f"{rk_s:.1f} s ({meas['s']:.2f} s measured)", ""],
        ["time domain: RK4 (stable step) / stiff", f"{rk_s / stiff_s:.1f}x", "≥ 20x"],
        [f"time domain: max deviation stiff vs RK4 (stable step) over [0, {span:g}] s", f"{sim['max_dev_rel']:.2e} ({sim['worst']})", "≤ 1e-2"],
        [f"time domain: warm `simulate` end to end / integration, CSV ({e2e['csv_s']:.2f} s / {e2e['integration_csv_s']:.2f} s)",
         f"{e2e['ratio_csv']:.2f}", "≤ 1.5"],
        [f"time domain: warm `simulate` end to end / integration, npz ({e2e['npz_s']:.2f} s / {e2e['integration_npz_s']:.2f} s)",
         f"{e2e['ratio_npz']:.2f}", ""],
        ["time domain: the same, what is not integration (CSV); a bare `python -c 'import numpy'`",
         f"{e2e['overhead_csv_s']:.2f} s; {e2e['floor_s']:.2f} s", ""],
    ]


# =========================================================================== python vs compiled kernel
def kernel_speedup(path, scenario, repeat: int) -> dict:
    """The integration time (``stats.wall_s``) of ``scenario`` on the python and the compiled kernel,
    runs interleaved (python, compiled, python, ...; best of ``repeat`` each, the compiled kernel
    compiled or loaded before): ``speedup`` python over compiled; their steps and how far apart the
    results are (``final_max_rel``: the final values, relative; ``max_dev``: the largest deviation
    over the run, relative to each signal's range)."""
    from hpsnet.analysis import timedomain as td

    ct = td.compiled(path, scenario)
    sc = ct.scenario
    t0 = time.perf_counter()
    ode = ct.problem().compiled_ode()
    load_s = time.perf_counter() - t0
    best: dict = {}
    last: dict = {}
    for _ in range(max(1, repeat)):
        for k in ("python", "compiled"):
            r = td.integrate(ct.problem(), sc, kernel=k)
            best[k] = min(best.get(k, math.inf), r.stats["wall_s"])
            last[k] = r
    a, b = last["python"], last["compiled"]
    rng = np.ptp(a.data, axis=1)
    ok = rng > 0
    fin = np.abs(b.data[:, -1] - a.data[:, -1]) / np.maximum(np.abs(a.data[:, -1]), 1e-300)
    return {"model": Path(str(path)).name, "scenario": scenario, "python_s": best["python"], "compiled_s": best["compiled"],
            "speedup": best["python"] / best["compiled"], "steps_python": int(a.stats["steps"]),
            "steps_compiled": int(b.stats["steps"]), "final_max_rel": float(np.max(fin[np.abs(a.data[:, -1]) > 0])),
            "max_dev": float(np.max(np.abs(b.data - a.data)[ok] / rng[ok, None])), "load_s": load_s,
            "kernel_cache": ode.cache_state}


def _bench_kernels(model, repeat, say) -> dict:
    """``compiled_speedup`` (the bench model's rate_3: python over compiled integration time, same run)
    and ``kernels``: the same on hps_kinematic's rate_3 and the friction chain; ``compile``: a fresh
    process with an empty numba cache (the loop and the kernels compiled) and one after it (loaded)."""
    from hpsnet.analysis.numerics import rodas_compiled

    if not rodas_compiled.available():
        say("time domain: compiled kernel skipped (numba is not installed)")
        return {"compiled_speedup": None}
    out = {"kernels": []}
    root = Path(__file__).resolve().parents[2] / "models"
    for path, scen in [(model, SCENARIO)] + [(root / m, s) for m, s in KERNEL_MODELS if (root / m).exists()
                                               and (root / m).resolve() != Path(model).resolve()]:
        say(f"time domain: python vs compiled kernel, {Path(path).name} {scen}, interleaved")
        out["kernels"].append(kernel_speedup(path, scen, repeat))
    out["compiled_speedup"] = out["kernels"][0]["speedup"]
    say("time domain: the compiled kernel in a fresh process, cold numba cache then warm")
    out["compile"] = compile_cost(model)
    return out


def compile_cost(model) -> dict:
    """``cold_s``: what a fresh ``hpsnet simulate --kernel compiled`` (derivation cached) spends on the
    compiled kernel with an empty numba cache (``NUMBA_CACHE_DIR`` a new directory: the loop and the
    model's kernels compiled); ``warm_s``: the same process again (machine code loaded from the cache);
    ``numba_import_s``: a process that imports numba and stops, less one that imports numpy."""
    import json
    import os
    import subprocess
    import sys
    import tempfile

    cmd = [sys.executable, "-m", "hpsnet", "simulate", str(model), "--scenario", SCENARIO, "--t-end", "0.01",
           "--kernel", "compiled", "--json", "--quiet"]
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        env.pop("HPSNET_KERNEL", None)
        got = [json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True, env=env).stdout)["stats"]
               for _ in range(2)]

        def wall(code):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True, env=env)
            return time.perf_counter() - t0
        imp = min(wall("import numba") for _ in range(2)) - min(wall("import numpy") for _ in range(2))
    return {"cold_s": got[0]["kernel_load_s"], "cold_cache": got[0]["kernel_cache"], "warm_s": got[1]["kernel_load_s"],
            "warm_cache": got[1]["kernel_cache"], "numba_import_s": imp}


def _kernel_rows(sim: dict) -> list:
    if sim.get("compiled_speedup") is None:
        return [["time domain: compiled kernel", "numba not installed", ""]]
    rows = [[f"time domain: {k['model']} {k['scenario']}, integration python / compiled (interleaved)",
             f"{k['python_s']:.3f} / {k['compiled_s']:.3f} s = {k['speedup']:.1f}x; steps {k['steps_python']} / "
             f"{k['steps_compiled']}, finals {k['final_max_rel']:.1e}", "≥ 3x"] for k in sim["kernels"]]
    c = sim["compile"]
    rows.append(["time domain: compiled kernel in a fresh process: cold numba cache / warm; numba's import",
                 f"{c['cold_s']:.1f} s / {c['warm_s']:.2f} s; {c['numba_import_s']:.2f} s", ""])
    return rows
