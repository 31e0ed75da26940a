"""Hydraulic components: pressure p [Pa] across, volume flow q [m³/s] through.

Flows are positive INTO the component at each port.  Fluid properties
(``density``, ``bulk_modulus``, ``kinematic_viscosity``) come from the model's
``[fluid]`` table unless a component gives them.

Time domain (``equations``): the nonlinear network (turbulent orifices,
compressible volumes, lumped pipe segments).  Frequency domain
(``frequency``, where defined): exact small-signal forms used by linear
analyses instead of linearising ``equations`` (the distributed pipe).

Reference: thesis eqs 2.2-2.7 (line impedances), 3.15 (pump), 3.20-3.27
(valve, cylinder), 5.2-5.16 (frequency-domain hydraulic subsystem); the
SPEC §6 slips are noted where they matter.  The relief valve and the regulated
pump (issue 19) give their provenance in their docstrings.
"""
from hpsnet.model.component import Component, Option, Param
from hpsnet.core.ports import HYD, ROT, TRANS

from . import _partial

_FLUID = {
    "density": Param("kg/m^3", positive=True, fluid="density", doc="fluid density"),
    "bulk_modulus": Param("Pa", positive=True, fluid="bulk_modulus", doc="fluid bulk modulus"),
    "kinematic_viscosity": Param("m^2/s", positive=True, fluid="kinematic_viscosity", doc="fluid kinematic viscosity"),
}


def _fluid(*names):
    return {n: _FLUID[n] for n in names}


def equivalent_bulk_modulus(beta, r_i, r_o, E, nu):
    """Equivalent bulk modulus of fluid in an elastic thick-walled tube (numbers or sympy).

    1/β_e = 1/β + (2/E)·((r_o² + r_i²)/(r_o² − r_i²) + ν)

    (Lamé: radial wall displacement of a thick cylinder under internal
    pressure with axial stress of a closed end neglected, ν the wall's
    Poisson ratio).  Thin-wall limit e = r_o − r_i ≪ r_i: (r_o²+r_i²)/(r_o²−r_i²)
    → r_i/e, so 1/β_e → 1/β + d/(e·E) (+ 2ν/E, negligible), the classical
    Korteweg formula with d = 2 r_i.
    """
    k = (r_o ** 2 + r_i ** 2) / (r_o ** 2 - r_i ** 2) + nu
    return 1 / (1 / beta + 2 * k / E)


def orifice_flow(sym, Cd, A, dp, rho, p_t):
    """Turbulent orifice q = Cd·A·sqrt(2Δp/ρ) (eq 3.20), regularised near Δp = 0.

    q = Cd·A·sqrt(2/ρ)·Δp/(Δp² + p_t²)^(1/4): smooth and odd in Δp; equals the
    turbulent law to a relative error (p_t/Δp)²/4 for |Δp| ≫ p_t and becomes a
    laminar (linear) law q = Cd·A·sqrt(2/ρ)·Δp/sqrt(p_t) for |Δp| ≪ p_t.  Its
    small-signal conductance at a mean drop Δp̄ ≫ p_t is q̄/(2Δp̄), i.e. the
    thesis's linearised resistance 2Δp̄/q̄ (eq 5.9, with Δp̄ the mean pressure
    *drop*: SPEC slip 3).
    """
    return Cd * A * sym.sqrt(2 / rho) * dp / (dp ** 2 + p_t ** 2) ** sym.Rational(1, 4)


class Pipe(Component):
    """Hydraulic line (steel tube or hose) with fluid compressibility and wall elasticity.

    Per-unit-length line constants (thesis eqs 2.2-2.4 divided by the length --
    SPEC slip 1: only per-unit-length quantities make eq 2.7 consistent):
    A = π r_i², R' = 8μ/(π r_i⁴) (laminar, μ = ρν), L' = ρ/A, C' = A/β_e with the
    equivalent bulk modulus of :func:`equivalent_bulk_modulus`.

    Frequency domain: the exact distributed transfer matrix (eq 2.7 with
    per-unit-length constants), γ² = C's(L's + R'),

        [p_b; −q_b] = [[cosh γl, −(L's+R')·sinh(γl)/γ], [−C's·sinh(γl)/γ, cosh γl]]·[p_a; q_a]

    written with z = (γl)² as cosh γl = cosh√z and sinh(γl)/γ = l·sinh√z/√z,
    both entire in s (no branch cut), det = 1.  It is stated with one
    internal unknown, the inflow q_a, so that every entry of the network
    matrix is entire.

    Time domain: ``n_segments`` lumped π-segments (series R'l/n, L'l/n; shunt
    C'l/n split half/half at the segment ends): internal unknowns are the
    segment flows q_1..q_n and the interior pressures p_1..p_{n-1}.  Its
    linearised response converges to the exact matrix as n grows (second
    order in 1/n).
    """

    summary = "hydraulic line: exact distributed model (frequency), n lumped segments (time)"
    ports = {"a": HYD, "b": HYD}
    parameters = {
        "length": Param("m", positive=True, doc="line length"),
        "inner_radius": Param("m", positive=True, doc="inner radius r_i"),
        "wall_thickness": Param("m", positive=True, doc="wall thickness r_o − r_i"),
        "wall_modulus": Param("Pa", positive=True, doc="Young's modulus of the wall (steel 2.1e11 Pa)"),
        "wall_poisson": Param("", default=0.3, nonnegative=True, doc="Poisson ratio of the wall"),
        "n_segments": Param("", default=8, positive=True, doc="number of lumped segments (time domain only)"),
        **_fluid("density", "bulk_modulus", "kinematic_viscosity"),
    }

    @classmethod
    def validate(cls, values):
        out = []
        n = values.get("n_segments")
        if n is not None and (n != int(n) or n < 1):
            out.append(("n_segments", f"must be a whole number >= 1, got {n:g}"))
        nu = values.get("wall_poisson")
        if nu is not None and nu > 0.5:
            out.append(("wall_poisson", f"must not exceed 0.5, got {nu:g}"))
        return out

    # -- line constants ------------------------------------------------------------
    def line_constants(self, sym):
        """(R', L', C') per unit length, as expressions of the parameters."""
        r = self.inner_radius
        A = sym.pi * r ** 2
        mu = self.density * self.kinematic_viscosity
        beta_e = equivalent_bulk_modulus(self.bulk_modulus, r, r + self.wall_thickness, self.wall_modulus, self.wall_poisson)
        return 8 * mu / (sym.pi * r ** 4), self.density / A, A / beta_e

    def frequency(self, eq):
        Rp, Lp, Cp = self.line_constants(eq.sym)
        s, l = eq.s, self.length
        zs = Lp * s + Rp                     # series impedance per length
        ys = Cp * s                          # shunt admittance per length
        z = ys * zs * l ** 2                 # (γ l)²
        ch = eq.cosh_sqrt(z)
        sh = l * eq.sinhc_sqrt(z)            # sinh(γl)/γ
        pa, pb = eq.x("a"), eq.x("b")
        qa = eq.variable("q_a")
        eq.flow("a", qa)
        eq.flow("b", ys * sh * pa - ch * qa)          # q_b = −(−C's·sinh/γ·p_a + cosh·q_a)
        eq.residual(pb - ch * pa + zs * sh * qa)      # p_b = cosh·p_a − Z·sinh/γ·q_a

    def equations(self, eq):
        Rp, Lp, Cp = self.line_constants(eq.sym)
        n = int(self.values.get("n_segments") or 8)
        dl = self.length / n
        Rs, Ls, Cs = Rp * dl, Lp * dl, Cp * dl
        p = [eq.x("a")] + [eq.variable(f"p{k}") for k in range(1, n)] + [eq.x("b")]
        q = [None] + [eq.variable(f"q{k}") for k in range(1, n + 1)]
        for k in range(1, n + 1):
            eq.residual(Ls * eq.der(q[k]) + Rs * q[k] - (p[k - 1] - p[k]))
        for k in range(1, n):
            eq.residual(Cs * eq.der(p[k]) - (q[k] - q[k + 1]))
        eq.flow("a", q[1] + Cs / 2 * eq.v("a"))
        eq.flow("b", -q[n] + Cs / 2 * eq.v("b"))


class Pump(Component):
    """Positive-displacement (vane) pump delivering a mean flow Q̄ into ``out``.

    The mean flow is ``flow`` (a fixed delivered flow, the thesis's Q_pump), or -- a regulated
    pump, ``displacement`` and ``flow_limit`` instead -- the integrated flow-control valve's
    characteristic: the geometric flow q_g = displacement·n (n = ``speed_rpm``/60 rev/s) held at
    ``flow_limit`` once it exceeds it, as a smooth min

        Q̄ = q_g·(1 + (q_g/flow_limit)^p)^(−1/p),   p = ``sharpness`` (default 8)

    (the p-norm of the two; analytic for q_g ≥ 0 and exactly 0 at n = 0; relative error
    against the sharp min(q_g, flow_limit) below (q_g/flow_limit)^p/p under the corner speed and
    (flow_limit/q_g)^p/p above it: 8e-5 at 0.4× and 2e-6 at 4× the corner speed for p = 8;
    2^(−1/p) = 0.917 at the corner).  The by-passed excess goes back to the inlet inside the
    pump and does not appear in the network.  A vane pump's flow-control valve holds about
    6-10 L/min above ~1000 rpm (shop-manual figures: Ford 3.0 L 9.8 L/min at 1500 rpm).

    Time domain: q_out = Q̄·(1 + α·sin(2π·N_v·n/60·t)), the fundamental of the vane ripple at
    vanes × speed (thesis 3.15 states the ripple as a pressure ripple α·P̄ of the mean pressure;
    for a flow-source pump the delivered flow carries it -- documented modelling choice).  At
    speed 0 a regulated pump delivers nothing and has no ripple (a stalled engine: manual
    steering).  The inlet is not modelled (suction from the tank is implicit).

    Small-signal boundary (``boundary`` option): ``"flow"`` -- an ideal flow
    source, Q_U = 0 in free vibration (the state form 5.19-5.31 and the
    physically right choice for a vane pump, SPEC slip 5); ``"pressure"`` --
    P_U = 0, the boundary used to print Table 5.1 (eq 5.16).  The operating
    point is always flow-driven.
    """

    summary = "pump: mean flow (fixed, or displacement*speed regulated to flow_limit) with vane ripple"
    ports = {"out": HYD}
    parameters = {
        "flow": Param("m^3/s", default=0.0, positive=True, doc="mean delivered flow (instead of displacement and flow_limit)"),
        "displacement": Param("m^3", default=0.0, positive=True, doc="geometric displacement per revolution (regulated pump)"),
        "flow_limit": Param("m^3/s", default=0.0, positive=True, doc="flow-control valve setting (regulated pump)"),
        "sharpness": Param("", default=8, positive=True, doc="exponent p of the smooth min of displacement*speed and flow_limit"),
        "ripple": Param("", default=0.017, nonnegative=True, doc="ripple coefficient α (thesis 1.7 %)"),
        "vanes": Param("", default=10, positive=True, doc="number of vanes N_v"),
        "speed_rpm": Param("rpm", default=1000.0, nonnegative=True, doc="pump speed"),
    }
    options = {"boundary": Option(("flow", "pressure"), "flow", "small-signal boundary: flow source (Q_U = 0) or pressure source (P_U = 0)")}

    @classmethod
    def validate(cls, values):
        a = values.get("ripple")
        if a is not None and a >= 1:
            return [("ripple", f"a ripple coefficient >= 1 ({a:g}) makes the pump flow negative")]
        p = values.get("sharpness")
        if p is not None and p < 1:
            return [("sharpness", f"the smooth min's exponent must be >= 1 (a C1 flow at zero speed), got {p:g}")]
        flow, disp, lim = (values.get(k) or 0.0 for k in ("flow", "displacement", "flow_limit"))
        if flow > 0 and (disp > 0 or lim > 0):
            return [("displacement" if disp > 0 else "flow_limit",
                     "give either flow (a fixed delivered flow) or displacement and flow_limit (a regulated pump), not both")]
        if flow <= 0 and not (disp > 0 and lim > 0):
            missing = "flow_limit" if disp > 0 else ("displacement" if lim > 0 else "flow")
            return [(missing, "give the delivered flow, or displacement and flow_limit (a regulated pump)")]
        return []

    @property
    def regulated(self) -> bool:
        return (self.values.get("flow") or 0.0) <= 0

    def mean_flow(self):
        """Q̄ in the parameters (the regulated pump's smooth min, or ``flow``)."""
        if not self.regulated:
            return self.flow
        q_g = self.displacement * self.speed_rpm / 60
        p = self.sharpness
        return q_g * (1 + (q_g / self.flow_limit) ** p) ** (-1 / p)

    def equations(self, eq):
        w = 2 * eq.sym.pi * self.vanes * self.speed_rpm / 60
        eq.flow("out", -self.mean_flow() * (1 + self.ripple * eq.sym.sin(w * eq.t)))

    def frequency(self, eq):
        if self.boundary == "pressure":
            q = eq.variable("q")
            eq.flow("out", q)
            eq.residual(eq.x("out"))
        # flow source: no small-signal flow (Q_U = 0): nothing to add

    def check_operating(self, op):
        """``op``: callable evaluating an expression at the operating point.  A regulated pump at
        speed 0 delivers nothing: a valid operating point (all pressures at the tank's)."""
        q = op(self.mean_flow())
        if q < 0 or (q == 0 and not self.regulated):
            return f"negative (or zero) flow through the pump: {q:g} m^3/s"
        return None


class Tank(Component):
    """Reservoir: p = 0 (gauge); the flow into it is an internal unknown (reaction)."""

    summary = "tank / reservoir, p = 0"
    ports = {"port": HYD}

    def equations(self, eq):
        q = eq.variable("q")
        eq.flow("port", q)
        eq.residual(eq.x("port"))


class Orifice(_partial.PartialCompliant):
    """Fixed turbulent orifice a → b: q = Cd·A·sqrt(2Δp/ρ), regularised (:func:`orifice_flow`).

    Small-signal: a resistance 2Δp̄/q̄ at the operating point (eq 5.9).
    """

    summary = "turbulent orifice (regularised near Δp = 0)"
    ports = {"a": HYD, "b": HYD}
    parameters = {
        "area": Param("m^2", positive=True, doc="orifice area"),
        "Cd": Param("", default=0.7, positive=True, doc="discharge coefficient (thesis 0.7)"),
        "p_transition": Param("Pa", default=1000.0, positive=True, doc="laminar/turbulent blend pressure"),
        **_fluid("density"),
    }

    def law(self, eq):
        return orifice_flow(eq.sym, self.Cd, self.area, self.dx(eq), self.density, self.p_transition)


def relief_opening(sym, dp, p_crack, p_range):
    """Opened fraction of a relief valve against its pressure drop: 0 up to ``p_crack``, 1 from
    ``p_crack + p_range``, the smoothstep 3ξ² − 2ξ³ of ξ = (Δp − p_crack)/p_range between
    (C¹: no kink where the valve cracks or where it is fully open).  Exactly 0, with a zero
    derivative, when closed: a linearisation there sees no branch."""
    xi = (dp - p_crack) / p_range
    return sym.Piecewise((0, xi <= 0), (xi ** 2 * (3 - 2 * xi), xi < 1), (1, True))


class ReliefValve(Component):
    """Pressure-relief valve a → b: a turbulent orifice (:func:`orifice_flow`) whose area opens with
    the pressure drop Δp = p_a − p_b, A = area_max·x, x = :func:`relief_opening` (0 below p_crack,
    1 above p_crack + p_range, C¹ between).  Its steady pressure at a flow q through it is the
    orifice law solved for Δp at the opened area (fully open: Δp = ρ/2·(q/(Cd·area_max))²).

    ``tau > 0``: the spool lags, τ·ẋ = x_static(Δp) − x (a first-order spool, its opening an
    internal state ``x``); ``tau = 0``: static, x = x_static(Δp).  No flow from b to a (closed
    for Δp ≤ p_crack).

    Small-signal (linearised at the operating point like every component without
    ``frequency``): its conductance ∂q/∂Δp there -- with the opening's slope when it is cracked
    -- or, closed, nothing (exact zero: no branch).  :meth:`linear_note` says which.

    Provenance: the static relief valve of Simscape Fluids' *Pressure Relief Valve (IL)* (an
    orifice whose area follows the normalised pressure (Δp − p_set)/(p_max − p_set) -- here with a
    C¹ smoothstep for its linear ramp and end smoothing) and of the Modelica Hydraulic library's
    ``Valves.PressureControl.PressureReliefValve`` (pMin, pMax, AMax, Cd and a first-order spool
    time constant t1); HPS pumps relieve at 7.8-10.2 MPa (shop-manual figures, issue 19).
    """

    summary = "pressure-relief valve: orifice opening C1 from p_crack to p_crack + p_range (optional spool lag)"
    ports = {"a": HYD, "b": HYD}
    parameters = {
        "p_crack": Param("Pa", positive=True, doc="cracking pressure drop (area 0 up to it)"),
        "p_range": Param("Pa", positive=True, doc="pressure rise from cracking to fully open"),
        "area_max": Param("m^2", positive=True, doc="fully open area"),
        "Cd": Param("", default=0.7, positive=True, doc="discharge coefficient"),
        "tau": Param("s", default=0.0, nonnegative=True, doc="spool time constant (0: static)"),
        "p_transition": Param("Pa", default=1000.0, positive=True, doc="laminar/turbulent blend pressure"),
        **_fluid("density"),
    }

    def opening(self, sym, dp):
        """The static opened fraction at the drop ``dp``."""
        return relief_opening(sym, dp, self.p_crack, self.p_range)

    def equations(self, eq):
        dp = eq.x("a") - eq.x("b")
        x = self.opening(eq.sym, dp)
        if (self.values.get("tau") or 0.0) > 0:
            xs = x
            x = eq.variable("x")
            eq.residual(self.tau * eq.der(x) - (xs - x))
        q = orifice_flow(eq.sym, self.Cd, self.area_max * x, dp, self.density, self.p_transition)
        eq.flow("a", q)
        eq.flow("b", -q)

    def linear_note(self, at):
        """Open or closed at the linearisation point (``at.x``: hydraulic pressures there, or None)."""
        pa, pb = at.x("a"), at.x("b")
        if pa is None or pb is None:
            return None
        v = self.values
        dp = pa - pb
        if dp <= v["p_crack"]:
            return f"closed at the operating point (drop {dp:.4g} Pa <= p_crack {v['p_crack']:.4g} Pa): no small-signal branch"
        xi = min((dp - v["p_crack"]) / v["p_range"], 1.0)
        frac = xi * xi * (3 - 2 * xi)
        return (f"open {100 * frac:.3g} % at the operating point (drop {dp:.4g} Pa): linear analyses take its conductance "
                "there" + (" (with the opening's slope)" if frac < 1 else ""))


class Volume(Component):
    """Compressible fluid volume: q = (V/β)·ṗ."""

    summary = "fluid volume (capacitance V/β)"
    ports = {"port": HYD}
    parameters = {"V": Param("m^3", positive=True, doc="volume"), **_fluid("bulk_modulus")}

    def equations(self, eq):
        eq.flow("port", self.V / self.bulk_modulus * eq.v("port"))


def _smooth_max0(sym, x, w):
    """max(x, 0) smoothed over a width w: (x + sqrt(x² + w²))/2 (analytic, error ≤ w/2)."""
    return (x + sym.sqrt(x ** 2 + w ** 2)) / 2


def _closing_area(sym, phi, B1, B2, W1, W2, R, phi_key, a_min, phi_smooth):
    """Eq 3.27: the closing orifice's area against the twist φ (spool − sleeve).

    A(φ) = B1·W1 + (B2 − Rφ)·W2 for φ ≤ φ_key, then it decreases with slope R·W1:
    A(φ) = A(φ_key) − R·(φ − φ_key)·W1 (this is eq 3.27's (B1 + B2 − Rφ)·W1 when
    φ_key = B2/R, the angle at which the long edge closes; anchoring the second
    branch at A(φ_key) keeps the curve continuous for any φ_key), never below
    the leakage area ``a_min``.  The opening orifices have A(−φ).

    Written without branches, A = a2 + R·(W2 − W1)·max(φ_key − φ, 0) and
    max(A, a_min), each max smoothed (:func:`_smooth_max0`) over φ_smooth and
    a_min: the curves are analytic, so Newton and the small-signal
    linearisation see no kink (the corner is rounded over ±φ_smooth).
    """
    a2 = B1 * W1 + (B2 - R * phi_key) * W2 - R * (phi - phi_key) * W1
    a = a2 + R * (W2 - W1) * _smooth_max0(sym, phi_key - phi, phi_smooth)
    return a_min + _smooth_max0(sym, a - a_min, a_min)


class OpenCentreValve(Component):
    """Four-way open-centre rotary valve (thesis 3.21-3.24, 3.27).

    Four turbulent orifices (regularised like :class:`Orifice`): P→A and B→T
    open (area A(−φ)), P→B and A→T close (area A(φ)) as the twist
    φ = x(spool) − x(sleeve) grows; q1 = P→A, q2 = P→B, q3 = B→T, q4 = A→T
    (Q_s = q1 + q2, Q_L = q1 − q4, eqs 3.21-3.22).  At φ = 0 all four have the
    neutral area B1·W1 + B2·W2 (open centre).  The rotational ports sense the
    twist and carry no torque (the reaction torque of the flow is neglected,
    as in the thesis).

    Small-signal (linearised at the operating point): the four orifice
    conductances q̄/(2Δp̄) and, with ``flow_gain = true`` (default), the flow
    gains ∂q/∂φ that couple the valve to the torsion-bar twist.  The thesis's
    frequency-domain model keeps the valve impedance constant (eq 5.13 and the
    remark after it): ``flow_gain = false`` reproduces that.
    """

    summary = "four-way open-centre rotary valve (eq 3.27 area curves)"
    ports = {"P": HYD, "T": HYD, "A": HYD, "B": HYD, "spool": ROT, "sleeve": ROT}
    operating_inputs = {"twist": ("spool", "sleeve")}
    parameters = {
        "Cd": Param("", default=0.7, positive=True, doc="discharge coefficient (thesis Table 4.1: 0.7)"),
        "B1": Param("m", nonnegative=True, doc="short-edge opening (eq 3.27)"),
        "B2": Param("m", nonnegative=True, doc="long-edge opening (eq 3.27)"),
        "W1": Param("m", nonnegative=True, doc="short-edge width (eq 3.27)"),
        "W2": Param("m", nonnegative=True, doc="long-edge width (eq 3.27)"),
        "R": Param("m", positive=True, doc="spool radius"),
        "phi_key": Param("rad", nonnegative=True, doc="twist at which the long edge closes (= B2/R for eq 3.27)"),
        "area_min": Param("m^2", default=1e-9, positive=True, doc="leakage area (lower bound)"),
        "phi_smooth": Param("rad", default=1e-4, positive=True, doc="rounding of the area curves' corner at phi_key"),
        "p_transition": Param("Pa", default=1000.0, positive=True, doc="laminar/turbulent blend pressure"),
        **_fluid("density"),
    }
    options = {"flow_gain": Option((True, False), True, "include ∂q/∂φ in the small-signal model (thesis: false)")}

    @classmethod
    def validate(cls, values):
        if values.get("B1", 1) * values.get("W1", 1) + values.get("B2", 1) * values.get("W2", 1) <= 0:
            return [("B1", "the neutral area B1·W1 + B2·W2 is zero: the valve is not open-centre")]
        return []

    def areas(self, sym, phi):
        args = (self.B1, self.B2, self.W1, self.W2, self.R, self.phi_key, self.area_min, self.phi_smooth)
        return _closing_area(sym, -phi, *args), _closing_area(sym, phi, *args)   # (opening, closing)

    def equations(self, eq):
        sym = eq.sym
        phi = eq.x("spool") - eq.x("sleeve")
        if not self.flow_gain:
            phi = eq.frozen(phi)
        a_open, a_close = self.areas(sym, phi)
        pP, pT, pA, pB = eq.x("P"), eq.x("T"), eq.x("A"), eq.x("B")

        def orf(a, dp):
            return orifice_flow(sym, self.Cd, a, dp, self.density, self.p_transition)

        q1, q2, q3, q4 = orf(a_open, pP - pA), orf(a_close, pP - pB), orf(a_open, pB - pT), orf(a_close, pA - pT)
        eq.flow("P", q1 + q2)
        eq.flow("A", -q1 + q4)
        eq.flow("B", -q2 + q3)
        eq.flow("T", -q3 - q4)



class SpeedSensitiveValve(OpenCentreValve):
    """Speed-sensitive four-way open-centre rotary valve (thesis 6.3, the VARIATRONIC valve; Fig 6.10).

    :class:`OpenCentreValve` with the orifice areas from a 2-D lookup table instead of eq 3.27:
    ``area`` is the CLOSING orifice's area A(φ, v) against the twist φ = x(spool) − x(sleeve) [rad]
    and the vehicle speed v [m/s] (the parameter ``vehicle_speed``, normally a model parameter), and
    the opening orifices have A(−φ, v) -- the same open/closing orifice logic as eq 3.27, so the
    valve is symmetric and at φ = 0 all four orifices have the neutral area A(0, v).  Everything
    else (the four regularised turbulent orifices, the flow-gain option, the ports) is the parent's.

    Fig 6.10's shape is the table's business: the area falls with the twist at every speed and, at a
    given twist, is smaller at a lower speed (more pressure at parking).  Keep A(0, v) independent
    of v if the on-centre pressure is not to change with speed (``models/hps_speed_sensitive.toml``
    does).  The areas are bounded below by ``area_min`` (a leakage area, smoothly, like the parent),
    so a table that reaches zero still gives a solvable network.  The vehicle speed enters the time
    domain and the linearisations as a parameter (constant in a run); the table's analytic partial
    derivatives give the flow gains ∂q/∂φ and the sensitivities to ``vehicle_speed``.
    """

    summary = "speed-sensitive open-centre rotary valve: orifice areas from a table of twist and vehicle speed (thesis 6.3)"
    parameters = {
        "Cd": Param("", default=0.7, positive=True, doc="discharge coefficient (thesis Table 4.1: 0.7)"),
        "area": Param("m^2", nonnegative=True, table=("rad", "m/s"),
                      doc="closing orifice area A(twist, vehicle speed); the opening orifices have A(-twist, speed)"),
        "vehicle_speed": Param("m/s", nonnegative=True, doc="vehicle speed (the table's second argument)"),
        "area_min": Param("m^2", default=1e-9, positive=True, doc="leakage area (lower bound of every orifice)"),
        "p_transition": Param("Pa", default=1000.0, positive=True, doc="laminar/turbulent blend pressure"),
        **_fluid("density"),
    }

    @classmethod
    def validate(cls, values):
        return []          # the table's bounds (nonnegative) are checked where it is read

    def areas(self, sym, phi):
        v, a_min = self.vehicle_speed, self.area_min

        def bounded(a):
            return a_min + _smooth_max0(sym, a - a_min, a_min)

        return bounded(self.area(-phi, v)), bounded(self.area(phi, v))     # (opening, closing)


class Cylinder(Component):
    """Double-rod power cylinder (thesis 3.25, 5.20).

    Chambers A and B with volumes V_A, V_B (``volume`` = total, each chamber
    V/2 -- capacitance V/(2β), as in 3.25/5.20 -- or ``volume_a``/``volume_b``):

        q_A = (V_A/β)·ṗ_A + A_p·(ẋ_rod − ẋ_housing)
        q_B = (V_B/β)·ṗ_B − A_p·(ẋ_rod − ẋ_housing)

    Force into the cylinder at ``rod`` −A_p(p_A − p_B), at ``housing``
    +A_p(p_A − p_B) (the boost force acts +on the rack, −on the housing).
    Power balance: p_A q_A + p_B q_B + F_rod ẋ_rod + F_housing ẋ_housing equals
    the rate of change of the stored compression energy (no loss, no leakage).
    """

    summary = "double-rod power cylinder (chambers A, B; rod and housing)"
    ports = {"A": HYD, "B": HYD, "rod": TRANS, "housing": TRANS}
    parameters = {
        "piston_area": Param("m^2", positive=True, doc="piston area A_p"),
        "volume": Param("m^3", default=0.0, nonnegative=True, doc="total chamber volume (each chamber V/2)"),
        "volume_a": Param("m^3", default=0.0, nonnegative=True, doc="chamber A volume (instead of volume)"),
        "volume_b": Param("m^3", default=0.0, nonnegative=True, doc="chamber B volume (instead of volume)"),
        **_fluid("bulk_modulus"),
    }

    @classmethod
    def validate(cls, values):
        v, va, vb = values.get("volume") or 0.0, values.get("volume_a") or 0.0, values.get("volume_b") or 0.0
        if v > 0 and (va > 0 or vb > 0):
            return [("volume", "give either volume or volume_a and volume_b, not both")]
        if v <= 0 and not (va > 0 and vb > 0):
            return [("volume", "give the total volume (> 0) or both volume_a and volume_b (> 0)")]
        return []

    def chamber_volumes(self):
        if (self.values.get("volume") or 0.0) > 0:
            return self.volume / 2, self.volume / 2
        return self.volume_a, self.volume_b

    def equations(self, eq):
        VA, VB = self.chamber_volumes()
        Ap, beta = self.piston_area, self.bulk_modulus
        vrel = eq.v("rod") - eq.v("housing")
        eq.flow("A", VA / beta * eq.v("A") + Ap * vrel)
        eq.flow("B", VB / beta * eq.v("B") - Ap * vrel)
        dp = eq.x("A") - eq.x("B")
        eq.flow("rod", -Ap * dp)
        eq.flow("housing", Ap * dp)
