"""Lookup tables (like Modelica's CombiTable1D/2D): 1-D and 2-D, with units, interpolation and
extrapolation, evaluated with analytic derivatives of any order.

A component declares a table parameter with ``Param(unit, table=(axis units...))``; the model
file gives it inline or as a CSV file next to the model (:func:`hpsnet.core.table_reading.from_spec`)::

    ratio = { x = [-0.06, 0.0, 0.06], y = [7.2e-3, 6.0e-3, 7.2e-3], x_unit = "m", unit = "m/rad",
              interpolation = "pchip", extrapolation = "hold" }
    ratio = { file = "tables/vr_rack.csv", x_unit = "mm", unit = "mm/deg" }
    area  = { x = [...], x2 = [...], y = [[...], ...], x_unit = "deg", x2_unit = "km/h", unit = "mm^2" }

A :class:`Table` holds the SI data and evaluates numerically (scalars: plain-float bisection and
Horner; arrays: numpy), for the generated code (:mod:`hpsnet.assembly.codegen`) and anyone else.

* 1-D interpolation: ``linear``, ``pchip`` (monotone C1), ``akima``, ``makima``, ``cubic``
  (not-a-knot spline): scipy's interpolators, held as their piecewise polynomials (``PPoly``), so
  a derivative of any order is the polynomial's.
* 2-D (a grid ``x`` × ``x2``): ``linear`` (bilinear), ``cubic`` (the tensor-product not-a-knot
  spline, = scipy's ``RectBivariateSpline(kx=ky=3, s=0)``) and
  ``pchip`` (bicubic Hermite patches whose node slopes are scipy's 1-D pchip slopes along each
  axis: monotone-preserving along the grid lines).  Partial derivatives of any order.
* extrapolation: ``hold`` (the end value, zero derivatives outside), ``linear`` (the tangent at
  the end) or ``error`` (a :class:`~hpsnet.core.errors.ModelError` naming the table and the value).
* 1-D: :meth:`Table.recip_integral` G(x) = ∫_0^x dξ/N(ξ) (Gauss–Legendre per segment, analytic
  outside the table) and :meth:`Table.recip_integral_inverse` G⁻¹ (safeguarded Newton), in
  :mod:`hpsnet.core.table_integral`.
* Reading a model file's table entry (inline or CSV, units converted): :mod:`hpsnet.core.table_reading`.

Tables register themselves by :attr:`Table.key` (name and content digest), the name by which
generated code calls them (``_tables[key]``); unpickling a table registers it too.  This module
imports neither sympy nor pint at import time (the cached path of the CLI needs neither); the
sympy side is :mod:`hpsnet.model.table_functions`.
"""
from __future__ import annotations

import hashlib
import math
from bisect import bisect_right

import numpy as np

from .errors import ModelError
from .table_integral import ReciprocalIntegral

INTERPOLATIONS_1D = ("linear", "pchip", "akima", "makima", "cubic")
INTERPOLATIONS_2D = ("linear", "cubic", "pchip")
EXTRAPOLATIONS = ("hold", "linear", "error")

#: every table loaded in this process, by key (generated code resolves its tables here when the
#: compiling caller gives none)
_REGISTRY: dict[str, "Table"] = {}


def registered(key: str) -> "Table | None":
    return _REGISTRY.get(key)


def register(table: "Table") -> "Table":
    _REGISTRY[table.key] = table
    return table


#: the latest evaluation outside a table with ``extrapolation = "error"`` (a solver that treats a
#: ValueError as "outside a function's domain, retry a smaller step" reports it when it gives up)
_LAST_RANGE_ERROR: list = []


def pop_range_error() -> "ModelError | None":
    """The latest out-of-range :class:`ModelError` of a table since the last call (and forget it)."""
    err = _LAST_RANGE_ERROR[-1] if _LAST_RANGE_ERROR else None
    _LAST_RANGE_ERROR.clear()
    return err


def fmt(v: float) -> str:
    """A table value in messages."""
    return f"{v:.6g}"


class Table(ReciprocalIntegral):
    """A 1-D table N(x) or a 2-D table N(x, x2), SI data.

    ``name``: how it is shown (``"gear.ratio"``); ``axes``: one or two strictly increasing 1-D
    arrays; ``values``: shape ``(len(x),)`` or ``(len(x), len(x2))``; ``axis_units``/``unit``: the
    SI unit strings (for messages); ``source``: where it came from (model file or CSV path).
    """

    def __init__(self, name: str, axes, values, *, interpolation: str = "linear", extrapolation: str = "hold",
                 axis_units=(), unit: str = "", source: str = "", where: str | None = None):
        self.name = name
        self.axes = [np.ascontiguousarray(a, dtype=float) for a in axes]
        self.values = np.ascontiguousarray(values, dtype=float)
        self.interpolation = interpolation
        self.extrapolation = extrapolation
        self.axis_units = tuple(axis_units) or ("",) * len(self.axes)
        self.unit = unit
        self.source = source
        self.where = where
        self._check()
        self.key = f"{name}#{self.digest()[:12]}"
        self._prep = None
        register(self)

    # ------------------------------------------------------------------ identity, pickling
    @property
    def ndim(self) -> int:
        return len(self.axes)

    def digest(self) -> str:
        h = hashlib.sha256()
        h.update(f"{self.name}\0{self.interpolation}\0{self.extrapolation}\0{self.ndim}\0".encode())
        for a in self.axes:
            h.update(a.tobytes())
            h.update(b"\0")
        h.update(np.asarray(self.values.shape, np.int64).tobytes())
        h.update(self.values.tobytes())
        return h.hexdigest()

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_prep"] = None
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)
        register(self)

    def __repr__(self) -> str:
        shape = "x".join(str(len(a)) for a in self.axes)
        return f"<Table {self.name} {shape} {self.interpolation}/{self.extrapolation}>"

    def error(self, message: str) -> ModelError:
        return ModelError(message, file=self.source or None, where=self.where or f"table {self.name}")

    # ------------------------------------------------------------------ checks
    def _check(self) -> None:
        axis_names = ("x", "x2")
        if self.ndim not in (1, 2):
            raise self.error("a table has one or two axes")
        for an, a in zip(axis_names, self.axes):
            if a.ndim != 1:
                raise self.error(f"axis {an} must be a list of numbers")
            if len(a) < 2:
                raise self.error(f"axis {an} needs at least 2 points, got {len(a)}")
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise self.error(f"axis {an}[{bad[0]}] = {float(a[bad[0]])!r} is not finite")
            dec = np.flatnonzero(np.diff(a) <= 0)
            if dec.size:
                i = int(dec[0])
                raise self.error(f"axis {an} must be strictly increasing: {an}[{i}] = {fmt(a[i])}, "
                                 f"{an}[{i + 1}] = {fmt(a[i + 1])}")
        want = tuple(len(a) for a in self.axes)
        if self.values.shape != want:
            if self.ndim == 1:
                raise self.error(f"sizes do not match: {len(self.axes[0])} x values, {self.values.size} y values")
            raise self.error(f"sizes do not match: y must have {want[0]} rows (len(x)) of {want[1]} values (len(x2)), "
                             f"got shape {'x'.join(str(d) for d in self.values.shape)}")
        bad = np.argwhere(~np.isfinite(self.values))
        if bad.size:
            idx = ", ".join(str(int(i)) for i in bad[0])
            raise self.error(f"y[{idx}] = {float(self.values[tuple(bad[0])])!r} is not finite")
        allowed = INTERPOLATIONS_1D if self.ndim == 1 else INTERPOLATIONS_2D
        if self.interpolation not in allowed:
            raise self.error(f"unknown interpolation {self.interpolation!r} for a {self.ndim}-D table; "
                             f"one of {', '.join(allowed)}")
        if self.extrapolation not in EXTRAPOLATIONS:
            raise self.error(f"unknown extrapolation {self.extrapolation!r}; one of {', '.join(EXTRAPOLATIONS)}")

    def check_bounds(self, *, positive: bool = False, nonnegative: bool = False) -> None:
        """The declared bounds on the table's values (at its points)."""
        v = self.values
        if positive and not (v > 0).all():
            i = tuple(int(k) for k in np.argwhere(~(v > 0))[0])
            raise self.error(f"must be positive: y[{', '.join(map(str, i))}] = {fmt(v[i])} {self.unit}")
        if nonnegative and not (v >= 0).all():
            i = tuple(int(k) for k in np.argwhere(~(v >= 0))[0])
            raise self.error(f"must not be negative: y[{', '.join(map(str, i))}] = {fmt(v[i])} {self.unit}")

    # ------------------------------------------------------------------ preparation
    def _prepared(self):
        if self._prep is None:
            self._prep = self._prepare_1d() if self.ndim == 1 else self._prepare_2d()
        return self._prep

    def _ppoly(self):
        from scipy import interpolate as si

        x, y = self.axes[0], self.values
        m = self.interpolation
        if m == "linear" or len(x) == 2:
            c = np.vstack([np.diff(y) / np.diff(x), y[:-1]])
            return si.PPoly(c, x)
        if m == "pchip":
            return si.PchipInterpolator(x, y, extrapolate=True)
        if m in ("akima", "makima"):
            return si.Akima1DInterpolator(x, y, method=m, extrapolate=True)
        return si.CubicSpline(x, y, extrapolate=True)       # cubic: not-a-knot

    def _prepare_1d(self):
        pp = self._ppoly()
        x = self.axes[0]
        # coefficient arrays per derivative order, highest power first, shape (K, n-1)
        coefs = [np.asarray(pp.c, float)]
        while coefs[-1].shape[0] > 1:
            c = coefs[-1]
            k = c.shape[0] - 1
            coefs.append(c[:-1] * np.arange(k, 0, -1)[:, None])
        return {"pp": pp, "x": x, "xl": x.tolist(), "coefs": coefs,
                "cl": [c.T.tolist() for c in coefs], "x0": float(x[0]), "xn": float(x[-1]), "nseg": len(x) - 1}

    # ------------------------------------------------------------------ 1-D evaluation
    def _poly1(self, prep, i: int, dx: float, nu: int) -> float:
        cl = prep["cl"]
        if nu >= len(cl):
            return 0.0
        acc = 0.0
        for c in cl[nu][i]:
            acc = acc * dx + c
        return acc

    def range_error(self, message: str) -> ModelError:
        """The error of an evaluation outside the table (``extrapolation = "error"``), remembered for
        :func:`pop_range_error`."""
        err = self.error(message)
        _LAST_RANGE_ERROR[:] = [err]
        return err

    def _outside(self, v, lo, hi, axis: int = 0):
        an = ("x", "x2")[axis]
        u = self.axis_units[axis] if axis < len(self.axis_units) else ""
        return self.range_error(f"{an} = {fmt(v)}{' ' + u if u else ''} is outside the table [{fmt(lo)}, {fmt(hi)}] "
                                f"(extrapolation = \"error\")")

    def _scalar1(self, x: float, nu: int) -> float:
        prep = self._prepared()
        x0, xn = prep["x0"], prep["xn"]
        if x < x0 or x > xn:
            ext = self.extrapolation
            if ext == "error":
                raise self._outside(x, x0, xn)
            end, i = (x0, 0) if x < x0 else (xn, prep["nseg"] - 1)
            dxe = end - prep["xl"][i]
            if ext == "hold":
                return self._poly1(prep, i, dxe, 0) if nu == 0 else 0.0
            if nu == 0:
                return self._poly1(prep, i, dxe, 0) + (x - end) * self._poly1(prep, i, dxe, 1)
            return self._poly1(prep, i, dxe, 1) if nu == 1 else 0.0
        if x != x:                                 # NaN
            return math.nan
        i = bisect_right(prep["xl"], x) - 1
        if i >= prep["nseg"]:
            i = prep["nseg"] - 1
        return self._poly1(prep, i, x - prep["xl"][i], nu)

    def _array1(self, x, nu: int):
        prep = self._prepared()
        x = np.asarray(x, dtype=float)
        x0, xn = prep["x0"], prep["xn"]
        lo, hi = x < x0, x > xn
        if self.extrapolation == "error" and (lo.any() or hi.any()):
            bad = x[lo | hi].flat[0]
            raise self._outside(float(bad), x0, xn)
        xc = np.clip(x, x0, xn)
        i = np.clip(np.searchsorted(prep["x"], xc, side="right") - 1, 0, prep["nseg"] - 1)
        dx = xc - prep["x"][i]

        def poly(n):
            if n >= len(prep["coefs"]):
                return np.zeros_like(xc)
            c = prep["coefs"][n]
            acc = np.zeros_like(xc)
            for row in c:
                acc = acc * dx + row[i]
            return acc

        out = poly(nu)
        if lo.any() or hi.any():
            out = np.array(out, dtype=float)
            outside = lo | hi
            if self.extrapolation == "hold":
                if nu > 0:
                    out[outside] = 0.0
            else:   # linear
                d1 = poly(1)
                if nu == 0:
                    out[outside] = out[outside] + (x[outside] - xc[outside]) * d1[outside]
                elif nu == 1:
                    out[outside] = d1[outside]
                else:
                    out[outside] = 0.0
        return out

    # ------------------------------------------------------------------ 2-D
    def _prepare_2d(self):
        from scipy import interpolate as si

        x, x2 = self.axes
        F = self.values
        m = self.interpolation
        if m == "linear":
            Fx = Fy = Fxy = np.zeros_like(F)
        else:
            cls = si.CubicSpline if m == "cubic" else si.PchipInterpolator

            def slopes(axis_pts, data, axis):
                if len(axis_pts) == 2:          # two points: the line
                    d = np.diff(data, axis=axis) / (axis_pts[1] - axis_pts[0])
                    return np.concatenate([d, d], axis=axis)
                return cls(axis_pts, data, axis=axis)(axis_pts, 1)

            Fx = slopes(x, F, 0)
            Fy = slopes(x2, F, 1)
            Fxy = slopes(x2, Fx, 1)
        A = np.stack([np.stack([F, Fy]), np.stack([Fx, Fxy])])      # A[row kind, col kind, i, j]
        return {"x": x, "x2": x2, "xl": x.tolist(), "x2l": x2.tolist(), "A": A,
                "Al": A.tolist(), "linear": m == "linear"}

    def _basis(self, prep, pts, ptsl, v, nu, axis, array: bool):
        """(cell index, basis weights [value i, value i+1, slope i, slope i+1]) at v (scalar or array)."""
        lo_v, hi_v = ptsl[0], ptsl[-1]
        n = len(ptsl) - 1
        linear = prep["linear"]
        ext = self.extrapolation
        if array:
            v = np.asarray(v, dtype=float)
            lo, hi = v < lo_v, v > hi_v
            if ext == "error" and (lo.any() or hi.any()):
                raise self._outside(float(v[lo | hi].flat[0]), lo_v, hi_v, axis)
            vc = np.clip(v, lo_v, hi_v)
            i = np.clip(np.searchsorted(pts, vc, side="right") - 1, 0, n - 1)
            h = pts[i + 1] - pts[i]
            s = (vc - pts[i]) / h
            B = _hermite(s, h, nu, linear, np)
            if lo.any() or hi.any():
                outside = lo | hi
                if ext == "hold":
                    if nu > 0:
                        for b in B:
                            b[outside] = 0.0
                else:
                    B1 = _hermite(s, h, 1, linear, np)
                    for b, b1 in zip(B, B1):
                        if nu == 0:
                            b[outside] = b[outside] + (v[outside] - vc[outside]) * b1[outside]
                        elif nu == 1:
                            b[outside] = b1[outside]
                        else:
                            b[outside] = 0.0
            return i, B
        # scalar
        if v < lo_v or v > hi_v:
            if ext == "error":
                raise self._outside(v, lo_v, hi_v, axis)
            end = lo_v if v < lo_v else hi_v
            i = 0 if v < lo_v else n - 1
            h = ptsl[i + 1] - ptsl[i]
            s = (end - ptsl[i]) / h
            if ext == "hold":
                return i, (_hermite_s(s, h, 0, linear) if nu == 0 else (0.0, 0.0, 0.0, 0.0))
            if nu >= 2:
                return i, (0.0, 0.0, 0.0, 0.0)
            b1 = _hermite_s(s, h, 1, linear)
            if nu == 1:
                return i, b1
            b0 = _hermite_s(s, h, 0, linear)
            return i, tuple(a + (v - end) * b for a, b in zip(b0, b1))
        i = bisect_right(ptsl, v) - 1
        if i >= n:
            i = n - 1
        h = ptsl[i + 1] - ptsl[i]
        return i, _hermite_s((v - ptsl[i]) / h, h, nu, linear)

    def _eval2(self, x, y, nux: int, nuy: int):
        prep = self._prepared()
        array = not (isinstance(x, (int, float)) and isinstance(y, (int, float)))
        if not array:
            x, y = float(x), float(y)
            if x != x or y != y:
                return math.nan
            i, bx = self._basis(prep, prep["x"], prep["xl"], x, nux, 0, False)
            j, by = self._basis(prep, prep["x2"], prep["x2l"], y, nuy, 1, False)
            A = prep["Al"]
            acc = 0.0
            for r in range(4):
                wr = bx[r]
                if wr == 0.0:
                    continue
                Ar = A[r >> 1]
                ii = i + (r & 1)
                for c in range(4):
                    wc = by[c]
                    if wc != 0.0:
                        acc += wr * wc * Ar[c >> 1][ii][j + (c & 1)]
            return acc
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        shape = x.shape
        x, y = x.ravel(), y.ravel()
        i, bx = self._basis(prep, prep["x"], prep["xl"], x, nux, 0, True)
        j, by = self._basis(prep, prep["x2"], prep["x2l"], y, nuy, 1, True)
        A = prep["A"]
        out = np.zeros(x.shape)
        for r in range(4):
            for c in range(4):
                out += bx[r] * by[c] * A[r >> 1, c >> 1, i + (r & 1), j + (c & 1)]
        return out.reshape(shape)

    def arrays(self, *, recip: bool = False) -> dict:
        """The prepared SI arrays the evaluation runs on, for a compiled evaluator
        (:mod:`hpsnet.analysis.numerics.rodas_compiled`).  1-D: ``x`` (breakpoints) and ``coefs``, the
        polynomial coefficients of every derivative order (highest power first, shape
        (K − nu, len(x) − 1)); with ``recip`` also the reciprocal integral's ``gl`` (Gauss-Legendre
        nodes and weights on [0, 1]), sub-grid ``sx``, its segments ``sseg`` and ``G`` there.
        2-D: ``x``, ``x2``, the Hermite patches ``A`` (2, 2, len(x), len(x2)) and ``linear``."""
        prep = self._prepared()
        if self.ndim == 2:
            return {"x": prep["x"], "x2": prep["x2"], "A": prep["A"], "linear": prep["linear"]}
        out = {"x": prep["x"], "coefs": prep["coefs"]}
        if recip:
            rp = self._recip_prep()
            out.update(gl=rp["gl"], sx=rp["sx"], sseg=rp["sseg"], G=rp["G"])
        return out

    # ------------------------------------------------------------------ public evaluation
    def __call__(self, *args, nu=None):
        """N(x) / N(x, x2) (scalars or arrays; SI); ``nu``: derivative order(s), e.g. 1 or (1, 0)."""
        if self.ndim == 1:
            (x,) = args
            return self.ev(x, 0 if nu is None else int(nu))
        x, y = args
        nux, nuy = (0, 0) if nu is None else nu
        return self.ev2(x, y, nux, nuy)

    def ev(self, x, nu: int = 0):
        """d^nu N / dx^nu at x (1-D), a float for a scalar, an array for an array."""
        if isinstance(x, (int, float)):
            return self._scalar1(float(x), nu)
        x = np.asarray(x)
        if np.iscomplexobj(x):
            x = x.real
        if x.ndim == 0:
            return self._scalar1(float(x), nu)
        return self._array1(x, nu)

    def ev2(self, x, y, nux: int = 0, nuy: int = 0):
        """∂^(nux+nuy) N / ∂x^nux ∂x2^nuy at (x, x2) (2-D)."""
        if isinstance(x, (int, float)) and isinstance(y, (int, float)):
            return self._eval2(float(x), float(y), nux, nuy)
        if np.iscomplexobj(x) or np.iscomplexobj(y):
            x, y = np.real(x), np.real(y)
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            x, y = float(x), float(y)
        return self._eval2(x, y, nux, nuy)


def _hermite_s(s: float, h: float, nu: int, linear: bool):
    """Weights (value left, value right, slope left, slope right) of the cubic Hermite cell basis
    (or the linear one) at local coordinate s ∈ [0, 1] of a cell of width h, derivative order nu in x."""
    if linear:
        if nu == 0:
            return (1.0 - s, s, 0.0, 0.0)
        if nu == 1:
            return (-1.0 / h, 1.0 / h, 0.0, 0.0)
        return (0.0, 0.0, 0.0, 0.0)
    s2 = s * s
    if nu == 0:
        return (2 * s2 * s - 3 * s2 + 1, -2 * s2 * s + 3 * s2, h * (s2 * s - 2 * s2 + s), h * (s2 * s - s2))
    if nu == 1:
        return ((6 * s2 - 6 * s) / h, (-6 * s2 + 6 * s) / h, 3 * s2 - 4 * s + 1, 3 * s2 - 2 * s)
    if nu == 2:
        h2 = h * h
        return ((12 * s - 6) / h2, (-12 * s + 6) / h2, (6 * s - 4) / h, (6 * s - 2) / h)
    if nu == 3:
        h3 = h * h * h
        h2 = h * h
        return (12 / h3, -12 / h3, 6 / h2, 6 / h2)
    return (0.0, 0.0, 0.0, 0.0)


def _hermite(s, h, nu: int, linear: bool, xp):
    """:func:`_hermite_s` for arrays: a list of 4 arrays."""
    one = xp.ones_like(s)
    zero = xp.zeros_like(s)
    if linear:
        if nu == 0:
            return [1.0 - s, s.copy(), zero.copy(), zero.copy()]
        if nu == 1:
            return [-one / h, one / h, zero.copy(), zero.copy()]
        return [zero.copy() for _ in range(4)]
    s2 = s * s
    if nu == 0:
        return [2 * s2 * s - 3 * s2 + 1, -2 * s2 * s + 3 * s2, h * (s2 * s - 2 * s2 + s), h * (s2 * s - s2)]
    if nu == 1:
        return [(6 * s2 - 6 * s) / h, (-6 * s2 + 6 * s) / h, 3 * s2 - 4 * s + 1, 3 * s2 - 2 * s]
    if nu == 2:
        return [(12 * s - 6) / h ** 2, (-12 * s + 6) / h ** 2, (6 * s - 4) / h, (6 * s - 2) / h]
    if nu == 3:
        return [12 / h ** 3 * one, -12 / h ** 3 * one, 6 / h ** 2 * one, 6 / h ** 2 * one]
    return [zero.copy() for _ in range(4)]
