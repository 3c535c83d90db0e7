"""What :func:`~.geometry.check_geometry` reports: one :class:`ObstacleCheck` per obstacle (per
bead of a packing), the obstacle centres inside the gel (:class:`CenterInside`), inverted and
degenerate elements, gathered in a :class:`GeometryReport` whose problems are sentences that
say what to do; :class:`GeometryError` raises them."""

from dataclasses import dataclass, field

import numpy as np

from shapeopt.errors import ShapeOptError

__all__ = ["GeometryError", "GeometryReport", "ObstacleCheck", "CenterInside", "RELATIVE_FLOOR"]

#: relative floor of every tolerance (times R for a curved obstacle, times the mesh's
#: bounding-box diagonal for a flat one)
RELATIVE_FLOOR = 1e-9


class GeometryError(ShapeOptError):
    """A gel's geometry fails :func:`~.geometry.check_geometry`; the message lists the problems.

    Attributes
    ----------
    report : GeometryReport
    problems : list of str
    """

    def __init__(self, report):
        self.report = report
        self.problems = list(report.problems)
        n = len(self.problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"the gel's geometry fails {n} check{'s' if n != 1 else ''}:\n{lines}")


def _py(value):
    """Plain Python (JSON-ready) version of numpy scalars and arrays."""
    if isinstance(value, np.ndarray):
        return [_py(v) for v in value.tolist()] if value.dtype.kind == "f" else value.tolist()
    if isinstance(value, (list, tuple)):
        return [_py(v) for v in value]
    if isinstance(value, dict):
        return {k: _py(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


@dataclass
class ObstacleCheck:
    """How one obstacle (one bead of a :class:`~shapeopt_hydrogel.obstacles.Beads`) meets
    the gel's boundary.

    Attributes
    ----------
    label : str
        What the problems call it: ``"bead 7 (radius 0.3)"``, ``"obstacle 1 (Plane(...))"``.
    kind : str
        What the obstacle calls itself (its ``kind``: ``"bead"``, ``"sphere"``, ``"ellipsoid"``,
        ``"superellipsoid"``, ``"plane"``, ``"level set"``, or a plugin's own).
    obstacle : int or None
        Its position in the ``obstacles`` given (``None``: from ``bead_centers``).
    bead : int or None
        The bead's index among its obstacle's centres (``None``: not a bead).
    method : str
        ``"exact"`` (closed forms: spheres, beads, planes) or ``"converged"`` (a converged
        minimization over each face: ellipsoids, superellipsoids, level sets).
    radius : float or None
        ``R`` of the chord error: the obstacle's smallest radius of curvature (``None`` for a
        flat obstacle, or one whose curvature is unknown).
    center : list of float or None
        A point known to lie inside it (a sphere's centre; ``None`` for a plane).
    center_element : int or None
        The gel's element that contains its centre (``None``: the centre is outside the gel).
    depth : float or None
        How deep the gel reaches into it: the largest penetration of a boundary face (minus
        its least signed distance, ``R - dist(c, face)`` for a sphere); when its centre is
        inside the gel, the centre's depth in the obstacle plus its distance to the gel's
        boundary (the gel covers it that deep).  Negative: the clearance.  ``None``: no boundary
        face comes near the obstacle (within two face sizes of it).
    tolerance : float or None
        The tolerance of that face (the nearest one when the centre is inside).
    face : int or None
        That face's id, into ``mesh.cells(dim - 1)``.
    point : list of float or None
        Its deepest point.
    faces_beyond : int
        Boundary faces deeper than their tolerance.
    beyond_depth, beyond_tolerance : float or None
        The penetration and tolerance of the deepest of those faces (``None`` if there is
        none; usually the deepest face itself, but a deeper face may be within a larger
        tolerance).
    faces_between : int
        Those of them whose vertices are all within the tolerance: the face cuts into the
        obstacle between its vertices, which vertex constraints cannot prevent.
    vertices_inside : int
        Boundary vertices deeper than the tolerance of one of their faces: the vertex
        constraint itself did not hold.
    vertex_depth : float or None
        The deepest of those vertices (``None`` if there is none).
    oversized_faces : int
        Faces in contact (closer than ``1e-6 R``) whose circumradius is at least ``R``: the
        contact is not resolved.
    largest_contact_face : float or None
        The largest circumradius among those faces.
    """

    label: str
    kind: str
    obstacle: int | None
    bead: int | None
    method: str
    radius: float | None = None
    center: list | None = None
    center_element: int | None = None
    depth: float | None = None
    tolerance: float | None = None
    face: int | None = None
    point: list | None = None
    faces_beyond: int = 0
    beyond_depth: float | None = None
    beyond_tolerance: float | None = None
    faces_between: int = 0
    vertices_inside: int = 0
    vertex_depth: float | None = None
    oversized_faces: int = 0
    largest_contact_face: float | None = None

    @property
    def ok(self):
        return self.center_element is None and self.faces_beyond == 0 and self.oversized_faces == 0

    def problem(self):
        """One sentence saying what is wrong and what to do, or ``None``."""
        if self.ok:
            return None
        curved = self.radius is not None  # a chord-error allowance: a known, finite curvature
        flat = self.kind == "plane"
        what = "bead" if self.kind == "bead" else "obstacle"
        parts = []
        if self.center_element is not None:
            c = ", ".join(f"{x:.3g}" for x in self.center)
            parts.append(f"its centre ({c}) is inside the gel (element {self.center_element}), which covers "
                         f"it {self.depth:.3g} deep")
        if self.faces_beyond:
            n = self.faces_beyond
            if flat:
                allowance = "the rounding floor"
            elif not curved:
                allowance = "its curvature is unknown, so only the rounding floor"
            elif self.beyond_tolerance <= 2 * RELATIVE_FLOOR * self.radius:
                allowance = f"no chord-error allowance for a face larger than the {what}"
            else:
                allowance = "from the chord error"
                if self.kind not in ("bead", "sphere"):
                    allowance += f" with its smallest radius of curvature {self.radius:.3g}"
            parts.append(f"{n} boundary face{'s cut up to' if n != 1 else ' cuts'} "
                         f"{self.beyond_depth:.3g} into it (tolerance {self.beyond_tolerance:.3g}, {allowance})")
        if self.vertices_inside:
            n = self.vertices_inside
            parts.append(f"{n} boundary vert{'ices are' if n != 1 else 'ex is'} {'behind' if flat else 'inside'} "
                         f"it, up to {self.vertex_depth:.3g} deep: the solve did not keep the gel out of it "
                         f"(not a feasible state; check that the run converged)")
        if self.oversized_faces:
            parts.append(f"the contact is not resolved: boundary faces near the {what} are larger than the {what} "
                         f"({self.oversized_faces} in contact, circumradius up to {self.largest_contact_face:.3g} "
                         f"against radius {self.radius:.3g})")
        if not flat and (self.oversized_faces or self.faces_between or self.center_element is not None):
            advice = f"refine the gel's surface (--surface-mesh-size) near {'the beads' if what == 'bead' else 'it'}"
            if self.center_element is not None:
                advice += f", and start with every {what} outside the gel"
            parts.append(advice)
        return f"{self.label}: " + "; ".join(parts)

    def as_dict(self):
        d = {k: _py(getattr(self, k)) for k in self.__dataclass_fields__}
        d["ok"] = self.ok
        return d


@dataclass
class CenterInside:
    """An obstacle's centre that lies inside the gel.

    Attributes
    ----------
    label : str
    obstacle : int or None
    bead : int or None
    center : list of float
    element : int
        A top-grade element of the gel that contains it.
    """

    label: str
    obstacle: int | None
    bead: int | None
    center: list
    element: int

    def problem(self):
        c = ", ".join(f"{x:.3g}" for x in self.center)
        return (f"{self.label}: its centre ({c}) is inside the gel (element {self.element}): the gel has closed "
                f"over it; refine the gel's surface (--surface-mesh-size) near the beads, and start with every "
                f"obstacle outside the gel")

    def as_dict(self):
        return {k: _py(getattr(self, k)) for k in self.__dataclass_fields__}


@dataclass
class GeometryReport:
    """What :func:`check_geometry` found.

    Attributes
    ----------
    obstacles : list of ObstacleCheck
        One per obstacle, one per bead of a :class:`~shapeopt_hydrogel.obstacles.Beads`.
    faces_beyond : int
        Boundary faces deeper than their tolerance into at least one obstacle.
    centers_inside : list of CenterInside
        Every obstacle centre inside the gel (its :class:`ObstacleCheck` says so too).
    inverted : ndarray of int or None
        Top-grade elements whose orientation differs from the reference's (``None``: no
        reference was given).
    degenerate : ndarray of int
        Top-grade elements of zero volume (``|V| <= 1e-12 l_max^dim``).
    problems : list of str
        One sentence per problem, each saying what to do.
    faces_checked, elements_checked : int
    """

    obstacles: list = field(default_factory=list)
    faces_beyond: int = 0
    centers_inside: list = field(default_factory=list)
    inverted: np.ndarray | None = None
    degenerate: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    problems: list = field(default_factory=list)
    faces_checked: int = 0
    elements_checked: int = 0

    @property
    def ok(self):
        """No problem found."""
        return not self.problems

    def raise_if_failed(self):
        """Raise :class:`GeometryError` listing the problems; return the report if none."""
        if self.problems:
            raise GeometryError(self)
        return self

    def as_dict(self):
        """Plain lists, numbers, strings and ``None`` only (``json.dumps`` takes it)."""
        return {
            "ok": self.ok,
            "problems": list(self.problems),
            "faces_checked": int(self.faces_checked),
            "elements_checked": int(self.elements_checked),
            "faces_beyond": int(self.faces_beyond),
            "obstacles": [c.as_dict() for c in self.obstacles],
            "centers_inside": [c.as_dict() for c in self.centers_inside],
            "inverted": None if self.inverted is None else _py(self.inverted),
            "degenerate": _py(self.degenerate),
        }

    def __str__(self):
        head = (f"geometry {'ok' if self.ok else 'FAILS'}: {self.faces_checked} boundary faces against "
                f"{len(self.obstacles)} obstacle{'s' if len(self.obstacles) != 1 else ''}, "
                f"{self.elements_checked} elements")
        return "\n".join([head] + [f"  - {p}" for p in self.problems])
