"""Integration of a :class:`~hpsnet.analysis.timedomain.problem.Problem` over a scenario.

Default ``Rodas``: hpsnet's own RODAS4 (:mod:`hpsnet.analysis.numerics.rosenbrock`; Hairer-Wanner,
linearly implicit, L-stable, stiffly accurate, order 4(3), continuous extension of
order 3), used when the system is an explicit ODE with diagonal A (no algebraic
unknowns) -- else it falls back to Radau.  It runs on
:class:`~hpsnet.analysis.timedomain.problem.FastODE`: the split ``f = L·y + r(t, y_S)``, the
exact Jacobian and ∂f/∂t, and the LU of (1/(hγ))·I − J as a LAPACK band
factorisation in the reverse-Cuthill-McKee order of the Jacobian pattern.  Dense
output and the output columns are evaluated a block of :data:`STREAM_BLOCK` samples at a time
as the steps pass them, and handed to a ``sink`` when one is given (the CLI's CSV writer,
:mod:`hpsnet.analysis.timedomain.stream`).  ``stats``: ``wall_s`` the integration's own wall time,
``setup_s`` the solver's set-up before it, ``output_s`` the output sampled during it.
Measured (hps_typical ``rate_3``, 2 s, 2-core machine): what limits the step is the
phase accuracy of the model's own lightly damped oscillations, not the kHz pipe modes
(L-stability damps them) nor the ripple.  With a speed STEP the undamped 137 Hz column
mode rang at ±3 rad/s for the whole run (99 % of the error estimate; 12.8k steps, ≈ 5 s);
with the scenarios' 0.1 s speed ramp it is not excited: 4.1k steps, ≈ 1.3 s at the
default rtol 1e-5 (≈ 300 µs per step).
Two kernels run RODAS4 on the fast path (:func:`choose_kernel`, the one place that picks): ``python``
above, and ``compiled`` -- the same algorithm step for step with the model's kernels and the step
loop in numba-compiled code (:mod:`hpsnet.analysis.numerics.rodas_compiled`; the default where numba
is installed, ``HPSNET_KERNEL`` sets it), no Python per step: hps_typical ``rate_3`` 6.4× less
integration time, the same 4058 steps (``hpsnet bench``: ``simulate.compiled_speedup``).
The scipy solvers stay selectable (``method``): ``Radau`` with the sparse analytic
Jacobian (the former default: ≈ 49 s for the same run), ``BDF``, ``LSODA``; and a
fixed-step classical RK4 (``rk4_step``, for reference and the benchmark).
Output is sampled on a uniform grid (``sample_rate``, default 20 kHz).

A failure raises :class:`~hpsnet.analysis.timedomain.result.IntegrationError` with the time
reached, the state that blew up (:func:`_culprit`) and the result up to there.
"""
from __future__ import annotations

import math
import os
import time as _time
from dataclasses import dataclass

import numpy as np

from hpsnet.analysis.numerics.rosenbrock import dense_output, progress_reporter, rodas4
from hpsnet.core.errors import ModelError
from .compile import compiled
from .initial import initial_state, state_scales
from .problem import FastODE, InnerFailure, Problem
from .result import IntegrationError, Result
from .scenario import Scenario


#: the largest output grid a simulation allocates (states, algebraic unknowns and signals x samples x 8 bytes)
GRID_LIMIT_BYTES = 2 * 1024 ** 3


def _bytes(n: float) -> str:
    for unit, f in (("TiB", 1024 ** 4), ("GiB", 1024 ** 3), ("MiB", 1024 ** 2)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n / 1024:.3g} KiB"


def check_grid(ct, sc: Scenario) -> int:
    """The number of output samples of ``sc`` for the compiled system ``ct``; a grid larger than
    :data:`GRID_LIMIT_BYTES` is refused (a one-line :class:`~hpsnet.core.errors.ModelError`) before any work."""
    from hpsnet.core.errors import ModelError

    samples = math.floor(sc.t_end * sc.sample_rate + 1e-9) + 2 if math.isfinite(sc.t_end * sc.sample_rate) else math.inf
    rows = len(ct.states) + len(getattr(ct, "algebraic", ()) or ()) + len(ct.columns) + 1
    need = samples * rows * 8.0
    if not need <= GRID_LIMIT_BYTES:
        what = f"{samples:.3g} samples" if math.isfinite(samples) else "an unbounded number of samples"
        raise ModelError(
            f"the output grid would hold {what} x {rows} rows ({_bytes(need) if math.isfinite(need) else 'unbounded'}), "
            f"more than the {_bytes(GRID_LIMIT_BYTES)} limit; lower the sample rate (--sample-rate HZ, or the "
            f"scenario's sample_rate, now {sc.sample_rate:g} Hz) or shorten the run (--t-end, now {sc.t_end:g} s)",
            file=ct.file, where=f"scenario {sc.name!r}")
    return int(samples)


#: output rows sampled, evaluated and handed to a sink at a time while RODAS4 runs
STREAM_BLOCK = 2048


class _Sampler:
    """The output grid of a run and what is known on it: the states ``Ys`` and algebraic unknowns
    ``Zs`` up to sample ``filled``, the output columns ``data`` up to sample ``emitted`` (handed to
    the ``sink`` too), and the time spent producing output while the integration runs
    (``output_s``)."""

    def __init__(self, prob, sc, sink):
        t_end = sc.t_end
        dt = 1.0 / sc.sample_rate
        ngrid = int(math.floor(t_end / dt + 1e-9)) + 1
        grid = np.arange(ngrid) * dt
        if grid[-1] < t_end - 1e-12 * t_end:
            grid = np.append(grid, t_end)
        self.prob, self.grid, self.sink, self.n = prob, grid, sink, prob.n
        self.Ys = np.empty((prob.n, grid.size))
        self.Zs = np.empty((prob.na, grid.size))
        self.data = np.empty((len(prob.ct.columns), grid.size))
        self.filled = 0
        self.emitted = 0
        self.output_s = 0.0

    def start(self, y0):
        """Sample 0 is the initial state (and its algebraic unknowns)."""
        self.Ys[:, 0] = y0
        if self.prob.na:
            self.Zs[:, 0] = self.prob.solve_z(0.0, y0)
        self.filled = 1

    def emit_upto(self, j1):
        """The output columns of samples [emitted, j1), to the sink too."""
        if j1 > self.emitted:
            j0 = self.emitted
            block = self.prob.outputs(self.grid[j0:j1], self.Ys[:, j0:j1], self.Zs[:, j0:j1])   # sample-major rows
            self.data[:, j0:j1] = block
            self.emitted = j1
            if self.sink is not None:
                self.sink.push(self.grid[j0:j1], block)

    def fill_dense(self, tt, dense_fn):
        """The samples up to ``tt`` from ``dense_fn(ts)`` -> (n, len(ts)) (the scipy solvers, RK4)."""
        prob, filled = self.prob, self.filled
        j1 = int(np.searchsorted(self.grid, tt, side="right"))
        if j1 > filled:
            ts = self.grid[filled:j1]
            Y = dense_fn(ts)
            self.Ys[:, filled:j1] = Y.reshape(self.n, -1)
            if prob.na:
                for k, tk in enumerate(ts):
                    self.Zs[:, filled + k] = prob.solve_z(tk, self.Ys[:, filled + k])
            self.filled = j1

    def fill_segments(self, segs, j1, rows):
        """The samples [filled, j1) from RODAS4's steps (``rows``: the integrator's state order)."""
        dense_output(segs, self.grid[self.filled:j1], self.n, rows=rows, out=self.Ys[:, self.filled:j1])
        self.filled = j1

    def streamer(self, rows):
        """``on_step(t, store)`` for :func:`rodas4`: the samples strictly before the step's end are
        final; sample and emit them a block of :data:`STREAM_BLOCK` at a time (timed apart: output
        is not integration)."""
        grid = self.grid

        def on_step(tt, store):
            if grid[min(self.filled + STREAM_BLOCK, grid.size - 1)] < tt * (1.0 - 1e-12):
                t0 = _time.perf_counter()
                j1 = int(np.searchsorted(grid, tt * (1.0 - 1e-12), side="left"))
                self.fill_segments(store.segments(), j1, rows)
                self.emit_upto(j1)
                self.output_s += _time.perf_counter() - t0
        return on_step

    def finish_segments(self, segs, t_last, rows):
        """After RODAS4: the samples up to the time reached (with no accepted step sample 0 stays y0)."""
        j1 = int(np.searchsorted(self.grid, t_last + 1e-12 * max(1.0, t_last), side="right"))
        if segs[0].size:
            self.fill_segments(segs, j1, rows)
        self.filled = j1


@dataclass
class _Run:
    """What one of the integration loops reports: steps taken, the failure (None, or (t, message,
    y)) and the time reached."""

    steps: int = 0
    failure: tuple | None = None
    t_last: float = 0.0


#: the integration kernels: ``python`` (RODAS4 in numpy, :mod:`hpsnet.analysis.numerics.rosenbrock`) and
#: ``compiled`` (the same RODAS4 with the model's kernels compiled by numba, :mod:`hpsnet.analysis.numerics.rodas_compiled`)
KERNELS = ("python", "compiled")


#: the environment variable that sets the default kernel (``python`` or ``compiled``)
KERNEL_ENV = "HPSNET_KERNEL"


def default_kernel() -> str:
    """``$HPSNET_KERNEL`` when set, else ``compiled`` where numba is installed, else ``python``."""
    from hpsnet.analysis.numerics import rodas_compiled

    env = os.environ.get(KERNEL_ENV, "").strip()
    if env:
        if env not in KERNELS:
            raise ModelError(f"{KERNEL_ENV}={env!r} is not a kernel; one of {', '.join(KERNELS)}")
        return env
    return "compiled" if rodas_compiled.available() else "python"


def choose_kernel(kernel: str | None, prob: Problem | None = None, method: str = "Rodas", rk4_step=None) -> str | None:
    """The kernel a run uses -- the one place every integrating command (simulate, studies,
    sweep-scenario, the report, the FMU's slave) picks it.  ``None``: :func:`default_kernel` for RODAS4
    on the fast path (an explicit ODE with diagonal A).  ``"compiled"`` asked for where it cannot run
    (numba absent, RK4, a scipy solver) is a one-line :class:`~hpsnet.core.errors.ModelError`; the
    default falls back to ``python`` there.  Returns None for a run that is not RODAS4 on the fast
    path (RK4, the scipy solvers: neither kernel applies)."""
    from hpsnet.analysis.numerics import rodas_compiled

    if kernel is not None and kernel not in KERNELS:
        raise ModelError(f"unknown kernel {kernel!r}; one of {', '.join(KERNELS)}", where="--kernel")
    asked = kernel == "compiled"
    kernel = kernel or default_kernel()
    rodas = rk4_step is None and method == "Rodas" and (prob is None or prob.fast)
    if kernel == "compiled" and not rodas_compiled.available():
        raise ModelError(rodas_compiled.why_unavailable(), where="--kernel compiled" if asked else KERNEL_ENV)
    if asked and not rodas:
        what = "RK4" if rk4_step is not None else (method if method != "Rodas" else "an index-1 DAE or a non-diagonal mass matrix (Radau)")
        raise ModelError(f"the compiled kernel runs RODAS4 on an explicit ODE; this run is {what}: use --kernel python",
                         file=prob.ct.file if prob is not None else None, where="--kernel compiled")
    return kernel if rodas else None


def rodas_ode(prob: Problem, kernel: str, *, asked: bool = False):
    """(the fast path's ``ode`` for RODAS4, the kernel it runs, a note): :class:`FastODE` (python; new
    per run) or the compiled one (kept with the problem for its next runs).  When the compiled
    kernel cannot be built -- numba fails to import or to compile what a component generated -- a
    run that did not ask for it (``asked``) falls back to the python kernel and says why in the
    note; one that asked gets a one-line :class:`~hpsnet.core.errors.ModelError`."""
    if kernel != "compiled":
        return FastODE(prob), kernel, None
    try:
        return prob.compiled_ode(), kernel, None
    except Exception as exc:  # noqa: BLE001 - numba's import or compile errors: the python kernel still runs
        why = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
        if asked:
            raise ModelError(f"the compiled kernel could not be built ({why})", file=prob.ct.file,
                             where="--kernel compiled") from None
        return FastODE(prob), "python", f"compiled kernel unavailable, python used ({why})"


def prepare_kernel(prob: Problem, sc: Scenario) -> str | None:
    """Compile (or load from numba's cache) the kernel a default run of ``prob`` under ``sc`` would
    use, ahead of the runs (a study's worker: once per process).  Returns that kernel."""
    kernel = choose_kernel(None, prob, sc.method)
    if kernel == "compiled":
        kernel = rodas_ode(prob, kernel)[1]
    return kernel


def integrate(prob: Problem, sc: Scenario, *, y0=None, progress=None, method: str | None = None, rk4_step: float | None = None,
              keep_states: bool = False, sink=None, kernel: str | None = None) -> Result:
    """Integrate ``prob`` over [0, sc.t_end]; raises :class:`IntegrationError` (with ``partial``) on failure.

    ``sink``: an object with ``push(t, data)`` (e.g. a :class:`~hpsnet.analysis.timedomain.stream.CSVStream`)
    that receives the output rows in order -- with RODAS4 in blocks of :data:`STREAM_BLOCK` rows as
    the integration passes them, with the other methods at the end.  The caller closes it.
    ``kernel``: ``"python"``, ``"compiled"`` or None (:func:`choose_kernel`).

    The stages: the grid and the initial state; the solver's set-up (timed apart: LAPACK's import
    and the band order, or loading the compiled kernel); one of the loops (:func:`_run_rk4`,
    :func:`_run_rodas`, :func:`_run_scipy`); the statistics; the result (or the error naming the
    culprit)."""
    check_grid(prob.ct, sc)
    method = method or sc.method
    asked = kernel == "compiled"
    kernel = choose_kernel(kernel, prob, method, rk4_step)
    y0 = initial_state(prob, sc) if y0 is None else np.asarray(y0, float)
    scale = state_scales(prob.ct, y0)
    atol_v = np.full(len(y0), sc.atol) if sc.atol is not None else sc.rtol * scale
    out = _Sampler(prob, sc, sink)
    t_setup = _time.perf_counter()
    ode, kernel, note = rodas_ode(prob, kernel, asked=asked) if kernel is not None else (None, None, None)
    setup_s = _time.perf_counter() - t_setup
    wall0 = _time.perf_counter()
    if rk4_step is not None:
        run = _run_rk4(prob, sc, out, y0, rk4_step)
    elif ode is not None:
        run = _run_rodas(ode, kernel, sc, out, y0, atol_v, progress, wall0)
    else:
        method = "Radau" if method == "Rodas" else method     # an index-1 DAE or a non-diagonal A: scipy
        run = _run_scipy(prob, sc, out, y0, atol_v, method, progress, wall0)
    wall = _time.perf_counter() - wall0 - out.output_s
    stats = _stats(prob, sc, run, "RK4" if rk4_step is not None else method, wall, setup_s, out.output_s, len(y0))
    if kernel is not None:
        stats.update(_kernel_stats(ode, kernel, note))
    return _result(prob, sc, out, run, stats, scale, keep_states)


def _kernel_stats(ode, kernel, note=None) -> dict:
    """``kernel`` and, compiled, ``kernel_load_s``: what numba took to compile the loop with the model's
    kernels or load it from its cache in this process (0 once loaded), and ``kernel_cache``
    (``"hit"``, ``"compiled"`` or ``"loaded"`` -- already in this process); ``kernel_note`` after a
    fallback to the python kernel."""
    if kernel != "compiled":
        return {"kernel": kernel, **({"kernel_note": note} if note else {})}
    return {"kernel": kernel, "kernel_load_s": ode.load_s, "kernel_cache": ode.cache_state}


def _run_rk4(prob, sc, out: _Sampler, y0, h) -> _Run:
    """Fixed-step classical RK4 (reference / benchmark), linear between the steps."""
    run = _Run()
    y = y0.copy()
    tt = 0.0
    out.start(y)
    t_end = sc.t_end
    try:
        while tt < t_end - 1e-15:
            hh = min(h, t_end - tt)
            k1 = prob.rhs(tt, y)
            k2 = prob.rhs(tt + hh / 2, y + hh / 2 * k1)
            k3 = prob.rhs(tt + hh / 2, y + hh / 2 * k2)
            k4 = prob.rhs(tt + hh, y + hh * k3)
            yn = y + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t0, y0s = tt, y
            tt, y = tt + hh, yn
            run.steps += 1
            if not np.all(np.isfinite(y)):
                run.failure = (tt, "a state became non-finite", y)
                break
            out.fill_dense(tt, lambda ts, t0=t0, y0s=y0s, y1=y, hh=hh: y0s[:, None] + (y1 - y0s)[:, None] * ((ts - t0) / hh)[None, :])
            run.t_last = tt
    except InnerFailure as exc:
        run.failure = (exc.t, str(exc), y)
    return run


def _run_rodas(ode, kernel, sc, out: _Sampler, y0, atol_v, progress, wall0) -> _Run:
    """RODAS4 on the banded fast path (python or compiled); the output is sampled and emitted as it comes."""
    out.Ys[:, 0] = y0                   # sample 0 stays unfilled: the dense output of the first step gives it
    args = (y0[ode.perm], sc.t_end, sc.rtol, atol_v[ode.perm], sc.max_step)
    kw = dict(progress=progress, wall0=wall0, on_step=out.streamer(ode.iperm))
    if kernel == "compiled":
        (steps, fail, t_last, y_last, segs), (nfev, njev) = ode.run(*args, **kw)
        out.prob.nfev += nfev
        out.prob.njev += njev
    else:
        steps, fail, t_last, y_last, segs = rodas4(ode, *args, **kw)
    out.finish_segments(segs, t_last, ode.iperm)
    failure = None if fail is None else (fail[0], fail[1], np.asarray(fail[2])[ode.iperm])
    return _Run(steps, failure, t_last)


def _run_scipy(prob, sc, out: _Sampler, y0, atol_v, method, progress, wall0) -> _Run:
    """scipy's BDF, Radau or LSODA with the analytic Jacobian, step by step."""
    from scipy import integrate as si      # only here: RODAS4 and RK4 do not need it

    cls = {"BDF": si.BDF, "Radau": si.Radau, "LSODA": si.LSODA}[method]
    jac = prob.jac if method != "LSODA" else (lambda t, y: prob.jac(t, y).toarray())
    kw = dict(rtol=sc.rtol, atol=atol_v, jac=jac)
    if math.isfinite(sc.max_step):
        kw["max_step"] = sc.max_step
    t_end = sc.t_end
    report = progress_reporter(progress, t_end, wall0)
    run, solver = _Run(), None
    try:
        solver = cls(prob.rhs, 0.0, y0, t_end, **kw)
        out.start(y0)
        while solver.status == "running":
            msg = solver.step()
            if solver.status == "failed":
                run.failure = (solver.t, msg or "step failed", solver.y)
                break
            run.steps += 1
            if not np.all(np.isfinite(solver.y)):
                run.failure = (solver.t, "a state became non-finite", solver.y)
                break
            out.fill_dense(solver.t, solver.dense_output())
            run.t_last = solver.t
            report(solver.t, run.steps)
    except InnerFailure as exc:
        run.failure = (exc.t, str(exc), solver.y if solver is not None else y0)
    except (ValueError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError) as exc:
        run.failure = (run.t_last, f"{exc.__class__.__name__}: {exc}", solver.y if solver is not None else y0)
    return run


def _stats(prob, sc, run: _Run, method, wall, setup_s, output_s, n) -> dict:
    """``Result.stats``: ``wall_s`` the integration's own wall time, ``setup_s`` the solver's set-up
    before it, ``output_s`` the output sampled during it; the counts and settings."""
    stats = {"wall_s": wall, "setup_s": setup_s, "output_s": output_s, "steps": run.steps, "nfev": prob.nfev,
             "njev": prob.njev, "newton_iterations": prob.nnewton, "method": method, "rtol": sc.rtol, "n_states": n,
             "n_algebraic": prob.na}
    if prob.initial_report is not None:
        stats["initial_state"] = prob.initial_report
    return stats


def _result(prob, sc, out: _Sampler, run: _Run, stats, scale, keep_states) -> Result:
    """The sampled :class:`Result` (the last outputs emitted); a failure raises
    :class:`IntegrationError` with it as ``partial`` and the culprit named."""
    out.emit_upto(out.filled)
    Yk, tk = out.Ys[:, :out.filled], out.grid[:out.filled]
    ct = prob.ct
    res = Result(tk, list(ct.columns), out.data[:, :out.filled], complete=run.failure is None, stats=stats,
                 t_reached=run.t_last if run.failure else sc.t_end, states=Yk.copy() if keep_states else None)
    if run.failure is not None:
        tf, msg, yf = run.failure
        culprit = _culprit(prob, tf, np.asarray(yf, float), scale)
        raise IntegrationError(
            f"integration failed at t = {tf:.6g} s of {sc.t_end:g} s: {msg}; {culprit}",
            file=ct.file, where=f"scenario {sc.name!r}", t_reached=float(tf), state=culprit, partial=res)
    return res


def _culprit(prob, t, y, scale) -> str:
    names = prob.ct.states
    bad = [names[i] for i in range(len(y)) if not np.isfinite(y[i])]
    if bad:
        return f"non-finite state(s): {', '.join(bad[:5])}"
    from hpsnet.core.tables import pop_range_error

    pop_range_error()
    try:
        with np.errstate(all="ignore"):
            f = prob.rhs(t, y)
    except Exception:  # noqa: BLE001 - diagnostics only
        f = None
    table_err = pop_range_error()      # a lookup table evaluated outside with extrapolation = "error"
    if table_err is not None:
        return ": ".join(p for p in (table_err.where, table_err.message) if p)
    if f is not None:
        badf = [names[i] for i in range(len(f)) if not np.isfinite(f[i])]
        if badf:
            return f"non-finite derivative of: {', '.join(badf[:5])}"
    i = int(np.argmax(np.abs(y) / scale))
    msg = f"largest state relative to its scale: {names[i]} = {y[i]:.4g}"
    if f is not None:
        j = int(np.argmax(np.abs(f) / scale))
        msg += f"; fastest-changing: {names[j]} (d/dt = {f[j]:.4g})"
    return msg


def simulate(path, scenario: str | None = None, *, t_end: float | None = None, values: dict | None = None,
             use_cache: bool = True, progress=None, method: str | None = None, rk4_step: float | None = None,
             kernel: str | None = None) -> Result:
    """Simulate a model file under a scenario.  ``values``: parameter overrides (by symbol name) on top of the file."""
    ct = compiled(path, scenario, t_end=t_end, use_cache=use_cache)
    prob = ct.problem(ct.param_vector(values))
    return integrate(prob, ct.scenario, progress=progress, method=method, rk4_step=rk4_step, kernel=kernel)


def advance_state(prob: Problem, sc: Scenario, y, t0: float, h: float, atol, *, kernel: str | None = None):
    """The state at t0 + h from ``y`` at t0: a fresh RODAS4 run over [t0, t0 + h] on the fast path (the
    kernel as :func:`choose_kernel` picks it), else scipy's solver of the scenario's method.  Raises
    ValueError on a failure (the FMU's communication step, :mod:`hpsnet.outputs.fmu_slave`)."""
    asked = kernel == "compiled"
    kernel = choose_kernel(kernel, prob, sc.method)
    if kernel is None:
        return _advance_scipy(prob, sc, y, t0, h, atol)
    if kernel == "compiled":
        kernel = rodas_ode(prob, kernel, asked=asked)[1]       # the python kernel if it cannot be built
    ode = prob.compiled_ode() if kernel == "compiled" else prob.python_ode()
    args = (y[ode.perm], h, sc.rtol, atol[ode.perm], sc.max_step)
    if kernel == "compiled":
        (steps, fail, t_last, y_last, _), _counts = ode.run(*args, t0=t0)
    else:
        steps, fail, t_last, y_last, _ = rodas4(_Shifted(ode, t0), *args)
    if fail is not None:
        raise ValueError(f"integration failed at t = {t0 + fail[0]:.9g} s: {fail[1]}")
    return np.asarray(y_last, float)[ode.iperm]


def _advance_scipy(prob, sc, y, t0, h, atol):
    from scipy.integrate import solve_ivp

    method = sc.method if sc.method != "Rodas" else "Radau"
    kw = {"max_step": sc.max_step} if math.isfinite(sc.max_step) else {}
    if method != "LSODA":
        kw["jac"] = prob.jac
    sol = solve_ivp(prob.rhs, (t0, t0 + h), y, method=method, rtol=sc.rtol, atol=atol, **kw)
    if sol.status != 0:
        raise ValueError(f"integration failed: {sol.message}")
    return sol.y[:, -1]


class _Shifted:
    """An ``ode`` of :func:`~hpsnet.analysis.numerics.rosenbrock.rodas4` whose time starts at ``t0`` (rodas4 integrates from 0)."""

    def __init__(self, ode, t0):
        self.ode, self.t0, self.n = ode, t0, ode.n

    def f(self, t, y, out=None):
        return self.ode.f(t + self.t0, y, out)

    def jac(self, t, y):
        return self.ode.jac(t + self.t0, y)

    def factor(self, fac):
        return self.ode.factor(fac)

    def solve(self, b):
        return self.ode.solve(b)
