"""The worker side, the same for the local process pool and for dask.distributed workers.

Each worker process keeps the evaluators it has built in the module-level :data:`_EVALUATORS`,
keyed by the study's digest: the first chunk of a study (or the pool's initializer) unpickles the
evaluator and compiles its generated code, every later chunk in that process reuses it -- a worker
compiles the model once, not once per sample.  The evaluator arrives as bytes: in the local pool
through the initializer's arguments, on dask as one scattered (broadcast) object that the workers
hold in memory, so the workers need neither the model file nor the derivation cache.  An evaluator
that keeps state between samples (``thread_safe = False``: the roots provider) is built once per
thread instead, for dask workers that run several tasks at once (``--nthreads``; the analyses are
Python-bound, so ``dask worker --nthreads 1 --nworkers N`` is the better layout anyway).

:func:`run_chunk` evaluates a chunk of samples and returns a plain dict (JSON-ready): the sample
indices, statuses, messages and outputs, the worker's pid and how many evaluators it has built.
It never raises for a failing sample.
"""
from __future__ import annotations

import math
import os
import pickle
import signal
import threading
import time

_EVALUATORS: dict = {}
_SAFE: dict = {}
_LOCK = threading.Lock()
_BUILDS = {"count": 0, "pid": os.getpid()}


def blas_limit():
    """One BLAS thread, as a context (restored at exit) or, called and dropped, for the process.

    Every sample is evaluated with one BLAS thread -- in a pool worker, a dask worker or this
    process -- so that no result depends on how a library splits a sum over threads, and the
    workers, which are the parallelism, do not oversubscribe the cores (OpenBLAS's own threads cost
    ~25 % more CPU per rate_3 run with two workers here).  threadpoolctl (the ``studies`` extra) sets
    it in the already loaded library; without it this is a no-op.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(1)


def limit_blas_threads() -> None:
    blas_limit()


def evaluator(digest: str, blob: bytes | None, *, limit_threads: bool = True):
    """This process's evaluator of the study ``digest`` (built from ``blob`` on first use)."""
    if _BUILDS["pid"] != os.getpid():        # a forked child: what the parent built is not this worker's
        _EVALUATORS.clear()
        _SAFE.clear()
        _BUILDS.update(count=0, pid=os.getpid())
    safe = _SAFE.get(digest)
    # a stateful evaluator (the roots provider re-solves its operating point in place) is kept per
    # thread, for a dask worker that runs several tasks at once
    ev = None if safe is None else _EVALUATORS.get(digest if safe else (digest, threading.get_ident()))
    if ev is None:
        if blob is None:
            raise RuntimeError("this worker has no evaluator for the study (initializer not run)")
        if limit_threads:
            limit_blas_threads()
        ev = pickle.loads(blob)
        ev.prepare()
        with _LOCK:
            if digest not in _SAFE:          # one study at a time per worker: drop the evaluators of earlier ones
                _EVALUATORS.clear()
                _SAFE.clear()
                _SAFE[digest] = bool(ev.thread_safe)
            ev = _EVALUATORS.setdefault(digest if ev.thread_safe else (digest, threading.get_ident()), ev)
            _BUILDS["count"] += 1
    return ev


def hpsnet_environment() -> dict:
    """The ``HPSNET_*`` environment variables of this process (the cache directory, ``HPSNET_NO_CACHE``)."""
    return {k: v for k, v in os.environ.items() if k.startswith("HPSNET_")}


def init_local(digest: str, blob: bytes, env: dict | None = None) -> None:
    """Initializer of a local pool worker: the parent's ``HPSNET_*`` environment (a fork server started
    earlier holds the environment of its start), Ctrl-C/SIGTERM left to the parent, the evaluator built."""
    if env is not None:
        for k in [k for k in os.environ if k.startswith("HPSNET_") and k not in env]:
            del os.environ[k]
        os.environ.update(env)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    evaluator(digest, blob)


def _clean(v: float):
    return None if not math.isfinite(v) else v


def run_chunk(digest: str, blob: bytes | None, chunk: int, first: int, rows, limit_threads: bool = True) -> dict:
    """Evaluate ``rows`` (the sample values, SI), samples ``first, first + 1, ...``
    (``limit_threads``: set one BLAS thread for this process -- False when the caller has)."""
    ev = evaluator(digest, blob, limit_threads=limit_threads)
    t0 = time.perf_counter()
    status, message, outputs = [], [], []
    for x in rows:
        st, msg, out = ev.run(x)
        status.append(st)
        message.append(msg)
        outputs.append([_clean(v) for v in out])
    return {"chunk": int(chunk), "first": int(first), "n": len(status), "status": status, "message": message,
            "outputs": outputs, "pid": os.getpid(), "builds": _BUILDS["count"], "wall_s": time.perf_counter() - t0}
