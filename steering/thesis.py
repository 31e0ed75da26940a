"""The thesis's coupled form J(λ) (eq 5.32) with the blocks S1–S4, built from the graph.

The thesis couples the 24-state mechanical system (eq 5.1) to a serial
hydraulic chain from the pump (upstream, U) to one cylinder chamber
(downstream, D) through two pressure "states" P_D, P_U (eqs 5.19–5.31):

    Y = [u, u̇, P_D, P_U] (26 states),  J = [[0, I, 0], [−M⁻¹K, −M⁻¹C, S1], [0, S2, S3]]

    S1 (12×2): the piston force per unit P_D on each DOF (−A_p housing, +A_p rack)
    S2 (2×12): C2, C5 in the rack-velocity column
    S3 = diag(C1, C4),  S4 = [C3; C6] (forcing; not part of J)
    C1 = 2β/(Z11·V)  C2 = −2β·A_p/V  C3 = −(2β/V)(Z12/Z11)·Q_U
    C4 = 2β/(V·T11·Z21)  C5 = −(2β/V)·A_p/T11  C6 = −(T12/T11)·Q̇_U − (2β/V)·Z22/(T11·Z21)·Q_U

with T (eq 5.14) the chain's transfer matrix [P_D; Q_D] = T·[P_U; Q_U] and Z
its impedance form (eq 5.19): Z11 = T11/T21, Z12 = −det T/T21, Z21 = 1/T21,
Z22 = −T22/T21.  Nothing here is typed in per layout: the chain is the
network between the two declared terminal ports with the terminal components
cut out (:func:`hpsnet.assembly.frequency.compile_network` with ``exclude``), and T is
obtained at each λ by solving that network for the two inputs (P_U, Q_U) =
(1, 0) and (0, 1); S1 and S2 come from the linearised cylinder flows and
forces projected on the DOFs.  The layout file names the terminals::

    [analysis.thesis_form]
    upstream = "pump.out"          # the pump's port (the pump is cut out; Q_U is the input)
    downstream = "cylinder.A"      # the chamber port (the cylinder is cut out; its V/2β, A_p enter via C1..C6)
    rod = "cylinder.rod"           # the port whose DOF velocity drives S2 (the rack)
    housing = "cylinder.housing"
    volume = "V_cyl"               # parameter: the thesis's V (2β/V is the chamber's stiffness)
    reduction = "high_pressure"    # optional: analyse the circuit as [analysis.reductions.NAME] reduces it
    piston_area = "A_p"            # parameter
    bulk_modulus = "fluid.bulk_modulus"

What the code does with each slip of SPEC §6 that touches this form
(switchable where a user may want the literal print):

* slip 6 (C1 written 2β/(Z11·V) in 5.24, 2β/(V·Z21) in the list): default
  ``c1="5.24"`` (the derivation); ``c1="list"`` uses the printed list.
  With 5.24, C1 = C4 identically (both 2β·T21/(V·T11)).
* slip 7 (5.27 differentiates T11, T12 as constants): harmless in the frequency
  domain (a factor λ); the form follows 5.29 as printed.
* slip 8 (P_U is not an independent state): kept by default (``pu_row=True``,
  the printed 26-state structure), so det(J − λI) = (C4 − λ)·det(reduced) and the
  zeros of C4 − λ, which depend on V but not on A_p, appear as roots (rows 6, 8,
  9 of Tables 5.3/5.4 are identical); ``pu_row=False`` drops it (25 states).
* slip 9 (S1 adds forces to acceleration rows without M⁻¹): units force M⁻¹·S1
  (default ``s1="mass"``); ``s1="literal"`` adds A_p·P_D to the accelerations.
* slip 10 (S2 uses the rack velocity only): default ``s2="rod"`` (as printed: the
  vehicle block then keeps its mechanical eigenvalues exactly);
  ``s2="relative"`` uses the piston velocity relative to the housing.
* slip 12 (poles at the zeros of T11): the P_D and P_U rows are multiplied by
  T11(λ) -- a row scaling, so the zeros are unchanged -- and the function is
  entire, as the certified root search needs.  The mechanical rows are
  multiplied by M (constant), which does not move zeros either.
* slip 4 (Z_A = jβ/(Vω)): not used -- the chamber enters through 5.20 (2β/V).
* slip 5: the pump is cut out and Q_U sits in the forcing S4 (flow source).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hpsnet.core.errors import ModelError


@dataclass
class ThesisOptions:
    s1: str = "mass"        # "mass" (M^-1 S1, units-consistent) | "literal"
    s2: str = "rod"         # "rod" (thesis: rack velocity) | "relative" (rod - housing)
    c1: str = "5.24"        # "5.24" | "list"
    pu_row: bool = True     # keep the (spurious) P_U state, as printed

    def check(self):
        for name, val, ok in (("s1", self.s1, ("mass", "literal")), ("s2", self.s2, ("rod", "relative")), ("c1", self.c1, ("5.24", "list"))):
            if val not in ok:
                raise ModelError(f"thesis form option {name}={val!r}: use one of {', '.join(ok)}")


@dataclass
class ThesisForm:
    """Provider of the thesis's characteristic matrix J(λ) − λI (rows scaled, entire)."""

    file: str
    dofs: list[str]
    names: list[str]
    values: np.ndarray
    mech: object                  # CompiledMechanical
    chain: object                 # CompiledNetwork of the cut chain (hydraulic only)
    iU: int                       # index of P_U among the chain's unknowns
    iD: int                       # index of P_D
    rowU: int                     # node-balance rows of U and D in the chain matrix
    rowD: int
    s1_col: np.ndarray            # force on each DOF per unit P_D (from the cylinder)
    s2_row: np.ndarray            # dQ/du̇ of the chamber per DOF (A_p at rod, -A_p at housing)
    rod_dof: int
    jV: int
    jA: int
    jB: int
    chain_idx: np.ndarray         # positions of the chain's parameters in the full parameter vector
    opts: ThesisOptions = field(default_factory=ThesisOptions)

    # -- names -----------------------------------------------------------------------
    @property
    def unknowns(self) -> list[str]:
        out = list(self.dofs) + [d + ".v" for d in self.dofs] + ["P_D"]
        return out + (["P_U"] if self.opts.pu_row else [])

    @property
    def mechanical(self) -> list[str]:
        return list(self.dofs)

    # -- the chain ---------------------------------------------------------------------
    def _at(self, p):
        p = self.values if p is None else np.asarray(p, float)
        pc = p[self.chain_idx]
        if not np.array_equal(pc, self.chain.values):
            self.chain.set_operating_point(values=pc)
        return p

    def chain_T(self, s, p=None, *, derivative=False):
        """(T, dT/ds) of the chain, each (k, 2, 2): [P_D; Q_D] = T [P_U; Q_U]."""
        self._at(p)
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        A = self.chain.T_raw(s)
        n = A.shape[1]
        cols = [j for j in range(n) if j != self.iU]
        eD = np.zeros(n)
        eD[self.rowD] = 1.0
        eU = np.zeros(n)
        eU[self.rowU] = 1.0
        # unknowns [x without P_U, Q_D];  A x + e_D Q_D = e_U Q_U  (Q_D leaves the chain at D)
        B = np.concatenate([A[:, :, cols], np.broadcast_to(eD[None, :, None], (len(s), n, 1))], axis=2)
        rhs = np.stack([-A[:, :, self.iU], np.broadcast_to(eU, (len(s), n))], axis=2)   # inputs P_U=1 / Q_U=1
        X = np.linalg.solve(B, rhs)                              # (k, n, 2)
        iD = cols.index(self.iD)
        T = np.stack([X[:, iD, :], X[:, -1, :]], axis=1)       # rows P_D, Q_D ; cols P_U, Q_U
        if not derivative:
            return T, None
        dA = self.chain._fn("netdT")(self.chain._args(), s)[0]
        dB = np.concatenate([dA[:, :, cols], np.zeros((len(s), n, 1))], axis=2)
        drhs = np.stack([-dA[:, :, self.iU], np.zeros((len(s), n))], axis=2)
        dX = np.linalg.solve(B, drhs - dB @ X)
        dT = np.stack([dX[:, iD, :], dX[:, -1, :]], axis=1)
        return T, dT

    # -- J(λ) - λI ---------------------------------------------------------------------
    def _blocks(self, s, p, derivative):
        p = self._at(p)
        M, C, K = self.mech.matrices(p)
        V, Ap, beta = p[self.jV], p[self.jA], p[self.jB]
        T, dT = self.chain_T(s, p, derivative=derivative)
        return p, M, C, K, V, Ap, beta, T, dT

    def T(self, s, p=None):
        return self._build(np.atleast_1d(np.asarray(s, complex)), p, False)[0]

    def dT(self, s, p=None):
        return self._build(np.atleast_1d(np.asarray(s, complex)), p, True)[1]

    def _build(self, s, p, derivative):
        p, M, C, K, V, Ap, beta, T, dT = self._blocks(s, p, derivative)
        n = len(self.dofs)
        k = len(s)
        N = 2 * n + (2 if self.opts.pu_row else 1)
        out = np.zeros((k, N, N), complex)
        dout = np.zeros((k, N, N), complex) if derivative else None
        lam = s[:, None, None]
        I = np.eye(n)
        # rows 0..n-1:  u̇ - λ u = 0
        out[:, :n, :n] = -lam * I
        out[:, :n, n:2 * n] = I
        # rows n..2n-1 (multiplied by M): -K u + (-C - λM) u̇ + M·S1'·P = 0
        out[:, n:2 * n, :n] = -K
        out[:, n:2 * n, n:2 * n] = -C - lam * M
        s1 = self.s1_col if self.opts.s1 == "mass" else M @ self.s1_col      # M·(M⁻¹S1) = S1 ; literal: M·S1
        out[:, n:2 * n, 2 * n] = s1
        if derivative:
            dout[:, :n, :n] = -I
            dout[:, n:2 * n, n:2 * n] = -M
        T11, T21 = T[:, 0, 0], T[:, 1, 0]
        g = 2.0 * beta / V
        s2 = self.s2_row.copy()
        if self.opts.s2 == "rod":
            keep = np.zeros_like(s2)
            keep[self.rod_dof] = s2[self.rod_dof]
            s2 = keep
        # P_D row × T11:  C2·T11·u̇ + (C1 − λ)·T11·P_D = 0, C2 = −(2β/V)·(∂Q/∂u̇),  C1·T11 = 2β·T21/V (5.24)
        rD = 2 * n
        out[:, rD, n:2 * n] = -g * s2[None, :] * T11[:, None]
        c1T11 = g * T21 if self.opts.c1 == "5.24" else g * T21 * T11
        out[:, rD, rD] = c1T11 - s * T11
        if self.opts.pu_row:
            rU = 2 * n + 1
            # P_U row × T11: C5·T11·u̇ + (C4 − λ)·T11·P_U = 0, C5·T11 = −(2β/V)·(∂Q/∂u̇), C4·T11 = 2β·T21/V
            out[:, rU, n:2 * n] = -g * s2[None, :]
            out[:, rU, rU] = g * T21 - s * T11
        if derivative:
            dT11, dT21 = dT[:, 0, 0], dT[:, 1, 0]
            dout[:, rD, n:2 * n] = -g * s2[None, :] * dT11[:, None]
            dc1 = g * dT21 if self.opts.c1 == "5.24" else g * (dT21 * T11 + T21 * dT11)
            dout[:, rD, rD] = dc1 - T11 - s * dT11
            if self.opts.pu_row:
                dout[:, rU, rU] = g * dT21 - T11 - s * dT11
        return out, dout

    def dT_dp(self, s, p=None, only=None):
        """∂/∂p_j of the matrix (k, n_params, N, N) by central differences (the thesis form is a
        reproduction aid; the network form has analytic parameter derivatives)."""
        p0 = np.array(self.values if p is None else p, float)
        s = np.atleast_1d(np.asarray(s, complex))
        idx = range(len(p0)) if only is None else [only]
        base = self.T(s, p0)
        out = np.zeros((len(s), len(p0)) + base.shape[1:], complex)
        for j in idx:
            h = 1e-6 * max(abs(p0[j]), 1e-12)
            pp, pm = p0.copy(), p0.copy()
            pp[j] += h
            pm[j] -= h
            out[:, j] = (self.T(s, pp) - self.T(s, pm)) / (2 * h)
        self._at(p0)
        return out

    # -- symbolic blocks, for printing ------------------------------------------------
    def symbolic_blocks(self):
        """S1, S2, S3, S4 as sympy matrices in C1..C6 and A_p, and the C_i definitions."""
        import sympy as sp

        n = len(self.dofs)
        Ap, V, beta, QU, dQU = sp.symbols("A_p V beta Q_U Qdot_U")
        Z11, Z12, Z21, Z22, T11, T12 = sp.symbols("Z11 Z12 Z21 Z22 T11 T12")
        C1, C2, C3, C4, C5, C6 = sp.symbols("C1:7")
        S1 = sp.zeros(n, 2)
        for i, f in enumerate(self.s1_col):
            if f != 0:
                S1[i, 0] = sp.nsimplify(np.sign(f)) * Ap
        S2 = sp.zeros(2, n)
        cols = [self.rod_dof] if self.opts.s2 == "rod" else [i for i, v in enumerate(self.s2_row) if v != 0]
        for i in cols:
            sg = sp.nsimplify(np.sign(self.s2_row[i]))
            S2[0, i] = sg * C2
            S2[1, i] = sg * C5
        S3 = sp.diag(C1, C4)
        S4 = sp.Matrix([C3, C6])
        defs = {
            C1: 2 * beta / (Z11 * V) if self.opts.c1 == "5.24" else 2 * beta / (V * Z21),
            C2: -2 * beta * Ap / V,
            C3: -2 * beta / V * Z12 / Z11 * QU,
            C4: 2 * beta / (V * T11 * Z21),
            C5: -2 * beta / V * Ap / T11,
            C6: -T12 / T11 * dQU - 2 * beta / V * Z22 / (T11 * Z21) * QU,
        }
        Tm = sp.Matrix(2, 2, sp.symbols("T11 T12 T21 T22"))
        zdefs = {Z11: Tm[0, 0] / Tm[1, 0], Z12: -Tm.det() / Tm[1, 0], Z21: 1 / Tm[1, 0], Z22: -Tm[1, 1] / Tm[1, 0]}
        return {"S1": S1, "S2": S2, "S3": S3, "S4": S4}, defs, zdefs


def _port(model, spec, key):
    if not isinstance(spec, str) or spec.count(".") != 1:
        raise model.error(f"[analysis.thesis_form] {key} must be 'component.port', got {spec!r}")
    c, p = spec.split(".")
    if c not in model.components or p not in model.components[c].ports:
        raise model.error(f"[analysis.thesis_form] {key}: no port {spec!r} in the model")
    return c, p


def thesis_form(path, opts: ThesisOptions | None = None, *, inputs: dict | None = None, use_cache=True) -> ThesisForm:
    """Build the thesis-form provider of a model (file path or loaded Model; its ``[analysis.thesis_form]``
    table) at the operating inputs ``inputs`` (``{name: SI value}``; those the analysed circuit declares)."""
    from hpsnet.core import cache
    from hpsnet.assembly.frequency import compile_network
    from hpsnet.model.inputs import declared
    from hpsnet.model.model import as_model
    from hpsnet.assembly.system import mechanical

    opts = opts or ThesisOptions()
    opts.check()
    model = as_model(path)
    cfg = (model.raw.get("analysis") or {}).get("thesis_form")
    if not isinstance(cfg, dict):
        raise model.error("the thesis form needs an [analysis.thesis_form] table naming upstream, downstream, rod, housing, "
                          "volume, piston_area and bulk_modulus (see steering/thesis.py); use --form network otherwise")
    cU, pU = _port(model, cfg.get("upstream"), "upstream")
    cD, pD = _port(model, cfg.get("downstream"), "downstream")
    crod, prod = _port(model, cfg.get("rod"), "rod")
    chou, phou = _port(model, cfg.get("housing"), "housing")
    for key in ("volume", "piston_area", "bulk_modulus"):
        if cfg.get(key) not in model.symbols:
            raise model.error(f"[analysis.thesis_form] {key} = {cfg.get(key)!r} is not a parameter of the model; "
                              f"parameters: {', '.join(model.symbols)}")
    mech = mechanical(model, use_cache=use_cache)
    full = model
    red = cfg.get("reduction")
    if red:
        from hpsnet.model.model import reduced

        model = reduced(model, red)
    chain = cache.cached(model, "thesis-chain", lambda: compile_network(model, "hydraulic", exclude=(cU, cD), eliminate=False),
                         use_cache=use_cache)
    chain.file = full.file
    chain.values = np.array([model.symbols[n] for n in chain.names], float)
    keep = declared(model)
    chain.inputs = {k: v for k, v in (inputs or {}).items() if v is not None and k in keep}
    chain.set_operating_point()
    nU, nD = model.port_node[(cU, pU)], model.port_node[(cD, pD)]
    try:
        iU, iD = chain.unknowns.index(nU), chain.unknowns.index(nD)
        rowU, rowD = chain.rows.index(f"node {nU}"), chain.rows.index(f"node {nD}")
    except ValueError:
        raise model.error(f"the chain between {cU}.{pU} and {cD}.{pD} has no free pressure at a terminal "
                          "(is a terminal tied to the tank?)") from None
    # S1 / S2 from the cylinder: the DOFs of its rod and housing ports, A_p from the parameter
    Ap = model.symbols[cfg["piston_area"]]
    dof_of = _dof_map(model, mech)
    drod, dhou = dof_of.get(model.port_node[(crod, prod)]), dof_of.get(model.port_node[(chou, phou)])
    if drod is None:
        raise model.error(f"[analysis.thesis_form] rod port {crod}.{prod} is not on a DOF")
    n = len(mech.dofs)
    s1 = np.zeros(n)
    s2 = np.zeros(n)
    s1[drod] += Ap          # +A_p·P_D on the rod (rack)
    s2[drod] += Ap          # chamber flow per rod velocity
    if dhou is not None:
        s1[dhou] -= Ap
        s2[dhou] -= Ap
    p = mech.param_vector()
    names = list(mech.names)
    missing = [n for n in chain.names if n not in names]
    if missing:
        raise model.error(f"internal: chain parameters {missing} are not model parameters")
    chain_idx = np.array([names.index(n) for n in chain.names], dtype=int)
    return ThesisForm(full.file, list(mech.dofs), names, p.copy(), mech, chain, iU, iD, rowU, rowD, s1, s2, drod,
                      names.index(cfg["volume"]), names.index(cfg["piston_area"]), names.index(cfg["bulk_modulus"]),
                      chain_idx, opts)


def _dof_map(model, mech) -> dict:
    """node id -> DOF index, for nodes that are DOFs themselves (named after their inertia)."""
    out = {}
    for nid, members in model.nodes.items():
        for c, port in members:
            comp = model.components[c]
            name = f"{c}.{port}" if port in comp.internal else c
            if name in mech.dofs:
                out[nid] = mech.dofs.index(name)
    return out


# --------------------------------------------------------------------------- the plugin form
def options_from(options) -> ThesisOptions:
    """ThesisOptions from ``options``: None (defaults), ThesisOptions, a dict of its fields, or the parsed
    command line (``--s1``, ``--s2``, ``--c1``, ``--no-pu-row``: :func:`hpsnet.steering.cli.form_arguments`)."""
    if options is None:
        return ThesisOptions()
    if isinstance(options, ThesisOptions):
        return options
    if isinstance(options, dict):
        return ThesisOptions(**options)
    d = ThesisOptions()
    return ThesisOptions(s1=getattr(options, "s1", d.s1), s2=getattr(options, "s2", d.s2), c1=getattr(options, "c1", d.c1),
                         pu_row=not getattr(options, "no_pu_row", not d.pu_row))


def form(model, *, subsystem="coupled", inputs=None, options=None, use_cache=True, reduction=None) -> ThesisForm:
    """The ``thesis`` form of :func:`hpsnet.assembly.characteristic.provider` (``hpsnet roots --form thesis``)."""
    if reduction:
        raise ModelError("the thesis form applies the reduction named in [analysis.thesis_form]; --reduce is for the network form")
    if subsystem == "hydraulic":
        raise ModelError("the thesis form is the coupled system; for the hydraulic subsystem use --form network --subsystem hydraulic",
                         file=getattr(model, "file", None))
    return thesis_form(model, options_from(options), inputs=inputs, use_cache=use_cache)
