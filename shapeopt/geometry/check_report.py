"""What :func:`~.check.check_geometry` reports: one :class:`ObstacleCheck` per obstacle (per
part of one made of parts, such as the beads of a packing), the obstacles' inside points
that the body covers (:class:`CenterInside`), inverted and degenerate elements, gathered in a
:class:`GeometryReport` whose problems are sentences that say what to do;
:class:`GeometryError` raises them.  A :class:`Wording` names the body and the remedy the
way its application does (a gel, and its mesher's option)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ShapeOptError

__all__ = ["GeometryError", "GeometryReport", "ObstacleCheck", "CenterInside", "Wording", "RELATIVE_FLOOR",
           "SURFACE_FLOOR"]

#: relative floor of every tolerance (times R for a curved obstacle, times the mesh's
#: bounding-box diagonal for a flat one)
RELATIVE_FLOOR = 1e-9
#: how deep (times R, or the bounding-box diagonal) a face may reach into an obstacle that
#: holds the whole surface (:class:`~shapeopt.constraints.SurfaceContact`): none, up to the
#: residual of a converged active set
SURFACE_FLOOR = 1e-6


@dataclass(frozen=True)
class Wording:
    """How the problems name the body and what to refine.

    Attributes
    ----------
    body : str
        The body (``"body"``; ``"gel"`` in the hydrogel study).
    refine : str
        The remedy for faces too coarse for an obstacle, with ``{where}`` for the place.
    """

    body: str = "body"
    refine: str = "refine the body's surface near {where}, or hold its whole surface (SurfaceContact)"


#: the framework's wording
BODY = Wording()


class GeometryError(ShapeOptError):
    """A body's geometry fails :func:`~.check.check_geometry`; the message lists the problems.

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
        super().__init__(f"the {getattr(report, 'wording', BODY).body}'s geometry fails {n} check{'s' if n != 1 else ''}:\n{lines}")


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
    """How one obstacle (one part of it, such as one bead of a packing) meets the body's
    boundary.

    Attributes
    ----------
    label : str
        What the problems call it: ``"bead 7 (radius 0.3)"``, ``"obstacle 1 (Plane(...))"``.
    kind : str
        What the obstacle calls itself (its ``kind``: ``"bead"``, ``"sphere"``, ``"ellipsoid"``,
        ``"superellipsoid"``, ``"plane"``, ``"level set"``, or a plugin's own).
    obstacle : int or None
        Its position in the ``obstacles`` given (``None``: added by the application, such as
        beads given as arrays).
    bead : int or None
        The part's index among its obstacle's parts (a bead's among its packing's; ``None``:
        an obstacle of one part).
    method : str
        ``"exact"`` (closed forms: spheres, beads, planes) or ``"converged"`` (a converged
        minimization over each face: ellipsoids, superellipsoids, level sets).
    radius : float or None
        ``R`` of the chord error: the obstacle's smallest radius of curvature (``None`` for a
        flat obstacle, or one whose curvature is unknown).
    center : list of float or None
        A point known to lie inside it: its own (a sphere's centre), or for an obstacle that
        knows none (a level set, a plane) a point just inside its surface where it comes
        closest to the body's vertices (``None``: no such point found).
    witness : str
        What ``center`` is: ``"centre"`` (the obstacle's own) or ``"point"`` (found near the
        body).
    center_element : int or None
        The body's element that contains ``center`` (``None``: it is outside the body).
    depth : float or None
        How deep the body reaches into it: the largest penetration of a boundary face (minus
        its least signed distance, ``R - dist(c, face)`` for a sphere); when ``center`` is
        inside the body, its depth in the obstacle plus its distance to the body's boundary
        (the body covers it that deep).  Negative: the clearance.  ``None``: no boundary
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
    held : str
        How the solve held the surface against it: ``"vertices"`` (a face may dip by its
        chord error) or ``"surface"`` (no face may reach in further than ``1e-6 R``:
        :data:`SURFACE_FLOOR`).
    vertices_inside : int
        Boundary vertices deeper than the tolerance of one of their faces: the vertex
        constraint itself did not hold.
    vertex_depth : float or None
        The deepest of those vertices (``None`` if there is none).
    oversized_faces : int
        Faces in contact (closer than ``1e-6 R``) whose circumradius is at least ``R``: held
        at their vertices only, the contact is not resolved (a problem); held on the whole
        surface, it is coarse (reported, not a problem).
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
    witness: str = "centre"
    held: str = "vertices"
    wording: Wording = field(default=BODY, repr=False, compare=False)

    @property
    def unresolved(self) -> bool:
        """Faces larger than the obstacle touch it while only their vertices are held: it can
        slip between them.  (Held on the whole surface, such faces cannot cut in: the contact
        is coarse, not wrong.)"""
        return self.oversized_faces > 0 and self.held == "vertices"

    @property
    def ok(self):
        return self.center_element is None and self.faces_beyond == 0 and not self.unresolved

    def problem(self):
        """One sentence saying what is wrong and what to do, or ``None``."""
        if self.ok:
            return None
        curved = self.radius is not None  # a chord-error allowance: a known, finite curvature
        flat = self.kind == "plane"
        what = "bead" if self.kind == "bead" else "obstacle"
        parts = []
        body = self.wording.body
        if self.center_element is not None:
            c = ", ".join(f"{x:.3g}" for x in self.center)
            witness = "its centre" if self.witness == "centre" else "a point inside it"
            parts.append(f"{witness} ({c}) is inside the {body} (element {self.center_element}), which covers "
                         f"it {self.depth:.3g} deep")
        if self.faces_beyond:
            n = self.faces_beyond
            if self.held == "surface":
                allowance = "its whole surface is held, so no allowance"
            elif flat:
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
                         f"it, up to {self.vertex_depth:.3g} deep: the solve did not keep the {body} out of it "
                         f"(not a feasible state; check that the run converged)")
        if self.unresolved:
            parts.append(f"the contact is not resolved: boundary faces near the {what} are larger than the {what} "
                         f"({self.oversized_faces} in contact, circumradius up to {self.largest_contact_face:.3g} "
                         f"against radius {self.radius:.3g})")
        if not flat and (self.unresolved or self.faces_between or self.center_element is not None):
            advice = self.wording.refine.format(where="the beads" if what == "bead" else "it")
            if self.center_element is not None:
                advice += f", and start with every {what} outside the {body}"
            parts.append(advice)
        return f"{self.label}: " + "; ".join(parts)

    def as_dict(self):
        d = {k: _py(getattr(self, k)) for k in self.__dataclass_fields__ if k != "wording"}
        d["ok"] = self.ok
        return d


@dataclass
class CenterInside:
    """An obstacle's inside point that lies inside the body.

    Attributes
    ----------
    label : str
    obstacle : int or None
    bead : int or None
    center : list of float
    element : int
        A top-grade element of the body that contains it.
    """

    label: str
    obstacle: int | None
    bead: int | None
    center: list
    element: int
    wording: Wording = field(default=BODY, repr=False, compare=False)

    def problem(self):
        c = ", ".join(f"{x:.3g}" for x in self.center)
        body = self.wording.body
        return (f"{self.label}: its centre ({c}) is inside the {body} (element {self.element}): the {body} has "
                f"closed over it; {self.wording.refine.format(where='the beads')}, and start with every obstacle "
                f"outside the {body}")

    def as_dict(self):
        return {k: _py(getattr(self, k)) for k in self.__dataclass_fields__ if k != "wording"}


@dataclass
class GeometryReport:
    """What :func:`check_geometry` found.

    Attributes
    ----------
    obstacles : list of ObstacleCheck
        One per obstacle, one per part of an obstacle made of parts (a bead of a packing).
    faces_beyond : int
        Boundary faces deeper than their tolerance into at least one obstacle.
    centers_inside : list of CenterInside
        Every obstacle's inside point inside the body (its :class:`ObstacleCheck` says so too).
    inverted : ndarray of int or None
        Top-grade elements whose orientation differs from the reference's (``None``: no
        reference was given).
    degenerate : ndarray of int
        Top-grade elements of zero volume (``|V| <= 1e-12 l_max^dim``).
    problems : list of str
        One sentence per problem, each saying what to do.
    faces_checked, elements_checked : int
    self_intersecting : bool or None
        Whether the surface intersects itself (``None``: not checked; a problem with a
        self-contact term checks it).
    """

    obstacles: list = field(default_factory=list)
    faces_beyond: int = 0
    centers_inside: list = field(default_factory=list)
    inverted: np.ndarray | None = None
    degenerate: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    problems: list = field(default_factory=list)
    faces_checked: int = 0
    elements_checked: int = 0
    self_intersecting: bool | None = None
    wording: Wording = field(default=BODY, repr=False, compare=False)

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
            "deepest_face": _py(self.deepest_face),
            "self_intersecting": self.self_intersecting,
        }

    @property
    def deepest_face(self) -> float | None:
        """The deepest any boundary face reaches into any obstacle (negative: the least
        clearance; ``None``: no face came near one)."""
        depths = [c.depth for c in self.obstacles if c.depth is not None]
        return max(depths) if depths else None

    def __str__(self):
        head = (f"geometry {'ok' if self.ok else 'FAILS'}: {self.faces_checked} boundary faces against "
                f"{len(self.obstacles)} obstacle{'s' if len(self.obstacles) != 1 else ''}, "
                f"{self.elements_checked} elements")
        return "\n".join([head] + [f"  - {p}" for p in self.problems])
