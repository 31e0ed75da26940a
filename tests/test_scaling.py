"""Large generated layouts (issue 23): the sparse derivation gives the numbers of independent references.

* a fixed-free chain of N inertias and springs (with dampers): M, C, K, their parameter derivatives and
  the natural frequencies against hand-built tridiagonal matrices (scipy.linalg.eigh) and, for a uniform
  chain, the closed form ω_j = 2·sqrt(k/J)·sin((2j − 1)π / (2(2N + 1)));
* the generated parameter derivatives hold exactly the structural non-zeros (one line each);
* :func:`hpsnet.assembly.symbolic.derivative` is sympy's ``diff``, expression for expression;
* the sparse singleton elimination of the network matrix against the dense algorithm it replaced;
* N identical pipes in series have the roots of one pipe N times as long (the distributed transfer
  matrices multiply exactly), found by two different network assemblies.

No timing here: the growth figures are ``hpsnet bench --scaling`` (hpsnet/cli/bench_derive.py).
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from hpsnet.cli.bench_derive import chain_model, pipes_model


def _chain_values(n):
    J = np.array([0.01 + 0.0001 * i for i in range(1, n + 1)])
    k = np.array([1000.0 + 10 * i for i in range(1, n + 1)])
    d = np.array([float(f"{0.1 + 0.001 * i:.4g}") for i in range(1, n + 1)])
    J = np.array([float(f"{x:.4g}") for x in J])
    return J, k, d


def _tridiagonal(k):
    """Stiffness of a fixed-free chain: spring i between DOF i-1 (ground for i = 1) and DOF i."""
    n = k.size
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += k[i]
        if i + 1 < n:
            K[i, i] += k[i + 1]
            K[i, i + 1] = K[i + 1, i] = -k[i + 1]
    return K


@pytest.fixture(scope="module")
def chain30(tmp_path_factory):
    from hpsnet.assembly.system import mechanical

    p = tmp_path_factory.mktemp("chain") / "chain30.toml"
    p.write_text(chain_model(30))
    return mechanical(p, use_cache=False)


def test_chain_matrices_and_frequencies_match_hand_built(chain30):
    from hpsnet.analysis.modal import analyse

    n = 30
    J, k, d = _chain_values(n)
    assert chain30.dofs == [f"J{i}" for i in range(1, n + 1)]
    M, C, K = chain30.matrices()
    np.testing.assert_array_equal(M, np.diag(J))
    np.testing.assert_allclose(K, _tridiagonal(k), rtol=1e-15, atol=0)
    np.testing.assert_allclose(C, _tridiagonal(d), rtol=1e-15, atol=0)
    w2 = scipy.linalg.eigh(_tridiagonal(k), np.diag(J), eigvals_only=True)
    modes = analyse(M, C, K, chain30.dofs)
    np.testing.assert_allclose(modes.omega2, w2, rtol=1e-12, atol=0)


def test_chain_parameter_derivatives_are_the_structural_nonzeros(chain30):
    n = 30
    dM, dC, dK = chain30.derivatives()
    names = chain30.names
    for i in range(1, n + 1):
        e = np.zeros(n)
        e[i - 1] = 1.0
        np.testing.assert_array_equal(dM[names.index(f"J{i}.J")], np.diag(e))
        np.testing.assert_array_equal(dK[names.index(f"k{i}.k")], _tridiagonal(e))
        np.testing.assert_array_equal(dC[names.index(f"k{i}.d")], _tridiagonal(e))
    # the generated source writes exactly those entries: n for dM, 1 + 4(n − 1) for each of dK and dC
    src = chain30.sources["dmck"]
    writes = [ln for ln in src.splitlines() if ln.lstrip().startswith("_o") and "] = " in ln]
    assert len(writes) == n + 2 * (1 + 4 * (n - 1))


def test_uniform_chain_closed_form(tmp_path):
    """Equal J and k (no dampers): ω_j = 2·sqrt(k/J)·sin((2j − 1)π / (2(2N + 1))), j = 1..N."""
    from hpsnet.analysis.modal import analyse
    from hpsnet.assembly.system import mechanical

    n, J, k = 25, 0.02, 3000.0
    text = chain_model(n, damped=False)
    text = "\n".join(ln if not ln.startswith(("J = ", "k = ")) else (f'J = "{J} kg*m^2"' if ln.startswith("J") else f'k = "{k} N*m/rad"')
                     for ln in text.splitlines())
    p = tmp_path / "uniform.toml"
    p.write_text(text + "\n")
    cm = mechanical(p, use_cache=False)
    M, C, K = cm.matrices()
    j = np.arange(1, n + 1)
    w = 2 * np.sqrt(k / J) * np.sin((2 * j - 1) * np.pi / (2 * (2 * n + 1)))
    np.testing.assert_allclose(np.sqrt(analyse(M, C, K, cm.dofs).omega2), w, rtol=1e-12, atol=0)


@pytest.mark.parametrize("expr", [
    "k*(x - y) + d*(v - w)", "-k5*(x - y) - 2*d*(v - w)", "2*c*x*(a + b)", "3*(a + x)*(b + y)", "x**2*k + x*y",
    "sin(x)*k + k*cos(y)*x", "sqrt(x**2 + p**2)*k", "x*y*z", "(a*x + b)*(c*x + d)", "exp(-x/t)*x", "x", "k",
    "Rational(1, 2)*(x + y)", "x*(x + 1)", "-x", "k*x/(m + n)", "tanh(b*(x - y))*T0",
])
def test_derivative_is_sympy_diff(expr):
    from hpsnet.assembly.symbolic import derivative

    e = sp.sympify(expr)
    for s in sorted(e.free_symbols | {sp.Symbol("zz")}, key=str):
        a, b = derivative(e, s), sp.diff(e, s)
        assert sp.srepr(a) == sp.srepr(b), (expr, s)


def test_derivative_is_sympy_diff_on_model_equations(hps_typical):
    """Every (flow, node symbol) pair of a real layout: the same expression as sympy's diff."""
    from hpsnet.assembly.flatten import flatten
    from hpsnet.assembly.symbolic import derivative
    from hpsnet.model.model import load

    fl = flatten(load(hps_typical))
    pairs = 0
    for rec in fl.context("time").values():
        for _, e, _ in rec.flows:
            for s in e.free_symbols:
                assert sp.srepr(derivative(e, s)) == sp.srepr(sp.diff(e, s))
                pairs += 1
    assert pairs > 100


def _dense_singletons(T, unknowns, kinds, labels):
    """The dense elimination the sparse one replaced (hpsnet before issue 23), as the reference."""
    rows = list(range(T.shape[0]))
    cols = list(range(T.shape[1]))
    changed = True
    while changed:
        changed = False
        for i in list(rows):
            nz = [j for j in cols if T[i, j] != 0]
            if len(nz) == 1 and T[i, nz[0]].is_number and T[i, nz[0]] != 0:
                rows.remove(i)
                cols.remove(nz[0])
                changed = True
        for j in list(cols):
            nz = [i for i in rows if T[i, j] != 0]
            if len(nz) == 1 and T[nz[0], j].is_number and T[nz[0], j] != 0:
                cols.remove(j)
                rows.remove(nz[0])
                changed = True
    return T.extract(rows, cols), [unknowns[j] for j in cols], [kinds[j] for j in cols], [labels[i] for i in rows]


@pytest.mark.parametrize("seed", range(6))
def test_sparse_singleton_elimination_matches_dense(seed):
    from hpsnet.assembly.frequency import _eliminate_singletons

    rng = np.random.default_rng(seed)
    n = 14
    a = sp.Symbol("a")
    T = sp.zeros(n, n)
    for i in range(n):
        for j in rng.choice(n, size=int(rng.integers(1, 4)), replace=False):
            T[i, j] = int(rng.integers(-3, 4)) if rng.random() < 0.6 else a * int(rng.integers(1, 3))
    names = [f"u{j}" for j in range(n)]
    got = _eliminate_singletons(T, names, ["k"] * n, [f"r{i}" for i in range(n)])
    ref = _dense_singletons(T, names, ["k"] * n, [f"r{i}" for i in range(n)])
    assert got[1:] == ref[1:] and got[0] == ref[0]


def test_pipes_in_series_have_the_roots_of_one_long_pipe(tmp_path):
    """n identical pipes of length l/n in series = one pipe of length l (exact transfer matrices multiply)."""
    from hpsnet.analysis.roots import find_roots
    from hpsnet.assembly.characteristic import provider

    same = lambda i: 0.004          # noqa: E731 - identical pipes
    (tmp_path / "six.toml").write_text(pipes_model(6, length=0.2, radius=same, n_segments=1))
    (tmp_path / "one.toml").write_text(pipes_model(1, length=1.2, radius=same, n_segments=1))
    window = (-1000.0, 1.0, 1.0, 10000.0)
    found = []
    for f in ("six.toml", "one.toml"):
        prov = provider(tmp_path / f, use_cache=False)
        found.append(np.sort_complex(find_roots(prov.T, prov.dT, window).roots))
    assert found[0].size == found[1].size >= 2
    np.testing.assert_allclose(found[0], found[1], rtol=1e-9)


def test_bench_scaling_hook_reports_the_ratios(monkeypatch):
    """``hpsnet bench --scaling`` wiring: the parser takes the flag, the hook files the figures under
    ``derive`` with a table row each (the cold runs themselves are the benchmark's, not a test's)."""
    from hpsnet.cli import bench, bench_derive
    from hpsnet.cli.app import build_parser

    args = build_parser().parse_args(["bench", "--scaling", "--json"])
    assert args.scaling is True and build_parser().parse_args(["bench"]).scaling is False
    assert bench_derive.bench in bench._extra_benches(scaling=True)
    assert bench_derive.bench not in bench._extra_benches(scaling=False)
    fake = {"chain_20_s": 2.0, "chain_160_s": 5.0, "chain_160_over_20": 2.5, "pipes_4_s": 3.0, "pipes_20_s": 6.0,
            "pipes_20_over_4": 2.0}
    monkeypatch.setattr(bench_derive, "scaling", lambda say: dict(fake))
    res = {"derive": {"cold_s": 1.0}}
    bench_derive.bench(res, None, 1, lambda m: None)
    assert res["derive"]["chain_160_over_20"] == 2.5 and res["derive"]["cold_s"] == 1.0
    assert any("2.50" in row[1] for row in res["_rows"])


def test_generated_models_are_valid(tmp_path):
    """The bench's layouts are ordinary model files: N DOFs for a chain, N pipes between pump and tank."""
    from hpsnet.model.model import load

    (tmp_path / "c.toml").write_text(chain_model(7))
    (tmp_path / "p.toml").write_text(pipes_model(3))
    assert len(load(tmp_path / "c.toml").components) == 15
    assert [c for c in load(tmp_path / "p.toml").components if c.startswith("pipe")] == ["pipe1", "pipe2", "pipe3"]
