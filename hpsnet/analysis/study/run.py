"""Running a study end to end: :func:`run_study`.

1. read the study file (:func:`hpsnet.analysis.study.spec.load_study`), load the model (cached), resolve the
   varied names to model symbols;
2. build the evaluator from the model's compiled forms (:mod:`hpsnet.analysis.study.analyses`), resolve the
   distributions about its nominal values and check them against the parameters' bounds, then once
   against the model's full validation at their extreme values (:mod:`hpsnet.analysis.study.sampling`);
3. generate the whole sample matrix from the seed;
4. open DIR (:mod:`hpsnet.analysis.study.store`): a new study writes ``study.json``; ``--resume`` checks it
   (same study file, same model, same sample matrix) and reads the chunks that are done;
5. evaluate the nominal model (the output columns; the reference roots of a roots study); a
   simulation's nominal run is instead the first task of step 6 (``Evaluator.deferred_nominal``);
6. run the missing chunks on the local pool or the dask cluster (:mod:`hpsnet.analysis.study.execute`), each
   finished chunk written at once; a progress bar (tqdm) on stderr;
7. assemble ``samples.csv`` and ``summary.json`` (:mod:`hpsnet.analysis.study.summary`), the plots on request (by the caller: :mod:`hpsnet.outputs.study_plots`).

Ctrl-C and SIGTERM stop the workers; what is done stays in DIR, ``samples.csv``/``summary.json``
are written for the samples done (``"complete": false``) and :class:`StudyInterrupted` (a
KeyboardInterrupt) is raised; ``--resume`` finishes the study.
"""
from __future__ import annotations

import math
import os
import pickle
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hpsnet.core.errors import ModelError

#: the work a chunk holds (auto chunking): about this many seconds of one worker
CHUNK_TARGET_S = 0.5
#: the chunk id of the nominal run when it is a task (``Evaluator.deferred_nominal``)
NOMINAL = -1


class StudyInterrupted(KeyboardInterrupt):
    def __init__(self, out: Path, done: int, total: int):
        super().__init__(f"{done} of {total} samples done")
        self.out, self.done, self.total = out, done, total


@dataclass
class StudyRun:
    summary: dict
    out: Path
    samples: int
    completed: int          # samples with a result (ok or failed)
    failed: int
    workers: int
    wall_s: float
    columns: list[str] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    X: np.ndarray | None = None
    Y: np.ndarray | None = None
    status: list[str] = field(default_factory=list)
    nominal: list = field(default_factory=list)
    computed: int = 0       # samples evaluated by this run (the others were read back from DIR)
    stats: dict = field(default_factory=dict)
    study: object = None    # the study file as read (hpsnet.analysis.study.spec.Study)
    dists: list = field(default_factory=list)   # the varied parameters' distributions

    def as_json(self) -> dict:
        from .store import clean

        return {**clean(self.summary), "samples": self.samples, "completed": self.completed, "failed": self.failed,
                "workers": self.workers, "wall_s": self.wall_s}


@dataclass
class Prepared:
    study: object
    model: object
    evaluator: object
    dists: list
    design: object


def prepare(path) -> Prepared:
    """Steps 1-3: everything up to the sample matrix (all the checks of bad input)."""
    from hpsnet.model.model import load
    from .analyses import make_evaluator
    from .sampling import design, resolve, validate_extremes
    from .spec import load_study, resolve_names

    study = load_study(path)
    model = load(study.model)
    resolve_names(study, model)
    ev = make_evaluator(study, model)
    dists = resolve(study, model, ev.nominal_values())
    ev.bind(study, dists)
    validate_extremes(study, model, dists)
    return Prepared(study, model, ev, dists, design(study, dists))


class _Terminate:
    """Ctrl-C and SIGTERM -> KeyboardInterrupt in the main thread for the duration, through
    :data:`hpsnet.analysis.study.execute.INTERRUPTS` (raised at once, or by the local pool's loop between
    waits, where raising inside concurrent.futures could leave a lock held)."""

    def __enter__(self):
        from .execute import INTERRUPTS

        self.old = None
        if threading.current_thread() is threading.main_thread():
            def handler(signum, frame):
                INTERRUPTS.signal("SIGTERM" if signum == signal.SIGTERM else "SIGINT")

            INTERRUPTS.pending = None
            self.old = (signal.signal(signal.SIGTERM, handler), signal.signal(signal.SIGINT, handler))
        return self

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGTERM, self.old[0])
            signal.signal(signal.SIGINT, self.old[1])
        return False


def _quiet_signals():
    """Ignore Ctrl-C/SIGTERM while the assembled files are written after an interrupt."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    old = (signal.signal(signal.SIGINT, signal.SIG_IGN), signal.signal(signal.SIGTERM, signal.SIG_IGN))

    def restore():
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])

    return restore


def _progress_bar(total, initial, enabled):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a core dependency
        return None
    tqdm.monitor_interval = 0          # no monitor thread: one thread fewer in a process that starts workers
    return tqdm(total=total, initial=initial, unit="sample", file=sys.stderr, dynamic_ncols=True, smoothing=0.1,
                desc="study", mininterval=0.2)


def run_study(path, *, workers: int | None = None, scheduler: str | None = None, out=None, resume: bool = False,
              progress: bool = True, chunk: int | None = None) -> StudyRun:
    """Run (or with ``resume`` finish) the study file ``path``; see :mod:`hpsnet.analysis.study`.

    ``workers``: local pool size (default: the CPU count; 0 evaluates in this process, no pool);
    ``scheduler``: ``tcp://HOST:PORT`` of a dask scheduler instead; ``out``: DIR (default
    ``./STEM.study``); ``progress``: the tqdm bar on stderr (the plots: :mod:`hpsnet.outputs.study_plots`);
    ``chunk``: samples per chunk (default: the file's ``chunk``, else about 0.5 s of work).
    """
    from .execute import connect, dask_workers

    wall0 = time.perf_counter()
    _check_where(workers, scheduler)
    pr = prepare(path)
    store, state = _open_store(pr, out, resume)
    client = connect(scheduler) if scheduler is not None else None
    try:
        n_workers = dask_workers(client) if client is not None else (os.cpu_count() or 1) if workers is None else workers
        state = _resume_state(pr, store, state) if state is not None else _new_state(pr, store, chunk, n_workers)
        run = _Execution(pr, store, state, resume, progress)
        run.execute(client, n_workers)
    finally:
        if client is not None:
            client.close()
    return _finish(pr, store, run, n_workers, wall0)


def _check_where(workers, scheduler) -> None:
    if workers is not None and scheduler is not None:
        raise ModelError("give --workers or --scheduler, not both")
    if workers is not None and workers < 0:
        raise ModelError(f"--workers must be >= 0, got {workers}", where="--workers")


def _open_store(pr: Prepared, out, resume: bool):
    """The output directory and its saved state (None for a new study); a study there without --resume is refused."""
    from .store import Store, default_out

    store = Store(Path(out) if out is not None else default_out(pr.study.file))
    state = store.read_state() if store.exists() else None
    if state is not None and not resume:
        raise ModelError(f"{store.root} holds a study already: finish it with --resume, or give another --out (or remove it)",
                         where="--out")
    return store, state


def _resume_state(pr: Prepared, store, state: dict) -> dict:
    """The saved state of a study being resumed, checked against the files (study, model, design) as they are."""
    store.check_resume(state, study_file=pr.study.file, study_digest=pr.study.digest, model_digest=pr.model.digest,
                       design_digest=pr.design.digest())
    pr.evaluator.columns = list(state["columns"])
    pr.evaluator.restore(state.get("evaluator") or {})
    store.state = state
    return state


def _new_state(pr: Prepared, store, chunk: int | None, n_workers: int) -> dict:
    """The state of a new study (the nominal outputs, the chunk size from a timed evaluation), written to DIR."""
    from .store import FORMAT
    from .worker import blas_limit

    study, ev, des = pr.study, pr.evaluator, pr.design
    t0 = time.perf_counter()
    with blas_limit():
        nominal = ev.setup()
    t_eval = time.perf_counter() - t0
    if ev.deferred_nominal:          # an expensive nominal run (a simulation) goes to the workers
        t_eval = math.inf
    elif t_eval < 0.05:
        t0 = time.perf_counter()
        with blas_limit():
            ev.run(des.X[0] if des.n else [])
        t_eval = time.perf_counter() - t0
    chunk_size = chunk or study.chunk or _auto_chunk(des.n, t_eval, max(1, n_workers))
    state = {"format": FORMAT, "study_file": study.file, "study_digest": study.digest, "model": study.model,
             "model_digest": pr.model.digest, "design_digest": des.digest(), "analysis": study.analysis,
             "method": study.method, "n_samples": des.n, "chunk_size": chunk_size,
             "n_chunks": math.ceil(des.n / chunk_size), "parameters": study.names, "columns": ev.columns,
             "int_columns": sorted(ev.int_columns), "nominal": nominal, "evaluator": ev.state(),
             "created": time.strftime("%Y-%m-%dT%H:%M:%S")}
    store.write_state(state)
    return state


class _Execution:
    """The samples still to compute (as chunk tasks), their results as they arrive, the progress bar."""

    def __init__(self, pr: Prepared, store, state: dict, resume: bool, progress: bool):
        self.pr, self.store, self.state = pr, store, state
        self.nominal = state["nominal"]
        des, chunk_size = pr.design, int(state["chunk_size"])
        n_chunks = math.ceil(des.n / chunk_size)
        self.results = store.read_chunks(n_chunks, chunk_size, des.n, len(pr.evaluator.columns)) if resume else {}
        self.tasks = []
        if self.nominal is None:              # the nominal run is a task like the samples (chunk -1)
            self.tasks.append((NOMINAL, NOMINAL, [pr.evaluator.p0[pr.evaluator.idx].tolist()]))
        for k in range(n_chunks):
            if k not in self.results:
                first = k * chunk_size
                self.tasks.append((k, first, des.X[first:first + chunk_size].tolist()))
        self.computed = sum(len(t[2]) for t in self.tasks if t[0] != NOMINAL)
        self.bar = _progress_bar(des.n, sum(d["n"] for d in self.results.values()), progress)
        self.stats = {"pool_restarts": 0, "builds": {}}

    def on_result(self, res: dict) -> None:
        if res.get("pid") is not None:
            self.stats["builds"][res["pid"]] = res.get("builds")
        if res["chunk"] == NOMINAL:
            self.nominal = [None if v is None else v for v in res["outputs"][0]]
            self.state["nominal"] = self.nominal
            self.state["nominal_status"] = [res["status"][0], res["message"][0]]
            self.store.write_state(self.state)
            return
        self.store.write_chunk(res)
        self.results[res["chunk"]] = res
        if self.bar is not None:
            self.bar.update(res["n"])

    def execute(self, client, n_workers: int) -> None:
        """Every task on dask, in this process or on a local pool; an interrupt leaves DIR consistent."""
        t_exec = time.perf_counter()
        with _Terminate():
            try:
                self._dispatch(client, n_workers)
            except KeyboardInterrupt:
                self._interrupted()
        self.stats["exec_s"] = time.perf_counter() - t_exec
        if self.bar is not None:
            self.bar.close()

    def _dispatch(self, client, n_workers: int) -> None:
        from .execute import run_dask, run_local

        if not self.tasks:
            return
        pr, n_columns = self.pr, len(self.pr.evaluator.columns)
        digest = f"{pr.study.digest}:{pr.model.digest}"
        blob = pickle.dumps(pr.evaluator, protocol=pickle.HIGHEST_PROTOCOL)
        if client is not None:
            run_dask(self.tasks, client, digest, blob, self.on_result, n_columns=n_columns, stats=self.stats)
        elif n_workers == 0:
            _run_inline(self.tasks, digest, blob, self.on_result)
        else:
            run_local(self.tasks, n_workers, digest, blob, self.on_result, n_columns=n_columns, stats=self.stats)

    def _interrupted(self):
        pr = self.pr
        if self.bar is not None:
            self.bar.close()
        restore = _quiet_signals()
        try:
            _assemble(self.store, pr.study, pr.evaluator, pr.dists, pr.design,
                      self.nominal or [None] * len(pr.evaluator.columns), self.results, complete=False)
        finally:
            restore()
        raise StudyInterrupted(self.store.root, sum(d["n"] for d in self.results.values()), pr.design.n) from None


def _finish(pr: Prepared, store, run: _Execution, n_workers: int, wall0: float) -> StudyRun:
    """samples.csv and summary.json of the complete study, and the :class:`StudyRun`."""
    ev, des = pr.evaluator, pr.design
    nominal = run.nominal if run.nominal is not None else [None] * len(ev.columns)   # the nominal task always returns
    summary, Y, status = _assemble(store, pr.study, ev, pr.dists, des, nominal, run.results, complete=True)
    failed = sum(1 for s in status if s == "failed")
    return StudyRun(summary=summary, out=store.root, samples=des.n, completed=sum(1 for s in status if s), failed=failed,
                    workers=n_workers, wall_s=time.perf_counter() - wall0, columns=list(ev.columns),
                    names=pr.study.names, X=des.X, Y=Y, status=status, nominal=nominal, computed=run.computed,
                    stats=run.stats, study=pr.study, dists=pr.dists)


def _auto_chunk(n: int, t_eval: float, workers: int) -> int:
    """About CHUNK_TARGET_S of work per chunk, and at least 4 chunks per worker when there are enough samples."""
    by_time = max(1, int(CHUNK_TARGET_S / max(t_eval, 1e-6)))
    by_balance = max(1, math.ceil(n / (4 * workers)))
    return max(1, min(by_time, by_balance))


def _run_inline(tasks, digest, blob, on_result):
    from .worker import blas_limit, run_chunk

    with blas_limit():
        for c, first, rows in tasks:
            on_result(run_chunk(digest, blob, c, first, rows, limit_threads=False))


def _assemble(store, study, ev, dists, des, nominal, results, *, complete):
    from .summary import summarize

    n, m = des.n, len(ev.columns)
    Y = np.full((n, m), np.nan)
    status = [""] * n
    for d in results.values():
        for j in range(d["n"]):
            i = d["first"] + j
            status[i] = d["status"][j]
            Y[i] = [np.nan if v is None else v for v in d["outputs"][j]]
    store.write_samples(study.names, ev.columns, ev.int_columns, des.X, results)
    done = [i for i in range(n) if status[i]]
    if complete:
        summary = summarize(study, dists, ev.columns, nominal, des, Y, status, complete=True)
    else:
        from .sampling import Design

        sub = Design(U=des.U[done], X=des.X[done], method=des.method)
        summary = summarize(study, dists, ev.columns, nominal, sub, Y[done], [status[i] for i in done], complete=False)
        summary["study"]["n_samples"] = n
        summary["study"]["completed"] = len(done)
    store.write_summary(summary)
    return summary, Y, status
