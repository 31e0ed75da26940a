"""Where the chunks run: a local process pool (the default) or an existing dask.distributed cluster.

Both call :func:`hpsnet.analysis.study.worker.run_chunk` and hand each finished chunk to ``on_result`` in
the main process, which writes it (atomically) before anything else happens; neither decides what a
sample's values are (the sample matrix is made up front), so where a chunk ran does not change its
result.

* :func:`run_local` -- :class:`concurrent.futures.ProcessPoolExecutor` whose initializer builds the
  evaluator once per worker (:func:`hpsnet.analysis.study.worker.init_local`), its workers forked by a fork
  server (:func:`_context`: never a fork of this, possibly multi-threaded, process).  A worker that dies (killed, out
  of memory, a crash in native code) breaks the pool (``BrokenProcessPool``): the chunks not yet
  returned are resubmitted to a fresh pool, so no sample is lost.  If pools keep breaking without
  progress, the remaining chunks run one at a time, each in its own one-worker pool, and a chunk that
  still kills its worker is recorded as failed (so one poisonous sample cannot stall the study).
* :func:`run_dask` -- a :class:`distributed.Client` on ``tcp://HOST:PORT`` (a cluster started with
  ``dask scheduler`` / ``dask worker``).  The evaluator is scattered to every worker once
  (``broadcast=True``) and each chunk is a task; the scheduler reruns the tasks of a worker that dies
  (``distributed.scheduler.allowed-failures``, default 3) -- dask's own retry.  A task that still
  fails (``KilledWorker``) is recorded as failed samples.

On KeyboardInterrupt (Ctrl-C, or SIGTERM turned into it by :mod:`hpsnet.analysis.study.run`) the workers are
stopped -- the pool's processes terminated, the dask futures cancelled -- and the interrupt goes on.
While the local pool's loop waits, the interrupt is raised by the loop itself, not by the signal
handler (:class:`Interrupts`: a handler's exception inside ``concurrent.futures`` can leave a lock held).
"""
from __future__ import annotations

import logging
import os
import uuid
import threading
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool


class Interrupts:
    """Ctrl-C and SIGTERM during a study, as the signal handlers of :mod:`hpsnet.analysis.study.run` see them.

    A KeyboardInterrupt raised by a signal handler lands at an arbitrary bytecode: inside
    ``concurrent.futures.wait`` it can land after a future's condition lock is taken and before the
    ``with`` block that releases it is entered, and that lock then stays held -- the pool's manager
    thread blocks on it and the interpreter's exit hangs (seen in the SIGTERM test).  So while the
    local pool's loop waits (:func:`deferred`), the handlers only record the signal, and the loop
    raises the interrupt itself between waits; elsewhere they raise at once.
    """

    def __init__(self):
        self.pending: str | None = None
        self.defer = False

    def signal(self, name: str) -> None:
        """What the handlers call (main thread): raise now, or record for the loop."""
        if self.defer:
            self.pending = name
            return
        raise KeyboardInterrupt(name)

    def check(self) -> None:
        """Raise the recorded interrupt (from the loop, outside any lock)."""
        name, self.pending = self.pending, None
        if name is not None:
            raise KeyboardInterrupt(name)


INTERRUPTS = Interrupts()

#: how often the local pool's loop looks for a recorded interrupt [s]
POLL_S = 0.2


def _wait_first(remaining):
    """``wait(remaining, FIRST_COMPLETED)`` with the signals deferred (:class:`Interrupts`)."""
    if threading.current_thread() is not threading.main_thread():
        return wait(remaining, return_when=FIRST_COMPLETED)
    INTERRUPTS.defer = True
    try:
        while True:
            done, rest = wait(remaining, timeout=POLL_S, return_when=FIRST_COMPLETED)
            INTERRUPTS.defer = False
            INTERRUPTS.check()
            if done:
                return done, rest
            INTERRUPTS.defer = True
    finally:
        INTERRUPTS.defer = False

from hpsnet.core.errors import ModelError
from .worker import hpsnet_environment, init_local, run_chunk

#: seconds to reach a scheduler before giving up ($HPSNET_DASK_CONNECT_TIMEOUT overrides)
CONNECT_TIMEOUT_S = float(os.environ.get("HPSNET_DASK_CONNECT_TIMEOUT", "3"))


#: what the fork server imports once, so that every worker it forks starts in milliseconds with them
PRELOAD = ["numpy", "scipy.linalg", "hpsnet.analysis.study.worker", "hpsnet.analysis.study.analyses",
           "hpsnet.analysis.modal", "hpsnet.analysis.timedomain"]
#: the fork server starts with one BLAS/OpenMP thread: a process that forks must have no other thread
_ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _context():
    """The pool's start method: a fork server where the platform has one, else the platform's default.

    Forking this process itself is unsafe once it runs threads (a dask client, a progress bar, BLAS;
    Python 3.12 warns that a fork of a multi-threaded process may deadlock the child).  The fork server is a
    fresh single-threaded interpreter that imports :data:`PRELOAD` once and forks every worker from there.
    """
    import multiprocessing as mp

    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context()
    from multiprocessing import forkserver

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    saved = {k: os.environ.get(k) for k in _ONE_THREAD}
    os.environ.update(_ONE_THREAD)
    try:
        forkserver.ensure_running()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return ctx


def _stop(ex: ProcessPoolExecutor, *, kill: bool) -> None:
    if not kill:
        ex.shutdown(wait=True)
        return
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            if p.is_alive():
                p.terminate()
        except Exception:  # noqa: BLE001 - best effort
            pass
    for p in procs:
        try:
            p.join(2.0)
        except Exception:  # noqa: BLE001
            pass


def failed_chunk(task, n_columns: int, message: str) -> dict:
    chunk, first, rows = task
    n = len(rows)
    return {"chunk": int(chunk), "first": int(first), "n": n, "status": ["failed"] * n, "message": [message] * n,
            "outputs": [[None] * n_columns for _ in range(n)], "pid": None, "builds": None, "wall_s": 0.0}


def run_local(tasks, workers: int, digest: str, blob: bytes, on_result, *, n_columns: int, stats: dict | None = None) -> None:
    """Run ``tasks`` [(chunk, first, rows)] on a local pool of ``workers`` processes."""
    stats = stats if stats is not None else {}
    stats.setdefault("pool_restarts", 0)
    pending = {t[0]: t for t in tasks}
    ctx = _context()
    stalls = 0
    while pending:
        if stalls >= 2:
            _isolate(pending, ctx, digest, blob, on_result, n_columns, stats)
            return
        ex = ProcessPoolExecutor(max_workers=max(1, min(workers, len(pending))), mp_context=ctx, initializer=init_local,
                                 initargs=(digest, blob, hpsnet_environment()))
        kill = True
        before = len(pending)
        try:
            futs = {ex.submit(run_chunk, digest, None, c, first, rows): c for c, (_, first, rows) in sorted(pending.items())}
            remaining = set(futs)
            broken = False
            while remaining and not broken:
                done, remaining = _wait_first(remaining)
                for f in done:
                    try:
                        res = f.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    c = futs[f]
                    if c in pending:
                        on_result(res)
                        del pending[c]
            if broken:
                # futures that finished before the break still count
                for f, c in futs.items():
                    if c in pending and f.done() and not f.cancelled() and f.exception() is None:
                        on_result(f.result())
                        del pending[c]
                stats["pool_restarts"] += 1
                stalls = stalls + 1 if len(pending) == before else 0
            else:
                kill = False
        finally:
            _stop(ex, kill=kill)


def _isolate(pending, ctx, digest, blob, on_result, n_columns, stats) -> None:
    """One chunk per one-worker pool: a chunk that kills its worker is recorded as failed."""
    for c in sorted(pending):
        task = pending[c]
        ex = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=init_local,
                                 initargs=(digest, blob, hpsnet_environment()))
        kill = True
        try:
            try:
                res = ex.submit(run_chunk, digest, None, *task).result()
                kill = False
            except BrokenProcessPool:
                stats["pool_restarts"] += 1
                res = failed_chunk(task, n_columns, "the worker process died while evaluating this chunk (killed or crashed)")
            on_result(res)
        finally:
            _stop(ex, kill=kill)
    pending.clear()


# --------------------------------------------------------------------------------------- dask
def connect(address: str, timeout: float = CONNECT_TIMEOUT_S):
    """A dask client on ``address``, or a one-line ModelError naming it."""
    try:
        import dask
        from distributed import Client
    except ImportError:
        raise ModelError("--scheduler needs dask.distributed: pip install 'hpsnet[studies]'", where="--scheduler") from None
    import re

    if not re.match(r"^([a-z]+://)?(\[[0-9a-fA-F:]+\]|[^:/\s\[\]]+):\d+$", address):
        raise ModelError(f"{address!r} is not a scheduler address: give tcp://HOST:PORT", where="--scheduler")
    for name in ("distributed", "distributed.client", "distributed.comm", "distributed.core", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout}s"}):
            client = Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise ModelError(f"cannot reach the dask scheduler at {address} within {timeout:g} s ({text})", where="--scheduler") from None
    try:
        n = len(client.scheduler_info().get("workers", {}))
        if n == 0:
            client.wait_for_workers(1, timeout=10.0)
    except Exception:  # noqa: BLE001 - TimeoutError and friends
        client.close()
        raise ModelError(f"the dask scheduler at {address} has no workers (start some with: dask worker {address})",
                         where="--scheduler") from None
    return client


def dask_workers(client) -> int:
    return len(client.scheduler_info().get("workers", {}))


def run_dask(tasks, client, digest: str, blob: bytes, on_result, *, n_columns: int, stats: dict | None = None) -> None:
    """Run ``tasks`` on the cluster behind ``client``."""
    from distributed import as_completed

    stats = stats if stats is not None else {}
    [bf] = client.scatter([blob], broadcast=True)
    run = uuid.uuid4().hex[:8]
    futs = {}
    for task in tasks:
        c, first, rows = task
        f = client.submit(run_chunk, digest, bf, c, first, rows, key=f"hpsnet-study-{digest[:12]}-{run}-{c:05d}", pure=False)
        futs[f] = task
    try:
        for f in as_completed(list(futs), loop=client.loop):
            task = futs[f]
            try:
                res = f.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker after dask's retries, a lost connection
                res = failed_chunk(task, n_columns, " ".join(f"dask: {type(exc).__name__}: {exc}".split()))
            on_result(res)
            f.release()
    except BaseException:
        try:
            client.cancel(list(futs))
        except Exception:  # noqa: BLE001
            pass
        raise
