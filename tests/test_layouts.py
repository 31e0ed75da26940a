"""Small new layouts against hand-built matrices."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from hpsnet.core.errors import ModelError
from hpsnet.assembly.mechanics import assemble
from hpsnet.analysis.modal import analyse
from hpsnet.model.model import load
from hpsnet.assembly.system import mechanical


def both(path):
    """(symbolic system, compiled system)"""
    return assemble(load(path)), mechanical(path, use_cache=False)


def subs_by_name(expr, values):
    return expr.xreplace({s: values[s.name] for s in expr.free_symbols if s.name in values})


# --------------------------------------------------------------------------- (a) chain + transformers
CHAIN = """
[parameters]
J1 = "0.02 kg*m^2"
J2 = "0.005 kg*m^2"
J3 = "0.7 kg*m^2"
m = "3 kg"
k1 = "800 N*m/rad"
K_P = "2e4 N*m/rad"
N = "0.008 m/rad"
k = "3e5 N/m"
l = "0.15 m"

[components.in1]
type = "rotational.Inertia"
J = "J1"
[components.in2]
type = "rotational.Inertia"
J = "J2"
[components.mass]
type = "translational.Mass"
m = "m"
[components.wheel]
type = "rotational.Inertia"
J = "J3"
[components.s1]
type = "rotational.Spring"
k = "k1"
[components.mesh]
type = "rotational.Spring"
k = "K_P"
[components.gear]
type = "transformers.RackPinion"
N = "N"
[components.rod]
type = "translational.Spring"
k = "k"
[components.arm]
type = "transformers.Lever"
l = "l"

[[connections]]
ports = ["in1.flange", "s1.a"]
[[connections]]
ports = ["s1.b", "in2.flange", "mesh.a"]
[[connections]]
ports = ["mesh.b", "gear.pinion"]
[[connections]]
ports = ["gear.rack", "mass.flange", "rod.a"]
[[connections]]
ports = ["rod.b", "arm.trans"]
[[connections]]
ports = ["arm.rot", "wheel.flange"]
"""


def chain_hand():
    J1, J2, J3, m, k1, KP, N, k, l = sp.symbols("J1 J2 J3 m k1 K_P N k l")
    M = sp.diag(J1, J2, m, J3)
    K = sp.Matrix([
        [k1, -k1, 0, 0],
        [-k1, k1 + KP, -KP / N, 0],
        [0, -KP / N, KP / N**2 + k, -l * k],
        [0, 0, -l * k, l**2 * k],
    ])
    return M, K


def test_chain_with_transformers_symbolic(write_model):
    p = write_model(CHAIN)
    s, cm = both(p)
    assert s.dofs == ["in1", "in2", "mass", "wheel"]
    assert cm.dofs == s.dofs
    M, K = chain_hand()
    names = {x.name: x for x in M.free_symbols | K.free_symbols}
    fw = lambda A: A.xreplace({x: names[x.name] for x in A.free_symbols})  # noqa: E731
    assert sp.simplify(fw(s.M) - M) == sp.zeros(4, 4)
    assert sp.simplify(fw(s.K) - K) == sp.zeros(4, 4)
    assert s.C == sp.zeros(4, 4)
    # the individual transformer entries
    KP, N, k, l = (names[n] for n in ("K_P", "N", "k", "l"))
    Kf = fw(s.K)
    assert sp.simplify(Kf[2, 2] - (KP / N**2 + k)) == 0
    assert sp.simplify(Kf[1, 2] + KP / N) == 0 and sp.simplify(Kf[2, 1] + KP / N) == 0
    assert sp.simplify(Kf[2, 3] + l * k) == 0
    assert sp.simplify(Kf[3, 3] - l**2 * k) == 0


def test_chain_with_transformers_numeric(write_model):
    p = write_model(CHAIN)
    cm = mechanical(p, use_cache=False)
    M, K = chain_hand()
    vals = dict(zip(cm.names, cm.values))
    Mn = np.array(subs_by_name(M, vals), dtype=float)
    Kn = np.array(subs_by_name(K, vals), dtype=float)
    Mf, Cf, Kf = cm.matrices()
    np.testing.assert_allclose(Mf, Mn, rtol=1e-12)
    np.testing.assert_allclose(Kf, Kn, rtol=1e-12)
    assert np.all(Cf == 0)


def test_chain_frequencies_against_hand_eigenproblem(write_model):
    """(f) the chain's frequencies = eigenvalues of the hand matrices; one rigid mode."""
    import scipy.linalg as sla

    p = write_model(CHAIN)
    cm = mechanical(p, use_cache=False)
    M, K = chain_hand()
    vals = dict(zip(cm.names, cm.values))
    Mn = np.array(subs_by_name(M, vals), dtype=float)
    Kn = np.array(subs_by_name(K, vals), dtype=float)
    w2 = np.sort(np.clip(sla.eigh(Kn, Mn, eigvals_only=True), 0, None))
    f_hand = np.sqrt(w2) / (2 * np.pi)
    f_hand[0] = 0.0
    modes = analyse(*cm.matrices(), cm.dofs)
    assert modes.rigid.sum() == 1 and modes.frequencies_hz[0] == 0.0
    np.testing.assert_allclose(modes.frequencies_hz[1:], f_hand[1:], rtol=1e-9)


def test_two_dof_rack_pinion_closed_form(write_model):
    """(f) inertia J - spring K_P - rack-pinion N - mass m: ω² = K_P (1/J + 1/(m N²))."""
    J, KP, N, m = 0.01, 5e3, 0.007, 2.5
    p = write_model(f"""
        [components.pin]
        type = "rotational.Inertia"
        J = {J}
        [components.sp]
        type = "rotational.Spring"
        k = "{KP} N*m/rad"
        [components.g]
        type = "transformers.RackPinion"
        N = "{N} m/rad"
        [components.rack]
        type = "translational.Mass"
        m = "{m} kg"
        [[connections]]
        ports = ["pin.flange", "sp.a"]
        [[connections]]
        ports = ["sp.b", "g.pinion"]
        [[connections]]
        ports = ["g.rack", "rack.flange"]
        """)
    cm = mechanical(p, use_cache=False)
    modes = analyse(*cm.matrices(), cm.dofs)
    f = modes.frequencies_hz
    w = np.sqrt(KP * (1 / J + 1 / (m * N**2)))
    assert modes.rigid.tolist() == [True, False]
    assert f[1] == pytest.approx(w / (2 * np.pi), rel=1e-10)


def test_grounded_two_dof_closed_form(write_model):
    """(f) fixed - k1 - J1 - k2 - J2 (free end): classic 2-DOF closed form."""
    J1, J2, k1, k2 = 0.3, 0.1, 400.0, 250.0
    p = write_model(f"""
        [components.g]
        type = "rotational.Fixed"
        [components.a]
        type = "rotational.Inertia"
        J = {J1}
        [components.b]
        type = "rotational.Inertia"
        J = {J2}
        [components.s1]
        type = "rotational.Spring"
        k = {k1}
        [components.s2]
        type = "rotational.Spring"
        k = {k2}
        [[connections]]
        ports = ["g.flange", "s1.a"]
        [[connections]]
        ports = ["s1.b", "a.flange", "s2.a"]
        [[connections]]
        ports = ["s2.b", "b.flange"]
        """)
    cm = mechanical(p, use_cache=False)
    modes = analyse(*cm.matrices(), cm.dofs)
    # det(K - w² M) = 0: J1 J2 w⁴ - (J1 k2 + J2 (k1 + k2)) w² + k1 k2 = 0
    a, b, c = J1 * J2, -(J1 * k2 + J2 * (k1 + k2)), k1 * k2
    disc = np.sqrt(b * b - 4 * a * c)
    w2 = np.array([(-b - disc) / (2 * a), (-b + disc) / (2 * a)])
    assert not modes.rigid.any()
    np.testing.assert_allclose(modes.frequencies_hz, np.sqrt(w2) / (2 * np.pi), rtol=1e-10)


# --------------------------------------------------------------------------- (b) branched tree
TREE = """
[components.hub]
type = "rotational.Inertia"
J = 0.5
[components.A]
type = "rotational.Inertia"
J = 0.1
[components.B]
type = "rotational.Inertia"
J = 0.2
[components.kA]
type = "rotational.Spring"
k = 100
[components.kB]
type = "rotational.Spring"
k = 200
[components.kG]
type = "rotational.Spring"
k = 300
[components.ground]
type = "rotational.Fixed"

[[connections]]
ports = ["hub.flange", "kA.a", "kB.a", "kG.a"]
[[connections]]
ports = ["kA.b", "A.flange"]
[[connections]]
ports = ["kB.b", "B.flange"]
[[connections]]
ports = ["kG.b", "ground.flange"]
"""


def test_branched_tree(write_model):
    p = write_model(TREE)
    s, cm = both(p)
    assert cm.dofs == ["hub", "A", "B"]
    M, C, K = cm.matrices()
    np.testing.assert_allclose(M, np.diag([0.5, 0.1, 0.2]))
    np.testing.assert_allclose(K, [[600, -100, -200], [-100, 100, 0], [-200, 0, 200]])
    assert np.all(C == 0)
    # symbolically: the literal parameters are symbols named component.param
    kA, kB, kG = s.symbol("kA.k"), s.symbol("kB.k"), s.symbol("kG.k")
    assert sp.simplify(s.K[0, 0] - (kA + kB + kG)) == 0
    modes = analyse(M, C, K, cm.dofs)
    assert not modes.rigid.any()


def test_tree_with_grounded_inertia_loses_that_dof(write_model):
    """An inertia on a Fixed node is not a DOF."""
    p = write_model(TREE.replace('ports = ["kB.b", "B.flange"]', 'ports = ["kB.b", "B.flange", "g2.flange"]')
                    + '\n[components.g2]\ntype = "rotational.Fixed"\n')
    cm = mechanical(p, use_cache=False)
    assert cm.dofs == ["hub", "A"]
    M, C, K = cm.matrices()
    np.testing.assert_allclose(K, [[600, -100], [-100, 100]])


# --------------------------------------------------------------------------- (c) two clusters
CLUSTERS = """
[components.r1]
type = "rotational.Inertia"
J = 0.2
[components.m1]
type = "translational.Mass"
m = 2.0
[components.r2]
type = "rotational.Inertia"
J = 0.3
[components.m2]
type = "translational.Mass"
m = 3.0
[components.m3]
type = "translational.Mass"
m = 5.0
[components.kr]
type = "rotational.Spring"
k = 50
[components.kt1]
type = "translational.Spring"
k = 1000
[components.kt2]
type = "translational.Spring"
k = 2000

[[connections]]
ports = ["r1.flange", "kr.a"]
[[connections]]
ports = ["kr.b", "r2.flange"]
[[connections]]
ports = ["m1.flange", "kt1.a"]
[[connections]]
ports = ["kt1.b", "m2.flange", "kt2.a"]
[[connections]]
ports = ["kt2.b", "m3.flange"]
"""


def test_two_clusters_block_diagonal(write_model):
    p = write_model(CLUSTERS)
    cm = mechanical(p, use_cache=False)
    assert cm.dofs == ["r1", "m1", "r2", "m2", "m3"]
    assert cm.kinds == ["rot", "trans", "rot", "trans", "trans"]
    M, C, K = cm.matrices()
    rot = [0, 2]
    tr = [1, 3, 4]
    for A in (M, C, K):
        assert np.all(A[np.ix_(rot, tr)] == 0) and np.all(A[np.ix_(tr, rot)] == 0)
    np.testing.assert_allclose(K[np.ix_(rot, rot)], [[50, -50], [-50, 50]])
    np.testing.assert_allclose(K[np.ix_(tr, tr)], [[1000, -1000, 0], [-1000, 3000, -2000], [0, -2000, 2000]])
    np.testing.assert_allclose(np.diag(M), [0.2, 2.0, 0.3, 3.0, 5.0])
    modes = analyse(M, C, K, cm.dofs)
    assert int(modes.rigid.sum()) == 2
    assert np.all(modes.frequencies_hz[:2] == 0)
    # rotational cluster: w² = k (1/J1 + 1/J2)
    f_rot = np.sqrt(50 * (1 / 0.2 + 1 / 0.3)) / (2 * np.pi)
    assert np.any(np.isclose(modes.frequencies_hz, f_rot, rtol=1e-10))


def test_two_clusters_one_grounded(write_model):
    p = write_model(CLUSTERS.replace('ports = ["kt2.b", "m3.flange"]', 'ports = ["kt2.b", "m3.flange", "gt.flange"]')
                    + '\n[components.gt]\ntype = "translational.Fixed"\n')
    cm = mechanical(p, use_cache=False)
    assert "m3" not in cm.dofs
    modes = analyse(*cm.matrices(), cm.dofs)
    assert int(modes.rigid.sum()) == 1


# --------------------------------------------------------------------------- (d) massless node
def series(d=None):
    damper = f"d = {d}\n" if d is not None else ""
    return f"""
[components.a]
type = "rotational.Inertia"
J = 0.1
[components.b]
type = "rotational.Inertia"
J = 0.4
[components.k1]
type = "rotational.Spring"
k = 300
{damper}
[components.k2]
type = "rotational.Spring"
k = 600

[[connections]]
ports = ["a.flange", "k1.a"]
[[connections]]
ports = ["k1.b", "k2.a"]
[[connections]]
ports = ["k2.b", "b.flange"]
"""


def test_massless_node_condensed(write_model):
    p = write_model(series())
    s, cm = both(p)
    assert cm.dofs == ["a", "b"]
    assert len(cm.condensed) == 1 and "k1.b" in cm.condensed[0]
    keff = 300 * 600 / (300 + 600)
    M, C, K = cm.matrices()
    np.testing.assert_allclose(K, [[keff, -keff], [-keff, keff]], rtol=1e-12)
    np.testing.assert_allclose(M, np.diag([0.1, 0.4]))
    k1, k2 = s.symbol("k1.k"), s.symbol("k2.k")
    assert sp.simplify(s.K[0, 0] - k1 * k2 / (k1 + k2)) == 0
    assert sp.simplify(s.K[0, 1] + k1 * k2 / (k1 + k2)) == 0
    # derivatives of the condensed stiffness are consistent: dK/dk1 = (k2/(k1+k2))²
    dM, dC, dK = cm.derivatives()
    j = cm.names.index("k1.k")
    assert dK[j, 0, 0] == pytest.approx((600 / 900) ** 2, rel=1e-12)


def test_massless_node_with_damper_rejected(write_model):
    p = write_model(series(d=2.0))
    with pytest.raises(ModelError) as ei:
        mechanical(p, use_cache=False)
    msg = str(ei.value)
    assert str(p) in msg
    assert "k1.b" in msg and "damping" in msg


# --------------------------------------------------------------------------- (e) friction and sources
BASE = """
[components.a]
type = "rotational.Inertia"
J = 0.1
[components.b]
type = "rotational.Inertia"
J = 0.4
[components.wheel]
type = "rotational.Inertia"
J = 1.0
[components.hub]
type = "translational.Mass"
m = 20.0
[components.m1]
type = "translational.Mass"
m = 2.0
[components.ks]
type = "rotational.Spring"
k = 300
[components.kw]
type = "rotational.Spring"
k = 150
[components.kt]
type = "translational.Spring"
k = 1000
[components.tyre]
type = "tyre.Tyre"
k_twist = 5000
J_patch = 0.1
k_lat = 2e5
d_twist = 25
{tyre_extra}
{extra}

[[connections]]
ports = ["a.flange", "ks.a" {a_extra}]
[[connections]]
ports = ["ks.b", "b.flange", "kw.a" {b_extra}]
[[connections]]
ports = ["kw.b", "wheel.flange", "tyre.wheel_rot"]
[[connections]]
ports = ["hub.flange", "tyre.wheel_lat", "kt.a" {hub_extra}]
[[connections]]
ports = ["kt.b", "m1.flange" {m1_extra}]
"""

EXTRA = """
[components.rfric]
type = "rotational.Friction"
T0 = "1.5 N*m"
beta = 1000
[components.tfric]
type = "translational.Friction"
F0 = "20 N"
[components.driver]
type = "rotational.TorqueSource"
tau = "2 + 2.5*t"
[components.push]
type = "translational.ForceSource"
F = "10*sin(3*t)"
"""


def base_text(**kw):
    d = dict(tyre_extra="", extra="", a_extra="", b_extra="", hub_extra="", m1_extra="")
    d.update(kw)
    return BASE.format(**d)


def test_friction_and_sources_do_not_change_matrices(write_model):
    p0 = write_model(base_text(), "plain.toml")
    p1 = write_model(base_text(
        tyre_extra='T_ground = "40 N*m"', extra=EXTRA,
        a_extra=', "rfric.a", "driver.flange"', b_extra=', "rfric.b"',
        hub_extra=', "tfric.a", "push.flange"', m1_extra=', "tfric.b"'), "friction.toml")
    load(p1)  # validates
    cm0, cm1 = mechanical(p0, use_cache=False), mechanical(p1, use_cache=False)
    assert cm0.dofs == cm1.dofs == ["a", "b", "wheel", "hub", "m1", "tyre.patch"]
    for A0, A1 in zip(cm0.matrices(), cm1.matrices()):
        np.testing.assert_array_equal(A0, A1)
    s1 = assemble(load(p1))
    t = s1.t
    F = dict(zip(s1.dofs, list(s1.F)))
    assert sp.simplify(F["a"] - (2 + sp.Rational(5, 2) * t)) == 0
    assert sp.simplify(F["hub"] - 10 * sp.sin(3 * t)) == 0
    assert F["b"] == 0 and F["m1"] == 0
    # friction is kept for the time domain: the nonlinear vector has tanh terms on the right DOFs
    NL = dict(zip(s1.dofs, list(s1.nonlinear)))
    assert NL["a"].has(sp.tanh) and NL["b"].has(sp.tanh)
    assert NL["hub"].has(sp.tanh) and NL["m1"].has(sp.tanh)
    assert NL["tyre.patch"].has(sp.tanh)
    assert NL["wheel"] == 0
    # linear analysis is unaffected
    f0 = analyse(*cm0.matrices(), cm0.dofs).frequencies_hz
    f1 = analyse(*cm1.matrices(), cm1.dofs).frequencies_hz
    np.testing.assert_array_equal(f0, f1)


def test_speed_source_prescribes_its_node(write_model):
    p = write_model(base_text(extra='[components.drive]\ntype = "rotational.SpeedSource"\nomega = "0.2"\n',
                              a_extra=', "drive.flange"'))
    s = assemble(load(p))
    cm = mechanical(p, use_cache=False)
    assert "a" not in cm.dofs and "a" not in s.dofs
    assert set(cm.dofs) == {"b", "wheel", "hub", "m1", "tyre.patch"}
    M, C, K = cm.matrices()
    i = cm.dofs.index("b")
    assert K[i, i] == pytest.approx(300 + 150)   # b now sees ks against a prescribed node
    # the prescribed angle 0.2*t loads b through ks: F_b = ks * 0.2 t
    F = dict(zip(s.dofs, list(s.F)))
    assert sp.simplify(F["b"] - s.symbol("ks.k") * sp.Rational(1, 5) * s.t) == 0
    # the node coordinate of a is the prescribed motion
    xa = s.node_coords[load(p).port_node[("a", "flange")]]
    assert sp.simplify(xa - sp.Rational(1, 5) * s.t) == 0


def test_sources_alone_validate_via_check(write_model, capsys):
    from hpsnet.cli.app import main

    p = write_model(base_text(tyre_extra='T_ground = "40 N*m"', extra=EXTRA,
                              a_extra=', "rfric.a", "driver.flange"', b_extra=', "rfric.b"',
                              hub_extra=', "tfric.a", "push.flange"', m1_extra=', "tfric.b"'))
    assert main(["check", str(p)]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "6 DOFs" in out
