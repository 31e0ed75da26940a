"""Property tests on random layouts: chains/trees (plus a few loops) of inertias
and masses joined by springs, transformers between rotational and translational
parts, optional grounds.

* M symmetric positive definite, K symmetric positive semi-definite;
* number of 0 Hz modes = number of mechanically free clusters, counted here
  independently with a union-find over the generated layout;
* frequencies invariant under renaming components, reordering components,
  connections and the ports inside a connection.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hpsnet.analysis.modal import analyse
from hpsnet.assembly.system import mechanical

KIND = {
    "rot": dict(body="rotational.Inertia", bp="J", spring="rotational.Spring", fixed="rotational.Fixed",
                source="rotational.TorqueSource", sp_="tau"),
    "trans": dict(body="translational.Mass", bp="m", spring="translational.Spring", fixed="translational.Fixed",
                  source="translational.ForceSource", sp_="F"),
}
TRANSFORMER = {
    "RackPinion": dict(type="transformers.RackPinion", param="N", rot="pinion", trans="rack"),
    "Lever": dict(type="transformers.Lever", param="l", rot="rot", trans="trans"),
}


@dataclass
class Layout:
    bodies: list          # [(kind, inertia)]
    edges: list           # [(j, i, k, transformer or None, ratio)]  spring on j's side
    grounds: list         # per body: None | ("spring", k) | ("fixed",)


@st.composite
def layouts(draw):
    n = draw(st.integers(1, 5))
    kinds = [draw(st.sampled_from(["rot", "trans"])) for _ in range(n)]
    bodies = [(k, draw(st.floats(0.5, 5.0))) for k in kinds]
    edges = []
    for i in range(1, n):
        if draw(st.integers(0, 4)) > 0:       # mostly connected (tree), sometimes a new cluster
            j = draw(st.integers(0, i - 1))
            if draw(st.booleans()):
                j, i2 = i, j                       # spring on either side
            else:
                i2 = i
            edges.append((j, i2))
    # a few extra edges making loops
    for _ in range(draw(st.integers(0, 2)) if n > 2 else 0):
        a = draw(st.integers(0, n - 1))
        b = draw(st.integers(0, n - 1))
        if a != b:
            edges.append((a, b))
    full = []
    for j, i in edges:
        k = draw(st.floats(100.0, 1000.0))
        if kinds[j] != kinds[i]:
            tname = draw(st.sampled_from(sorted(TRANSFORMER)))
            # a discrete set: loops through transformers are then either exactly consistent
            # (a rigid mode survives) or clearly not (the loop locks the cluster)
            ratio = draw(st.sampled_from([0.05, 0.08, 0.1, 0.2] if tname == "RackPinion" else [0.1, 0.2, 0.25, 0.5]))
            full.append((j, i, k, tname, ratio))
        else:
            full.append((j, i, k, None, None))
    grounds = []
    for _ in range(n):
        g = draw(st.sampled_from(["none", "none", "spring", "fixed"]))
        grounds.append(None if g == "none" else ("spring", draw(st.floats(100.0, 1000.0))) if g == "spring" else ("fixed",))
    if all(g == ("fixed",) for g in grounds):
        grounds[0] = None
    return Layout(bodies, full, grounds)


def render(lay: Layout, names=None, rng: random.Random | None = None) -> tuple[str, dict]:
    """TOML text of the layout.  ``names`` maps canonical to actual component names;
    ``rng`` shuffles components, connections and ports."""
    comps = []      # (name, type, {param: value})
    nodes = {}      # key -> list of "comp.port"
    nm = (lambda c: names.get(c, c)) if names else (lambda c: c)
    for b, (kind, val) in enumerate(lay.bodies):
        comps.append((nm(f"body{b}"), KIND[kind]["body"], {KIND[kind]["bp"]: val}))
        nodes[("body", b)] = [f"{nm(f'body{b}')}.flange"]
    for e, (j, i, k, tname, ratio) in enumerate(lay.edges):
        kj, ki = lay.bodies[j][0], lay.bodies[i][0]
        s = nm(f"spring{e}")
        comps.append((s, KIND[kj]["spring"], {"k": k}))
        nodes[("body", j)].append(f"{s}.a")
        if tname is None:
            nodes[("body", i)].append(f"{s}.b")
        else:
            t = nm(f"xf{e}")
            T = TRANSFORMER[tname]
            comps.append((t, T["type"], {T["param"]: ratio}))
            nodes[("junction", e)] = [f"{s}.b", f"{t}.{T[kj]}"]
            nodes[("body", i)].append(f"{t}.{T[ki]}")
    used_fixed = set()
    for b, g in enumerate(lay.grounds):
        if g is None:
            continue
        kind = lay.bodies[b][0]
        f = nm(f"ground_{kind}")
        if kind not in used_fixed:
            comps.append((f, KIND[kind]["fixed"], {}))
            used_fixed.add(kind)
            nodes[("ground", kind)] = [f"{f}.flange"]
        if g[0] == "fixed":
            # a directly fixed body: its own Fixed component
            ff = nm(f"clamp{b}")
            comps.append((ff, KIND[kind]["fixed"], {}))
            nodes[("body", b)].append(f"{ff}.flange")
        else:
            s = nm(f"gspring{b}")
            comps.append((s, KIND[kind]["spring"], {"k": g[1]}))
            nodes[("body", b)].append(f"{s}.a")
            nodes[("ground", kind)].append(f"{s}.b")
    # an unused shared Fixed would leave a port alone -- give it a body-free spring? no: drop it
    for kind in list(used_fixed):
        if len(nodes[("ground", kind)]) == 1:
            f = nm(f"ground_{kind}")
            comps = [c for c in comps if c[0] != f]
            del nodes[("ground", kind)]
    # isolated bodies: a source keeps the port connected without changing M, C, K
    for b in range(len(lay.bodies)):
        if len(nodes[("body", b)]) == 1:
            kind = lay.bodies[b][0]
            src = nm(f"src{b}")
            comps.append((src, KIND[kind]["source"], {KIND[kind]["sp_"]: "1"}))
            nodes[("body", b)].append(f"{src}.flange")
    conns = [list(v) for v in nodes.values()]
    if rng is not None:
        rng.shuffle(comps)
        rng.shuffle(conns)
        for c in conns:
            rng.shuffle(c)
    lines = []
    for name, typ, pars in comps:
        lines.append(f"[components.{name}]")
        lines.append(f'type = "{typ}"')
        for p, v in pars.items():
            lines.append(f"{p} = {v!r}" if not isinstance(v, str) else f'{p} = "{v}"')
        lines.append("")
    for c in conns:
        lines.append("[[connections]]")
        lines.append("ports = [" + ", ".join(f'"{p}"' for p in c) + "]")
        lines.append("")
    return "\n".join(lines), nodes


def free_clusters(lay: Layout) -> int:
    """Number of clusters that can move rigidly, computed with a weighted union-find.

    A rigid motion leaves every spring undeformed, so along an edge the body
    potentials are proportional: p_i = g·p_j (g = 1 for a plain spring, r or 1/r
    through a transformer of ratio r).  A cluster is free unless it is joined to
    ground or a loop in it is kinematically inconsistent (the product of the gains
    around the loop is not 1 -- e.g. two parallel levers of different length),
    which locks it.
    """
    n = len(lay.bodies)
    parent = list(range(n))
    gain = [1.0] * n          # p_b = gain[b] * p_parent[b]
    locked = [False] * n

    def find(a):
        if parent[a] == a:
            return a, 1.0
        r, g = find(parent[a])
        parent[a], gain[a] = r, gain[a] * g
        return r, gain[a]

    for j, i, _k, tname, ratio in lay.edges:
        kj = lay.bodies[j][0]
        g = 1.0 if tname is None else (ratio if kj == "rot" else 1.0 / ratio)   # p_i = g * p_j
        (rj, gj), (ri, gi) = find(j), find(i)
        if rj == ri:
            if not np.isclose(gi, g * gj, rtol=1e-9, atol=0):
                locked[rj] = True
        else:
            # attach ri under rj: p_ri = p_i / gi = g gj / gi * p_rj
            parent[ri] = rj
            gain[ri] = g * gj / gi
            locked[rj] = locked[rj] or locked[ri]
    for b, gr in enumerate(lay.grounds):
        if gr is not None:
            locked[find(b)[0]] = True
    roots = {find(b)[0] for b in range(n)}
    return sum(1 for r in roots if not locked[r])


def n_dofs(lay: Layout) -> int:
    return sum(1 for g in lay.grounds if g != ("fixed",))


def compile_text(tmp_path_factory, text):
    d = tmp_path_factory.mktemp("lay")
    p = d / "m.toml"
    p.write_text(text)
    return mechanical(p, use_cache=False)


SETTINGS = settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                            HealthCheck.too_slow])


@SETTINGS
@given(lay=layouts())
def test_matrix_properties_and_rigid_modes(tmp_path_factory, lay):
    text, _ = render(lay)
    cm = compile_text(tmp_path_factory, text)
    assert len(cm.dofs) == n_dofs(lay)
    M, C, K = cm.matrices()
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-9 * max(np.abs(K).max(), 1.0))
    assert np.linalg.eigvalsh(M).min() > 0
    ev = np.linalg.eigvalsh(K)
    assert ev.min() >= -1e-9 * max(np.abs(ev).max(), 1.0)
    assert np.all(C == 0)
    modes = analyse(M, C, K, cm.dofs)
    assert int(modes.rigid.sum()) == free_clusters(lay), (text, modes.frequencies_hz)
    assert np.all(modes.frequencies_hz[modes.rigid] == 0)


@SETTINGS
@given(lay=layouts(), seed=st.integers(0, 2**32 - 1))
def test_frequencies_invariant_under_renaming_and_reordering(tmp_path_factory, lay, seed):
    text0, _ = render(lay)
    rng = random.Random(seed)
    # canonical names -> fresh random names (keeping them identifiers and unique)
    canon = [line[len("[components."):-1] for line in text0.splitlines() if line.startswith("[components.")]
    fresh = [f"{rng.choice('abcdefghxyz')}{k}_{rng.randrange(10**6)}" for k in range(len(canon))]
    rng.shuffle(fresh)
    names = dict(zip(canon, fresh))
    text1, _ = render(lay, names=names, rng=rng)
    cm0 = compile_text(tmp_path_factory, text0)
    cm1 = compile_text(tmp_path_factory, text1)
    assert sorted(names[d] for d in cm0.dofs) == sorted(cm1.dofs)
    f0 = analyse(*cm0.matrices(), cm0.dofs).frequencies_hz
    f1 = analyse(*cm1.matrices(), cm1.dofs).frequencies_hz
    np.testing.assert_allclose(np.sort(f1), np.sort(f0), rtol=1e-8, atol=1e-9 * max(f0.max(), 1.0))
    # the DOF ordering follows the file's component order
    order1 = [n for n in (line[len("[components."):-1] for line in text1.splitlines() if line.startswith("[components."))
              if n in cm1.dofs]
    assert cm1.dofs == order1


def _check_rigid(tmp_path_factory, lay):
    text, _ = render(lay)
    cm = compile_text(tmp_path_factory, text)
    modes = analyse(*cm.matrices(), cm.dofs)
    return int(modes.rigid.sum()), free_clusters(lay)


def test_parallel_levers_lock_or_not(tmp_path_factory):
    """Found by the property test: two parallel levers between the same bodies lock the
    rigid motion unless their lengths are equal (the oracle must know about loop gains)."""
    bodies = [("rot", 1.0), ("rot", 1.0), ("trans", 1.0)]
    locked = Layout(bodies, [(0, 2, 100.0, "Lever", 0.25), (0, 2, 100.0, "Lever", 0.5)], [None] * 3)
    assert _check_rigid(tmp_path_factory, locked) == (1, 1)     # only the isolated body 1 floats
    free = Layout(bodies, [(0, 2, 100.0, "Lever", 0.25), (0, 2, 300.0, "Lever", 0.25)], [None] * 3)
    assert _check_rigid(tmp_path_factory, free) == (2, 2)
    # a loop rot -> trans -> rot closed by a plain spring: consistent iff the ratios agree
    b3 = [("rot", 1.0), ("trans", 2.0), ("rot", 0.5)]
    for r2, expect in ((0.2, 1), (0.1, 0)):
        lay = Layout(b3, [(0, 1, 200.0, "RackPinion", 0.2), (1, 2, 300.0, "Lever", r2), (2, 0, 150.0, None, None)],
                     [None] * 3)
        assert _check_rigid(tmp_path_factory, lay) == (expect, expect)
