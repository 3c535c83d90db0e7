"""Quadrature rules on the reference simplex, in barycentric coordinates.

``simplex_rule(k, order)`` returns ``(points, weights)``: ``points`` of shape ``(nq, k+1)``
are barycentric coordinates (each row sums to 1) and ``weights`` of shape ``(nq,)`` sum to 1,
so that for a k-simplex of measure ``m`` with vertices ``X`` (shape ``(k+1, dim)``)

    integral of f over the simplex  ~=  m * sum_q weights[q] * f(points[q] @ X)

and the rule is exact whenever ``f`` is a polynomial of total degree <= ``order``.

How the rules are built (in code, not pasted tables):

* ``order <= 1``: the centroid, one point (exact for linear functions on every simplex).
* ``k = 1``: Gauss–Legendre with ``ceil((order+1)/2)`` points mapped to ``[0, 1]``.
* ``k = 2, 3``: Stroud's conical product rule.  The collapsed (Duffy) map
  ``u = t1, v = (1-t1) t2, w = (1-t1)(1-t2) t3`` takes the unit cube onto the reference
  simplex with Jacobian ``(1-t1)^(k-1) (1-t2)^(k-2)``; each factor of the Jacobian is absorbed
  into a Gauss–Jacobi weight, so ``m = ceil((order+1)/2)`` points per direction integrate
  every polynomial of total degree ``2m-1`` exactly.  All weights are positive and all points
  are strictly inside the simplex.

Rules are cached and returned as read-only arrays.

``simplex_children(k)`` gives the ``2^k`` children of the reference k-simplex under midpoint
(red) refinement, which the adaptive integrals use to subdivide an element whose rule does
not converge.
"""

from functools import lru_cache
from math import ceil, factorial

import numpy as np

from .errors import ParameterError

__all__ = ["simplex_rule", "simplex_children", "gauss_legendre_unit", "gauss_jacobi_unit"]


def gauss_legendre_unit(n):
    """``n``-point Gauss–Legendre rule on ``[0, 1]``: points and weights summing to 1."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def gauss_jacobi_unit(n, alpha):
    """``n``-point Gauss rule on ``[0, 1]`` for the weight ``(1 - t)^alpha``.

    The weights sum to ``1 / (alpha + 1)``, the integral of the weight.
    """
    from scipy.special import roots_jacobi

    if alpha == 0:
        return gauss_legendre_unit(n)
    # scipy's rule is for (1-x)^alpha (1+x)^beta on [-1, 1]; with t = (1+x)/2 the weight
    # (1-t)^alpha dt equals ((1-x)/2)^alpha dx/2.
    x, w = roots_jacobi(n, alpha, 0.0)
    return 0.5 * (x + 1.0), w / 2.0 ** (alpha + 1)


def _check(k, order):
    if int(k) != k or not 0 <= k <= 3:
        raise ParameterError(f"quadrature is available on simplices of dimension 0 to 3, got k={k!r}")
    if int(order) != order or order < 0:
        raise ParameterError(f"quadrature order must be a non-negative integer, got {order!r}")
    return int(k), int(order)


@lru_cache(maxsize=None)
def _rule(k, order):
    if k == 0:
        return np.ones((1, 1)), np.ones(1)
    if order <= 1:
        return np.full((1, k + 1), 1.0 / (k + 1)), np.ones(1)
    n = ceil((order + 1) / 2)
    if k == 1:
        t, w = gauss_legendre_unit(n)
        return np.stack([1.0 - t, t], axis=1), w
    # conical product: direction j carries the Jacobian factor (1 - t_j)^(k-1-j)
    factors = [gauss_jacobi_unit(n, k - 1 - j) for j in range(k)]
    grids = np.meshgrid(*[f[0] for f in factors], indexing="ij")
    weights = np.ones_like(grids[0])
    for j, (_, wj) in enumerate(factors):
        shape = [1] * k
        shape[j] = n
        weights = weights * wj.reshape(shape)
    t = [g.ravel() for g in grids]
    coords = []
    remaining = np.ones_like(t[0])
    for j in range(k):
        coords.append(remaining * t[j])
        remaining = remaining * (1.0 - t[j])
    coords = np.stack(coords, axis=1)  # (nq, k) Cartesian coordinates in the reference simplex
    points = np.concatenate([1.0 - coords.sum(axis=1, keepdims=True), coords], axis=1)
    # the reference simplex has measure 1/k!; normalize so the weights sum to 1
    return points, weights.ravel() * factorial(k)


def simplex_rule(k, order):
    """Quadrature rule on the k-simplex exact for polynomials of total degree <= ``order``.

    Parameters
    ----------
    k : int
        Simplex dimension: 0 (a point), 1 (segment), 2 (triangle) or 3 (tetrahedron).
    order : int
        Polynomial degree integrated exactly.  Any order is accepted; the number of points is
        ``ceil((order+1)/2)**k`` (one point for ``order <= 1``).

    Returns
    -------
    points : ndarray, shape (nq, k+1)
        Barycentric coordinates of the quadrature points.
    weights : ndarray, shape (nq,)
        Positive weights summing to 1 (multiply by the element's measure).
    """
    k, order = _check(k, order)
    points, weights = _rule(k, order)
    points.setflags(write=False)
    weights.setflags(write=False)
    return points, weights


def _midpoint_children(k):
    """Children as lists of parent-vertex pairs: a pair ``(a, b)`` is the midpoint of the edge
    ``ab`` (``(a, a)`` the vertex itself)."""
    if k == 1:
        return [[(0, 0), (0, 1)], [(0, 1), (1, 1)]]
    if k == 2:
        return [[(0, 0), (0, 1), (0, 2)], [(0, 1), (1, 1), (1, 2)],
                [(0, 2), (1, 2), (2, 2)], [(0, 1), (1, 2), (0, 2)]]
    # Bey's refinement: four corner tetrahedra and the octahedron cut along the diagonal
    # from the midpoint of 02 to that of 13; with vertices kept in this order the children
    # fall into at most three similarity classes, however deep the recursion goes.
    return [[(0, 0), (0, 1), (0, 2), (0, 3)], [(0, 1), (1, 1), (1, 2), (1, 3)],
            [(0, 2), (1, 2), (2, 2), (2, 3)], [(0, 3), (1, 3), (2, 3), (3, 3)],
            [(0, 1), (0, 2), (0, 3), (1, 3)], [(0, 1), (0, 2), (1, 2), (1, 3)],
            [(0, 2), (0, 3), (1, 3), (2, 3)], [(0, 2), (1, 2), (1, 3), (2, 3)]]


@lru_cache(maxsize=None)
def _children(k):
    eye = np.eye(k + 1)
    return np.array([[0.5 * (eye[a] + eye[b]) for a, b in child] for child in _midpoint_children(k)])


def simplex_children(k):
    """The ``2^k`` children of the reference k-simplex (k = 1, 2, 3) under midpoint refinement.

    Returns an array ``(2^k, k+1, k+1)``: row ``a`` of child ``c`` holds the barycentric
    coordinates of the child's vertex ``a`` in the parent.  The children tile the parent and
    each has measure ``1 / 2^k`` of it, so a rule on every child with weights divided by
    ``2^k`` is a rule on the parent.
    """
    if int(k) != k or not 1 <= k <= 3:
        raise ParameterError(f"simplices of dimension 1 to 3 can be subdivided, got k={k!r}")
    children = _children(int(k))
    children.setflags(write=False)
    return children
