"""``hpsnet bench`` part for the certified root search (issue: frequency domain).

The coupled network of the benchmark model, window Re ∈ [−200, 1], Im ∈ [1, 3500]
(edges off the rigid-body root at 0 and the undamped roots on the axis):

* certified: :func:`hpsnet.analysis.roots.find_roots` -- time and evaluations of T;
* grid: the thesis's method (5.5.1) -- log|det T| on a grid of step 1 over the
  window, vectorised numpy determinants, local minima refined by Newton
  (:func:`hpsnet.analysis.roots.grid_search`).  The full window is 201 × 3500 points;
  the grid is timed on the sub-window Im ∈ [1, 500] and its time scaled by the
  ratio of evaluation counts (stated in the output), and its roots there are
  compared with the certified ones (``max_rel_diff`` over the roots both found;
  ``grid_missed`` counts certified roots the grid did not find).
"""
from __future__ import annotations

import time

import numpy as np

WINDOW = (-200.0, 1.0, 1.0, 3500.0)
SUB = (-200.0, 1.0, 1.0, 500.0)


def bench(res: dict, model, repeat: int, say) -> None:
    from hpsnet.assembly.characteristic import provider
    from hpsnet.analysis.roots import find_roots, grid_search

    say("roots: building the coupled network")
    prov = provider(model)
    T, dT = prov.T, prov.dT
    find_roots(T, dT, WINDOW)                    # warm-up (code paths, caches)
    best = None
    for _ in range(max(1, min(repeat, 3))):
        t0 = time.perf_counter()
        r = find_roots(T, dT, WINDOW)
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    say(f"roots: certified {r.count} roots in {best:.3f} s; grid on the sub-window (step 1)")
    t0 = time.perf_counter()
    groots, gev = grid_search(T, SUB, 1.0)
    gdt = time.perf_counter() - t0
    nx = int(np.floor((WINDOW[1] - WINDOW[0]) / 1.0)) + 1
    ny = int(np.floor((WINDOW[3] - WINDOW[2]) / 1.0)) + 1
    full = nx * ny
    scale = full / gev
    inside = r.roots[(r.roots.imag >= SUB[2]) & (r.roots.imag <= SUB[3])]
    # one-to-one matching at 1e-6 relative: a grid root counts for one certified root only
    diffs, missed = [], 0
    free = list(groots)
    for z in inside:
        if not free:
            missed += 1
            continue
        d = np.abs(np.array(free) - z)
        j = int(np.argmin(d))
        if d[j] <= 1e-6 * abs(z):
            diffs.append(float(d[j] / abs(z)))
            free.pop(j)
        else:
            missed += 1
    res["roots"] = {
        "certified_s": best,
        "certified_evaluations": int(r.evaluations),
        "count": int(r.count),
        "grid_s": gdt * scale,
        "grid_evaluations": int(full),
        "grid_measured": {"window": list(SUB), "s": gdt, "evaluations": int(gev), "scaled_by": scale},
        "max_rel_diff": max(diffs) if diffs else None,
        "grid_missed": int(missed),
        "compared": len(inside),
    }
    rr = res["roots"]
    res.setdefault("_rows", []).extend([
        ["roots: certified search (coupled, window)", f"{best:.3f} s, {r.evaluations} evaluations, {r.count} roots", "< 0.2 s"],
        ["roots: grid step 1 (thesis), scaled", f"{rr['grid_s']:.1f} s, {full} evaluations (timed on Im [1, 500])", ""],
        ["roots: grid / certified", f"{rr['grid_s'] / best:.0f}x time, {full / r.evaluations:.0f}x evaluations", "≥ 100x, ≥ 1000x"],
        ["roots: agreement (sub-window)", (f"max rel diff {rr['max_rel_diff']:.1e} over {len(diffs)}; " if diffs else "") +
         f"the grid missed {missed} of {len(inside)} certified roots", "≤ 1e-8"],
    ])
