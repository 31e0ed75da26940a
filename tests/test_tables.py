"""Lookup tables (issue 12 part 1): against scipy's interpolators, derivatives against finite
differences, the integral of the reciprocal against scipy.integrate.quad, generated code against
the table, each bad table as a one-line CLI error, and a user-library component end to end."""
from __future__ import annotations

import math
import pickle
import re
import sys
import textwrap

import numpy as np
import pytest
from scipy import integrate
from scipy import interpolate as si

from hpsnet.assembly.codegen import GeneratedFunctions
from hpsnet.core.errors import ModelError
from hpsnet.core.tables import Table

X = np.array([-0.06, -0.03, 0.0, 0.02, 0.06])
Y = np.array([7.2e-3, 6.4e-3, 6.0e-3, 6.3e-3, 7.5e-3])
XS = np.linspace(-0.06, 0.06, 97)

SCIPY_1D = {
    "pchip": lambda x, y: si.PchipInterpolator(x, y),
    "akima": lambda x, y: si.Akima1DInterpolator(x, y),
    "makima": lambda x, y: si.Akima1DInterpolator(x, y, method="makima"),
    "cubic": lambda x, y: si.CubicSpline(x, y),
}


# ------------------------------------------------------------------------------ numerics
@pytest.mark.parametrize("method", list(SCIPY_1D))
def test_1d_equals_scipy_with_derivatives(method):
    t = Table("t", [X], Y, interpolation=method)
    ref = SCIPY_1D[method](X, Y)
    for nu in range(4):
        scale = max(1.0, np.max(np.abs(ref(XS, nu))))
        assert np.max(np.abs(t.ev(XS, nu) - ref(XS, nu))) <= 1e-12 * scale
        assert max(abs(t.ev(float(v), nu) - ref(v, nu)) for v in XS[::7]) <= 1e-12 * scale
    assert t.ev(XS, 4) == pytest.approx(np.zeros_like(XS))


def test_1d_linear_and_extrapolation():
    t = Table("t", [X], Y, interpolation="linear")
    assert np.max(np.abs(t.ev(XS) - np.interp(XS, X, Y))) < 1e-17
    # hold: the end values, zero slope outside
    out = np.array([-0.1, 0.1])
    assert t.ev(out) == pytest.approx([Y[0], Y[-1]], rel=1e-15)
    assert t.ev(out, 1) == pytest.approx([0.0, 0.0])
    assert t.ev(-0.1) == pytest.approx(Y[0])
    # linear: the end tangent
    tl = Table("t", [X], Y, interpolation="pchip", extrapolation="linear")
    p = si.PchipInterpolator(X, Y)
    for v in (-0.1, 0.09):
        end = X[0] if v < 0 else X[-1]
        assert tl.ev(v) == pytest.approx(p(end) + (v - end) * p(end, 1), rel=1e-14)
        assert tl.ev(np.array([v]), 1)[0] == pytest.approx(p(end, 1), rel=1e-14)
        assert tl.ev(v, 2) == 0.0
    # error: a ModelError naming the table and the value
    te = Table("gear.ratio", [X], Y, extrapolation="error", axis_units=("m",), where="component 'gear'")
    with pytest.raises(ModelError, match=r"gear.*x = 0\.07 m is outside the table \[-0\.06, 0\.06\]"):
        te.ev(0.07)
    with pytest.raises(ModelError, match="outside the table"):
        te.ev(np.array([0.0, -0.07]))
    assert te.ev(0.06) == pytest.approx(Y[-1])


def _grid():
    x = np.array([-0.06, -0.02, 0.0, 0.03, 0.06])
    x2 = np.array([0.0, 1.0, 2.5, 3.0, 5.0, 6.0])
    gx, gy = np.meshgrid(x, x2, indexing="ij")
    return x, x2, np.sin(30 * gx) + 0.1 * gy ** 2 + gx * gy


def test_2d_equals_scipy():
    x, x2, F = _grid()
    rng = np.random.default_rng(1)
    px, py = rng.uniform(x[0], x[-1], 40), rng.uniform(x2[0], x2[-1], 40)
    lin = Table("a", [x, x2], F, interpolation="linear")
    rgi = si.RegularGridInterpolator((x, x2), F)
    assert np.max(np.abs(lin.ev2(px, py) - rgi(np.c_[px, py]))) < 1e-14
    cub = Table("a", [x, x2], F, interpolation="cubic")
    rbs = si.RectBivariateSpline(x, x2, F, kx=3, ky=3, s=0)
    for dx in range(3):
        for dy in range(3):
            ref = rbs.ev(px, py, dx, dy)
            tol = 1e-12 * 30.0 ** (dx + 1) * 3.0 ** dy          # the scale of the derivative (sin(30 x))
            assert np.max(np.abs(cub.ev2(px, py, dx, dy) - ref)) < tol
            assert abs(cub.ev2(float(px[3]), float(py[3]), dx, dy) - ref[3]) < tol
    # pchip: on the grid lines it is scipy's 1-D pchip of that line (and its derivative along it)
    pch = Table("a", [x, x2], F, interpolation="pchip")
    assert np.max(np.abs(pch.ev2(px, np.full_like(px, x2[2])) - si.PchipInterpolator(x, F[:, 2])(px))) < 1e-14
    assert np.max(np.abs(pch.ev2(np.full_like(py, x[3]), py, 0, 1) - si.PchipInterpolator(x2, F[3])(py, 1))) < 1e-12


@pytest.mark.parametrize("method", ["linear", "cubic", "pchip"])
def test_2d_derivatives_against_finite_differences(method):
    x, x2, F = _grid()
    t = Table("a", [x, x2], F, interpolation=method, extrapolation="linear")
    pts = [(-0.05, 0.4), (0.01, 2.7), (0.045, 5.5), (0.08, 3.3), (-0.01, -1.0)]   # last two: extrapolated
    hx, hy = 1e-6, 1e-5
    for a, b in pts:
        fx = (t.ev2(a + hx, b) - t.ev2(a - hx, b)) / (2 * hx)
        fy = (t.ev2(a, b + hy) - t.ev2(a, b - hy)) / (2 * hy)
        assert t.ev2(a, b, 1, 0) == pytest.approx(fx, rel=1e-6, abs=1e-6)
        assert t.ev2(a, b, 0, 1) == pytest.approx(fy, rel=1e-6, abs=1e-6)
        if method != "linear":
            fxy = (t.ev2(a + hx, b, 0, 1) - t.ev2(a - hx, b, 0, 1)) / (2 * hx)
            assert t.ev2(a, b, 1, 1) == pytest.approx(fxy, rel=1e-5, abs=1e-5)
            fxx = (t.ev2(a + hx, b, 1, 0) - t.ev2(a - hx, b, 1, 0)) / (2 * hx)
            assert t.ev2(a, b, 2, 0) == pytest.approx(fxx, rel=1e-5, abs=1e-3)


@pytest.mark.parametrize("method", ["pchip", "makima", "cubic", "linear"])
def test_1d_derivatives_against_finite_differences(method):
    t = Table("t", [X], Y, interpolation=method, extrapolation="linear")
    h = 1e-7
    for v in (-0.05, -0.011, 0.013, 0.05, 0.08, -0.09):
        assert t.ev(v, 1) == pytest.approx((t.ev(v + h) - t.ev(v - h)) / (2 * h), rel=1e-6, abs=1e-9)
        if method != "linear":
            assert t.ev(v, 2) == pytest.approx((t.ev(v + h, 1) - t.ev(v - h, 1)) / (2 * h), rel=1e-5, abs=1e-6)


@pytest.mark.parametrize("extrapolation", ["hold", "linear"])
def test_integral_of_the_reciprocal_and_its_inverse(extrapolation):
    t = Table("t", [X], Y, interpolation="pchip", extrapolation=extrapolation)
    for v in (-0.08, -0.045, -0.03, 0.0, 0.007, 0.02, 0.05, 0.075):
        pts = [p for p in X if min(0, v) < p < max(0, v)] or None
        q = integrate.quad(lambda s: 1.0 / t.ev(s), 0.0, v, points=pts, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
        G = t.recip_integral(v)
        assert G == pytest.approx(q, rel=1e-12, abs=1e-13)
        assert t.recip_integral_inverse(G) == pytest.approx(v, rel=1e-13, abs=1e-15)
    vs = np.array([-0.05, 0.01, 0.07])
    G = t.recip_integral(vs)
    assert np.allclose(t.recip_integral_inverse(G), vs, rtol=1e-13, atol=1e-15)
    # G' = 1/N, H' = N(H)
    h = 1e-7
    for v in (-0.02, 0.04):
        assert (t.recip_integral(v + h) - t.recip_integral(v - h)) / (2 * h) == pytest.approx(1 / t.ev(v), rel=1e-7)
    with pytest.raises(ModelError, match="without zeros"):
        Table("z", [X], Y - 6.2e-3).recip_integral(0.01)


def test_generated_code_equals_the_table():
    """The sympy functions printed by codegen (vectorised, scalar, kernel) evaluate the tables,
    their derivatives, the integral of the reciprocal and its inverse."""
    import sympy as sp

    from hpsnet.assembly.codegen import compile_source, generate, generate_kernel
    from hpsnet.model.table_functions import TableHandle

    x, x2, F = _grid()
    t1 = Table("gear.ratio", [X], Y, interpolation="pchip", extrapolation="linear")
    t2 = Table("valve.area", [x, x2], F, interpolation="cubic")
    N, A = TableHandle(t1), TableHandle(t2)
    T, k = sp.symbols("t k")
    u = sp.sin(T) * 0.05
    exprs = [k * N(u), sp.diff(k * N(u), T), sp.diff(N(u), T, 2), A(u, 2 + T), sp.diff(A(u, 2 + T), T),
             N.integral(reciprocal=True)(u), sp.diff(N.integral(reciprocal=True)(u), T),
             N.inverse_integral(reciprocal=True)(3 * u), sp.diff(N.inverse_integral(reciprocal=True)(3 * u), T)]
    ts = np.linspace(0.1, 3.0, 7)
    uu, du, ddu = 0.05 * np.sin(ts), 0.05 * np.cos(ts), -0.05 * np.sin(ts)
    H = t1.recip_integral_inverse(3 * uu)
    want = np.array([2 * t1.ev(uu), 2 * t1.ev(uu, 1) * du, t1.ev(uu, 2) * du ** 2 + t1.ev(uu, 1) * ddu,
                     t2.ev2(uu, 2 + ts), t2.ev2(uu, 2 + ts, 1, 0) * du + t2.ev2(uu, 2 + ts, 0, 1),
                     t1.recip_integral(uu), du / t1.ev(uu), H, t1.ev(H) * 3 * du]).T
    out = sp.Matrix([exprs])
    tables = {"gear.ratio": t1, "valve.area": t2}
    vec = compile_source(generate("f", [k], [out], extra_args=(T,), vectorised="t"), "f", tables)
    got = vec(np.array([2.0]), ts)[0][:, 0, :]
    assert np.allclose(got, want, rtol=1e-12, atol=1e-15)
    sca = compile_source(generate("f", [k], [out], extra_args=(T,), scalar=True), "f", tables)
    ker = compile_source(generate_kernel("g", [k], [T], [list(exprs)]), "g", tables)([2.0])
    for i, tv in enumerate(ts):
        assert np.allclose(sca([2.0], float(tv))[0][0], want[i], rtol=1e-12, atol=1e-15)
        assert np.allclose(ker([float(tv)])[0], want[i], rtol=1e-12, atol=1e-15)
    # printed by name; pickled expressions keep their derivatives
    assert "gear.ratio'(" in sp.sstr(exprs[1]) and "valve.area(" in sp.sstr(exprs[3])
    again = pickle.loads(pickle.dumps(exprs))
    assert [sp.diff(e, T) for e in again] == [sp.diff(e, T) for e in exprs]


def test_compiled_forms_carry_their_tables():
    """A GeneratedFunctions form pickles the tables its sources call (a cached form compiles
    without its model)."""
    import sympy as sp

    from hpsnet.core import tables as tabmod
    from hpsnet.assembly.codegen import generate
    from hpsnet.model.table_functions import TableHandle

    t1 = Table("only.here", [X], Y * 3, interpolation="akima")
    T = sp.Symbol("t")
    form = _Form({"f": generate("f", [], [sp.Matrix([[TableHandle(t1)(T)]])], extra_args=(T,), scalar=True)})
    blob = pickle.dumps(form)
    tabmod._REGISTRY.pop(t1.key)
    back = pickle.loads(blob)               # unpickling registers the table again
    assert back._fn("f")([], 0.01)[0][0, 0] == pytest.approx(t1.ev(0.01), rel=1e-15)


class _Form(GeneratedFunctions):
    def __init__(self, sources):
        self.sources, self._fns = sources, {}


# ------------------------------------------------------------------------------ the model side
LIB = '''
from hpsnet.model.component import Component, Param
from hpsnet.core.ports import TRANS


class TableSpring(Component):
    """F_a = F(x_a - x_b), F a 1-D table of the stretch."""

    summary = "spring with a force table"
    ports = {"a": TRANS, "b": TRANS}
    parameters = {"force": Param("N", table=("m",), doc="force against stretch")}

    def equations(self, eq):
        s = eq.x("a") - eq.x("b")
        eq.flow("a", self.force(s))
        eq.flow("b", -self.force(s))


class TableDamper(Component):
    """F_a = c(stretch, rate)·rate, c a 2-D table."""

    summary = "damper with a 2-D coefficient table"
    ports = {"a": TRANS, "b": TRANS}
    parameters = {"c": Param("N*s/m", nonnegative=True, table=("m", "m/s"), doc="damping")}

    def equations(self, eq):
        s = eq.x("a") - eq.x("b")
        v = eq.v("a") - eq.v("b")
        eq.flow("a", self.c(s, v) * v)
        eq.flow("b", -self.c(s, v) * v)
'''

FX = [-0.1, -0.05, 0.0, 0.05, 0.1]
FY = [-120.0, -45.0, 0.0, 45.0, 120.0]
MODEL = """
[model]
name = "tspring"
libraries = ["tables_testlib"]
[components.mass]
type = "translational.Mass"
m = "2 kg"
[components.spring]
type = "springs.TableSpring"
force = FORCE
[components.damp]
type = "springs.TableDamper"
c = DAMP
[components.ground]
type = "translational.Fixed"
[[connections]]
ports = ["mass.flange", "spring.a", "damp.a"]
[[connections]]
ports = ["spring.b", "damp.b", "ground.flange"]
[scenarios.free]
t_end = 0.3
rtol = 1e-9
atol = 1e-12
initial = { mass = 0.08 }
"""
INLINE = '{ x = [-0.1, -0.05, 0.0, 0.05, 0.1], y = [-120, -45, 0, 45, 120], x_unit = "m", unit = "N", interpolation = "pchip" }'
DAMP = '{ x = [-0.1, 0, 0.1], x2 = [-1, 0, 1, 2], y = [[3, 2, 3, 4], [2, 1, 2, 3], [3, 2, 3, 4]], interpolation = "cubic" }'
NODAMP = "0"


@pytest.fixture(scope="module")
def testlib(tmp_path_factory):
    root = tmp_path_factory.mktemp("tlib")
    pkg = root / "tables_testlib"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "springs.py").write_text(textwrap.dedent(LIB))
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(root))
        yield root
    for name in list(sys.modules):
        if name.startswith("tables_testlib"):
            del sys.modules[name]


def _model(write_model, force=INLINE, damp=DAMP, name="m.toml"):
    return write_model(MODEL.replace("FORCE", force).replace("DAMP", damp), name=name)


def test_end_to_end_modal_equations_time(testlib, write_model, run_cli):
    from hpsnet.analysis import timedomain as td
    from hpsnet.model.model import load

    p = _model(write_model)
    m = load(p)
    assert set(m.tables) == {"spring.force", "damp.c"}
    assert m.components["spring"].values["force"] is None
    # modal: k = F'(0) of the pchip (900 N/m here), damping c(0, 0) = 1 N*s/m
    k = float(si.PchipInterpolator(FX, FY)(0.0, 1))
    mode = run_cli.json("modal", p, "--json")["modes"][0]
    assert mode["frequency_hz"] == pytest.approx(math.sqrt(k / 2.0) / (2 * math.pi), rel=1e-12)
    assert mode["damping_ratio"] == pytest.approx(1.0 / (2 * math.sqrt(k * 2.0)), rel=1e-12)
    code, out, err = run_cli("equations", p)
    assert code == 0 and "spring.force(mass)" in out and "damp.c(mass, mass')" in out
    # time domain, undamped: the energy 1/2 m v^2 + ∫_0^x F is conserved (∫F from scipy's antiderivative)
    p0 = _model(write_model, damp=NODAMP, name="undamped.toml")
    res = td.simulate(p0, "free")
    V = si.PchipInterpolator(FX, FY).antiderivative()
    x, v = res["mass"], res["mass.v"]
    E = 0.5 * 2.0 * v ** 2 + (V(x) - V(0.0))
    assert np.std(x) > 0.02
    assert np.max(np.abs(E - E[0])) < 1e-5 * E[0]
    # the CSV form (mm, with a header) is the same table
    (p.parent / "force.csv").write_text("# provenance: test\nstretch_mm,force_N\n" +
                                        "".join(f"{1000 * a:g},{b:g}\n" for a, b in zip(FX, FY)))
    pc = _model(write_model, force='{ file = "force.csv", x_unit = "mm", unit = "N", interpolation = "pchip" }',
                name="csv.toml")
    assert run_cli.json("modal", pc, "--json")["modes"][0]["frequency_hz"] == pytest.approx(mode["frequency_hz"], rel=1e-12)
    # the variant keeps the tables
    var = m.variant(set={"mass.m": "8 kg"})
    assert var.tables["spring.force"].key == m.tables["spring.force"].key
    from hpsnet.assembly.system import mechanical

    M, C, K = mechanical(var).matrices()
    assert (M[0, 0], C[0, 0], K[0, 0]) == (pytest.approx(8.0), pytest.approx(1.0), pytest.approx(k, rel=1e-12))


def test_editing_the_csv_rederives(testlib, write_model, run_cli):
    p = _model(write_model, force='{ file = "k.csv", interpolation = "linear" }', damp=NODAMP)
    (p.parent / "k.csv").write_text("-0.1,-100\n0.1,100\n")
    f1 = run_cli.json("modal", p, "--json")["modes"][0]["frequency_hz"]
    (p.parent / "k.csv").write_text("-0.1,-400\n0.1,400\n")
    f2 = run_cli.json("modal", p, "--json")["modes"][0]["frequency_hz"]
    assert f1 == pytest.approx(math.sqrt(1000 / 2) / (2 * math.pi), rel=1e-12)
    assert f2 == pytest.approx(2 * f1, rel=1e-12)


def test_constant_table(testlib, write_model, run_cli):
    p = _model(write_model, force='"30 N"', damp='"2 N*s/m"')
    from hpsnet.model.model import load

    m = load(p)
    assert m.tables == {} and m.symbols["damp.c"] == 2.0
    code, out, err = run_cli("check", p)
    assert code == 0, err


def test_extrapolation_error_at_run_time(testlib, write_model, run_cli):
    force = INLINE.replace('"pchip" }', '"pchip", extrapolation = "error" }')
    p = write_model(MODEL.replace("FORCE", force).replace("DAMP", NODAMP).replace("mass = 0.08", "mass = 0.2"))
    err = run_cli.error("simulate", p, "--scenario", "free")
    assert len(err.strip().splitlines()) == 1
    assert "parameter 'force'" in err and "x = 0.2 m is outside the table [-0.1, 0.1]" in err


BAD = {
    "unsorted": ('{ x = [0.1, -0.05, 0.0, 0.05, 0.1], y = [1, 2, 3, 4, 5] }', "strictly increasing"),
    "nan": ('{ x = [-0.1, -0.05, 0.0, 0.05, 0.1], y = [1, nan, 3, 4, 5] }', "y[1] = nan is not finite"),
    "inf_axis": ('{ x = [-0.1, inf], y = [1, 2] }', "x[1] = inf is not finite"),
    "size": ('{ x = [-0.1, -0.05, 0.0, 0.05, 0.1], y = [1, 2, 3, 4] }', "sizes do not match: 5 x values, 4 y values"),
    "unit": ('{ x = [-0.1, 0.1], y = [1, 2], x_unit = "s" }', "x_unit = 's' has dimension [time], expected 'm'"),
    "value_unit": ('{ x = [-0.1, 0.1], y = [1, 2], unit = "N*m" }', "unit = 'N*m' has dimension"),
    "missing_file": ('{ file = "nope.csv" }', "table file 'nope.csv' does not exist"),
    "bad_cell": ('{ file = "bad.csv" }', "bad.csv line 3, column 2: 'abc' is not a number"),
    "cell": ('{ x = [-0.1, 0.1], y = [1, "a"] }', "y[1] = 'a' is not a number"),
    "interp": ('{ x = [-0.1, 0.1], y = [1, 2], interpolation = "spline" }', "unknown interpolation 'spline'"),
    "extrap": ('{ x = [-0.1, 0.1], y = [1, 2], extrapolation = "clamp" }', "unknown extrapolation 'clamp'"),
    "key": ('{ x = [-0.1, 0.1], y = [1, 2], xunit = "m" }', "unknown table key 'xunit'"),
    "one_point": ('{ x = [0.0], y = [1] }', "needs at least 2 points"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_table_is_a_one_line_error(case, testlib, write_model, run_cli):
    force, msg = BAD[case]
    p = _model(write_model, force=force, damp=NODAMP)
    (p.parent / "bad.csv").write_text("x,y\n-1,2\n0,abc\n1,3\n")
    err = run_cli.error("check", p)
    assert len(err.strip().splitlines()) == 1
    assert "m.toml: component 'spring' (springs.TableSpring): parameter 'force'" in err
    assert msg in err


def test_bad_2d_table_and_bounds(testlib, write_model, run_cli):
    neg = '{ x = [-0.1, 0, 0.1], x2 = [-1, 0, 1, 2], y = [[3, 2, 3, 4], [2, -1, 2, 3], [3, 2, 3, 4]] }'
    err = run_cli.error("check", _model(write_model, damp=neg))
    assert "parameter 'c'" in err and "must not be negative: y[1, 1] = -1" in err
    ragged = '{ x = [-0.1, 0, 0.1], x2 = [-1, 0, 1, 2], y = [[3, 2, 3, 4], [2, 1, 2], [3, 2, 3, 4]] }'
    assert "sizes do not match: y must have 3 rows" in run_cli.error("check", _model(write_model, damp=ragged))
    err = run_cli.error("check", write_model(MODEL.replace("FORCE", INLINE).replace("DAMP", NODAMP)
                                             .replace('m = "2 kg"', 'm = { x = [1, 2], y = [1, 2] }')))
    assert "a table for 'm' (not declared a table by its component) needs of = \"NAME\"" in err


def test_any_parameter_may_be_a_table(testlib, write_model, run_cli):
    """A parameter not declared a table, given as a table of a model parameter (of = "NAME"), or a
    source's expression as a table of t."""
    from hpsnet.analysis import timedomain as td
    from hpsnet.model.model import load

    text = (MODEL.replace("FORCE", INLINE).replace("DAMP", NODAMP)
            .replace('[model]', '[parameters]\nspeed = "50 km/h"\n[model]')
            .replace('m = "2 kg"', 'm = { x = [0, 100], y = [1, 3], x_unit = "km/h", unit = "kg", of = "speed" }')
            .replace('"spring.a", "damp.a"]', '"spring.a", "damp.a", "push.flange"]')
            + '[components.push]\ntype = "translational.ForceSource"\nF = { x = [0, 0.1, 0.2], y = [0, 10, 10] }\n')
    p = write_model(text)
    m = load(p)
    assert m.components["mass"].values["m"] == pytest.approx(2.0) and m.symbols["speed"] == pytest.approx(50 / 3.6)
    k = float(si.PchipInterpolator(FX, FY)(0.0, 1))
    f = run_cli.json("modal", p, "--json")["modes"][0]["frequency_hz"]
    assert f == pytest.approx(math.sqrt(k / 2.0) / (2 * math.pi), rel=1e-12)
    assert m.variant(set={"speed": "100 km/h"}).components["mass"].values["m"] == pytest.approx(3.0)
    # the analytic sensitivity: f ~ m^-1/2, (speed/m) dm/dspeed = 0.5 -> -0.25
    sens = run_cli.json("sensitivity", p, "--json")["modes"][0]["normalised"]["speed"]
    assert sens == pytest.approx(-0.25, rel=1e-9)
    code, out, err = run_cli("equations", p)
    assert "mass.m(speed)" in out and "push.F(t)" in out
    res = td.simulate(p, "free")
    assert res.complete
    err = run_cli.error("check", write_model(text.replace('of = "speed"', 'of = "sped"'), name="b.toml"))
    assert "of = 'sped' is not a model parameter; did you mean 'speed'?" in err



def test_extends_reads_the_table_file_next_to_the_base(testlib, write_model, run_cli):
    p = _model(write_model, force='{ file = "k.csv", interpolation = "linear" }', damp=NODAMP)
    (p.parent / "k.csv").write_text("-0.1,-100\n0.1,100\n")
    sub = p.parent / "variants"
    sub.mkdir()
    (sub / "heavy.toml").write_text('[model]\nextends = "../m.toml"\n[components.mass]\nm = "8 kg"\n')
    f = run_cli.json("modal", sub / "heavy.toml", "--json")["modes"][0]["frequency_hz"]
    assert f == pytest.approx(math.sqrt(1000 / 8) / (2 * math.pi), rel=1e-12)


# ------------------------------------------------------------------------------ properties
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@st.composite
def _positive_table(draw):
    """A 1-D table of a positive ratio: 3-9 strictly increasing knots (gaps of 1-20 mm) around 0."""
    n = draw(st.integers(3, 9))
    gaps = draw(st.lists(st.floats(1e-3, 2e-2), min_size=n - 1, max_size=n - 1))
    x = np.concatenate([[0.0], np.cumsum(gaps)])
    x = x - x[draw(st.integers(0, n - 1))]              # 0 at a knot or inside
    y = np.array(draw(st.lists(st.floats(1e-3, 1e-2), min_size=n, max_size=n)))
    return x, y, draw(st.sampled_from(["linear", "pchip", "akima", "makima", "cubic"]))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_positive_table(), st.floats(-1.5, 1.5))
@example((np.array([0.0, 0.0156, 0.0352, 0.0547, 0.0619, 0.0768]),      # CI, 2026-12-16: makima dips below 0
          np.array([0.0078, 0.0078, 0.0078, 0.0086, 0.001, 0.0041]), "makima"), 0.0)   # between 0.0547 and 0.0619
def test_every_table_integral_inverts_and_differentiates(spec, s):
    """For any positive 1-D table: G(x) = ∫_0^x dξ/N is inverted by H (G(H(φ)) = φ, H(G(x)) = x), G' = 1/N
    against a central difference, and the value at every knot is the given value -- the identities the
    variable-ratio gear's exact constraint rests on.  (A cubic or makima interpolant may dip below zero
    between positive knots: the loader refuses such a table for the integral, and the test checks that the
    refusal is true -- the interpolant really changes sign at the place the message names.)"""
    x, y, method = spec
    t = Table("t", [x], y, interpolation=method)
    assert np.max(np.abs(t.ev(x) - y)) <= 1e-12 * np.max(y)
    try:
        t.recip_integral(0.0)
    except ModelError as e:
        m = re.search(r"it is 0 near x = (\S+)$", str(e))
        assert m, str(e)
        z, d = float(m.group(1)), 1e-4 * (x[-1] - x[0])   # the message rounds z to 6 digits
        assert min(t.ev(z - d), t.ev(z + d)) < 0 < max(t.ev(z - d), t.ev(z + d)) or abs(t.ev(z)) < 1e-9 * np.max(y)
        return
    xq = x[0] + (x[-1] - x[0]) * (s + 1.5) / 3.0      # a point of the table's range
    g = t.recip_integral(xq)
    assert t.recip_integral_inverse(g) == pytest.approx(xq, abs=1e-12 * (x[-1] - x[0]))
    phi = g * 0.7
    assert t.recip_integral(t.recip_integral_inverse(phi)) == pytest.approx(phi, abs=1e-9 * max(1.0, abs(phi)))
    h = 1e-7 * (x[-1] - x[0])
    if x[0] + h < xq < x[-1] - h and not np.any(np.abs(x - xq) < 2 * h):   # away from knots (pchip/linear kinks)
        fd = (t.recip_integral(xq + h) - t.recip_integral(xq - h)) / (2 * h)
        assert fd == pytest.approx(1.0 / t.ev(xq), rel=1e-6)
