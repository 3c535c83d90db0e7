"""A body's surface kept free of self-intersection, by a barrier between its own faces.

Where a gel wraps a small bead or folds between beads, its surface can meet itself, and no
obstacle constraint stops it passing through itself.  :class:`SelfContact` is an energy term
(added with ``problem.add_energy``) that stands in for the one-sided constraint "no two
non-adjacent surface primitives closer than zero":

* its **value** is the incremental-potential-contact barrier over every (vertex, face) and
  (edge, edge) pair of the surface closer than ``dhat``, zero beyond: ``stiffness * b(d)`` with
  ``b(d) = -(d - dhat)^2 log(d / dhat)``, infinite at contact, with exact gradient and Hessian
  (:mod:`ipctk`, the IPC toolkit);
* it **refuses every step** along which the surface would touch itself (continuous collision
  detection of the straight step, :func:`ipctk.is_step_collision_free`), so no iterate of any
  method passes through;
* it **reports** whether a state's surface intersects itself (:meth:`SelfContact.intersects`),
  which the check after a solve includes.

The barrier acts only within ``dhat`` (default a hundredth of the surface's mean edge
length), so a surface that never comes that close to itself is untouched: the default is a
numerical device, not a change of the physics.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import scipy.sparse as sp

from ..errors import MeshError, ParameterError
from ..terms import Term

if TYPE_CHECKING:
    from ..dofs import DofBlock, DofLayout, State
    from ..mesh import Mesh

__all__ = ["SelfContact", "DHAT_FRACTION"]

#: the barrier's default range, as a fraction of the surface's mean edge length
DHAT_FRACTION = 1e-2


def _ipctk():
    import ipctk  # a compiled wheel, loaded when a self-contact is made

    return ipctk


class SelfContact(Term):
    """The boundary surface of ``mesh`` kept from touching itself (module docstring).

    Parameters
    ----------
    mesh : Mesh
        The body: a volume mesh (its boundary faces are the surface) or a triangulated
        surface in 3D (segments in 2D).
    dhat : float, optional
        The barrier's range, a length (default: ``1e-2`` of the surface's mean edge length).
    stiffness : float, optional
        The barrier's weight, an energy (default 1).
    """

    def __init__(self, mesh: Mesh, dhat: float | None = None, stiffness: float = 1.0) -> None:
        ipctk = _ipctk()
        k = mesh.dim - 1
        if mesh.max_grade == mesh.dim:
            faces = mesh.cells(k)[np.asarray(mesh.boundary(k), dtype=np.int64)]
        elif mesh.max_grade == k:
            faces = mesh.cells(k)
        else:
            raise MeshError(f"SelfContact keeps a surface from touching itself: give a volume mesh or its surface "
                            f"(triangles in 3D, segments in 2D), got {mesh!r}")
        faces = np.asfortranarray(faces, dtype=np.int32)
        if mesh.dim == 3:
            edges = np.asfortranarray(ipctk.edges(faces), dtype=np.int32)
            self.collision_mesh = ipctk.CollisionMesh.build_from_full_mesh(mesh.vertices, edges, faces)
        else:
            self.collision_mesh = ipctk.CollisionMesh.build_from_full_mesh(mesh.vertices, faces)
        self.dim = mesh.dim
        self.nv = mesh.nv
        if dhat is None:
            X = mesh.vertices[faces]
            lengths = np.linalg.norm(np.roll(X, -1, axis=1) - X, axis=2)
            dhat = DHAT_FRACTION * float(lengths.mean())
        self.dhat = float(dhat)
        self.stiffness = float(stiffness)
        if not (np.isfinite(self.dhat) and self.dhat > 0 and np.isfinite(self.stiffness) and self.stiffness > 0):
            raise ParameterError(f"SelfContact needs dhat > 0 and stiffness > 0, got dhat={dhat!r}, stiffness={stiffness!r}")
        self.potential = ipctk.BarrierPotential(self.dhat, self.stiffness)

    # -- geometry -----------------------------------------------------------------------
    def _surface(self, vertices):
        return self.collision_mesh.vertices(np.asfortranarray(vertices, dtype=float))

    def _collisions(self, surface):
        collisions = _ipctk().NormalCollisions()
        collisions.build(self.collision_mesh, surface, self.dhat)
        return collisions

    def intersects(self, vertices: np.ndarray) -> bool:
        """Whether the surface at these vertex positions ``(nv, dim)`` intersects itself."""
        return bool(_ipctk().has_intersections(self.collision_mesh, self._surface(vertices)))

    def closest_approach(self, vertices: np.ndarray) -> float:
        """The least distance between two non-adjacent primitives of the surface within the
        barrier's range (``inf`` where none comes that close)."""
        surface = self._surface(vertices)
        collisions = self._collisions(surface)
        if len(collisions) == 0:
            return float("inf")
        d2 = collisions.compute_minimum_distance(self.collision_mesh, surface)
        return float(np.sqrt(d2))

    # -- the term -----------------------------------------------------------------------
    def value(self, state: State) -> float:
        surface = self._surface(state.mesh.vertices)
        return float(self.potential(self._collisions(surface), self.collision_mesh, surface))

    def gradients(self, state: State, layout: DofLayout) -> tuple[float, list[tuple[DofBlock, Any]]]:
        block = layout.vertex_block
        surface = self._surface(state.mesh.vertices)
        collisions = self._collisions(surface)
        value = float(self.potential(collisions, self.collision_mesh, surface))
        if block is None:
            return value, []
        g = self.collision_mesh.to_full_dof(self.potential.gradient(collisions, self.collision_mesh, surface))
        return value, [(block, np.asarray(g).reshape(self.nv, self.dim))]

    def hessians(self, state: State, layout: DofLayout, psd: bool = False) -> list[tuple[tuple[DofBlock, DofBlock], Any]]:
        block = layout.vertex_block
        if block is None:
            return []
        ipctk = _ipctk()
        surface = self._surface(state.mesh.vertices)
        projection = ipctk.PSDProjectionMethod.CLAMP if psd else ipctk.PSDProjectionMethod.NONE
        H = self.potential.hessian(self._collisions(surface), self.collision_mesh, surface, projection)
        return [((block, block), sp.csr_matrix(self.collision_mesh.to_full_dof(H)))]

    def has_hessian(self, layout: DofLayout) -> bool:
        return layout.vertex_block is not None

    def check_step(self, path: Callable[[float], State]) -> str | None:
        start = self._surface(path(0.0).mesh.vertices).copy()  # the state's mesh is reloaded per state
        end = self._surface(path(1.0).mesh.vertices)
        if not _ipctk().is_step_collision_free(self.collision_mesh, start, end):
            return "the step would carry the surface through itself"
        return None

    @property
    def name(self) -> str:
        return "SelfContact"

    def __str__(self) -> str:
        return f"self-contact of the surface (barrier range {self.dhat:.3g}, stiffness {self.stiffness:g})"
