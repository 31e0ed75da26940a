"""Result and error types of the certified root search.

:class:`RootResult` carries the zeros of ``det T`` found in a rectangle
together with the certificate they rest on: the argument-principle ``count``
(the zeros are listed with multiplicity, so ``len(roots) == count``), the
final boxes of the subdivision with their own certified counts, and per root
the residual ``sigma_min(T)/sigma_max(T)`` that documents how singular ``T``
is there.  :meth:`RootResult.pairs` reports each complex-conjugate pair once
when the root set is conjugate-symmetric (real ``T`` on a rectangle symmetric
about the real axis).

:class:`RootSearchError` is raised whenever the search cannot give a
trustworthy answer; it is an :class:`~hpsnet.core.errors.AnalysisError`, so the CLI
reports it as a one-line message, and the search never returns a partial list.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hpsnet.core.errors import AnalysisError

__all__ = ["RootSearchError", "RootResult"]


class RootSearchError(AnalysisError):
    """The root search cannot give a trustworthy (certified) answer.

    Always a :class:`ValueError` (via :class:`~hpsnet.core.errors.AnalysisError`);
    the message says what went wrong and what to change (usually: move a
    rectangle edge, or use a smaller rectangle).
    """


@dataclass
class RootResult:
    """Result of :func:`find_roots`.

    roots       complex zeros, sorted by imaginary then real part; a zero of
                multiplicity k appears k times, so ``len(roots) == count``.
    count       certified argument-principle count for the rectangle.
    evaluations number of points s at which T (and dT) were evaluated.
    residuals   per root: sigma_min(T)/sigma_max(T) for n > 1, and the
                relative Newton correction |k f/f'|/max(|s|, 1) for n == 1.
    boxes       final leaves of the subdivision: list of (rect, count).
    multiplicities  per entry of ``roots``: multiplicity of that zero.
    """

    roots: np.ndarray
    count: int
    evaluations: int
    residuals: np.ndarray
    boxes: list = field(default_factory=list)
    multiplicities: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    def pairs(self, rtol: float = 1e-8) -> np.ndarray:
        """Roots with Im >= 0 if the root set is conjugate-symmetric, else all.

        Use this to report each complex-conjugate pair once (e.g. when the
        rectangle is symmetric about the real axis).
        """
        r = np.asarray(self.roots, complex)
        if r.size == 0:
            return r.copy()
        scale = max(1.0, float(np.max(np.abs(r))))
        tol = rtol * scale
        a = np.sort_complex(r)
        b = np.sort_complex(np.conj(r))
        # sort_complex is lexicographic (real, imag); near-equal reals can
        # permute, so match greedily instead of elementwise.
        used = np.zeros(b.size, bool)
        for z in a:
            d = np.abs(b - z)
            d[used] = np.inf
            j = int(np.argmin(d))
            if d[j] > tol:
                return r.copy()
            used[j] = True
        return r[r.imag >= -tol]

