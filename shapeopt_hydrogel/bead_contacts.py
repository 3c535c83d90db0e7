"""Hard beads as one smooth constraint per bead: every (vertex, bead) pair is a row.

The union of the beads as one level set, ``min_b |x - c_b|^2 / R^2 - 1``, has a crease
where neighbouring beads overlap (the paper's packings do): a vertex pressed into the crease
sees its constraint's gradient jump, reprojection fails there and fixed-step descent stalls.
Here each bead keeps its own level set ``f_b(x) = |x - c_b|^2 / R^2 - 1 >= 0`` on every
vertex of the selection, so a vertex in a crease simply has two active rows and the active
set projects onto their intersection.  Everything is vectorized over the pairs (a
``(n_vertices, n_beads)`` grid); the barrier energy that stands in for the contacts while
Newton finds them, the curvature of the rows and the tunnel test (a step whose path dips
deeper into a bead than ``R (1 - 1/sqrt 2)`` went through it) come with it.
"""

import numpy as np
import scipy.sparse as sp

from shapeopt.constraints import Constraint, ConstraintRows
from shapeopt.errors import ParameterError
from shapeopt.functionals import assemble
from shapeopt.functionals.barrier import barrier_terms
from shapeopt.functionals.base import psd_blocks
from shapeopt.terms import Term

__all__ = ["BeadContacts", "BeadBarrier"]

#: a chord across a quarter turn of a unit circle dips this deep below the arc
_QUARTER_TURN_SAGITTA = 1.0 - np.sqrt(0.5)


class BeadContacts(Constraint):
    """Every vertex of ``selection`` outside every bead: one one-sided row per (vertex, bead).

    Parameters
    ----------
    centers : array_like (n_beads, dim)
    radius : float
        The beads' common radius.
    selection : shapeopt.Selection, optional
        The vertices that may touch (the gel's boundary); default every vertex.

    Rows are vertex-major: row ``v * n_beads + b`` is ``|x_v - c_b|^2 / R^2 - 1``.
    """

    onesided = True

    def __init__(self, centers, radius, selection=None):
        C = np.array(centers, dtype=float)
        if C.ndim == 1:
            C = C[None, :]
        if C.ndim != 2 or C.shape[0] == 0 or not np.all(np.isfinite(C)):
            raise ParameterError(f"BeadContacts centers must be a finite (n_beads, dim) array, got shape {np.shape(centers)}")
        radius = float(radius)
        if not (np.isfinite(radius) and radius > 0):
            raise ParameterError(f"BeadContacts radius must be a finite number > 0, got {radius!r}")
        self.centers = C
        self.radius = radius
        self.selection = selection

    @property
    def n_beads(self):
        return self.centers.shape[0]

    @property
    def tunnel_depth(self):
        """Depth past which a straight step went through a bead, not round it."""
        return _QUARTER_TURN_SAGITTA * self.radius

    def vertex_ids(self, mesh):
        return np.arange(mesh.nv) if self.selection is None else self.selection.ids(0)

    def offsets(self, mesh):
        """``(ids, u)``: the vertices and ``u = (x_v - c_b) / R``, shape ``(n, n_beads, dim)``."""
        ids = self.vertex_ids(mesh)
        u = (mesh.vertices[ids][:, None, :] - self.centers[None, :, :]) / self.radius
        return ids, u

    # -- the constraint protocol --------------------------------------------------------------
    def rows(self, state, layout):
        mesh = state.mesh
        ids, u = self.offsets(mesh)
        n, nb, dim = u.shape
        residual = np.einsum("vbi,vbi->vb", u, u).ravel() - 1.0
        cells = np.repeat(ids, nb)[:, None]
        grads = (2.0 / self.radius) * u.reshape(n * nb, 1, dim)
        J = assemble.element_jacobian(cells, grads, mesh.nv * dim)
        return ConstraintRows.of(self, residual, layout.place_columns([(layout.vertex_block, J)], residual.shape[0]),
                                 onesided=True)

    def has_curvature(self, layout):
        return layout.vertex_block is not None

    def curvature(self, state, layout, weights):
        """Each row's Hessian is ``2 I / R^2`` on its vertex: the weighted sum is diagonal."""
        mesh = state.mesh
        ids = self.vertex_ids(mesh)
        per_vertex = np.zeros(mesh.nv)
        per_vertex[ids] = weights.reshape(ids.shape[0], self.n_beads).sum(axis=1)
        H = sp.diags(np.repeat(per_vertex * (2.0 / self.radius**2), mesh.dim), format="csr")
        return layout.place_hessian([((layout.vertex_block, layout.vertex_block), H)])

    def barrier(self, gap, stiffness):
        return BeadBarrier(self, gap, stiffness)

    def penetration(self, state):
        _, u = self.offsets(state.mesh)
        return np.maximum((1.0 - np.sqrt(np.einsum("vbi,vbi->vb", u, u))) * self.radius, 0.0).ravel()

    def through(self, state):
        return self.penetration(state) > self.tunnel_depth

    def __str__(self):
        where = "every vertex" if self.selection is None else repr(self.selection)
        return f"bead contacts: {self.n_beads} beads of radius {self.radius:g}, {where} outside each"


class BeadBarrier(Term):
    """``stiffness * sum_{v,b} B(f_b(x_v) / gap)`` (the clamped log barrier of
    :mod:`shapeopt.functionals.barrier`) for a :class:`BeadContacts`: zero where a vertex is
    farther than ``gap`` (in level-set units) from a bead, infinite at its surface; it also
    refuses a step whose straight path carries a vertex through a bead."""

    #: interior points of a step where the path is checked
    PATH_POINTS = (0.25, 0.5, 0.75)

    def __init__(self, contacts, gap, stiffness):
        for name, value in (("gap", gap), ("stiffness", stiffness)):
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"BeadBarrier {name} must be a finite number > 0, got {value!r}")
        self.contacts = contacts
        self.gap = float(gap)
        self.stiffness = float(stiffness)

    def _near(self, mesh):
        """The pairs within the barrier's range: vertex positions in ``ids``, bead indices,
        scaled offsets ``u`` and barrier arguments ``s``."""
        ids, u = self.contacts.offsets(mesh)
        s = (np.einsum("vbi,vbi->vb", u, u) - 1.0) / self.gap
        v, b = np.nonzero(s < 1.0)
        return ids, v, u[v, b], s[v, b]

    def value(self, state):
        _, _, _, s = self._near(state.mesh)
        B, _, _ = barrier_terms(s)
        return self.stiffness * float(np.sum(B))

    def gradients(self, state, layout):
        mesh = state.mesh
        ids, v, u, s = self._near(mesh)
        B, dB, _ = barrier_terms(s)
        with np.errstate(invalid="ignore"):
            per_pair = (self.stiffness * dB / self.gap * 2.0 / self.contacts.radius)[:, None] * u
        g = assemble.scatter_gradient(ids[v][:, None], per_pair[:, None, :], mesh.nv)
        return self.stiffness * float(np.sum(B)), [(layout.vertex_block, g)]

    def hessians(self, state, layout, psd=False):
        mesh = state.mesh
        ids, v, u, s = self._near(mesh)
        _, dB, d2B = barrier_terms(s)
        R, dim = self.contacts.radius, mesh.dim
        grad_f = (2.0 / R) * u  # d f / d x per pair
        with np.errstate(invalid="ignore"):
            blocks = (self.stiffness * d2B / self.gap**2)[:, None, None] * grad_f[:, :, None] * grad_f[:, None, :]
            blocks += (self.stiffness * dB / self.gap * 2.0 / R**2)[:, None, None] * np.eye(dim)[None]
        blocks = blocks[:, None, :, None, :]
        if psd:
            blocks = psd_blocks(blocks)
        H = assemble.scatter_hessian(ids[v][:, None], blocks, mesh.nv)
        return [((layout.vertex_block, layout.vertex_block), H)]

    def has_hessian(self, layout):
        return layout.vertex_block is not None

    def check_step(self, path):
        for t in self.PATH_POINTS:
            if np.any(self.contacts.through(path(t))):
                return "the step would carry a vertex through a bead"
        return None

    @property
    def name(self):
        return "BeadBarrier"
