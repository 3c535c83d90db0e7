"""Vertex potentials: :class:`ScalarPotential` (a function of position at every vertex) and
:class:`PairwisePotential` (a function of the distance between every pair of vertices).

Both accept a vectorized Python callable or a sympy expression.  Derivatives come, in order
of preference, from what the user gives, from sympy (an expression is differentiated
exactly; a callable is first *traced* by calling it on sympy symbols, which works for
arithmetic, ``**`` and sympy functions), and otherwise from central differences, with a
:class:`~shapeopt.ShapeOptWarning` saying so.

A ScalarPotential is used as an energy (``prob.add_energy``) or as a local constraint
(``prob.add_local_constraint(pot, onesided=True)`` keeps every vertex where ``f >= 0``).
It is also an obstacle that knows its geometry (:class:`shapeopt.geometry.Obstacle`): the
signed distance and closest point of its zero set, by a converged closest-point
projection.  The obstacles of :mod:`shapeopt_hydrogel.obstacles` are ScalarPotentials given
their analytic level set, gradient and Hessian, with closed-form geometry where it exists.

The modules: :mod:`.callables` (a user's function as point functions), :mod:`.scalar`,
:mod:`.pairwise`.
"""

from .pairwise import PairwisePotential
from .scalar import ScalarPotential

__all__ = ["ScalarPotential", "PairwisePotential"]
