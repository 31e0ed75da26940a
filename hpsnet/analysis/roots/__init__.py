"""Certified search for the zeros of ``det T(s)`` in a rectangle.

``T : C -> C^{n x n}`` is a matrix-valued function that is *entire* (holomorphic,
no poles) in and near the search rectangle -- typically the characteristic
matrix of a coupled mechanical / hydraulic network, whose entries are
polynomials in ``s`` plus pipe terms ``cosh(gamma(s) l)``,
``sinh(gamma(s) l)/gamma(s)``.  The zeros of ``f(s) = det T(s)`` are the
eigenvalues (poles) of the system.  ``|det T|`` easily spans hundreds of orders
of magnitude across the rectangle, so the package never forms ``det T`` as a
number: it works with the *phase* of the determinant (``np.linalg.slogdet``)
and with its logarithmic derivative::

    f'(s)/f(s) = trace(T(s)^{-1} T'(s))        (batched np.linalg.solve)

Public functions
----------------
``find_roots(T, dT, rect, ...) -> RootResult``
    all zeros in ``rect = (re_min, re_max, im_min, im_max)`` with a certified
    count, polished to ``tol`` (relative).
``count_roots(T, dT, rect) -> (count, evaluations)``
    only the argument-principle count.
``grid_search(T, rect, step) -> (roots, evaluations)``
    the brute-force baseline (local minima of ``log|det T|`` on a grid,
    Newton-refined); it uses no derivative and no contour integrals, so it is an
    independent oracle for tests and a benchmark.

Modules (in the order the search uses them)
-------------------------------------------
``result``    :class:`RootResult` and :class:`RootSearchError`.
``evaluate``  phase, ``log|det T|`` and ``f'/f`` at batches of points, cached.
``contour``   1. *count* -- the argument principle on adaptively refined,
              phase-certified dyadic edge segments; 2. *subdivide* -- bisection
              on a global dyadic grid until each box holds few zeros.
``moments``   3a. *estimate* -- contour moments ``mu_k`` and the eigenvalues
              of their Hankel pencil as starting points.
``polish``    3b. *locate* -- deflated simultaneous Newton (Aberth-Ehrlich),
              multiplicities from tiny certified boxes; 4. *verify* each box.
``search``    :func:`find_roots` / :func:`count_roots`: the driver.
``grid``      :func:`grid_search`, the uncertified baseline.

What is guaranteed -- and what it rests on
------------------------------------------
The returned ``count`` is exact **provided** ``det T`` is analytic in a
neighbourhood of the rectangle and its logarithm is resolved by the adaptive
sampling of the boundary, i.e. the phase of ``det T`` does not wind by a
multiple of 2 pi between samples in a way that also escapes the Simpson
consistency test and the ``|segment| |f'/f|`` bound.  This is a numerical
certificate (two independent estimates of every phase increment must agree,
and the total must be an integer), **not** interval arithmetic: a function
that is only sampled can always hide features between samples.  For the
functions met in practice (polynomial and hyperbolic entries, zeros not
extremely close to the contour) the conditions are very conservative.
Every returned zero is a converged Newton point (``|step| <= tol * scale``)
inside the rectangle, the zeros reproduce the certified count box by box, and
``residuals`` documents how singular ``T`` is there.  A zero reported with
multiplicity ``k`` means: ``k`` zeros (with multiplicity) were certified in a
tiny box (half-width at most ~1e-7 max(|s|, 1e-3 diam)) around it; they may be
a cluster of distinct zeros closer than that.  Poles of ``T`` break the
method (the argument principle counts zeros minus poles); a negative or
inconsistent count is reported as an error, but poles are not detected in
general -- ``T`` must really be entire near the rectangle.

Ill-conditioned Hankel matrices (clusters) are not bisected right away: the
deflated Newton iteration usually resolves them, and only boxes whose zeros
then fail verification are bisected, which saves evaluations.

Accuracy: simple zeros are polished to about ``tol`` relative (limited by the
conditioning of ``T`` near the zero); a ``k``-fold zero of a function whose
determinant is only evaluated to machine precision can be determined only to
about ``eps^(1/k)``.

Alternative: Beyn (2012) integrates the *matrix* resolvent ``T(s)^{-1}``
against random probing matrices along the contour (a block Hankel / SVD
method); it avoids determinants altogether but needs a fixed, fine
quadrature.  The scalar log-derivative approach here allows the adaptive,
phase-certified count.

References
----------
* L. M. Delves, J. N. Lyness, "A numerical method for locating the zeros of
  an analytic function", Math. Comp. 21 (1967) 543-560.
* P. Kravanja, M. Van Barel, *Computing the Zeros of Analytic Functions*,
  Lecture Notes in Mathematics 1727, Springer, 2000.
* W.-J. Beyn, "An integral method for solving nonlinear eigenvalue
  problems", Linear Algebra Appl. 436 (2012) 3839-3863.
* O. Aberth, "Iteration methods for finding all zeros of a polynomial
  simultaneously", Math. Comp. 27 (1973) 339-344.
"""
from __future__ import annotations

from .grid import grid_search
from .result import RootResult, RootSearchError
from .search import count_roots, find_roots

__all__ = ["RootSearchError", "RootResult", "find_roots", "count_roots", "grid_search"]
