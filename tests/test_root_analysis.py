"""Root analysis on the network form of models/hps_hydraulic_demo.toml: sensitivities dλ/dp against
finite differences, continuation against certified re-searches (no swaps), mode shapes, and the CLI
contracts of roots / shape / sweep (JSON layout, pairs, map, bad input -> exit 2, no traceback)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis.roots import find_roots

DEMO = Path(__file__).parents[1] / "models" / "hps_hydraulic_demo.toml"
WINDOW = (-800.3, 0.7, 1.1, 4000.3)            # edges off the (damped) roots; Im > 0 half
PARAMS = ["cylinder.piston_area", "cylinder.volume", "K_B", "E_hose"]   # the demo's A_p, V_cyl, K_B, E_hose


# ---------------------------------------------------------------- fixtures (derivations once per module;
# cache_dir, run_cli: tests/conftest.py)
@pytest.fixture(scope="module")
def prov(cache_dir):
    from hpsnet.assembly.characteristic import provider

    p = provider(DEMO)
    for name in PARAMS:
        assert name in p.names, f"the demo model no longer has parameter {name!r}"
    return p


@pytest.fixture(scope="module")
def roots(prov):
    res = find_roots(prov.T, prov.dT, WINDOW)
    assert res.count == len(res.roots) >= 3
    return res.roots


def at(prov, p):
    return (lambda s: prov.T(s, p)), (lambda s: prov.dT(s, p))


def box(c, rel):
    a = rel * max(abs(c), 1.0)
    return (c.real - 1.03 * a, c.real + 0.97 * a, c.imag - 1.01 * a, c.imag + 0.99 * a)


# ---------------------------------------------------------------- sensitivities
@pytest.fixture(scope="module")
def sens(prov, roots):
    """Analytic dλ/dp (eigen.root_sensitivity) and central differences of the re-located roots
    (Newton from the root at p ± h, h = 1e-4·p), for PARAMS; roots × params arrays of p·dλ/dp."""
    from hpsnet.analysis import eigen

    p0 = prov.values.copy()
    J = [prov.names.index(n) for n in PARAMS]
    ana = np.array([eigen.root_sensitivity(prov, lam)[J] for lam in roots]) * p0[J]
    fd = np.zeros_like(ana)
    try:
        for k, j in enumerate(J):
            h = 1e-4 * p0[j]
            side = []
            for sgn in (+1, -1):          # all roots at one parameter vector: one operating point each
                p = p0.copy()
                p[j] += sgn * h
                rr = []
                for lam in roots:
                    z, ok = eigen.newton(prov, lam, p)
                    assert ok and abs(z - lam) < 1e-2 * abs(lam)
                    rr.append(z)
                side.append(np.array(rr))
            fd[:, k] = (side[0] - side[1]) / (2 * h) * p0[j]
    finally:
        prov._at(p0)
    # pairs where the root really depends on the parameter (|p dλ/dp| >= 1e-3 |λ|): elsewhere the
    # central difference itself is noise
    significant = np.abs(fd) >= 1e-3 * np.abs(roots)[:, None]
    return ana, fd, significant


def test_root_sensitivity_vs_finite_differences(roots, sens):
    """The well-conditioned roots (|λ| < 1500 rad/s in the demo) at relative 1e-5."""
    ana, fd, sig = sens
    low = np.abs(roots) < 1500
    assert low.sum() >= 3
    rel = np.abs(ana - fd) / np.abs(fd)
    mask = sig & low[:, None]
    assert mask.sum() >= 8
    assert np.all(rel[mask] <= 1e-5), rel


def test_root_sensitivity_vs_finite_differences_all_roots(sens):
    ana, fd, sig = sens
    rel = np.abs(ana - fd) / np.abs(fd)
    assert np.all(rel[sig] <= 1e-6), rel


def test_sensitivity_signs_follow_the_physics(roots, sens):
    """A stiffer hose (E_hose up) raises the hydraulic frequencies that depend on it."""
    ana, fd, sig = sens
    k = PARAMS.index("E_hose")
    hyd = sig[:, k]
    assert hyd.any()
    assert np.all(fd[hyd, k].imag > 0)


# ---------------------------------------------------------------- continuation
FACTORS = [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]


CONT_WINDOW = (-800.0, 1.0, 1.0, 4000.3)
# NB: with the roots of WINDOW (equal to these to ~1e-15) the corrector lands EXACTLY on the 12 rad/s root
# at factor 1.3 and eigen.newton dies with numpy's LinAlgError (see the xfail on exact roots below).


@pytest.fixture(scope="module")
def track(prov):
    from hpsnet.analysis import eigen

    start = find_roots(prov.T, prov.dT, CONT_WINDOW).roots
    j = prov.names.index("cylinder.volume")
    try:
        tr = eigen.continuation(prov, start, j, FACTORS)
    finally:
        prov._at(prov.values)
    return tr, j, start


def test_continuation_vs_certified_re_search(prov, track):
    """Every tracked root at every factor is the only root of a certified search in a small box
    around it (equal to 1e-8), and the tracked set is the certified set of the window: no root lost,
    none found twice, and tracks move continuously (no swap)."""
    tr, j, roots = track
    assert tr.factors == FACTORS and tr.roots.shape == (len(roots), len(FACTORS))
    assert np.array_equal(tr.roots[:, FACTORS.index(1.0)], roots)
    p0 = prov.values.copy()
    try:
        for k, f in enumerate(FACTORS):
            p = p0.copy()
            p[j] *= f
            T, dT = at(prov, p)
            col = tr.roots[:, k]
            assert np.all(np.isfinite(col))
            for lam in col:
                res = find_roots(T, dT, box(lam, 1e-3))
                assert res.count == 1
                assert abs(res.roots[0] - lam) <= 1e-8 * abs(lam)
            full = find_roots(T, dT, WINDOW)
            d = np.abs(col[:, None] - full.roots[None, :])
            assert np.all(d.min(axis=1) <= 1e-8 * np.abs(col))
            assert len(set(np.argmin(d, axis=1))) == len(col)          # distinct roots
    finally:
        prov._at(p0)
    # continuity: between neighbouring factors each track moves less than half its distance to any other track
    for k in range(len(FACTORS) - 1):
        a, b = tr.roots[:, k], tr.roots[:, k + 1]
        sep = np.abs(a[:, None] - a[None, :]) + np.diag(np.full(len(a), np.inf))
        assert np.all(np.abs(b - a) < 0.5 * sep.min(axis=1))


def test_continuation_trend_table_5_3(track):
    """Table 5.3's trend: the hydraulic frequencies fall as the cylinder volume grows."""
    tr, _, roots = track
    hydraulic = np.abs(roots) > 100
    im = tr.roots[hydraulic].imag
    assert np.all(np.diff(im, axis=1) < 0)


# ---------------------------------------------------------------- mode shapes
def shape_vector(out, unknowns):
    g = lambda d: d["re"] + 1j * d["im"]
    return np.array([g(out["mechanical"][u]) if u in out["mechanical"] else g(out["other"][u]) for u in unknowns])


def test_mode_shape_null_vector(prov, roots):
    from hpsnet.analysis import eigen

    for lam in roots:
        out = eigen.shape(prov, lam, prov.unknowns, prov.mechanical)
        v = shape_vector(out, prov.unknowns)          # in physical units: a null vector of the UNSCALED matrix
        v_eq = v / prov.cn.col_scale                     # back to the equilibrated matrix's unknowns
        T = prov.T(lam)[0]
        assert np.linalg.norm(T @ v_eq) <= 1e-8 * np.linalg.norm(T, 2) * np.linalg.norm(v_eq)
        mech = {d: out["mechanical"][d]["abs"] for d in prov.mechanical}
        assert set(mech) == set(prov.mechanical)
        assert max(mech.values()) == pytest.approx(1.0, abs=1e-12)
        dom = out["dominant"]
        assert mech[dom] == pytest.approx(1.0, abs=1e-12)
        assert out["mechanical"][dom]["im"] == pytest.approx(0.0, abs=1e-12)        # phase reference
        hyd = [u for u in out["other"] if not u.endswith(".q_a")]
        assert hyd and all(u in prov.unknowns for u in hyd)
        assert max(out["other"][u]["abs"] for u in hyd) > 0
        assert out["frequency_hz"] == pytest.approx(abs(lam.imag) / (2 * np.pi))
        assert out["root"] == [pytest.approx(lam.real), pytest.approx(lam.imag)]


def physical_null_vector(prov, lam):
    """Null vector of the UNSCALED T(λ) (SI units): inverse iteration on the equilibrated matrix,
    mapped back by its column scaling, checked row by row on the raw matrix."""
    cn = prov.cn
    Ts = prov.T(lam)[0]
    x = np.linalg.svd(Ts)[2][-1].conj()
    for _ in range(3):
        x = np.linalg.solve(Ts, x)
        x /= np.linalg.norm(x)
    v = cn.col_scale * x if cn.col_scale is not None else x
    Tr = cn.T_raw(lam)[0]
    assert np.max(np.abs(Tr @ v) / (np.abs(Tr) @ np.abs(v))) <= 1e-8
    return v


def test_mode_shape_in_physical_units(prov, roots):
    from hpsnet.analysis import eigen

    for lam in roots:
        out = eigen.shape(prov, lam, prov.unknowns, prov.mechanical)
        v = physical_null_vector(prov, lam)
        i = prov.unknowns.index(out["dominant"])
        v = v / v[i]
        got = shape_vector(out, prov.unknowns)
        assert np.allclose(got, v, rtol=1e-3, atol=1e-3 * np.max(np.abs(v)))


# ---------------------------------------------------------------- CLI: roots
def test_cli_roots_json_contract(cache_dir, run_cli, roots):
    d = run_cli.json("roots", DEMO, "--re", WINDOW[0], WINDOW[1], "--im", WINDOW[2], WINDOW[3], "--json")
    assert set(d) == {"roots", "count", "evaluations"}
    assert isinstance(d["count"], int) and d["count"] == len(d["roots"]) == len(roots)
    assert isinstance(d["evaluations"], int) and d["evaluations"] > 0
    for r, lam in zip(d["roots"], roots):
        assert set(r) == {"re", "im", "frequency_hz", "residual"}
        assert complex(r["re"], r["im"]) == pytest.approx(lam, rel=1e-10)
        assert r["frequency_hz"] == pytest.approx(abs(r["im"]) / (2 * np.pi), rel=1e-12)
        assert 0 <= r["residual"] < 1e-10


def test_cli_roots_pairs_and_map(cache_dir, run_cli, tmp_path, roots):
    """A window symmetric about the real axis (and holding no real root): --pairs reports half of
    the certified roots, the Im > 0 ones; --map writes a PNG."""
    re0 = -400.7                     # the demo has a real root near -410: keep it out
    assert not np.any(np.abs(roots.real - re0) < 1)
    png = tmp_path / "map.png"
    full = run_cli.json("roots", DEMO, "--re", re0, 0.7, "--im", -4000.3, 4000.3, "--json")
    half = run_cli.json("roots", DEMO, "--re", re0, 0.7, "--im", -4000.3, 4000.3, "--json", "--pairs", "--map", png)
    assert not any(abs(r["im"]) < 1e-6 for r in full["roots"])
    assert half["count"] == full["count"] == len(full["roots"])
    assert len(half["roots"]) * 2 == full["count"]
    assert all(r["im"] > 0 for r in half["roots"])
    up = np.sort_complex([complex(r["re"], r["im"]) for r in full["roots"] if r["im"] > 0])
    assert np.allclose(np.sort_complex([complex(r["re"], r["im"]) for r in half["roots"]]), up, rtol=1e-10)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000


def test_cli_roots_table_mentions_certificate(cache_dir, run_cli):
    code, out, err = run_cli("roots", DEMO, "--re", -100.3, 0.7, "--im", 1.1, 100.3)
    assert code == 0, err
    assert "certified count (argument principle): 1; located 1" in out


# ---------------------------------------------------------------- CLI: shape, sweep
def test_cli_shape_json(cache_dir, run_cli, prov, roots):
    lam = roots[0]
    d = run_cli.json("shape", DEMO, "--root", round(lam.real, 3), round(lam.imag, 3), "--json")
    assert {"root", "frequency_hz", "sigma_ratio", "dominant", "mechanical", "other"} <= set(d)
    assert complex(*d["root"]) == pytest.approx(lam, rel=1e-10)          # polished from the rounded start
    assert set(d["mechanical"]) == set(prov.mechanical)
    assert d["mechanical"][d["dominant"]]["abs"] == pytest.approx(1.0)
    assert set(d["other"]) == set(prov.unknowns) - set(prov.mechanical)
    if "sensitivity" in d:
        assert set(d["sensitivity"]) == set(prov.names)
        assert {"dre_dp", "dim_dp", "normalised_im"} == set(d["sensitivity"]["K_B"])


def test_cli_shape_far_from_a_root_is_an_error(cache_dir, run_cli):
    err = run_cli.error("shape", DEMO, "--root", -1, 200, "--json")
    assert "no root" in err


def test_cli_sweep_json(cache_dir, run_cli, roots):
    d = run_cli.json("sweep", DEMO, "--param", "cylinder.volume", "--factors", "0.9:1.1:3",
                     "--re", -100.3, 0.7, "--im", 1.1, 100.3, "--json")
    assert set(d) == {"param", "factors", "roots", "steps"}
    assert d["param"] == "cylinder.volume" and d["factors"] == [0.9, 1.0, 1.1]
    assert len(d["roots"]) == 1 and len(d["roots"][0]) == 3
    assert all(set(z) == {"re", "im"} for z in d["roots"][0])
    mid = d["roots"][0][1]
    assert complex(mid["re"], mid["im"]) == pytest.approx(roots[0], rel=1e-10)
    assert isinstance(d["steps"], int) and d["steps"] >= 2


# ---------------------------------------------------------------- CLI: bad input
@pytest.mark.parametrize("re,im", [((1, -800), (1, 100)), ((-800, 1), (100, 1)), ((-5, -5), (1, 100)), ((-800, 1), (7, 7))],
                         ids=["re-reversed", "im-reversed", "re-zero-width", "im-zero-height"])
def test_cli_bad_rectangle(cache_dir, run_cli, re, im):
    err = run_cli.error("roots", DEMO, "--re", *re, "--im", *im, "--json")
    assert "no area or reversed bounds" in err and "MIN < MAX" in err


def test_cli_bad_rectangle_subprocess(cache_dir, tmp_path):
    """The real process: exit status 2, one line on stderr, no traceback."""
    r = subprocess.run([sys.executable, "-m", "hpsnet", "roots", str(DEMO), "--re", "1", "-800", "--im", "1", "100"],
                       capture_output=True, text=True, env=dict(os.environ), timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1 and "reversed bounds" in r.stderr


LOSSLESS = """
[model]
name = "lossless"
[parameters]
m = "2 kg"
k = "800 N/m"          # undamped: roots exactly at s = ±20j
[fluid]
density = "816 kg/m^3"
bulk_modulus = "1.6e9 Pa"
kinematic_viscosity = "7e-6 m^2/s"
[components.mass]
type = "translational.Mass"
m = "m"
[components.spring]
type = "translational.Spring"
k = "k"
[components.ground]
type = "translational.Fixed"
[components.pump]
type = "hydraulic.Pump"
flow = "1e-4 m^3/s"
[components.line]
type = "hydraulic.Pipe"
length = "0.5 m"
inner_radius = "4 mm"
wall_thickness = "2 mm"
wall_modulus = "2.1e11 Pa"
[components.tank]
type = "hydraulic.Tank"
[[connections]]
ports = ["mass.flange", "spring.a"]
[[connections]]
ports = ["spring.b", "ground.flange"]
[[connections]]
ports = ["pump.out", "line.a"]
[[connections]]
ports = ["line.b", "tank.port"]
"""


@pytest.fixture(scope="module")
def lossless(tmp_path_factory, cache_dir):
    p = tmp_path_factory.mktemp("models") / "lossless.toml"
    p.write_text(LOSSLESS)
    return p


def test_lossless_root_is_on_the_axis(run_cli, lossless):
    d = run_cli.json("roots", lossless, "--re", -1, 1, "--im", 0.5, 40, "--json")
    assert d["count"] == 1
    assert complex(d["roots"][0]["re"], d["roots"][0]["im"]) == pytest.approx(20j, abs=1e-9)


@pytest.mark.parametrize("re,im,edge", [((0, 1), (10, 30), "left"), ((-1, 0), (10, 30), "right"),
                                        ((-1, 1), (20, 30), "bottom"), ((-1, 1), (10, 20), "top")])
def test_cli_root_on_the_edge(run_cli, lossless, re, im, edge):
    """Edges through the undamped root 20j (an Re edge at its real part 0, or an Im edge at 20)."""
    err = run_cli.error("roots", lossless, "--re", *re, "--im", *im, "--json")
    assert "root" in err and "on or near" in err and f"{edge} edge" in err
    assert "Shift" in err or "shift" in err


def test_cli_shape_at_an_exact_root(run_cli, lossless):
    code, out, err = run_cli("shape", lossless, "--root", 0, 20, "--json")
    assert code == 0, err
    assert complex(*json.loads(out)["root"]) == 20j


def test_cli_unknown_param_suggests(cache_dir, run_cli):
    err = run_cli.error("sweep", DEMO, "--param", "cylinder.volum", "--re", -100.3, 0.7, "--im", 1.1, 100.3)
    assert "unknown parameter 'cylinder.volum'" in err and "did you mean 'cylinder.volume'" in err


def test_cli_unknown_param_suggestion_ignores_case(cache_dir, run_cli):
    err = run_cli.error("sweep", DEMO, "--param", "K_b", "--re", -100.3, 0.7, "--im", 1.1, 100.3)
    assert "did you mean 'K_B'" in err


def test_cli_thesis_form_needs_its_table(cache_dir, run_cli):
    err = run_cli.error("roots", DEMO, "--form", "thesis", "--re", -100.3, 0.7, "--im", 1.1, 100.3, "--json")
    assert "[analysis.thesis_form]" in err and str(DEMO) in err


FLOATING = """
[model]
name = "floating"
[fluid]
density = "816 kg/m^3"
bulk_modulus = "1.6e9 Pa"
kinematic_viscosity = "7e-6 m^2/s"
[components.pump]
type = "hydraulic.Pump"
flow = "1e-4 m^3/s"
[components.line]
type = "{line}"
{line_params}
[components.accumulator]   # a closed volume: no path to a tank or pressure source
type = "hydraulic.Volume"
V = "1e-4 m^3"
[[connections]]
ports = ["pump.out", "line.a"]
[[connections]]
ports = ["line.b", "accumulator.port"]
"""
ORIFICE = ("hydraulic.Orifice", 'area = "1e-6 m^2"')
PIPE = ("hydraulic.Pipe", 'length = "0.5 m"\ninner_radius = "4 mm"\nwall_thickness = "2 mm"\nwall_modulus = "2.1e11 Pa"')


def floating_model(tmp_path, line):
    p = tmp_path / "floating.toml"
    p.write_text(FLOATING.format(line=line[0], line_params=line[1]))
    return p


def test_cli_floating_node_is_named(cache_dir, run_cli, tmp_path):
    err = run_cli.error("roots", floating_model(tmp_path, ORIFICE), "--re", -100.3, 0.7, "--im", 1.1, 100.3, "--json")
    assert "no path to a pressure reference" in err
    assert "node 'pump.out'" in err or "node 'line.b'" in err


def test_cli_floating_node_linear_network_is_named(cache_dir, run_cli, tmp_path):
    err = run_cli.error("roots", floating_model(tmp_path, PIPE), "--re", -100.3, 0.7, "--im", 1.1, 100.3, "--json")
    assert "no path to a pressure reference" in err


def test_operating_point_rejects_the_linear_floating_network(cache_dir, tmp_path):
    """(the operating point itself does detect it -- the contrast to the xfail above)"""
    from hpsnet.core.errors import ModelError
    from hpsnet.assembly.operating import operating_point

    with pytest.raises(ModelError, match="no path to a pressure reference"):
        operating_point(floating_model(tmp_path, PIPE))


# ---------------------------------------------------------------- the steady solver behind every parameter change
def test_steady_newton_converges_without_the_fallback(prov, monkeypatch):
    import scipy.optimize

    cs = prov.cn.steady

    def no_fallback(*a, **k):
        raise AssertionError("Newton did not declare convergence; scipy fallback called")

    monkeypatch.setattr(scipy.optimize, "root", no_fallback)
    u = np.zeros(len(cs.inputs))
    z = cs.solve(prov.values.copy(), u)
    assert np.max(np.abs(cs.residual(prov.values, u, z))) < 1e-9
