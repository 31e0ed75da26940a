"""Cheap single runs (issue 10): what a study multiplies.

* ∂T/∂q of the network form is derived on first use of ``dT_dp`` (plain ``roots`` never needs it),
  then stored in the cache with the network; the lazy derivative equals the eager one.
* Continuation asks the provider for the swept parameter's ∂T/∂p only, once per step and root (not on
  every halving of the step).
* A warm ``roots`` imports neither sympy nor pint; RODAS4 runs without scipy.integrate.
* The simulation CSV is byte for byte what ``np.savetxt(fmt="%.9g")`` writes.
* A warm run does not recompile the generated kernels (their code objects are cached).
"""
from __future__ import annotations

import io
import json
import os
import pickle
import subprocess
import sys
import textwrap
from collections import Counter

import numpy as np
import pytest

S = np.array([3.0 + 40j, -80 + 700j, -20 + 1650j])


def _stored(cache_root, name):
    hits = list(cache_root.glob(f"*/{name}.pkl"))
    assert len(hits) == 1, hits
    with open(hits[0], "rb") as fh:
        return pickle.load(fh)


def test_network_derives_dTq_on_first_use_and_caches_it(tmp_path, monkeypatch, hps_hydraulic_demo):
    from hpsnet.core.errors import ModelError
    from hpsnet.assembly.frequency import compile_network, network
    from hpsnet.model.model import as_model

    root = tmp_path / "cache"
    monkeypatch.setenv("HPSNET_CACHE_DIR", str(root))
    cn = network(hps_hydraulic_demo, subsystem="hydraulic", inputs={"twist": 0.0})
    assert "netdTq" not in cn.sources                              # roots: T and dT/ds only
    assert "netdTq" not in _stored(root, "network-hydraulic").sources
    T0 = cn.T(S)
    D = cn.dT_dp(S)                                                # derived now ...
    assert "netdTq" in cn.sources and "netdTq" in _stored(root, "network-hydraulic").sources   # ... and stored
    again = network(hps_hydraulic_demo, subsystem="hydraulic", inputs={"twist": 0.0})
    assert "netdTq" in again.sources
    assert np.array_equal(again.dT_dp(S), D) and np.array_equal(again.T(S), T0)
    # the lazy derivative is the eager one
    eager = compile_network(as_model(hps_hydraulic_demo), "hydraulic", derivatives=True)
    eager.inputs = {"twist": 0.0}
    eager.set_operating_point()
    eager.row_scale, eager.col_scale = cn.row_scale, cn.col_scale
    assert np.array_equal(eager.dT_dp(S), D)
    # an unpickled network without its model says what to do
    bare = pickle.loads(pickle.dumps(network(hps_hydraulic_demo, subsystem="coupled", inputs={"twist": 0.0})))
    bare.sources.pop("netdTq", None)
    with pytest.raises(ModelError, match="derived on first use"):
        bare.dT_dp(S)


class _Recording:
    """A provider that records what dT_dp is asked for."""

    def __init__(self, prov):
        self.prov = prov
        self.names, self.values = prov.names, prov.values
        self.calls = []

    def T(self, s, p=None):
        return self.prov.T(s, p)

    def dT(self, s, p=None):
        return self.prov.dT(s, p)

    def dT_dp(self, s, p=None, only=None):
        self.calls.append((complex(np.atleast_1d(s)[0]), None if p is None else tuple(p), only))
        return self.prov.dT_dp(s, p, only=only)


def test_continuation_asks_for_the_swept_parameter_once_per_step(hps_hydraulic_demo):
    from hpsnet.assembly.characteristic import provider
    from hpsnet.analysis.eigen import continuation, root_sensitivity
    from hpsnet.analysis.roots import find_roots

    prov = provider(hps_hydraulic_demo, subsystem="hydraulic")
    res = find_roots(lambda s: prov.T(s), lambda s: prov.dT(s), (-400, 1, 1, 3500), max_roots=50)
    roots = np.asarray(res.roots)
    roots = roots[roots.imag > 0]
    assert len(roots) >= 2
    rec = _Recording(prov)
    j = prov.names.index(prov.names[0])
    tr = continuation(rec, roots, j, [0.6, 0.8, 1.0, 1.2, 1.5])
    assert rec.calls and all(only == j for *_, only in rec.calls)
    # no (root, parameter vector) asked twice -- but for the start at factor 1, once per direction
    p0 = tuple(prov.values)
    counts = Counter(rec.calls)
    assert all(c == (2 if p == p0 else 1) for (_, p, _), c in counts.items()), counts
    assert sum(p == p0 for _, p, _ in counts) == len(roots)
    assert np.all(np.isfinite(tr.roots))
    # the one-parameter sensitivity is that entry of the full one
    full = root_sensitivity(prov, roots[0])
    one = root_sensitivity(prov, roots[0], only=j)
    assert one[j] == pytest.approx(full[j], rel=1e-12) and np.count_nonzero(one) <= 1


def _modules_after(code: str) -> dict:
    """Which of sympy, pint, scipy.integrate a fresh process has imported after ``code``, run twice:
    the first fills the cache (in a fresh process: the code version it is keyed on is the one on disk
    now, whatever this test process hashed), the second is the warm run."""
    probe = textwrap.dedent(f"""
        import io, json, sys, contextlib
        with contextlib.redirect_stdout(io.StringIO()):
            {code}
        print(json.dumps({{m: m in sys.modules for m in ("sympy", "pint", "scipy.integrate")}}))
    """)
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_warm_roots_imports_neither_sympy_nor_pint(hps_typical):
    args = ["roots", str(hps_typical), "--re", "-200", "1", "--im", "1", "3500", "--json"]
    mods = _modules_after(f"from hpsnet.cli.app import main; main({args!r})")
    assert mods == {"sympy": False, "pint": False, "scipy.integrate": False}



def test_warm_frf_imports_neither_sympy_nor_pint(hps_typical):
    """The exact FRF's forcing column and output row are cached with the model: a warm ``frf``
    neither flattens the model nor imports sympy (it re-derived them on every call)."""
    args = ["frf", str(hps_typical), "--input", "pump.flow", "--output", "cylinder_pressure", "--freq", "200:270:8", "--json"]
    mods = _modules_after(f"from hpsnet.cli.app import main; main({args!r})")
    assert mods == {"sympy": False, "pint": False, "scipy.integrate": False}


TINY = """
[model]
name = "tiny_rodas"
[parameters]
k1 = "1000 N*m/rad"
J1 = "0.01 kg*m^2"
[components.ground]
type = "rotational.Fixed"
[components.s1]
type = "rotational.Spring"
k = "k1"
d = 0.5
[components.m1]
type = "rotational.Inertia"
J = "J1"
[components.drive]
type = "rotational.TorqueSource"
tau = "sin(30*t)"
[[connections]]
ports = ["ground.flange", "s1.a"]
[[connections]]
ports = ["s1.b", "m1.flange", "drive.flange"]
[scenarios.run]
t_end = 0.5
sample_rate = 2000
"""


def test_rodas4_does_not_import_scipy_integrate(write_model):
    from hpsnet.analysis.timedomain import simulate

    p = write_model(TINY)
    assert simulate(p, "run").stats["method"] == "Rodas"             # the fast path, not the scipy solvers
    mods = _modules_after(f"from hpsnet.analysis.timedomain import simulate; simulate({str(p)!r}, 'run')")
    assert not mods["scipy.integrate"] and not mods["sympy"] and not mods["pint"]


def test_warm_run_does_not_recompile_the_generated_code(write_model, tmp_path):
    """The generated kernels' code objects are cached (marshal, keyed on source and bytecode version):
    a warm simulate compiles none of them; a cold one compiles each, and stores it."""
    p = write_model(TINY)
    probe = textwrap.dedent(f"""
        import builtins, io, contextlib
        real, n = builtins.compile, [0]
        def counting(source, filename, *a, **k):
            n[0] += str(filename).startswith("<hpsnet-generated")
            return real(source, filename, *a, **k)
        builtins.compile = counting
        from hpsnet.analysis.timedomain import simulate
        simulate({str(p)!r}, "run")
        print(n[0])
    """)
    counts = []
    env = dict(os.environ, HPSNET_CACHE_DIR=str(tmp_path / "own-cache"))      # cold for the first run
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, env=env)
        assert out.returncode == 0, out.stderr
        counts.append(int(out.stdout.split()[-1]))
    assert counts[0] > 0 and counts[1] == 0, counts


def test_csv_is_what_savetxt_writes():
    from hpsnet.analysis.timedomain.result import Result

    rng = np.random.default_rng(3)
    n = 5000                                                          # a few blocks of rows and a short last one
    data = rng.standard_normal((5, n)) * 10.0 ** rng.integers(-12, 12, (5, n))
    data[0, :8] = [0.0, -0.0, np.nan, np.inf, -np.inf, 1e-4, 5e-324, 1.7976931348623157e308]
    data[1] = np.round(data[1], 3)
    t = np.arange(n) / 2000.0
    r = Result(t, ["a", "b", "c", "d", "e"], data)
    buf = io.StringIO()
    buf.write("t,a,b,c,d,e\n")
    np.savetxt(buf, np.vstack([t[None, :], data]).T, fmt="%.9g", delimiter=",")
    assert r.csv_text() == buf.getvalue()
    assert Result(t[:0], ["a"], data[:1, :0]).csv_text() == "t,a\n"
