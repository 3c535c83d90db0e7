"""Mesh generation (``so.meshgen``): balls, spheres, boxes, lines and level-set domains.

Every generator returns a :class:`~shapeopt.mesh.Mesh` with no unused vertices whose
top-dimensional elements (edges on a line, triangles in the plane, tetrahedra in space) are
all positively oriented; closed surfaces have outward normals.  Results are deterministic:
the same arguments (and ``seed``) give the same mesh.

Unstructured meshes come from a DistMesh-style algorithm (Persson & Strang 2004): points
start on a well-shaped lattice (hexagonal in 2D, body-centred cubic in 3D), repel each other
along the edges of their Delaunay triangulation (``scipy.spatial.Delaunay``) until the
edge lengths even out, and points that leave the domain are projected back onto its
boundary.  The final triangulation is cleaned: elements outside the domain and flat
boundary elements are removed, interior slivers are broken up by nudging their vertices and
re-triangulating, boundary vertices are projected onto the boundary one last time.

One module per step: :mod:`.sizing` (size fields), :mod:`.points` (starting points),
:mod:`.spreading` (the spring relaxation), :mod:`.tetrahedralize` (triangulation and
repair), :mod:`.surface` (distances and projections onto the boundary), and the generators
:mod:`.balls`, :mod:`.simple` and :mod:`.levelset`.  Refinement and quality
(:func:`refine`, :func:`quality`, ...) come from :mod:`shapeopt.mesh`.
"""

from ..mesh.quality import MeshQuality, min_angles, quality, radius_ratios
from ..mesh.refine import Refinement, refine
from .balls import ball, nested_balls
from .levelset import from_levelset
from .simple import box, circle, line, sphere
from .sizing import point_sizing
from .surface import onto_sphere

__all__ = [
    "ball", "nested_balls", "onto_sphere", "point_sizing", "sphere", "box", "line", "circle", "from_levelset",
    "refine", "Refinement", "quality", "radius_ratios", "min_angles", "MeshQuality",
]
