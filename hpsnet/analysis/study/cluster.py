"""A throw-away dask.distributed cluster on 127.0.0.1, for the tests and ``hpsnet bench``.

:func:`local_cluster` starts ``dask scheduler`` (a free port on 127.0.0.1, no dashboard) and
``n_workers`` ``dask worker`` processes (one thread each, no nanny: a killed worker stays dead) with
the standard command-line entry points, yields the scheduler's address once every worker has
registered, and stops them all at the end (terminate, then kill after a timeout).  Only the loopback
interface is used.
"""
from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _stop(procs, timeout=10.0):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    t_end = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(max(0.1, t_end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


@contextlib.contextmanager
def local_cluster(n_workers: int = 2, *, timeout: float = 60.0, env: dict | None = None):
    """``with local_cluster(2) as (address, procs): ...`` -- a scheduler and ``n_workers`` workers."""
    tmp = Path(tempfile.mkdtemp(prefix="hpsnet-dask-"))
    sfile = tmp / "scheduler.json"
    penv = {**os.environ, **(env or {})}
    penv.setdefault("DASK_DISTRIBUTED__WORKER__DAEMON", "False")
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):   # as dask's nanny sets them
        penv.setdefault(k, "1")
    logs = []
    procs = []

    def spawn(args, name):
        log = open(tmp / f"{name}.log", "wb")
        logs.append(log)
        p = subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log, stderr=subprocess.STDOUT, env=penv,
                             cwd=str(tmp), start_new_session=True)
        procs.append(p)
        return p

    try:
        spawn(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sfile)], "scheduler")
        t_end = time.monotonic() + timeout
        address = None
        while time.monotonic() < t_end:
            if procs[0].poll() is not None:
                raise RuntimeError(f"dask scheduler exited: {(tmp / 'scheduler.log').read_text()[-2000:]}")
            try:
                address = json.loads(sfile.read_text())["address"]
                break
            except (OSError, ValueError, KeyError):
                time.sleep(0.1)
        if address is None:
            raise RuntimeError("dask scheduler did not start in time")
        for i in range(n_workers):
            spawn(["worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny", "--no-dashboard",
                   "--memory-limit", "0", "--death-timeout", "30", "--name", f"w{i}", "--local-directory", str(tmp)], f"worker{i}")
        from distributed import Client

        with Client(address, timeout=timeout, set_as_default=False) as c:
            c.wait_for_workers(n_workers, timeout=max(1.0, t_end - time.monotonic()))
        yield address, procs
    finally:
        _stop(procs[1:])
        _stop(procs[:1])
        for log in logs:
            log.close()
