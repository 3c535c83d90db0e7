"""Dissipations: the cost of moving a body from one state to the next, for gradient flows.

A gradient flow ``dissipation rate = -dE/dt`` is solved one step at a time as a minimization
(the minimizing movement, or implicit Euler step; :class:`~shapeopt.optimize.flow.GradientFlow`)::

    x_{n+1} = argmin_x  E(x) + D(x, x_n) / dt

A :class:`Dissipation` is the functional ``D(., x_n)``: an ordinary functional of the vertex
positions ``x`` (value, gradient, Hessian, selections, everything an energy has), with the
previous state ``x_n`` as its :attr:`~Dissipation.previous` positions, which the flow sets
before each step.  ``D`` is zero, with zero gradient, at ``x = x_n``, and convex in ``x``, so
each step is a well-posed minimization whose first-order condition is the flow's implicit
Euler equation ``dD/dx (x_{n+1}) / dt = -dE/dx (x_{n+1})``.

:class:`Friction` is the first: the network–solvent friction of Tanaka and Fillmore, a drag
on every piece of polymer proportional to its velocity relative to the (still) solvent.  A
dissipation that also depends on other unknowns (a poroelastic solvent flux, a Darcy
dissipation with pressure as a field) subclasses :class:`Dissipation` the same way.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray
from ..errors import FunctionalError, ParameterError
from ..mesh import measure as _m
from .base import Functional

if TYPE_CHECKING:
    from ..mesh.mesh import Mesh

__all__ = ["Dissipation", "Friction"]


class Dissipation(Functional):
    """Base class of a dissipation ``D(x, x_n)``: a functional of the positions ``x`` that
    depends on the previous state ``x_n`` (:attr:`previous`).

    A subclass writes the usual kernels (:class:`~shapeopt.functionals.base.Functional`) and
    reads the previous positions of each element's vertices from ``el.data["previous"]``
    (``(n, k+1, dim)``, gathered from :attr:`previous` on every evaluation).  It must be zero
    with a zero gradient at ``x = previous`` and convex, so that a flow step
    ``min E + D / dt`` is as well posed as its energy allows.

    Parameters
    ----------
    previous : array_like (nv, dim), optional
        The state the cost is measured from; default: the reference's vertices, for
        subclasses built on a reference mesh.
    """

    def __init__(self, previous: ArrayLike | None = None) -> None:
        self._previous: FloatArray | None = None
        if previous is not None:
            self.previous = previous

    @property
    def previous(self) -> FloatArray:
        """The previous state's vertex positions ``(nv, dim)`` (a copy is kept: moving the mesh
        afterwards does not move them)."""
        if self._previous is None:
            raise FunctionalError(f"{type(self).__name__} has no previous state: set .previous = mesh.vertices")
        return self._previous

    @previous.setter
    def previous(self, positions: ArrayLike) -> None:
        positions = np.array(positions, dtype=float)
        if positions.ndim != 2 or not np.all(np.isfinite(positions)):
            raise ParameterError("the previous state must be finite vertex positions (nv, dim)")
        self._previous = positions

    def element_data(self, mesh, grade):
        previous = self.previous
        if previous.shape != mesh.vertices.shape:
            raise FunctionalError(
                f"{type(self).__name__}'s previous state has {previous.shape[0]} vertices in {previous.shape[1]}D, "
                f"the mesh {mesh.nv} in {mesh.dim}D: set .previous to positions of this mesh")
        return {"previous": previous[mesh.cells(grade)]}


def _mass_weights(kp1: int, lumped: bool) -> FloatArray:
    """The ``(k+1, k+1)`` mass matrix of a unit-measure simplex with ``k+1`` vertices, for
    piecewise-linear functions: ``(1 + delta_ab) / ((k+1)(k+2))`` exactly (consistent), or
    ``delta_ab / (k+1)`` (lumped: each vertex carries its share of the measure)."""
    if lumped:
        return np.eye(kp1) / kp1
    return (np.ones((kp1, kp1)) + np.eye(kp1)) / (kp1 * (kp1 + 1))


class Friction(Dissipation):
    """Friction between a body and a still medium, per *reference* measure::

        D(x, x_n) = integral over the reference of  coefficient / 2 * |x - x_n|^2  dV_0

    with ``x - x_n`` the displacement since the previous state, piecewise linear on each
    element.  In a gradient flow (:class:`~shapeopt.optimize.flow.GradientFlow`) the force
    balance is ``coefficient * velocity = div(stress)`` per reference volume: Tanaka and
    Fillmore's network–solvent friction, where ``coefficient`` is the friction ``f`` per unit
    reference volume, so a gel's collective diffusion constant is ``D = (K + 4 mu / 3) / f``
    (docs/kinetics.md has how to set it from a measured one).  The friction is charged per
    piece of material (its reference measure), so a swollen element does not drag more
    because it grew: its polymer is the same.

    Parameters
    ----------
    coefficient : float or array_like
        ``f``: the friction per unit reference measure and unit velocity (> 0); or one value
        per top-grade element.
    reference : Mesh
        The reference (undeformed) state, whose element measures weigh the friction; its
        vertices are the first previous state.
    lumped : bool
        Each vertex carries the friction of its share of the measure (a diagonal mass
        matrix) instead of the exact integral of the piecewise-linear displacement
        (default False: exact, which is what converges to the continuum at the rate of the
        energy's discretization; lumping is the cheaper first-order choice of explicit
        schemes).

    Examples
    --------
    >>> import shapeopt as so
    >>> ball = so.meshgen.ball(radius=1.0, h=0.5, seed=0)
    >>> friction = so.Friction(2.0, reference=ball)
    >>> moved = ball.with_vertices(ball.vertices + [0.1, 0.0, 0.0])
    >>> volume = so.Volume().total(ball)
    >>> abs(friction.total(moved) - 2.0 / 2 * 0.1**2 * volume) < 1e-12  # a uniform shift
    True
    """

    elementwise = True

    def __init__(self, coefficient: float | ArrayLike = 1.0, *, reference: Mesh, lumped: bool = False) -> None:
        if not hasattr(reference, "cells") or not hasattr(reference, "vertices"):
            raise ParameterError(f"reference must be a shapeopt.Mesh, got {type(reference).__name__}")
        coefficient = np.asarray(coefficient, dtype=float)
        if coefficient.ndim > 1 or not np.all(np.isfinite(coefficient)) or np.any(coefficient <= 0):
            raise ParameterError("the friction coefficient must be positive and finite: one number, or one per element")
        k = reference.max_grade if self.grade is None else int(self.grade)
        measures = _m.measure(reference.vertices[reference.cells(k)])
        if coefficient.ndim == 1 and coefficient.shape[0] != measures.shape[0]:
            raise ParameterError(f"the friction has {coefficient.shape[0]} values, the reference has "
                                 f"{measures.shape[0]} grade-{k} elements: give one per element")
        super().__init__(reference.vertices)
        self.coefficient: float | FloatArray = float(coefficient) if coefficient.ndim == 0 else coefficient
        self.reference: Mesh = reference
        self.lumped: bool = bool(lumped)
        self._weight: FloatArray = coefficient * measures  # f |e|_0 per element

    def element_data(self, mesh, grade):
        if mesh.count(grade) != self._weight.shape[0]:
            raise FunctionalError(
                f"Friction was built on a reference with {self._weight.shape[0]} grade-{grade} elements; this mesh "
                f"has {mesh.count(grade)}: evaluate it on meshes with the reference's topology")
        data = super().element_data(mesh, grade)
        data["weight"] = self._weight
        return data

    def _mass(self, kp1):
        return _mass_weights(kp1, self.lumped)

    def element_values(self, el):
        U = el.X - el.data["previous"]  # (n, k+1, dim) displacements
        M = self._mass(U.shape[1])
        return 0.5 * el.data["weight"] * np.einsum("nai,ab,nbi->n", U, M, U, optimize=True)

    def element_gradients(self, el):
        U = el.X - el.data["previous"]
        M = self._mass(U.shape[1])
        MU = np.einsum("ab,nbi->nai", M, U, optimize=True)
        w = el.data["weight"]
        return 0.5 * w * np.einsum("nai,nai->n", U, MU), w[:, None, None] * MU

    def element_hessians(self, el):
        n, kp1, dim = el.X.shape
        block = np.einsum("ab,ij->aibj", self._mass(kp1), np.eye(dim))
        return el.data["weight"][:, None, None, None, None] * block[None]
