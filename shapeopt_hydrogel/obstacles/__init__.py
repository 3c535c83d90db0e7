"""Hard obstacles as level-set ScalarPotentials that know their geometry (the paper's beads
and walls).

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
points are strictly inside (``f < 0``).

Every obstacle implements the geometry protocol of :class:`shapeopt.geometry.Obstacle`:
signed distances, closest points and normals of points, the proximity of segments and
triangles (the least signed distance over each, where it is attained) and the first contact
of moving ones.  Spheres, beads and planes answer in closed form; an ellipsoid's distance of
a point is exact (the root of one monotone function, bracketed and bisected), and its
proximity of a simplex a converged minimization, which is global because an ellipsoid is
convex; a superellipsoid projects points onto its surface by Newton's method from its radial
projection (:class:`shapeopt.geometry.LevelSetGeometry`).

The modules: :mod:`.base` (the level-set base, sphere closed forms), :mod:`.ellipsoids`,
:mod:`.plane`, :mod:`.beads`.
"""

from .base import Obstacle
from .beads import Beads
from .ellipsoids import Ellipsoid, Sphere, Superellipsoid
from .plane import Plane

__all__ = ["Obstacle", "Sphere", "Ellipsoid", "Superellipsoid", "Plane", "Beads"]
