"""``hpsnet study`` (issue 10): the study file, its bad inputs, the sample matrix, the execution
(local pool, dask), interruption/resume, a killed worker, a failing sample, SALib's indices.

Fast: modal studies of a two-DOF model and a small one of hps_typical.  The time-domain and roots
studies are in test_study_slow.py.
"""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis.study import analyses

TWO_DOF = """
[model]
name = "two_dof"

[parameters]
k1 = "1000 N*m/rad"
k2 = "400 N*m/rad"
J1 = "0.01 kg*m^2"
J2 = "0.02 kg*m^2"
c2 = "0.5 N*m*s/rad"

[components.ground]
type = "rotational.Fixed"
[components.s1]
type = "rotational.Spring"
k = "k1"
[components.m1]
type = "rotational.Inertia"
J = "J1"
[components.s2]
type = "rotational.Spring"
k = "k2"
d = "c2"
[components.m2]
type = "rotational.Inertia"
J = "J2"

[[connections]]
ports = ["ground.flange", "s1.a"]
[[connections]]
ports = ["s1.b", "m1.flange", "s2.a"]
[[connections]]
ports = ["s2.b", "m2.flange"]
"""

MC = """
[study]
model = "two_dof.toml"
analysis = "modal"
method = "monte_carlo"
samples = {samples}
seed = {seed}
[study.vary]
k1 = {{ uniform = ["900 N*m/rad", "1100 N*m/rad"] }}
J2 = {{ normal = ["0.02 kg*m^2", "0.001 kg*m^2"] }}
c2 = {{ tolerance = "5 %" }}
"""


TINY_TD = """
[model]
name = "tiny_td"

[parameters]
k1 = "1000 N*m/rad"
J1 = "0.01 kg*m^2"
g = "10 1/s"              # the growth rate of the drive torque: bound to no component parameter (SPEC 10)

[components.ground]
type = "rotational.Fixed"
[components.s1]
type = "rotational.Spring"
k = "k1"
d = 0.5
[components.s2]
type = "rotational.Spring"
k = "10 N*m/rad"
[components.m1]
type = "rotational.Inertia"
J = "J1"
[components.drive]
type = "rotational.TorqueSource"
tau = "1e-3*exp(g*t)"     # overflows before t = 1 s when g > ~710: the integration fails

[[connections]]
ports = ["ground.flange", "s1.a", "s2.b"]
[[connections]]
ports = ["s1.b", "m1.flange", "drive.flange", "s2.a"]

[scenarios.grow]
t_end = 1.0
sample_rate = 2000
"""


@pytest.fixture
def two_dof(tmp_path):
    p = tmp_path / "two_dof.toml"
    p.write_text(TWO_DOF)
    return p


@pytest.fixture
def write_study(tmp_path, two_dof):
    def write(text: str, name: str = "study.toml") -> Path:
        p = tmp_path / name
        p.write_text(textwrap.dedent(text))
        return p

    return write


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def env():
    return {**os.environ, "PYTHONUNBUFFERED": "1"}


# ------------------------------------------------------------------------------------- the file
def test_parse_defaults_and_names(write_study, two_dof):
    from hpsnet.model.model import load
    from hpsnet.analysis.study.spec import load_study, resolve_names

    p = write_study("""
        [study]
        model = "two_dof.toml"
        analysis = "modal"
        samples = 8
        [study.vary]
        k1 = { tolerance = "5 %" }
        "s2.d" = { uniform = [0.1, 1] }
        J2 = { normal = ["0.02 kg*m^2", "0.004 kg*m^2"], truncate = true }
    """)
    st = load_study(p)
    assert st.method == "monte_carlo" and st.seed == 0 and st.samples == 8
    assert st.model == str(two_dof.resolve())
    assert [v.kind for v in st.vary] == ["tolerance", "uniform", "normal"] and st.vary[2].truncate
    resolve_names(st, load(st.model))
    assert [v.symbol for v in st.vary] == ["k1", "c2", "J2"]        # s2.d is the [parameters] name c2


def _bad(run_cli, path, tmp_path, *extra):
    err = run_cli.error("study", path, "--out", tmp_path / "out", "--quiet", *extra)
    assert err.count("\n") == 1, err          # one line
    return err


@pytest.mark.parametrize("vary, expect", [
    ('K1 = { uniform = [900, 1100] }', "unknown parameter 'K1'; did you mean 'k1'?"),
    ('s9.k = { uniform = [900, 1100] }', "unknown parameter 's9.k'"),
    ('k1 = { uniform = ["-10 N*m/rad", "1100 N*m/rad"] }', "reaches past the bound of s1.k"),
    ('J2 = { uniform = [0, 0.03] }', "must be positive"),
    ('J2 = { tolerance = "100 %" }', "reaches past the bound of m2.J"),
    ('k1 = { normal = [900, 2000] }', "within 0.45 standard deviations"),
    ('J2 = { normal = ["0.02 kg*m^2", "0.006 kg*m^2"] }', "add truncate = true"),
    ('k1 = { tolerance = 5 }', "a percentage such as \"5 %\""),
    ('k1 = { uniform = ["9 N/m", 10] }', "has dimension"),
    ('k1 = { gauss = [1, 2] }', "unknown key 'gauss'"),
    ('k1 = { uniform = [1100, 900] }', "empty or reversed"),
    ('k1 = { uniform = [900, 1100], truncate = true }', "truncate applies to a normal"),
])
def test_bad_vary(run_cli, write_study, tmp_path, vary, expect):
    p = write_study(f"""
        [study]
        model = "two_dof.toml"
        analysis = "modal"
        samples = 8
        [study.vary]
        {vary}
    """)
    err = _bad(run_cli, p, tmp_path)
    assert expect in err and "study.toml" in err


def test_truncated_normal_is_accepted_and_stays_in_bounds(write_study, tmp_path):
    from hpsnet.analysis.study.run import run_study

    p = write_study("""
        [study]
        model = "two_dof.toml"
        analysis = "modal"
        samples = 400
        seed = 2
        [study.vary]
        J2 = { normal = ["0.02 kg*m^2", "0.01 kg*m^2"], truncate = true }
    """)
    r = run_study(p, workers=0, out=tmp_path / "out", progress=False)
    assert r.failed == 0 and np.all(r.X[:, 0] > 0) and r.X[:, 0].min() < 0.005   # it does reach near the bound


@pytest.mark.parametrize("study, expect", [
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "modal"\nsamples = 8\n[study.vary]\n', "[study.vary] is empty"),
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "modal"\nsamples = 8\n', "[study.vary] is empty"),
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "modes"\nsamples = 8\n[study.vary]\nk1 = { tolerance = "5 %" }\n',
     "unknown analysis 'modes'; did you mean 'modal'?"),
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "modal"\nmethod = "sobel"\nsamples = 8\n[study.vary]\nk1 = { tolerance = "5 %" }\n',
     "unknown method 'sobel'; did you mean 'sobol'?"),
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "simulate"\nsamples = 8\n[study.vary]\nk1 = { tolerance = "5 %" }\n'
     '[study.simulate]\nscenario = "s"\nmetrics = ["maximum:x"]\n', "unknown metric 'maximum'; did you mean 'max'?"),
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "simulate"\nsamples = 8\n[study.vary]\nk1 = { tolerance = "5 %" }\n'
     '[study.simulate]\nscenario = "s"\nmetrics = ["max"]\n', "names no signal"),
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "modal"\nsamples = 8\n[study.vary]\nk1 = { tolerance = "5 %" }\n'
     '[study.simulate]\nscenario = "s"\n', "[study.simulate] is for analysis = \"simulate\""),
    ('[study]\nmodel = "nope.toml"\nanalysis = "modal"\nsamples = 8\n[study.vary]\nk1 = { tolerance = "5 %" }\n', "no such model file"),
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "modal"\nsamples = 8\nseeds = 1\n[study.vary]\nk1 = { tolerance = "5 %" }\n',
     "unknown key 'seeds'; did you mean 'seed'?"),
    ('[study]\nmodel = "two_dof.toml"\nanalysis = "roots"\nsamples = 8\n[study.vary]\nk1 = { tolerance = "5 %" }\n',
     "[study.roots] re: give the window"),
    ('[study\n', "malformed TOML"),
])
def test_bad_study_file(run_cli, write_study, tmp_path, study, expect):
    p = write_study(study)
    assert expect in _bad(run_cli, p, tmp_path)


def test_unreachable_scheduler_is_named(run_cli, write_study, tmp_path):
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                                  # nothing listens there now
    p = write_study(MC.format(samples=8, seed=1))
    t0 = time.perf_counter()
    err = _bad(run_cli, p, tmp_path, "--scheduler", f"tcp://127.0.0.1:{port}")
    assert f"cannot reach the dask scheduler at tcp://127.0.0.1:{port}" in err
    assert time.perf_counter() - t0 < 20


def test_existing_dir_needs_resume_and_workers_xor_scheduler(run_cli, write_study, tmp_path):
    p = write_study(MC.format(samples=8, seed=1))
    code, out, err = run_cli("study", p, "--out", tmp_path / "out", "--quiet", "--workers", "0")
    assert code == 0, err
    assert "holds a study already" in _bad(run_cli, p, tmp_path)
    assert "not both" in _bad(run_cli, p, tmp_path, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1")


def test_resume_with_a_changed_study_file_is_an_error(run_cli, write_study, tmp_path):
    p = write_study(MC.format(samples=8, seed=1))
    assert run_cli("study", p, "--out", tmp_path / "out", "--quiet", "--workers", "0")[0] == 0
    p.write_text(MC.format(samples=8, seed=2))
    err = _bad(run_cli, p, tmp_path, "--resume")
    assert "different study file" in err and "--resume" in err


# ------------------------------------------------------------------------------------- sampling
def test_methods_sample_matrices(write_study, tmp_path):
    from hpsnet.analysis.study.run import prepare

    base = """
        [study]
        model = "two_dof.toml"
        analysis = "modal"
        method = "{method}"
        samples = {n}
        seed = 4
        [study.vary]
        k1 = {{ uniform = [900, 1100] }}
        J2 = {{ tolerance = "5 %" }}
    """
    lhs = prepare(write_study(base.format(method="latin_hypercube", n=10))).design
    for j in range(2):                         # one sample in each of the 10 strata of every axis
        assert sorted(np.floor(lhs.U[:, j] * 10).astype(int).tolist()) == list(range(10))
    g = prepare(write_study(base.format(method="grid", n=3))).design
    assert g.n == 9 and sorted(set(g.X[:, 0].tolist())) == [900.0, 1000.0, 1100.0]
    assert np.allclose(sorted(set(g.X[:, 1].tolist())), [0.019, 0.02, 0.021])
    s = prepare(write_study(base.format(method="sobol", n=8))).design
    assert s.n == 8 * (2 + 2)
    m = prepare(write_study(base.format(method="morris", n=5))).design
    assert m.n == 5 * (2 + 1)
    mc = prepare(write_study(base.format(method="monte_carlo", n=500))).design
    assert mc.X[:, 0].min() >= 900 and mc.X[:, 0].max() <= 1100
    assert np.all(np.abs(mc.X[:, 1] / 0.02 - 1) <= 0.05 + 1e-12)


# ------------------------------------------------------------------------------------- results
def test_modal_monte_carlo_matches_a_direct_loop(tmp_path, hps_typical, run_cli):
    from hpsnet.analysis.modal import analyse
    from hpsnet.model.model import load
    from hpsnet.assembly.system import mechanical

    p = tmp_path / "mc.toml"
    p.write_text(textwrap.dedent(f"""
        [study]
        model = "{hps_typical}"
        analysis = "modal"
        samples = 20
        seed = 7
        [study.vary]
        K_B = {{ uniform = ["85 N*m/rad", "105 N*m/rad"] }}
        J_SW = {{ normal = ["0.03 kg*m^2", "0.003 kg*m^2"] }}
        C_TT = {{ tolerance = "5 %" }}
        "column.J" = {{ tolerance = "5 %" }}
    """))
    out = run_cli.json("study", p, "--out", tmp_path / "out", "--workers", "2", "--json")
    assert out["samples"] == 20 and out["completed"] == 20 and out["failed"] == 0 and out["workers"] == 2
    assert {"mean", "std", "q05", "q50", "q95", "failed_fraction", "n"} == set(out["outputs"]["f1"])
    rows = read_csv(tmp_path / "out" / "samples.csv")
    head, rows = rows[0], rows[1:]
    assert head[:7] == ["sample", "K_B", "J_SW", "C_TT", "column.J", "status", "message"]
    assert head[7:] == [f"f{k}" for k in range(1, 12)]
    cm = mechanical(load(hps_typical))
    syms = ["K_B", "J_SW", "C_TT", "J_C"]          # column.J is the [parameters] name J_C
    for i, r in enumerate(rows):
        assert int(r[0]) == i and r[5] == "ok"
        values = dict(zip(syms, map(float, r[1:5])))
        M, C, K = cm.matrices(values)
        modes = analyse(M, C, K, cm.dofs)
        f = modes.frequencies_hz[~modes.rigid]
        assert [float(x) for x in r[7:]] == f.tolist()       # bit for bit
    assert out["nominal"]["f2"] == pytest.approx(21.02, abs=1e-3)


def test_reproducible_same_seed_and_any_worker_count(write_study, tmp_path):
    from hpsnet.analysis.study.run import run_study

    p = write_study(MC.format(samples=300, seed=5))
    a = run_study(p, workers=1, out=tmp_path / "a", progress=False)
    b = run_study(p, workers=2, out=tmp_path / "b", progress=False, chunk=7)
    c = run_study(p, workers=0, out=tmp_path / "c", progress=False, chunk=300)
    ta = (tmp_path / "a" / "samples.csv").read_bytes()
    assert ta == (tmp_path / "b" / "samples.csv").read_bytes() == (tmp_path / "c" / "samples.csv").read_bytes()
    assert (tmp_path / "a" / "summary.json").read_bytes() == (tmp_path / "b" / "summary.json").read_bytes()
    assert a.failed == b.failed == 0 and b.workers == 2
    q = write_study(MC.format(samples=300, seed=6), "other.toml")
    run_study(q, workers=0, out=tmp_path / "d", progress=False)
    assert (tmp_path / "d" / "samples.csv").read_bytes() != ta


def test_each_worker_compiles_once(write_study, tmp_path):
    from hpsnet.analysis.study.run import run_study

    p = write_study(MC.format(samples=200, seed=1))
    r = run_study(p, workers=2, out=tmp_path / "out", progress=False, chunk=5)
    chunks = [json.loads(f.read_text()) for f in (tmp_path / "out" / "chunks").glob("chunk-*.json")]
    assert len(chunks) == 40
    by_pid = {}
    for c in chunks:
        by_pid.setdefault(c["pid"], set()).add(c["builds"])
    assert 1 <= len(by_pid) <= 2 and all(b == {1} for b in by_pid.values())
    assert os.getpid() not in by_pid and r.computed == 200


class _FlakyModal(analyses.ModalEvaluator):
    """A modal evaluator that fails for k1 > 1050 N*m/rad: its class travels in the evaluator's pickle, so the
    pool's workers (forked by a fork server, not from this process) run it too."""

    def compute(self, p):
        if p[self.params.index("k1")] > 1050:
            raise FloatingPointError("injected: k1 too stiff for this test")
        return super().compute(p)


def test_a_failing_sample_is_recorded_not_fatal(write_study, tmp_path, monkeypatch):
    from hpsnet.analysis.study.run import run_study

    real = analyses.make_evaluator

    def flaky(study, model):
        ev = real(study, model)
        ev.__class__ = _FlakyModal
        return ev

    monkeypatch.setattr(analyses, "make_evaluator", flaky)
    p = write_study(MC.format(samples=60, seed=3))
    for workers, out in ((0, "inline"), (2, "pool")):
        r = run_study(p, workers=workers, out=tmp_path / out, progress=False, chunk=4)
        rows = read_csv(tmp_path / out / "samples.csv")[1:]
        bad = [row for row in rows if float(row[1]) > 1050]
        assert 0 < len(bad) < 60 and r.failed == len(bad) and len(rows) == 60
        assert all(row[4] == "failed" and "injected: k1 too stiff" in row[5] and row[6] == row[7] == "" for row in bad)
        assert all(row[4] == "ok" and row[5] == "" and float(row[6]) > 0 for row in rows if float(row[1]) <= 1050)
    s = json.loads((tmp_path / "pool" / "summary.json").read_text())
    assert s["outputs"]["f1"]["failed_fraction"] == pytest.approx(len(bad) / 60)


def test_a_failing_simulation_is_recorded_not_fatal(tmp_path, write_study, run_cli):
    """A real failure: the drive torque e^(g t) overflows for g > ~710 and the integration stops."""
    (tmp_path / "tiny_td.toml").write_text(TINY_TD)
    p = write_study("""
        [study]
        model = "tiny_td.toml"
        analysis = "simulate"
        method = "latin_hypercube"
        samples = 12
        seed = 1
        [study.vary]
        g = { uniform = [100, 1000] }
        k1 = { tolerance = "5 %" }
        [study.simulate]
        scenario = "grow"
        metrics = ["max:m1", "final:m1.v", "mean:m1@0.1:0.2"]
    """)
    j = run_cli.json("study", p, "--out", tmp_path / "out", "--workers", "2", "--json")
    rows = read_csv(tmp_path / "out" / "samples.csv")
    assert rows[0] == ["sample", "g", "k1", "status", "message", "max_m1", "final_m1.v", "mean_m1_0.1_0.2"]
    bad = [r for r in rows[1:] if r[3] == "failed"]
    assert j["completed"] == 12 and j["failed"] == len(bad) and 0 < len(bad) < 12
    for r in rows[1:]:
        if float(r[1]) > 760:
            assert r in bad and "integration failed at t = " in r[4] and r[5:] == ["", "", ""]
        elif float(r[1]) < 650:
            assert r[3] == "ok" and float(r[5]) > 0
    assert j["nominal"]["max_m1"] > 0 and j["outputs"]["max_m1"]["failed_fraction"] == pytest.approx(len(bad) / 12)


def test_simulate_metric_checks(tmp_path, write_study, run_cli):
    (tmp_path / "tiny_td.toml").write_text(TINY_TD)
    base = """
        [study]
        model = "tiny_td.toml"
        analysis = "simulate"
        samples = 2
        [study.vary]
        k1 = {{ tolerance = "5 %" }}
        [study.simulate]
        scenario = "{scenario}"
        metrics = [{metrics}]
    """
    for scenario, metrics, expect in (("grow", '"max:m2"', "no signal 'm2'"), ("grow", '"shudder"', "no signal 'boost_force'"),
                                      ("grow", '"max:m1@0.5:3"', "ends after the run"),
                                      ("grow", '"onset:m1"', "median over 1-2 s, and the run ends at 1 s"),
                                      ("grow", '"onset:m1@0.2:0.5"', "onset takes no window"),
                                      ("grow", '"onset"', "write onset:SIGNAL"),
                                      ("grw", '"max:m1"', "grw")):
        p = write_study(base.format(scenario=scenario, metrics=metrics))
        assert expect in _bad(run_cli, p, tmp_path)


def test_sobol_indices_by_salib(write_study, tmp_path):
    """k1 and J2 move the modes, the damper c2 does not move the undamped frequencies: its ST is 0."""
    from hpsnet.analysis.study.run import run_study

    p = write_study("""
        [study]
        model = "two_dof.toml"
        analysis = "modal"
        method = "sobol"
        samples = 128
        seed = 3
        [study.vary]
        k1 = { tolerance = "10 %" }
        J2 = { tolerance = "10 %" }
        c2 = { uniform = [0.1, 1.0] }
    """)
    r = run_study(p, workers=2, out=tmp_path / "out", progress=False)
    assert r.samples == 128 * 5
    s = json.loads((tmp_path / "out" / "summary.json").read_text())["sensitivity"]
    for f in ("f1", "f2"):
        assert set(s[f]) == {"k1", "J2", "c2"}
        assert all(set(v) == {"S1", "S1_conf", "ST", "ST_conf"} for v in s[f].values())
        assert abs(s[f]["c2"]["ST"]) < 1e-9 and abs(s[f]["c2"]["S1"]) < 1e-9
        assert s[f]["k1"]["ST"] + s[f]["J2"]["ST"] == pytest.approx(1.0, abs=0.1)   # additive: ST ~ S1, sum ~ 1
    assert s["f2"]["k1"]["ST"] > 0.9 and s["f1"]["J2"]["ST"] > 0.7


def test_morris_by_salib(write_study, tmp_path):
    from hpsnet.analysis.study.run import run_study

    p = write_study("""
        [study]
        model = "two_dof.toml"
        analysis = "modal"
        method = "morris"
        samples = 20
        seed = 3
        [study.vary]
        k1 = { tolerance = "10 %" }
        c2 = { uniform = [0.1, 1.0] }
    """)
    run_study(p, workers=0, out=tmp_path / "out", progress=False)
    s = json.loads((tmp_path / "out" / "summary.json").read_text())["sensitivity"]
    assert set(s["f2"]["k1"]) == {"mu_star", "sigma"}
    assert s["f2"]["k1"]["mu_star"] > 1.0 and s["f2"]["c2"]["mu_star"] < 1e-9


def test_plot_and_table(run_cli, write_study, tmp_path):
    p = write_study(MC.format(samples=40, seed=1))
    png = tmp_path / "study.png"
    code, out, err = run_cli("study", p, "--out", tmp_path / "out", "--workers", "0", "--plot", png)
    assert code == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert "f1" in out and "most influential" in out and "40 samples (0 failed" in out
    assert "sample/s" in err                        # the progress bar, on stderr
    code, out, err = run_cli("study", p, "--out", tmp_path / "out2", "--workers", "0", "--json")
    assert code == 0 and err == ""                  # --json: no bar
    j = json.loads(out)
    assert {"samples", "completed", "failed", "workers", "wall_s", "outputs", "influence"} <= set(j)


# ------------------------------------------------------------------------------------- interruption
def _cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "hpsnet", "study", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env(), **kw)


def _wait_chunks(d: Path, n: int, proc, timeout=300.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if d.is_dir() and len(list(d.glob("chunk-*.json"))) >= n:
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.01)
    return False


def test_sigterm_then_resume(write_study, tmp_path):
    from hpsnet.analysis.study.run import run_study

    p = write_study(MC.format(samples=6000, seed=11))
    out = tmp_path / "out"
    proc = _cli(p, "--out", out, "--workers", "2", "--quiet", "--chunk", "6")
    try:
        assert _wait_chunks(out / "chunks", 20, proc), proc.communicate()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=300)       # generous: a loaded 2-core machine (the verdict is not the time)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert b"study interrupted" in err and b"--resume" in err
    partial = read_csv(out / "samples.csv")
    assert 1 < len(partial) < 6001                          # a consistent, partial samples.csv
    assert json.loads((out / "summary.json").read_text())["complete"] is False
    done = len(list((out / "chunks").glob("chunk-*.json")))
    res = subprocess.run([sys.executable, "-m", "hpsnet", "study", str(p), "--out", str(out), "--resume", "--json"],
                         capture_output=True, env=env(), timeout=600)
    assert res.returncode == 0, res.stderr
    j = json.loads(res.stdout)
    assert j["samples"] == j["completed"] == 6000 and j["complete"] is True
    final = read_csv(out / "samples.csv")
    ids = [int(r[0]) for r in final[1:]]
    assert ids == list(range(6000))                          # no duplicate, nothing missing
    by_id = {r[0]: r for r in final[1:]}
    assert all(by_id[r[0]] == r for r in partial[1:])        # earlier rows unchanged
    ref = run_study(p, workers=0, out=tmp_path / "ref", progress=False)
    assert (out / "samples.csv").read_bytes() == (tmp_path / "ref" / "samples.csv").read_bytes()
    assert ref.samples == 6000 and done < 1000


def test_killed_worker_loses_no_sample(write_study, tmp_path):
    psutil = pytest.importorskip("psutil")
    from hpsnet.analysis.study.run import run_study

    p = write_study(MC.format(samples=6000, seed=12))
    out = tmp_path / "out"
    proc = _cli(p, "--out", out, "--workers", "2", "--quiet", "--chunk", "6", "--json")
    try:
        assert _wait_chunks(out / "chunks", 10, proc), proc.communicate()
        kids = [k for k in psutil.Process(proc.pid).children() if "resource_tracker" not in " ".join(k.cmdline())]
        assert kids, "no worker processes"
        os.kill(kids[0].pid, signal.SIGKILL)
        stdout, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    j = json.loads(stdout)
    assert j["completed"] == 6000 and j["failed"] == 0
    pids = {json.loads(f.read_text())["pid"] for f in (out / "chunks").glob("chunk-*.json")}
    assert len(pids) >= 3                                      # a fresh pool took over
    run_study(p, workers=0, out=tmp_path / "ref", progress=False)
    assert (out / "samples.csv").read_bytes() == (tmp_path / "ref" / "samples.csv").read_bytes()


# ------------------------------------------------------------------------------------- dask
def test_dask_cluster_gives_the_same_samples(write_study, tmp_path):
    """A scheduler and two workers on 127.0.0.1, started and stopped here; samples.csv byte-identical."""
    pytest.importorskip("distributed")
    from hpsnet.analysis.study.cluster import local_cluster
    from hpsnet.analysis.study.run import run_study

    p = write_study(MC.format(samples=400, seed=9))
    local = run_study(p, workers=2, out=tmp_path / "local", progress=False)
    with local_cluster(2, timeout=60) as (address, procs):
        assert address.startswith("tcp://127.0.0.1:")
        res = subprocess.run([sys.executable, "-m", "hpsnet", "study", str(p), "--out", str(tmp_path / "dask"),
                              "--scheduler", address, "--json"], capture_output=True, env=env(), timeout=600)
        assert res.returncode == 0, res.stderr
    assert all(pr.poll() is not None for pr in procs)             # stopped
    j = json.loads(res.stdout)
    assert j["workers"] == 2 and j["completed"] == 400 and j["failed"] == 0
    assert (tmp_path / "dask" / "samples.csv").read_bytes() == (tmp_path / "local" / "samples.csv").read_bytes()
    chunks = [json.loads(f.read_text()) for f in (tmp_path / "dask" / "chunks").glob("chunk-*.json")]
    by_pid = {}
    for c in chunks:
        by_pid.setdefault(c["pid"], set()).add(c["builds"])
    assert all(b == {1} for b in by_pid.values())              # each dask worker built the evaluator once
    assert local.samples == 400


def test_shudder_growth_is_the_envelope_growth_rate():
    from hpsnet.analysis.study.analyses import shudder_growth

    t = np.arange(0, 2.0, 1 / 5000)
    for sigma in (-1.5, 0.0, 0.5, 2.0):
        x = 50 * t + 3 * np.exp(sigma * t) * np.sin(2 * np.pi * 21.5 * t) + 0.5 * np.sin(2 * np.pi * 150 * t)
        assert shudder_growth(t, x, (10.0, 40.0), (1.0, 2.0)) == pytest.approx(sigma, abs=0.03)
    assert np.isnan(shudder_growth(t, 0 * t, (10.0, 40.0), (1.0, 2.0)))


class _Result:
    """What simulate_metrics reads of a simulation result: t and the signals by name."""

    def __init__(self, t, **signals):
        self.t, self._s = t, signals

    def __getitem__(self, name):
        return self._s[name]


def test_onset_metric_of_a_known_exponential_envelope(tmp_path, write_study):
    """onset:SIGNAL on L + A·e^(σt)·sin(2π·21 t): the envelope crosses 5 % / 10 % of the level L at
    ln(0.05 L/A)/σ and ln(0.10 L/A)/σ; peak = the envelope's maximum over 1-2 s / L; start = its
    maximum over 0.3-0.5 s / L; frequency 21 Hz; columns prefixed with the signal's name."""
    from hpsnet.analysis.study.analyses import simulate_metrics
    from hpsnet.analysis.study.spec import load_study

    p = write_study("""
        [study]
        model = "two_dof.toml"
        analysis = "simulate"
        samples = 2
        [study.vary]
        k1 = { tolerance = "5 %" }
        [study.simulate]
        scenario = "s"
        metrics = ["onset:force", "max:force"]
    """)
    st = load_study(p)
    assert st.metrics[0].columns("boost_force") == ["force_onset_s", "force_reach_s", "force_peak", "force_start",
                                                    "force_frequency_hz", "force_level"]
    assert st.simulate["onset_band"] == (15.0, 30.0)          # no shudder_band: oscillation_onset's default
    t = np.arange(0, 2.0, 1 / 5000)
    L, A, sigma = 1000.0, 2.0, 3.0
    x = L + A * np.exp(sigma * t) * np.sin(2 * np.pi * 21.0 * t)
    on, reach, peak, start, f, level, mx = simulate_metrics(_Result(t, force=x), st.metrics, "boost_force",
                                                            onset_band=st.simulate["onset_band"])
    assert level == pytest.approx(L, rel=0.01)
    assert on == pytest.approx(np.log(0.05 * L / A) / sigma, abs=0.01)      # 1.54 s
    assert reach == pytest.approx(np.log(0.10 * L / A) / sigma, abs=0.01)   # 1.77 s
    assert peak == pytest.approx(A * np.exp(sigma * 1.95) / L, rel=0.02)    # the envelope ends half a window early
    assert start == pytest.approx(A * np.exp(sigma * 0.5) / L, rel=0.02)
    assert f == pytest.approx(21.0, abs=0.1)
    assert mx == float(np.max(x))
    # a band without the oscillation: no onset, no reach (empty cells)
    on, reach, *_ = simulate_metrics(_Result(t, force=x), st.metrics[:1], "boost_force", onset_band=(40.0, 60.0))
    assert np.isnan(on) and np.isnan(reach)
    # the shudder band, when the file gives one, is the onset band too
    p.write_text(p.read_text().replace('metrics = ["onset:force", "max:force"]',
                                       'metrics = ["onset:force"]\nshudder_band = [18, 25]'))
    assert load_study(p).simulate["onset_band"] == (18.0, 25.0)


def test_the_local_pool_never_forks_this_process():
    """Workers come from a fork server (a fresh single-threaded interpreter that preloads hpsnet): forking a
    process that runs threads (a dask client, tqdm, BLAS) may deadlock the child, and Python 3.12 warns on it.
    Starting the server leaves this process's environment as it was (one BLAS thread is the server's only)."""
    import multiprocessing as mp

    from hpsnet.analysis.study import execute

    before = {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    ctx = execute._context()
    if "forkserver" in mp.get_all_start_methods():
        assert ctx.get_start_method() == "forkserver"
    else:                                             # Windows: spawn, the platform's default
        assert ctx.get_start_method() != "fork"
    assert {k: os.environ.get(k) for k in before} == before
