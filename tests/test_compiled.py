"""The compiled kernel (issue 22: ``simulate --kernel compiled``, numba) against the python one and
against independent references.

* the lookup-table evaluators compiled for the kernels (hpsnet.analysis.numerics.tables_nb) against
  hpsnet.core.tables.Table (itself checked against scipy in tests/test_tables.py): every 1-D
  interpolation and extrapolation and derivative order, the 2-D patches, the reciprocal integral and
  its inverse -- equal to the last bit (the same operations in the same order);
* the band LU (LAPACK's dgbtf2/dgbtrs written out) against numpy's dense solve, with row swaps, and a
  singular matrix reported;
* the emitter: a generated kernel factory with Piecewise, Min, tanh, sqrt and a table, its emitted
  pointer kernel run as plain Python against the python kernel;
* a smooth chain of damped masses: the same steps (accepted-step times and sizes to round-off, the same
  RHS and Jacobian counts) and the same numbers (1e-8 of each signal's range) on both kernels -- the
  step count shown robust to round-off first (a perturbed start takes the same steps);
* one RODAS4 attempt (the six stages, y_new, the error norm) from states of a stick-slip run on both
  kernels to round-off, and the step-size controller bit for bit;
* a friction chain (tanh stick-slip, springs, a sinusoidal torque), where the step sequence itself
  depends on round-off: both kernels within the tolerance of each other and against scipy's Radau
  at rtol 1e-10 (an independent solver);
* hps_variable_ratio (a 1-D table and its reciprocal integral inside the kernels) on both kernels;
* the CLI: ``--kernel`` in the JSON stats, ``--kernel compiled`` with RK4's/Radau's methods refused
  in one line; without numba (a subprocess where ``import numba`` fails) simulate runs on the python
  kernel and ``--kernel compiled`` is a one-line error (exit 2);
* studies, sweep-scenario and the FMU's slave pick the kernel through the same function.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from hpsnet.analysis import timedomain as td
from hpsnet.analysis.numerics import rodas_compiled
from hpsnet.analysis.timedomain.integrate import choose_kernel
from hpsnet.core.errors import ModelError

needs_numba = pytest.mark.skipif(not rodas_compiled.available(), reason="numba (the 'compiled' extra) is not installed")


@pytest.fixture
def compiled_default(monkeypatch):
    """The default kernel as a user has it (no HPSNET_KERNEL): compiled where numba is installed."""
    monkeypatch.delenv("HPSNET_KERNEL", raising=False)


def friction_chain(models_dir) -> str:
    """models/friction_chain.toml: four rotors on springs with tanh friction to ground and a sinusoidal
    drive -- they stick and slip."""
    return str(models_dir / "friction_chain.toml")


# =========================================================================== tables
def _tables_1d():
    from hpsnet.core.tables import Table

    x = np.array([-0.06, -0.03, -0.01, 0.0, 0.02, 0.045, 0.06])
    y = np.array([7.2e-3, 6.5e-3, 6.1e-3, 6.0e-3, 6.2e-3, 6.9e-3, 7.3e-3])
    return [Table(f"n_{m}_{e}", [x], y, interpolation=m, extrapolation=e)
            for m in ("linear", "pchip", "akima", "makima", "cubic") for e in ("hold", "linear", "error")]


@needs_numba
def test_table_evaluators_equal_the_tables_to_the_last_bit():
    from hpsnet.analysis.numerics import tables_nb as rodas_nb
    from hpsnet.core.tables import Table

    ones = _tables_1d()
    g = np.linspace(-0.2, 0.3, 4)
    twos = [Table(f"a_{m}_{e}", [np.array([0.0, 0.5, 1.5, 3.0]), np.array([0.0, 10.0, 30.0])],
                  np.array([[1.0, 2.0, 4.0], [1.5, 2.5, 3.0], [2.0, 2.2, 5.0], [0.5, 1.0, 1.5]]) + g[:, None] * 0,
                  interpolation=m, extrapolation=e) for m in ("linear", "cubic", "pchip") for e in ("hold", "linear")]
    tables = ones + twos
    uses = {t.key: ["recip_integral", "recip_integral_inverse"] for t in ones}
    tb = rodas_compiled.pack_tables(tables, uses)
    xs = [-0.1, -0.06, -0.045, -0.01, 0.0, 0.013, 0.06, 0.07, 0.2]
    for k, t in enumerate(ones):
        for x in xs:
            for nu in range(4):
                want = math.nan if (t.extrapolation == "error" and not -0.06 <= x <= 0.06) else t.ev(x, nu)
                got = rodas_nb.tab_ev(tb, k, x, nu)
                assert got == want or (math.isnan(got) and math.isnan(want)), (t, x, nu, got, want)
            for fn, ref, arg in ((rodas_nb.tab_recip, t.recip_integral, x),
                                 (rodas_nb.tab_recip_inv, t.recip_integral_inverse, 9.0 * x / 0.06)):
                try:
                    want = ref(arg)
                except ModelError:              # outside with extrapolation = "error": the kernel's NaN
                    want = math.nan
                got = fn(tb, k, arg)
                assert got == want or (math.isnan(got) and math.isnan(want)), (t, fn, arg, got, want)
        assert math.isnan(rodas_nb.tab_ev(tb, k, math.nan, 0))
    for k, t in enumerate(twos, start=len(ones)):
        for x in (-1.0, 0.0, 0.7, 1.5, 2.9, 4.0):
            for y in (-5.0, 0.0, 12.0, 30.0, 40.0):
                for nux, nuy in ((0, 0), (1, 0), (0, 1), (1, 1), (2, 0), (0, 3)):
                    assert rodas_nb.tab_ev2(tb, k, x, y, nux, nuy) == t.ev2(x, y, nux, nuy), (t, x, y, nux, nuy)


@needs_numba
def test_band_lu_against_a_dense_solve():
    from hpsnet.analysis.numerics import rodas_nb

    rng = np.random.default_rng(7)
    n, kl, ku = 23, 3, 2
    ld = 2 * kl + ku + 1
    rows, cols = np.nonzero(np.abs(np.subtract.outer(np.arange(n), np.arange(n))) >= 0)
    band = (rows - cols <= kl) & (cols - rows <= ku)
    rows, cols = rows[band], cols[band]
    pos = (kl + ku + rows - cols) + cols * ld
    for trial in range(4):
        J = np.zeros((n, n))
        J[rows, cols] = rng.standard_normal(rows.size)
        fac = 0.0 if trial == 0 else 10.0 ** trial
        if trial == 0:
            J[0, 0] = 0.0                       # a zero first pivot: the LU must swap rows
        ab, piv = np.zeros(ld * n), np.zeros(n, np.int64)
        assert rodas_nb.band_factor(ab, np.zeros(ld * n), pos.astype(np.int64), J[rows, cols].copy(), fac, kl, ku, piv)
        if trial == 0:
            assert piv[0] != 0
        b = rng.standard_normal(n)
        x = b.copy()
        rodas_nb.band_solve(ab, kl, ku, piv, x)
        np.testing.assert_allclose(x, np.linalg.solve(fac * np.eye(n) - J, b), rtol=1e-10, atol=1e-12)
    # singular: a zero column
    J = np.zeros((n, n))
    J[rows, cols] = 1.0
    J[:, 5] = 0.0
    assert not rodas_nb.band_factor(np.zeros(ld * n), np.zeros(ld * n), pos.astype(np.int64), J[rows, cols].copy(), 0.0,
                                    kl, ku, np.zeros(n, np.int64))


# =========================================================================== the emitter
def test_emitted_kernel_equals_the_python_kernel():
    import sympy as sp

    from hpsnet.assembly.codegen import compile_source, generate_kernel
    from hpsnet.model.table_functions import TableHandle

    tab = _tables_1d()[1]
    a, b, x, y, t = sp.symbols("a b x y t")
    N = TableHandle(tab)
    outs = [[a * sp.tanh(b * (x - y)) + sp.Piecewise((0, x < 0), (3 * x - a * sp.Min(0.2, x) ** 3, True)),
             sp.sqrt((x - y) ** 2 + a) * sp.sin(t) / N(y)],
            [b * sp.exp(-x ** 2), sp.Integer(2)]]
    src = generate_kernel("kk", [a, b], [t, x, y], outs)
    py = compile_source(src, "kk", [tab])([0.7, 3.0])
    text, names, uses = rodas_compiled.emit_kernel("kernel_x", src, tables := [])
    assert tables == [tab.key] and uses == {tab.key: {"ev"}}

    class PyTables:                         # the evaluator's signature on a python Table
        @staticmethod
        def tab_ev(tb, k, xx, nu):
            return tab.ev(xx, nu)

    ns = {"math": math, "tab_ev": PyTables.tab_ev}
    exec(text, ns)
    c = np.array([float(dict(zip(py.__code__.co_freevars, py.__closure__))[nm].cell_contents) for nm in names])
    for v in ([0.1, -0.02, 0.01], [1.3, 0.05, -0.03], [2.0, 0.3, 0.3]):
        o0, o1 = np.zeros(2), np.zeros(2)
        ns["kernel_x"](np.array(v), c, None, o0, o1)
        want = py(v)
        np.testing.assert_array_equal(o0, want[0])
        np.testing.assert_array_equal(o1, want[1])


# =========================================================================== integration
def _pair(ct, **kw):
    """The same run on both kernels: (python result, compiled result)."""
    return (td.integrate(ct.problem(), ct.scenario, kernel="python", **kw),
            td.integrate(ct.problem(), ct.scenario, kernel="compiled", **kw))


def _max_dev(a, b):
    """max |a − b| over each signal's range, over all samples and signals."""
    rng = np.ptp(b.data, axis=1)
    ok = rng > 0
    return float(np.max(np.abs(a.data - b.data)[ok] / rng[ok, None]))


def spring_chain(n: int = 6) -> str:
    """n damped masses in a row, the last one driven by a sinusoidal force: a smooth linear ODE."""
    parts = ['[model]\nname = "spring_chain"\n[components.g]\ntype = "translational.Fixed"\n']
    for i in range(1, n + 1):
        parts.append(f'[components.m{i}]\ntype = "translational.Mass"\nm = "{1.0 + 0.1 * i} kg"\n'
                     f'[components.s{i}]\ntype = "translational.Spring"\nk = "{1e4 * (1 + 0.05 * i)} N/m"\n'
                     f'd = "{2.0 + 0.1 * i} N*s/m"\n')
    parts.append('[components.force]\ntype = "translational.ForceSource"\nF = "10*sin(40*t)"\n')
    parts.append('[[connections]]\nports = ["g.flange", "s1.a"]\n')
    for i in range(1, n + 1):
        nxt = f', "s{i + 1}.a"' if i < n else ', "force.flange"'
        parts.append(f'[[connections]]\nports = ["s{i}.b", "m{i}.flange"{nxt}]\n')
    parts.append('[scenarios.pull]\nt_end = 0.5\nrtol = 1e-7\nsample_rate = 4000\n')
    return "".join(parts)


def _rodas_python(prob, y0, atol, t_end, rtol):
    from hpsnet.analysis.numerics.rosenbrock import rodas4

    ode = prob.python_ode()
    return rodas4(ode, y0[ode.perm], t_end, rtol, atol[ode.perm], math.inf)


@needs_numba
def test_smooth_problem_same_steps_same_numbers(write_model):
    """A problem whose step sequence does not depend on round-off (shown: the python run from a start
    perturbed by 1e-14 takes the same steps) takes the same steps on both kernels, to round-off."""
    ct = td.compiled(str(write_model(spring_chain(), "springs.toml")), "pull")
    py, cp = _pair(ct)
    for k in ("steps", "nfev", "njev"):
        assert py.stats[k] == cp.stats[k], k
    assert _max_dev(py, cp) <= 1e-8
    np.testing.assert_allclose(cp.data[:, -1], py.data[:, -1], rtol=1e-8, atol=1e-10 * np.max(np.abs(py.data)))
    prob = ct.problem()
    y0 = td.initial_state(prob, ct.scenario)
    atol = ct.scenario.rtol * td.state_scales(ct, y0)
    ref = _rodas_python(prob, y0, atol, 0.5, 1e-7)
    margin = _rodas_python(prob, y0 * (1 + 1e-14) + 1e-16, atol, 0.5, 1e-7)
    assert margin[0] == ref[0] == cp.stats["steps"]          # the step count is robust to round-off here
    ode = prob.compiled_ode()
    (_, _, _, _, segs), _ = ode.run(y0[ode.perm], 0.5, 1e-7, atol[ode.perm], math.inf)
    # the accepted steps' times and sizes: the error estimate (an embedded difference) carries round-off of
    # ~1e-9 relative into the controller, h its fourth root
    np.testing.assert_allclose(segs[0], ref[4][0], rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(segs[1], ref[4][1], rtol=1e-7)


@needs_numba
def test_one_step_and_the_controller_are_the_python_ones(write_model, models_dir):
    """From states along a stick-slip run: one RODAS4 attempt (all six stages, y_new, the error norm) on
    both kernels to round-off, and the step-size controller bit for bit on a sequence of errors."""
    from hpsnet.analysis.numerics import rodas_nb as nb
    from hpsnet.analysis.numerics.rosenbrock import _error, _stages, _StepControl, _Work

    ct = td.compiled(friction_chain(models_dir), "run")
    prob = ct.problem()
    y0 = td.initial_state(prob, ct.scenario)
    atol = ct.scenario.rtol * td.state_scales(ct, y0)
    ode, fode = prob.compiled_ode(), prob.python_ode()
    segs = _rodas_python(prob, y0, atol, 2.0, 1e-6)[4]
    s, V, w, (v, r, jv, ftv), _ = ode._work(y0[ode.perm], atol[ode.perm], 2.0, 1e-6, math.inf, 0.0, 4)
    for k in (0, 57, 300, 901, 1500):
        t, h, y = float(segs[0][k]), float(segs[1][k]), np.ascontiguousarray(segs[2][k])
        f0 = fode.f(t, y)
        ft = fode.jac(t, y)
        assert fode.factor(1.0 / (h * 0.25))
        pw = _Work(ode.n, y, atol[ode.perm], 1e-6)
        ynew = _stages(fode, pw, t, h, y, f0, ft)
        err = _error(pw, ynew)
        V["absy"][:] = np.abs(y)
        nb.rhs(t, 0.0, y, V["f0"], ode.m, r, v)
        nb.jacobian(t, 0.0, y, V["ft"], jv, ftv, ode.m, v)
        assert nb.band_factor(w[0], w[4], w[5], jv, 1.0 / (h * 0.25), w[1], w[2], w[3])
        nb.stages(t, 0.0, h, y, V["f0"], V["ft"], V["K"], V["ya"], V["yn"], w, ode.m, r, v)
        e2 = nb.error_norm(V["K"][5], V["absy"], V["yn"], V["absn"], V["atol"], 1e-6)
        scale = np.abs(y) + atol[ode.perm]
        assert np.max(np.abs(V["yn"] - ynew) / scale) < 1e-12
        # K5, the embedded difference, is a cancellation (1e-4 of K0 here): its round-off is relatively larger
        assert np.max(np.abs(V["K"][:6] - pw.K[:6]) / (np.abs(pw.K[:6]).max(axis=1, keepdims=True) + 1e-300)) < 1e-8
        assert e2 == pytest.approx(err, rel=1e-7)
    ctl = _StepControl(2.0, math.inf)
    s = np.zeros(nb.S_SIZE)
    s[nb.S_H] = s[nb.S_HACC] = ctl.h
    s[nb.S_ERRACC], s[nb.S_HMAX] = 1.0, ctl.hmax
    for err in (0.3, 0.9, 0.01, 1e-5, 0.7, 0.99, 0.2):
        h = ctl.h
        ctl.accepted(err)
        nb.accepted_step(s, err, h)
        assert s[nb.S_H] == ctl.h and s[nb.S_HACC] == ctl.h_acc and s[nb.S_ERRACC] == ctl.err_acc


@needs_numba
def test_stick_slip_runs_agree_to_the_tolerance_and_with_radau(write_model, models_dir):
    """Stick-slip friction: here the step sequence itself depends on round-off (the python run from a
    start perturbed by 1e-15 takes a few steps more or fewer), so the kernels are compared where that
    is a result -- the step counts within 1 %, the signals within the integration's tolerance of each
    other, and both against scipy's Radau at rtol 1e-10 (an independent solver)."""
    from scipy.integrate import solve_ivp

    ct = td.compiled(friction_chain(models_dir), "run")
    py, cp = _pair(ct)
    assert py.stats["kernel"] == "python" and cp.stats["kernel"] == "compiled"
    assert py.stats["steps"] > 1000                          # the frictions stick and slip: a real run
    assert abs(py.stats["steps"] - cp.stats["steps"]) <= 0.01 * py.stats["steps"]
    assert _max_dev(py, cp) <= 1e-4
    prob = ct.problem()
    y0 = td.initial_state(prob, ct.scenario)
    ref = solve_ivp(prob.rhs, (0.0, 2.0), y0, method="Radau", jac=prob.jac, rtol=1e-10,
                    atol=1e-10 * td.state_scales(ct, y0), t_eval=cp.t)
    assert ref.success
    yref = prob.outputs(ref.t, ref.y)
    for res in (py, cp):
        dev = np.max(np.abs(res.data - yref) / np.maximum(np.ptp(yref, axis=1, keepdims=True), 1e-300))
        assert dev < 1e-3, dev


@needs_numba
def test_variable_ratio_tables_inside_the_compiled_kernels(models_dir):
    ct = td.compiled(models_dir / "hps_variable_ratio.toml", "rate_3", t_end=0.3)
    py, cp = _pair(ct)
    assert py.stats["steps"] == cp.stats["steps"] and py.stats["nfev"] == cp.stats["nfev"]
    assert _max_dev(py, cp) <= 1e-8


@needs_numba
@pytest.mark.slow
def test_speed_sensitive_2d_table_inside_the_compiled_kernels(models_dir):
    ct = td.compiled(models_dir / "hps_speed_sensitive.toml", "speed_0", t_end=0.3)
    py, cp = _pair(ct)
    assert py.stats["steps"] == cp.stats["steps"]
    assert _max_dev(py, cp) <= 1e-8


# =========================================================================== choosing the kernel
@needs_numba
def test_cli_kernel_option(write_model, run_cli, compiled_default):
    path = write_model(spring_chain(), "springs.toml")
    a = run_cli.json("simulate", path, "--scenario", "pull", "--kernel", "python", "--json", "--quiet")
    b = run_cli.json("simulate", path, "--scenario", "pull", "--json", "--quiet")        # default: compiled
    assert a["stats"]["kernel"] == "python" and b["stats"]["kernel"] == "compiled"
    assert b["stats"]["kernel_cache"] in ("compiled", "hit", "loaded") and b["stats"]["kernel_load_s"] >= 0
    assert a["stats"]["steps"] == b["stats"]["steps"]           # a smooth problem (see above)
    scale = max(abs(v) for v in a["final"].values())
    for k, v in a["final"].items():
        assert b["final"][k] == pytest.approx(v, rel=1e-8, abs=1e-10 * scale), k
    code, out, err = run_cli("simulate", path, "--scenario", "pull", "--quiet")
    assert code == 0 and "compiled kernel" in out
    err = run_cli.error("simulate", path, "--scenario", "pull", "--kernel", "compiled", "--method", "Radau")
    assert "compiled kernel runs RODAS4" in err and len(err.strip().splitlines()) == 1


def test_env_chooses_the_default_and_a_bad_value_is_one_line(monkeypatch):
    monkeypatch.setenv("HPSNET_KERNEL", "python")
    assert choose_kernel(None) == "python"
    assert choose_kernel(None, method="Radau") is None           # neither kernel applies to scipy's solvers
    monkeypatch.setenv("HPSNET_KERNEL", "fortran")
    with pytest.raises(ModelError, match="HPSNET_KERNEL"):
        choose_kernel(None)


_NO_NUMBA = "import sys; sys.modules['numba'] = None; from hpsnet.cli.app import main; sys.exit(main(sys.argv[1:]))"


def test_without_numba_the_python_kernel_runs_and_compiled_is_one_line(write_model, tmp_path, models_dir):
    path = friction_chain(models_dir)
    env = {k: v for k, v in os.environ.items() if k != "HPSNET_KERNEL"}
    cmd = [sys.executable, "-c", _NO_NUMBA, "simulate", str(path), "--scenario", "run", "--t-end", "0.2", "--quiet"]
    done = subprocess.run(cmd + ["--json"], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    stats = json.loads(done.stdout)["stats"]
    assert stats["kernel"] == "python" and stats["steps"] > 0
    bad = subprocess.run(cmd + ["--kernel", "compiled", "--out", str(tmp_path / "x.csv")], capture_output=True, text=True,
                         env=env)
    assert bad.returncode == 2
    assert bad.stderr.startswith("hpsnet: error:") and len(bad.stderr.strip().splitlines()) == 1
    assert "numba" in bad.stderr and "Traceback" not in bad.stderr
    assert not list(tmp_path.glob("x*.csv"))            # nothing written


@needs_numba
def test_everything_that_integrates_picks_the_same_kernel(write_model, compiled_default, tmp_path):
    """simulate, sweep-scenario, studies and the report call integrate(); the FMU's slave advance_state():
    all through choose_kernel -- with the default, the compiled one."""
    from hpsnet.analysis.study.analyses import SimulateEvaluator  # noqa: F401  (the study's evaluator is importable)
    from hpsnet.analysis.timedomain.integrate import advance_state, prepare_kernel

    ct = td.compiled(str(write_model(spring_chain(), "springs.toml")), "pull", t_end=0.5)
    prob = ct.problem()
    assert prepare_kernel(prob, ct.scenario) == "compiled"          # what a study's worker runs once
    y0 = td.initial_state(prob, ct.scenario)
    atol = ct.scenario.rtol * td.state_scales(ct, y0)
    # the FMU's communication steps: four steps of 0.125 s against one run over 0.5 s (restarts cost accuracy only)
    y = y0.copy()
    for k in range(4):
        y = advance_state(prob, ct.scenario, y, 0.125 * k, 0.125, atol)
    yp = y0.copy()
    for k in range(4):
        yp = advance_state(prob, ct.scenario, yp, 0.125 * k, 0.125, atol, kernel="python")
    np.testing.assert_allclose(y, yp, rtol=1e-8, atol=1e-10)
    full = td.integrate(ct.problem(), ct.scenario, keep_states=True)
    np.testing.assert_allclose(y, full.states[:, -1], rtol=1e-3, atol=1e-5)
    from hpsnet.analysis.timedomain.sweep import sweep_one

    row = sweep_one((ct, ct.params[0], float(ct.values[0]), ct.columns[0], (0.1, 0.5), None, None))
    assert row.get("error") is None


def test_a_kernel_that_cannot_be_built_falls_back_unless_asked_for(write_model, compiled_default, monkeypatch):
    """numba failing (to import, or to compile what a component generated): the default runs on the python
    kernel and says why; --kernel compiled is a one-line error."""
    from hpsnet.analysis.timedomain import problem

    def broken(prob):
        raise RuntimeError("no such function in nopython mode\nmore detail")

    monkeypatch.setattr(problem, "compiled_ode", broken)
    monkeypatch.setattr(rodas_compiled, "available", lambda: True)
    ct = td.compiled(str(write_model(spring_chain(2), "springs.toml")), "pull", t_end=0.05)
    res = td.integrate(ct.problem(), ct.scenario)
    assert res.stats["kernel"] == "python" and "RuntimeError: no such function" in res.stats["kernel_note"]
    with pytest.raises(ModelError, match="could not be built") as err:
        td.integrate(ct.problem(), ct.scenario, kernel="compiled")
    assert "\n" not in str(err.value)
