"""Distributions and the sample matrix of a study.

Every method draws in the unit hypercube first (``U``, one column per varied parameter) and maps
each column through its distribution's inverse CDF, so all methods support every distribution:

* ``monte_carlo``: ``numpy.random.default_rng(seed).random((samples, d))``;
* ``latin_hypercube``: :class:`scipy.stats.qmc.LatinHypercube` (scrambled, ``rng = seed``);
* ``sobol``: SALib's Saltelli/Sobol' sampler (:func:`SALib.sample.sobol.sample`), base ``N = samples``:
  ``N·(d + 2)`` rows (``N·(2d + 2)`` with ``second_order = true``), in SALib's order -- SALib's
  analyser reads the outputs in that order;
* ``morris``: SALib's trajectories (:func:`SALib.sample.morris.sample`, ``N = samples``, ``levels``
  grid levels, default 4): ``N·(d + 1)`` rows;
* ``grid``: ``samples`` points per axis (every combination, the last parameter fastest).

The distributions (``[study.vary]``):

* ``uniform = [LO, HI]``; ``tolerance = "5 %"``: uniform within ±5 % of the analysis's nominal value
  (the model's value, or the scenario's ``set``);
* ``normal = [MEAN, SD]``; with ``truncate = true`` it is cut at the parameter's bound (a truncated
  normal); without, a bound within 4 standard deviations of the mean is refused.

Grid and Morris put a normal's levels on its central 95 % (quantiles 2.5 % … 97.5 %), the other
methods clip u to [1e-12, 1 − 1e-12].  The sample matrix is a function of the study file alone
(method, seed, distributions): it is generated up front, before any sample runs, so a sample's
values do not depend on where or when it is evaluated.
"""
from __future__ import annotations

import hashlib
import itertools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from hpsnet.core.errors import ModelError

#: a normal's bound must lie at least this many standard deviations from its mean (unless truncated)
SIGMAS = 4.0
_EPS = 1e-12
_CENTRAL = 0.025


@dataclass
class Dist:
    name: str                  # as in [study.vary]
    symbol: str
    kind: str                  # uniform | normal
    a: float                   # uniform: lo; normal: mean
    b: float                   # uniform: hi; normal: sd
    truncate: bool = False
    bound: float | None = None  # the parameter's lower bound (0) if it has one
    strict: bool = False        # True: must be > bound (positive); False: >= bound (nonnegative)
    users: str = ""             # which component parameters impose the bound
    unit: str = ""
    nominal: float = float("nan")

    def ppf(self, u: np.ndarray, *, central: bool = False) -> np.ndarray:
        """Inverse CDF at ``u`` in [0, 1] (``central``: a normal's levels on its central 95 %)."""
        u = np.asarray(u, float)
        if self.kind == "uniform":
            return self.a + u * (self.b - self.a)
        u = _CENTRAL + (1 - 2 * _CENTRAL) * u if central else np.clip(u, _EPS, 1 - _EPS)
        if self.truncate and self.bound is not None:
            from scipy.stats import truncnorm

            lo = (self.bound - self.a) / self.b
            return truncnorm.ppf(u, lo, np.inf, loc=self.a, scale=self.b)
        from scipy.special import ndtri

        return self.a + self.b * ndtri(u)

    def extremes(self) -> tuple[float, float]:
        """The smallest and largest value a sample can take (a normal: mean ± 4 sd, or the truncation)."""
        if self.kind == "uniform":
            return self.a, self.b
        lo, hi = self.a - SIGMAS * self.b, self.a + SIGMAS * self.b
        if self.truncate and self.bound is not None:
            lo = float(self.ppf(np.array([_EPS]))[0])
        return lo, hi

    def describe(self) -> str:
        if self.kind == "uniform":
            return f"uniform [{self.a:g}, {self.b:g}]"
        return f"normal({self.a:g}, {self.b:g})" + (" truncated" if self.truncate else "")

    def as_json(self) -> dict:
        return {"symbol": self.symbol, "distribution": self.kind, "args": [self.a, self.b], "truncate": self.truncate,
                "nominal": self.nominal, "unit": self.unit}

    def violates(self, x: float) -> str | None:
        """A message if ``x`` is past the parameter's bound, else None."""
        if self.bound is None or not math.isfinite(x):
            return None if math.isfinite(x) else f"{self.name} = {x!r} is not finite"
        if self.strict and not x > self.bound:
            return f"{self.name} = {x:.6g} is not positive ({self.users} must be > {self.bound:g})"
        if not self.strict and x < self.bound:
            return f"{self.name} = {x:.6g} is negative ({self.users} must be >= {self.bound:g})"
        return None


def _bound(model, symbol):
    """(bound, strict, users) of a model symbol from its users' parameter specs."""
    strict, bounded, users = False, False, []
    for cname, pvs in model.params.items():
        for pname, pv in pvs.items():
            if pv.symbol != symbol:
                continue
            spec = model.components[cname].parameters.get(pname)
            if spec is None:
                continue
            if spec.positive:
                bounded, strict = True, True
                users.append(f"{cname}.{pname}")
            elif spec.nonnegative:
                bounded = True
                users.append(f"{cname}.{pname}")
    return (0.0 if bounded else None), strict, ", ".join(users)


def resolve(study, model, nominal: dict) -> list[Dist]:
    """The distributions of ``study.vary`` in SI, checked against the parameters' bounds.

    ``nominal``: symbol -> the analysis's nominal SI value (the centre of a tolerance).
    """
    from hpsnet.core.units import to_si

    out = []
    for v in study.vary:
        where = f"[study.vary] {v.name}"
        unit = model.symbol_units.get(v.symbol, "")
        bound, strict, users = _bound(model, v.symbol)
        nom = float(nominal.get(v.symbol, model.symbols.get(v.symbol, float("nan"))))

        def si(x, what):
            try:
                return to_si(x, unit, what=what)
            except ModelError as exc:
                raise ModelError(exc.message, file=study.file, where=f"{where}: {v.kind} {what}") from None

        if v.kind == "tolerance":
            frac = v.args[0]
            if nom == 0 or not math.isfinite(nom):
                raise study.error(f"a tolerance about the nominal value {nom:g} is empty: give uniform = [LO, HI]", where=where)
            lo, hi = sorted((nom * (1 - frac), nom * (1 + frac)))
            d = Dist(v.name, v.symbol, "uniform", lo, hi, bound=bound, strict=strict, users=users, unit=unit, nominal=nom)
            what = f"tolerance {100 * frac:g} % about {nom:g} {unit}".rstrip()
        elif v.kind == "uniform":
            lo, hi = si(v.args[0], "LO"), si(v.args[1], "HI")
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise study.error(f"uniform [{lo:g}, {hi:g}] (SI) is empty or reversed: give [LO, HI] with LO < HI", where=where)
            d = Dist(v.name, v.symbol, "uniform", lo, hi, bound=bound, strict=strict, users=users, unit=unit, nominal=nom)
            what = f"uniform [{lo:g}, {hi:g}] {unit}".rstrip()
        else:
            mean, sd = si(v.args[0], "MEAN"), si(v.args[1], "SD")
            if not (math.isfinite(mean) and math.isfinite(sd) and sd > 0):
                raise study.error(f"normal: the standard deviation must be > 0, got {sd:g}", where=where)
            d = Dist(v.name, v.symbol, "normal", mean, sd, truncate=v.truncate, bound=bound, strict=strict, users=users,
                     unit=unit, nominal=nom)
            what = f"normal({mean:g}, {sd:g}) {unit}".rstrip()
        if bound is not None:
            kind = "positive" if strict else "non-negative"
            if d.kind == "uniform":
                lo = d.a
                if (strict and not lo > bound) or (not strict and lo < bound):
                    raise study.error(f"{what} reaches past the bound of {users} (must be {kind}); keep LO "
                                      f"{'>' if strict else '>='} {bound:g}", where=where)
            else:
                mean, sd = d.a, d.b
                if (strict and not mean > bound) or (not strict and mean < bound):
                    raise study.error(f"{what}: its mean is past the bound of {users} (must be {kind})", where=where)
                if not d.truncate and mean - SIGMAS * sd <= bound:
                    raise study.error(f"{what} reaches the bound {bound:g} of {users} (must be {kind}) within "
                                      f"{(mean - bound) / sd:.3g} standard deviations of its mean (at least {SIGMAS:g} needed); "
                                      "narrow it or add truncate = true to cut it at the bound", where=where)
        out.append(d)
    return out


def validate_extremes(study, model, dists: list[Dist]) -> None:
    """Build the model (:meth:`Model.variant`, the loader's full validation) once with every varied parameter
    at its smallest and once at its largest possible value: a component's own checks (e.g. a ripple
    coefficient < 1, a Poisson ratio <= 0.5) refuse a distribution before any sample runs."""
    for side, k in (("smallest", 0), ("largest", 1)):
        values = {d.symbol: float(d.extremes()[k]) for d in dists}
        try:
            model.variant(set=values, origin="[study.vary]")
        except ModelError as exc:
            raise study.error(f"with every varied parameter at its {side} value the model is invalid: {exc.message}"
                              + (f" ({exc.where})" if exc.where else ""), where="[study.vary]") from None


@dataclass
class Design:
    U: np.ndarray              # (n, d) unit-space rows (SALib's order for sobol/morris)
    X: np.ndarray              # (n, d) SI values
    method: str
    salib: dict | None = None  # the SALib problem (unit bounds) for sobol/morris

    @property
    def n(self) -> int:
        return int(self.X.shape[0])

    def digest(self) -> str:
        return hashlib.sha256(np.ascontiguousarray(self.X, dtype="<f8").tobytes()).hexdigest()


def salib_problem_names(names: list[str]) -> dict:
    """SALib's problem in the unit hypercube (the distributions are applied by :meth:`Dist.ppf`)."""
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def salib_problem(dists: list[Dist]) -> dict:
    return salib_problem_names([d.name for d in dists])


GRID_LIMIT = 1_000_000


def design(study, dists: list[Dist]) -> Design:
    """The sample matrix of the study (see the module docstring)."""
    d = len(dists)
    n = study.samples
    central = False
    problem = None
    if study.method == "monte_carlo":
        U = np.random.default_rng(study.seed).random((n, d))
    elif study.method == "latin_hypercube":
        from scipy.stats import qmc

        try:
            U = qmc.LatinHypercube(d, rng=study.seed).random(n)
        except TypeError:                     # scipy < 1.15
            U = qmc.LatinHypercube(d, seed=study.seed).random(n)
    elif study.method == "sobol":
        from SALib.sample import sobol as salib_sobol

        problem = salib_problem(dists)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # "convergence ... only if N is a power of 2": the user's choice
            U = salib_sobol.sample(problem, n, calc_second_order=study.second_order, seed=study.seed)
    elif study.method == "morris":
        from SALib.sample import morris as salib_morris

        problem = salib_problem(dists)
        U = salib_morris.sample(problem, n, num_levels=study.levels, seed=study.seed)
        central = True
    elif study.method == "grid":
        total = n ** d
        if total > GRID_LIMIT:
            raise study.error(f"a grid of {n} points on each of {d} axes has {total:.3g} samples (more than {GRID_LIMIT:g}); "
                              "use fewer points or another method", where="[study] samples")
        axis = np.linspace(0.0, 1.0, n)
        U = np.array(list(itertools.product(*([axis] * d))), float).reshape(-1, d)
        central = True
    else:  # pragma: no cover - checked by the parser
        raise study.error(f"unknown method {study.method!r}")
    U = np.asarray(U, float)
    X = np.column_stack([dist.ppf(U[:, j], central=central) for j, dist in enumerate(dists)]) if d else np.zeros((U.shape[0], 0))
    return Design(U=U, X=X, method=study.method, salib=problem)
