"""Hard obstacles as level-set ScalarPotentials (the paper's beads and walls).

Each obstacle is a :class:`~shapeopt_hydrogel.potentials.ScalarPotential` ``f`` whose
one-sided local constraint ``f >= 0`` keeps the gel outside it (or, for a plane, on its
positive side), as in the paper's Morpho scripts::

    prob.add_local_constraint(Sphere((0, 0, 1.5), 0.5), onesided=True)

* ``Sphere(center, radius)``:          ``f = |x - c|^2 / r^2 - 1``
* ``Ellipsoid(center, radii)``:        ``f = sum_i ((x_i - c_i) / r_i)^2 - 1``
* ``Superellipsoid(center, radii, n)``: ``f = sum_i |(x_i - c_i) / r_i|^n - 1`` (n >= 2)
* ``Plane(normal, offset)``:           ``f = normal . x - offset`` (not normalized: the
  constraint set is what matters; ``Plane((0, 0, 1), -1)`` is the wall ``z + 1 >= 0``)
* ``Beads(centers, radius)``:          the union of equal spheres as one constraint,
  ``f(x) = min_b |x - c_b|^2 / r^2 - 1``; each vertex looks up only its nearest bead in a
  KD-tree built once, so 40 beads on 10^4 vertices cost one tree query, not 4*10^5
  evaluations.

Values, gradients and Hessians are exact and vectorized, and handed to the ScalarPotential
as its point functions, so nothing is traced with sympy.  ``contains(points)`` says which
points are strictly inside (``f < 0``).  Each obstacle also knows its geometry in lengths:
``depth_at(points)`` is how deep a point is inside (negative outside) and ``tunnel_depth``
the depth past which a straight step must have gone *through* the obstacle rather than
around it — the sagitta ``r (1 - 1/sqrt 2)`` of a chord spanning a quarter turn of a sphere
of radius ``r`` (infinite for a plane: a half-space is convex, so no straight step between
two points outside it ever enters it).  Newton's barrier phases refuse such steps.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt.errors import FunctionalError, ParameterError

#: a chord across a quarter turn of a unit circle dips this deep below the arc
_QUARTER_TURN_SAGITTA = 1.0 - np.sqrt(0.5)

from .potentials import ScalarPotential

if TYPE_CHECKING:
    from shapeopt.constraints import Constraint
    from shapeopt.selection import Selection

__all__ = ["Obstacle", "Sphere", "Ellipsoid", "Superellipsoid", "Plane", "Beads"]


def _vector(name, value, owner):
    try:
        v = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{owner} {name} must be a vector of numbers, got {value!r}") from None
    if not 1 <= v.size <= 3 or not np.all(np.isfinite(v)):
        raise ParameterError(f"{owner} {name} must be a finite vector of 1 to 3 numbers, got {value!r}")
    return v


def _positive(name, value, owner, size=None):
    v = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else np.array([float(value)])
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ParameterError(f"{owner} {name} must be finite and > 0, got {value!r}")
    if size is not None and v.size not in (1, size):
        raise ParameterError(f"{owner} {name} must have 1 or {size} entries (one per coordinate), got {v.size}")
    return v


class Obstacle(ScalarPotential):
    """Base of the analytic level sets: subclasses implement ``_level(P)``,
    ``_level_gradient(P)`` and ``_level_hessian(P)`` on points ``(n, dim)``, and the
    ScalarPotential evaluates them as given (nothing is traced)."""

    _level: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    _level_gradient: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    _level_hessian: Callable[[NDArray[np.float64]], NDArray[np.float64]]

    def __init__(self) -> None:
        super().__init__(self._level, gradient=self._level_gradient, hessian=self._level_hessian)

    def _check_dim(self, P, size):
        if P.shape[1] != size:
            raise FunctionalError(f"{type(self).__name__} is {size}-dimensional; the points are {P.shape[1]}-dimensional")

    def contains(self, points: ArrayLike, tol: float = 0.0) -> NDArray[np.bool_]:
        """Boolean mask of points strictly inside the obstacle (``f < -tol``)."""
        return self.values_at(points) < -tol

    def constraint(self, selection: Selection | None = None) -> Constraint:
        """The one-sided constraint that keeps the vertices of ``selection`` out of (or, for a
        plane, on the positive side of) this obstacle."""
        from shapeopt.constraints import LocalConstraint

        return LocalConstraint(self, selection, onesided=True)


class Superellipsoid(Obstacle):
    """``sum_i |(x_i - c_i) / r_i|^n - 1 >= 0`` outside; ``n = 2`` is an ellipsoid."""

    def __init__(self, center: ArrayLike, radii: ArrayLike, n: float = 4) -> None:
        self.center = _vector("center", center, type(self).__name__)
        self.radii = np.broadcast_to(_positive("radii", radii, type(self).__name__, self.center.size),
                                     self.center.shape).copy()
        try:
            n = float(n)
        except (TypeError, ValueError):
            raise ParameterError(f"{type(self).__name__} exponent n must be a number >= 2, got {n!r}") from None
        if not (np.isfinite(n) and n >= 2):
            raise ParameterError(f"{type(self).__name__} exponent n must be a finite number >= 2 "
                                 f"(smooth level set with a bounded Hessian), got {n!r}")
        self.n = n
        super().__init__()

    def _scaled(self, P):
        self._check_dim(P, self.center.size)
        return (P - self.center) / self.radii

    def _level(self, P):
        u = self._scaled(P)
        if self.n == 2:
            return np.einsum("pi,pi->p", u, u) - 1.0
        return np.sum(np.abs(u) ** self.n, axis=1) - 1.0

    def _level_gradient(self, P):
        u = self._scaled(P)
        if self.n == 2:
            return 2.0 * u / self.radii
        return self.n * np.abs(u) ** (self.n - 1) * np.sign(u) / self.radii

    def _level_hessian(self, P):
        u = self._scaled(P)
        diag = self.n * (self.n - 1) * np.abs(u) ** (self.n - 2) / self.radii ** 2
        H = np.zeros(u.shape + (u.shape[1],))
        idx = np.arange(u.shape[1])
        H[:, idx, idx] = diag
        return H

    def depth_at(self, points):
        """Depth inside along the scaled radius, in units of the smallest radius: exact for a
        sphere, ``(1 - rho) min(radii)`` with ``rho = (sum |u_i|^n)^(1/n)`` otherwise."""
        u = self._scaled(self._points(points))
        rho = np.sqrt(np.einsum("pi,pi->p", u, u)) if self.n == 2 else np.sum(np.abs(u) ** self.n, axis=1) ** (1 / self.n)
        return (1.0 - rho) * float(self.radii.min())

    @property
    def tunnel_depth(self):
        return _QUARTER_TURN_SAGITTA * float(self.radii.min())

    def __repr__(self):
        return f"Superellipsoid(center={self.center.tolist()}, radii={self.radii.tolist()}, n={self.n:g})"


class Ellipsoid(Superellipsoid):
    """``sum_i ((x_i - c_i) / r_i)^2 - 1 >= 0`` outside."""

    def __init__(self, center: ArrayLike, radii: ArrayLike) -> None:
        super().__init__(center, radii, n=2)

    def __repr__(self):
        return f"Ellipsoid(center={self.center.tolist()}, radii={self.radii.tolist()})"


class Sphere(Ellipsoid):
    """``|x - c|^2 / r^2 - 1 >= 0`` outside the sphere (a disk in 2D)."""

    def __init__(self, center: ArrayLike, radius: float) -> None:
        r = _positive("radius", radius, "Sphere")
        if r.size != 1:
            raise ParameterError(f"Sphere radius must be one number, got {radius!r}; use Ellipsoid for several radii")
        self.radius = float(r[0])
        super().__init__(center, self.radius)

    def __repr__(self):
        return f"Sphere(center={self.center.tolist()}, radius={self.radius!r})"


class Plane(Obstacle):
    """``normal . x - offset >= 0``: the gel stays on the side the normal points to."""

    def __init__(self, normal: ArrayLike, offset: float = 0.0) -> None:
        self.normal = _vector("normal", normal, "Plane")
        if not np.any(self.normal != 0):
            raise ParameterError("Plane normal must not be the zero vector")
        offset = float(offset)
        if not np.isfinite(offset):
            raise ParameterError(f"Plane offset must be finite, got {offset!r}")
        self.offset = offset
        super().__init__()

    def _level(self, P):
        self._check_dim(P, self.normal.size)
        return P @ self.normal - self.offset

    def _level_gradient(self, P):
        self._check_dim(P, self.normal.size)
        return np.broadcast_to(self.normal, P.shape).copy()

    def _level_hessian(self, P):
        self._check_dim(P, self.normal.size)
        return np.zeros(P.shape + (P.shape[1],))

    def depth_at(self, points):
        """Distance behind the plane (negative on the allowed side)."""
        P = self._points(points)
        self._check_dim(P, self.normal.size)
        return (self.offset - P @ self.normal) / float(np.linalg.norm(self.normal))

    tunnel_depth = np.inf  # a half-space is convex: no straight step between outside points enters it

    def __repr__(self):
        return f"Plane(normal={self.normal.tolist()}, offset={self.offset!r})"


class Beads(Obstacle):
    """Equal hard spheres as one level set: ``f(x) = min_b |x - c_b|^2 / r^2 - 1``.

    ``f >= 0`` exactly when ``x`` is outside every bead.  Each point is tested against its
    nearest bead only (a ``scipy.spatial.cKDTree`` of the centres, built once): the nearest
    centre is the bead of smallest level-set value because the radii are equal.  Gradient
    ``2 (x - c_nearest) / r^2`` and Hessian ``2 I / r^2`` are exact away from points
    equidistant from two centres (a set of measure zero, between beads).

    Parameters
    ----------
    centers : array_like ``(n_beads, dim)``
    radius : float
    """

    def __init__(self, centers: ArrayLike, radius: float) -> None:
        from scipy.spatial import cKDTree

        C = np.array(centers, dtype=float)
        if C.ndim == 1:
            C = C[None, :]
        if C.ndim != 2 or C.shape[0] == 0 or not 1 <= C.shape[1] <= 3 or not np.all(np.isfinite(C)):
            raise ParameterError(f"Beads centers must be a finite (n_beads, dim) array, got shape {np.shape(centers)}")
        r = _positive("radius", radius, "Beads")
        if r.size != 1:
            raise ParameterError("Beads need one common radius; add Sphere constraints for beads of other sizes")
        self.centers = C
        self.radius = float(r[0])
        self._tree = cKDTree(C)
        super().__init__()

    def nearest(self, points: ArrayLike) -> NDArray[np.int_]:
        """Index of the nearest bead of each point ``(n,)``."""
        P = self._points(points)
        self._check_dim(P, self.centers.shape[1])
        return self._tree.query(P, k=1)[1]

    def spheres(self) -> list[Sphere]:
        """The beads as separate :class:`Sphere` obstacles."""
        return [Sphere(c, self.radius) for c in self.centers]

    def constraint(self, selection: Selection | None = None) -> Constraint:
        """One smooth one-sided constraint per bead
        (:class:`~shapeopt_hydrogel.bead_contacts.BeadContacts`): a vertex in the crease
        between overlapping beads has one row per bead, where the union's level set has a kink."""
        from .bead_contacts import BeadContacts

        return BeadContacts(self.centers, self.radius, selection)

    def _offsets(self, P):
        return (P - self.centers[self.nearest(P)]) / self.radius

    def _level(self, P):
        u = self._offsets(P)
        return np.einsum("pi,pi->p", u, u) - 1.0

    def _level_gradient(self, P):
        return 2.0 * self._offsets(P) / self.radius

    def _level_hessian(self, P):
        self._check_dim(P, self.centers.shape[1])
        H = np.zeros(P.shape + (P.shape[1],))
        idx = np.arange(P.shape[1])
        H[:, idx, idx] = 2.0 / self.radius ** 2
        return H

    def depth_at(self, points):
        """Depth inside the nearest bead, ``R_b - |x - c|`` (negative outside every bead)."""
        u = self._offsets(self._points(points))
        return (1.0 - np.sqrt(np.einsum("pi,pi->p", u, u))) * self.radius

    @property
    def tunnel_depth(self):
        return _QUARTER_TURN_SAGITTA * self.radius

    def __repr__(self):
        return f"Beads({self.centers.shape[0]} beads, radius={self.radius!r})"
