"""Beads that move against a pinning energy: a finite confinement.

The paper's beads are fixed: an infinitely stiff confinement.  In the experiments the beads
are part of a granular packing that yields to the swelling gel.  Here each bead's centre is
a degree of freedom tethered to its place ``c0`` by ``K/2 |c - c0|^2``: the gel pushes the
bead out until the tether's force ``K |c - c0|`` balances the contact forces.  The solve
is one Newton problem over the vertices and the centres together
(:class:`~shapeopt_hydrogel.bead_contacts.BeadContacts` over
:class:`~shapeopt.dofs.Unknowns`); the beads may not press into each other further than they
start (:class:`~shapeopt_hydrogel.bead_contacts.BeadSpacing`) and, as fixed beads, keep every
gel vertex out.  As ``K`` grows the answer approaches the fixed beads'; as it falls the gel
swells more.  See docs/movable-beads.md for ``K`` against the pressure of a packing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

import shapeopt as so
from shapeopt.errors import ParameterError
from shapeopt.geometry import Obstacle

from .bead_contacts import BeadContacts, BeadSpacing
from .obstacles import Beads

if TYPE_CHECKING:
    from shapeopt.dofs import Unknowns
    from shapeopt.mesh import Mesh
    from shapeopt.problem import OptimizationProblem
    from shapeopt.selection import Selection

__all__ = ["TetheredBeads"]


class TetheredBeads(Obstacle):
    """Equal hard beads of radius ``radius`` whose centres are tethered to ``centers`` with
    stiffness ``stiffness`` (energy per length squared, in the gel's units).

    :meth:`add_to` puts them into a problem (unknowns, contacts, spacing, tether); after a
    solve, :attr:`centers` are the solved centres and :meth:`displacements`,
    :meth:`tether_forces`, :meth:`contact_areas` and :meth:`pressures` report them.  As an
    obstacle (:class:`shapeopt.geometry.Obstacle`) its geometry is that of the beads where
    they are now, so the checks and analyses of a solved state see the moved beads.
    """

    kind = "bead"
    exact = True

    def __init__(self, centers: ArrayLike, radius: float, stiffness: float) -> None:
        C = np.array(centers, dtype=float)
        if C.ndim != 2 or C.shape[0] == 0 or not np.all(np.isfinite(C)):
            raise ParameterError(f"TetheredBeads centers must be a finite (n_beads, dim) array, got shape {C.shape}")
        radius, stiffness = float(radius), float(stiffness)
        if not (np.isfinite(radius) and radius > 0):
            raise ParameterError(f"TetheredBeads radius must be a finite number > 0, got {radius!r}")
        if not (np.isfinite(stiffness) and stiffness > 0):
            raise ParameterError(f"TetheredBeads stiffness must be a finite number > 0 (omit it for fixed beads), "
                                 f"got {stiffness!r}")
        self.anchors: NDArray[np.float64] = C
        self.radius: float = radius
        self.stiffness: float = stiffness
        self.unknowns: Unknowns = so.Unknowns(C.copy(), name="bead centres")
        self.contacts: BeadContacts | so.constraints.SurfaceContact | None = None

    @property
    def centers(self) -> NDArray[np.float64]:
        """The current (after a solve: the solved) centres."""
        return self.unknowns.values

    def add_to(self, problem: OptimizationProblem, selection: Selection | None = None,
               contact: str = "surface", unknowns: so.Unknowns | None = None) -> None:
        """Add the beads to ``problem``: their centres as unknowns, the contacts, the pairwise
        spacing and the tether.  ``contact``: ``"surface"`` (default), the whole boundary
        surface of ``selection`` outside every bead where the beads are
        (:class:`shapeopt.constraints.SurfaceContact` moving with the centres), or
        ``"vertices"``, one row per (vertex of ``selection``, bead)
        (:class:`~shapeopt_hydrogel.bead_contacts.BeadContacts`: the paper's model).
        ``unknowns``: the centres' block to use (problems rebuilt around one solved state, as
        a sensitivity's are, share it); default fresh ones from where the beads are now."""
        if contact not in ("vertices", "surface"):
            raise ParameterError(f"TetheredBeads contact must be 'vertices' or 'surface', got {contact!r}")
        # fresh unknowns from where the beads are now: a second solve (a restart from an
        # answer) continues from the solved centres and never shares a block with the first
        self.unknowns = so.Unknowns(self.centers.copy(), name="bead centres") if unknowns is None else unknowns
        problem.add_unknowns(self.unknowns)
        if contact == "surface":
            self.contacts = so.constraints.SurfaceContact(self, selection, moving=self.unknowns)
        else:
            self.contacts = BeadContacts(self.unknowns, self.radius, selection)
        problem.add_constraint(self.contacts)
        if self.anchors.shape[0] > 1:
            problem.add_constraint(BeadSpacing(self.unknowns, self.radius))
        problem.add_energy(so.Tether(self.unknowns, self.stiffness, anchor=self.anchors))

    def report(self, mesh: Mesh, selection: Selection | None = None) -> dict:
        """What a solved state says about the beads (JSON-ready): the stiffness, each bead's
        displacement, the gel's force on it, its contact area and mean pressure."""
        area = self.contact_areas(mesh, selection)
        pressure = self.pressures(mesh, selection)
        finite = np.isfinite(pressure)
        return {"stiffness": self.stiffness, "displacements": self.displacements().tolist(),
                "forces": self.tether_forces().tolist(), "contact_areas": area.tolist(),
                "pressures": [float(p) if ok else None for p, ok in zip(pressure, finite)],
                "mean_displacement": float(np.linalg.norm(self.displacements(), axis=1).mean()),
                "mean_pressure": float(pressure[finite].mean()) if finite.any() else None}

    def as_fixed(self) -> Beads:
        """The beads where they are now, as fixed :class:`~shapeopt_hydrogel.obstacles.Beads`
        (kept until they move)."""
        return self.placed(self.centers)

    def placed(self, positions: ArrayLike) -> Beads:
        """The beads with their centres at ``positions`` ``(n_beads, dim)``, as fixed beads (a
        trial point of a solve moves them; the last one asked is kept:
        :meth:`Beads.placed <shapeopt_hydrogel.obstacles.Beads.placed>` of the beads at their
        anchors)."""
        if getattr(self, "_at_anchors", None) is None:
            self._at_anchors = Beads(self.anchors, self.radius)
        return self._at_anchors.placed(positions)

    def values_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """The level set of the beads where they are now (``>= 0`` outside every bead)."""
        return self.as_fixed().values_at(points)

    # -- the geometry of the beads where they are now -------------------------------------------
    n_parts = property(lambda self: self.as_fixed().n_parts)
    dim = property(lambda self: self.as_fixed().dim)
    scale = property(lambda self: self.radius)
    curvature_radius = property(lambda self: self.radius)

    def point_proximity(self, points, part=None, hint=None):
        return self.as_fixed().point_proximity(points, part)

    def proximity(self, simplices, part=None, start=None):
        return self.as_fixed().proximity(simplices, part, start)

    def first_contact(self, start, end, part=None, gap=0.0, tolerance=None):
        return self.as_fixed().first_contact(start, end, part, gap, tolerance)

    def distance_hessian(self, points, part=None):
        return self.as_fixed().distance_hessian(points, part)

    def near(self, points, reach):
        return self.as_fixed().near(points, reach)

    def part_of(self, points):
        return self.as_fixed().part_of(points)

    def part_label(self, part):
        return self.as_fixed().part_label(part)

    def interior_points(self):
        return self.as_fixed().interior_points()

    def displacements(self) -> NDArray[np.float64]:
        """``c - c0`` per bead ``(n_beads, dim)``."""
        return self.centers - self.anchors

    def tether_forces(self) -> NDArray[np.float64]:
        """The force the gel exerts on each bead at equilibrium, ``K (c - c0)``: what the
        tether holds back ``(n_beads, dim)``."""
        return self.stiffness * self.displacements()

    def contact_areas(self, mesh: Mesh, selection: Selection | None = None, tol: float = 1e-6) -> NDArray[np.float64]:
        """The gel's surface area in contact with each bead ``(n_beads,)``: the tributary
        areas (a third of each adjacent boundary triangle) of the boundary vertices that touch
        bead ``b`` (within ``tol`` of its radius; with the vertices of a face or edge that
        touches it, as a contact held on the whole surface does:
        :func:`shapeopt_hydrogel.analysis.touching_parts`), so a patch narrower than a triangle
        still counts."""
        from .analysis import touching_parts  # the analysis reads solved states: imported where used

        triangles = mesh.cells(2)[mesh.boundary(2)]
        X = mesh.vertices[triangles]
        areas = 0.5 * np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
        tributary = np.bincount(triangles.ravel(), weights=np.repeat(areas / 3.0, 3), minlength=mesh.nv)
        if selection is not None:
            keep = np.zeros(mesh.nv, dtype=bool)
            keep[selection.ids(0)] = True
            tributary = np.where(keep, tributary, 0.0)
        return tributary @ touching_parts(mesh, self.as_fixed(), tol)

    def pressures(self, mesh: Mesh, selection: Selection | None = None, tol: float = 1e-6) -> NDArray[np.float64]:
        """Mean confinement pressure on each bead: ``|K (c - c0)|`` over its contact area
        (NaN for a bead the gel does not touch)."""
        area = self.contact_areas(mesh, selection, tol)
        force = np.linalg.norm(self.tether_forces(), axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(area > 0, force / area, np.nan)

    def __repr__(self) -> str:
        return f"TetheredBeads({self.anchors.shape[0]} beads, radius={self.radius!r}, stiffness={self.stiffness!r})"
