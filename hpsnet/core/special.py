"""Entire special functions of distributed lines, as sympy functions with numpy printing.

A line's transfer matrix holds cosh(γl) and sinh(γl)/γ with γ = √(z)/l; written as functions of
z = (γl)² they are entire (no branch of the square root), so det T(s) of a network stays entire
and the argument principle applies (:mod:`hpsnet.analysis.roots`).  Components use them through
``eq.cosh_sqrt`` / ``eq.sinhc_sqrt`` (:class:`hpsnet.model.component.Equations`).
"""
from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=1)
def special():
    """(cosh_sqrt, sinhc_sqrt, dsinhc_sqrt): sympy functions of z, entire, with numpy printing.

    cosh_sqrt(z) = cosh √z, sinhc_sqrt(z) = sinh √z / √z, dsinhc_sqrt(z) = d/dz sinhc_sqrt
    = (cosh √z − sinhc √z)/(2z) (series for |z| < 1/2).  All are even in √z, so
    the branch of the root does not matter.
    """
    import sympy as sp

    def _sq(printer, z):
        return f"numpy.emath.sqrt({printer._print(z)})"

    class cosh_sqrt(sp.Function):
        nargs = 1

        def fdiff(self, argindex=1):
            return sinhc_sqrt(self.args[0]) / 2

        def _eval_evalf(self, prec):
            if not self.args[0].is_number:
                return None
            return sp.cosh(sp.sqrt(self.args[0]))._eval_evalf(prec)

        def _numpycode(self, printer):
            return f"numpy.cosh({_sq(printer, self.args[0])})"

    class sinhc_sqrt(sp.Function):
        nargs = 1

        def fdiff(self, argindex=1):
            return dsinhc_sqrt(self.args[0])

        def _eval_evalf(self, prec):
            z = self.args[0]
            if not z.is_number:
                return None
            if z == 0:
                return sp.Float(1, prec)
            return (sp.sinh(sp.sqrt(z)) / sp.sqrt(z))._eval_evalf(prec)

        def _numpycode(self, printer):
            return f"numpy.sinc(1j*{_sq(printer, self.args[0])}/numpy.pi)"

    class dsinhc_sqrt(sp.Function):
        nargs = 1

        def fdiff(self, argindex=1):
            z = self.args[0]
            return (sinhc_sqrt(z) / 2 - 3 * dsinhc_sqrt(z)) / (2 * z)

        def _eval_evalf(self, prec):
            z = self.args[0]
            if not z.is_number:
                return None
            if z == 0:
                return sp.Rational(1, 6)._eval_evalf(prec)
            return ((sp.cosh(sp.sqrt(z)) - sp.sinh(sp.sqrt(z)) / sp.sqrt(z)) / (2 * z))._eval_evalf(prec)

        def _numpycode(self, printer):
            z = printer._print(self.args[0])
            # series: sum_m z^m (m+1)/(2m+3)!, m = 0..10 (|z| < 1/2: error < 1e-22)
            import math

            coef = [(m + 1) / math.factorial(2 * m + 3) for m in range(11)]
            horner = repr(coef[-1])
            for c in reversed(coef[:-1]):
                horner = f"({repr(c)} + _z*{horner})"
            return (f"(lambda _z: numpy.where(numpy.abs(_z) < 0.5, {horner}, "
                    f"(numpy.cosh(numpy.emath.sqrt(_z)) - numpy.sinc(1j*numpy.emath.sqrt(_z)/numpy.pi))"
                    f"/(2*numpy.where(numpy.abs(_z) < 0.5, 1.0, _z))))(numpy.asarray({z}, dtype=complex))")

    return cosh_sqrt, sinhc_sqrt, dsinhc_sqrt
