"""``hpsnet bench``: speed figures measured in one run on this machine.

Reported as ratios where a baseline exists (the machine is shared and noisy);
absolute times are context.  Keys (``--json``):

* ``derive``: ``cold_s`` -- a fresh Python process loading the model, deriving
  symbolically and generating code with the cache bypassed (sympy and pint
  imports included, interpreter start excluded); ``warm_s`` -- a fresh process
  whose derivation is read from the cache (imports of hpsnet/numpy included).
* ``modal_s``: one undamped + damped modal analysis of the compiled matrices.
* ``matrices``: µs per evaluation of M, C, K -- generated code vs a hand-written
  numpy builder a plugin registers (``BENCHMARKS["matrices"]``, :mod:`hpsnet.core.plugins`; the
  steering layer's ``steering/baselines/hand_hps_typical.py``), when one fits the model.
* ``derive`` with ``--scaling`` (opt-in: one to two minutes of cold runs): ``chain_160_over_20`` -- cold
  ``hpsnet modal`` of a 160-DOF chain over a 20-DOF one -- and ``pipes_20_over_4`` -- cold ``hpsnet roots``
  of 20 pipes in series over 4 -- with their times (:mod:`hpsnet.cli.bench_derive`).
* ``study``: the study engine (:mod:`hpsnet.analysis.study.bench`, on the bundled hps_typical and
  hps_kinematic whatever ``--model`` says) -- ``modal_per_s`` (modal samples per second on one
  worker after compilation), ``speedup_2v1`` (a 16-sample rate_3 study on 2 local workers vs 1),
  ``dask_overhead`` (the same on a 2-worker dask cluster on 127.0.0.1 vs the local pool, − 1).

Later analyses add their own keys.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

from hpsnet.core.errors import ModelError

ROOT = Path(__file__).resolve().parents[1]


def default_model() -> Path:
    for cand in (ROOT / "models" / "hps_typical.toml", Path.cwd() / "models" / "hps_typical.toml"):
        if cand.exists():
            return cand
    raise ModelError("cannot find models/hps_typical.toml; pass --model FILE")


_PROBE = r"""
import sys, time, json
t0 = time.perf_counter()
from hpsnet.assembly.system import mechanical
cm = mechanical(sys.argv[1], use_cache=sys.argv[2] == "1")
cm.matrices()
print(json.dumps({"s": time.perf_counter() - t0}))
"""


def _fresh(model: Path, use_cache: bool, env) -> float:
    out = subprocess.run([sys.executable, "-c", _PROBE, str(model), "1" if use_cache else "0"], capture_output=True,
                         text=True, env=env, cwd=str(ROOT), check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["s"]


def _best(fn, repeat: int, number: int) -> float:
    return min(timeit.repeat(fn, repeat=repeat, number=number)) / number


def run(args, progress=None) -> dict:
    from hpsnet.analysis.modal import analyse
    from hpsnet.core.plugins import baseline
    from hpsnet.core.output import table
    from hpsnet.assembly.system import mechanical

    model = Path(args.model) if getattr(args, "model", None) else default_model()
    repeat = max(1, int(getattr(args, "repeat", 5)))
    say = progress or (lambda m: None)
    res: dict = {"model": str(model), "python": sys.version.split()[0], "cpus": os.cpu_count()}

    with tempfile.TemporaryDirectory() as cdir:
        env = dict(os.environ, HPSNET_CACHE_DIR=cdir)
        env.pop("HPSNET_NO_CACHE", None)
        say("derive: cold (fresh process, cache bypassed)")
        cold = min(_fresh(model, False, env) for _ in range(min(repeat, 3)))
        _fresh(model, True, env)  # fill the cache
        say("derive: warm (fresh process, cached)")
        warm = min(_fresh(model, True, env) for _ in range(repeat))
    res["derive"] = {"cold_s": cold, "warm_s": warm}

    cm = mechanical(model)
    M, C, K = cm.matrices()
    say("modal analysis")
    res["modal_s"] = _best(lambda: analyse(M, C, K, cm.dofs), repeat, 20)

    say("matrix evaluation: generated vs hand-written")
    p = cm.param_vector()
    gen = lambda: cm.matrices(p)  # noqa: E731
    hand_build = baseline("matrices", cm.names)        # a plugin's hand-written builder, if one fits the model
    if hand_build is not None:
        Mh, Ch, Kh = hand_build(p)
        agree = max(float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b))))) for a, b in ((M, Mh), (C, Ch), (K, Kh)))
        hand = lambda: hand_build(p)  # noqa: E731
        n = 2000
        g_us = _best(gen, repeat, n) * 1e6
        h_us = _best(hand, repeat, n) * 1e6
        res["matrices"] = {"generated_us": g_us, "hand_us": h_us, "ratio_generated_over_hand": g_us / h_us, "max_rel_diff": agree}
    else:
        res["matrices"] = {"generated_us": _best(gen, repeat, 2000) * 1e6, "hand_us": None}

    for hook in _extra_benches(scaling=bool(getattr(args, "scaling", False))):
        hook(res, model, repeat, say)

    if not getattr(args, "json", False):
        d = res["derive"]
        rows = [["derive, cold (fresh process, no cache)", f"{d['cold_s']:.3f} s", "≤ 2 s"],
                ["derive, warm (fresh process, cached)", f"{d['warm_s']:.3f} s", "≤ 0.3 s"],
                ["modal analysis", f"{res['modal_s'] * 1e3:.3f} ms", "≤ 5 ms"]]
        m = res["matrices"]
        if m.get("hand_us"):
            rows.append(["M, C, K: generated / hand-written", f"{m['generated_us']:.2f} / {m['hand_us']:.2f} µs = {m['ratio_generated_over_hand']:.2f}", "≤ 1"])
        for extra in res.get("_rows", []):
            rows.append(extra)
        print(table(["benchmark", "measured", "target"], rows, title=f"hpsnet bench on {model.name} (Python {res['python']}, {res['cpus']} CPUs; one run, ratios are the figures)"))
    res.pop("_rows", None)
    return res


def _extra_benches(scaling: bool = False):
    """Benchmarks contributed by other analyses (frequency domain, time domain; the derivation's growth
    with ``--scaling``)."""
    from .bench_derive import bench as bench_derive
    from .bench_roots import bench as bench_roots
    from .bench_time import bench as bench_time
    from hpsnet.analysis.study.bench import bench as bench_study

    return [bench_roots, bench_time, bench_study] + ([bench_derive] if scaling else [])
