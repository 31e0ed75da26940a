"""The ``study`` block of ``hpsnet bench``: :func:`run_bench`.

* ``modal_per_s`` -- modal samples per second on one worker after compilation: the evaluator of a
  ±5 % study on every ``[parameters]`` value of hps_typical, built and compiled once, then
  :meth:`~hpsnet.analysis.study.analyses.Evaluator.run` (what a worker does per sample: bounds check, M, C, K,
  the undamped modes) over 2000 samples of the study's matrix.  Target ≥ 1000.
* ``speedup_2v1`` -- a 16-sample ``rate_3`` study of hps_kinematic (±5 % on the eight parameters of
  the shudder study) on a local pool of 2 workers against 1: the ratio of the execution times (pool
  start, the workers' compilation, the 16 samples and the nominal run; the common set-up excluded).
  Target ≥ 1.7 (at most 17/9 = 1.89: 17 simulations on 2 workers take 9 rounds).
* ``dask_overhead`` -- the same study on a dask cluster of 2 workers on 127.0.0.1 (started for the
  benchmark with :func:`hpsnet.analysis.study.cluster.local_cluster`, its start-up excluded) against the
  local pool of 2: execution time ratio − 1.  Target ≤ 0.2.

The figures are ratios of runs made one after another on the same machine; on a shared machine
compare them, not the absolute times (``*_s`` keys, given for context).
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

from .run import prepare, run_study

ROOT = Path(__file__).resolve().parents[2]

SHUDDER_PARAMS = ("K_B", "A_p", "C_TT", "K_TT", "Q_pump", "V_cyl", "E_hose", "T_G")


def _model(name: str) -> Path:
    for cand in (ROOT / "models" / name, Path.cwd() / "models" / name):
        if cand.exists():
            return cand
    from hpsnet.core.errors import ModelError

    raise ModelError(f"cannot find models/{name}")


def _modal_study(d: Path, samples: int) -> Path:
    import tomllib

    model = _model("hps_typical.toml")
    params = list((tomllib.loads(model.read_text()).get("parameters") or {}))
    vary = "\n".join(f'{n} = {{ tolerance = "5 %" }}' for n in params)
    p = d / "bench_modal.toml"
    p.write_text(f'[study]\nmodel = "{model}"\nanalysis = "modal"\nsamples = {samples}\nseed = 1\n[study.vary]\n{vary}\n')
    return p


def _shudder_study(d: Path, samples: int = 16) -> Path:
    model = _model("hps_kinematic.toml")
    vary = "\n".join(f'{n} = {{ tolerance = "5 %" }}' for n in SHUDDER_PARAMS)
    p = d / "bench_rate3.toml"
    p.write_text(f'[study]\nmodel = "{model}"\nanalysis = "simulate"\nsamples = {samples}\nseed = 1\n[study.vary]\n{vary}\n'
                 '[study.simulate]\nscenario = "rate_3"\nmetrics = ["shudder", "max:twist_angle"]\n')
    return p


def modal_rate(n: int = 2000) -> dict:
    with tempfile.TemporaryDirectory(prefix="hpsnet-bench-") as tmp:
        pr = prepare(_modal_study(Path(tmp), n))
    ev = pr.evaluator
    ev.setup()
    ev.prepare()
    X = pr.design.X
    ev.run(X[0])
    t0 = time.perf_counter()
    failed = 0
    for x in X:
        failed += ev.run(x)[0] != "ok"
    dt = time.perf_counter() - t0
    return {"modal_per_s": n / dt, "modal_sample_ms": 1e3 * dt / n, "modal_failed": failed}


def run_bench(progress=None, *, dask: bool = True) -> dict:
    """The study benchmarks (see the module docstring): a dict with ``modal_per_s``, ``speedup_2v1``,
    ``dask_overhead`` and context (wall times, sample counts, targets)."""
    say = progress or (lambda msg: None)
    out = {"targets": {"modal_per_s": ">= 1000", "speedup_2v1": ">= 1.7", "dask_overhead": "<= 0.2"}}
    say("study: modal samples per second (one worker)")
    out.update(modal_rate())
    with tempfile.TemporaryDirectory(prefix="hpsnet-bench-") as tmp:
        tmp = Path(tmp)
        study = _shudder_study(tmp)
        prepare(study)                       # compile (or read from the cache) before timing
        say("study: 16-sample rate_3 study on 1 worker")
        r1 = run_study(study, workers=1, out=tmp / "w1", progress=False)
        say("study: the same on 2 workers")
        r2 = run_study(study, workers=2, out=tmp / "w2", progress=False)
        t1, t2 = r1.stats["exec_s"], r2.stats["exec_s"]
        out.update(speedup_2v1=t1 / t2, rate3_1_worker_s=t1, rate3_2_workers_s=t2, rate3_samples=r1.samples,
                   rate3_failed=r1.failed)
        same = (tmp / "w1" / "samples.csv").read_bytes() == (tmp / "w2" / "samples.csv").read_bytes()
        out["identical_1v2"] = same
        if dask:
            import importlib.util

            from .cluster import local_cluster

            if importlib.util.find_spec("distributed") is None:     # pragma: no cover - no studies extra
                out["dask_overhead"] = None
            else:
                say("study: the same on a dask cluster of 2 workers (127.0.0.1)")
                with local_cluster(2) as (address, _):
                    rd = run_study(study, scheduler=address, out=tmp / "dask", progress=False)
                td = rd.stats["exec_s"]
                out.update(dask_overhead=td / t2 - 1.0, rate3_dask_s=td,
                           identical_dask=(tmp / "dask" / "samples.csv").read_bytes() == (tmp / "w2" / "samples.csv").read_bytes())
    return out


def bench(res: dict, model, repeat: int, say) -> None:
    """The hook of ``hpsnet bench`` (:func:`hpsnet.cli.bench._extra_benches`): ``res["study"]`` is
    :func:`run_bench` (bundled models/hps_typical.toml and hps_kinematic.toml, whatever ``--model``
    says), and a table row per figure with its target."""
    try:
        _model("hps_typical.toml"), _model("hps_kinematic.toml")
    except Exception as exc:  # noqa: BLE001 - not a source checkout: nothing to benchmark
        say(f"study: skipped ({exc})")
        return
    st = run_bench(say)
    res["study"] = st
    rows = [["study: modal samples per second, one worker", f"{st['modal_per_s']:.0f} /s ({st['modal_sample_ms']:.2f} ms each)",
             "≥ 1000"],
            ["study: 16 × rate_3, 2 workers vs 1 (speed-up)",
             f"{st['rate3_1_worker_s']:.1f} / {st['rate3_2_workers_s']:.1f} s = {st['speedup_2v1']:.2f}", "≥ 1.7"]]
    if st.get("dask_overhead") is not None:
        rows.append(["study: the same on dask vs the local pool (overhead)",
                     f"{st['rate3_dask_s']:.1f} / {st['rate3_2_workers_s']:.1f} s − 1 = {st['dask_overhead']:+.2f}", "≤ 0.2"])
    else:
        rows.append(["study: dask overhead", "skipped (no dask.distributed: the studies extra)", "≤ 0.2"])
    res.setdefault("_rows", []).extend(rows)


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    json.dump(run_bench(lambda m: print(f"[hpsnet] {m}", file=sys.stderr)), sys.stdout, indent=2)
    print()
