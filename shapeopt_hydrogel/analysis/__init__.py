"""Analysis of the confined-bead study (paper §3, Figs. 1–4), usable without the CLI.

Everything here works on meshes and arrays (and, for contact forces, any functional with a
``gradient(mesh)``):

- strain (:mod:`.strain`): :func:`cauchy_green` from two states of one mesh,
  :func:`invariants` (``I1 = tr CG``, ``I2``, ``I3 = det CG``), :func:`strain_invariants`;
- profiles (:mod:`.profiles`): :func:`element_centroids`, :func:`radial_profile` (angular
  averages vs normalized radius), :func:`slice_elements` (planar cross-sections);
- contact (:mod:`.contact`): :func:`vertex_areas`, :func:`vertex_normals`,
  :func:`total_gradient`, :func:`contact_vertices`, :func:`touching_parts`, :func:`contact_forces`, :func:`held_reaction`,
  :func:`contact_pressure`, :func:`contact_profile`,
  :func:`hertz_pressure`, :func:`fit_hertz`;
- geometry (:mod:`.geometry`): :func:`check_geometry` (boundary faces, not only vertices,
  against the obstacles; obstacle centres inside the gel; inverted elements), its
  :class:`GeometryReport` and :class:`GeometryError`, and the exact kernels
  :func:`closest_points`, :func:`circumradii`, :func:`chord_error`;
- imaging (:mod:`.imaging`): :func:`voxelize`, :func:`projection_image`, :func:`bead_disks`;
- figures (:mod:`.figures`, matplotlib/pyvista imported on use): :func:`render_gel`,
  :func:`plot_projection`, :func:`plot_slice`, :func:`plot_radial_profiles`,
  :func:`render_force_field`, :func:`plot_contact_profile`.
"""

import importlib

from .contact import (
    ContactPressure,
    ContactProfile,
    HertzFit,
    bead_torque_fraction,
    boundary_facets,
    contact_forces,
    contact_pressure,
    contact_profile,
    contact_vertices,
    fit_hertz,
    gel_centroid,
    held_reaction,
    hertz_pressure,
    obstacle_normals,
    tangential_fraction,
    total_gradient,
    touching_parts,
    untouched_obstacles,
    vertex_areas,
    vertex_normals,
)
from .geometry import (
    CenterInside,
    GeometryError,
    GeometryReport,
    ObstacleCheck,
    check_geometry,
    chord_error,
    circumradii,
    closest_points,
)
from .imaging import ProjectionImage, VoxelGrid, bead_disks, projection_image, voxelize
from .profiles import MeshSlice, RadialProfile, element_centroids, radial_profile, slice_elements
from .strain import StrainInvariants, cauchy_green, gram_matrices, invariants, strain_invariants

# the figure functions live in .figures (light itself; matplotlib and pyvista load on use)
_FIGURES = (
    "render_gel", "plot_projection", "plot_slice", "plot_radial_profiles",
    "render_force_field", "plot_contact_profile",
)

__all__ = [
    "CenterInside", "ContactPressure", "ContactProfile", "GeometryError", "GeometryReport",
    "HertzFit", "MeshSlice", "ObstacleCheck", "ProjectionImage", "RadialProfile",
    "StrainInvariants", "VoxelGrid", "bead_disks", "bead_torque_fraction", "boundary_facets", "cauchy_green",
    "check_geometry", "chord_error", "circumradii", "closest_points", "contact_forces", "held_reaction",
    "contact_pressure", "contact_profile", "contact_vertices", "touching_parts", "element_centroids", "fit_hertz",
    "gel_centroid", "gram_matrices", "hertz_pressure", "invariants", "obstacle_normals",
    "projection_image", "radial_profile", "slice_elements", "strain_invariants",
    "tangential_fraction", "total_gradient", "untouched_obstacles", "vertex_areas", "vertex_normals", "voxelize", *_FIGURES,
]


def __getattr__(name):
    if name in _FIGURES:
        value = getattr(importlib.import_module("shapeopt_hydrogel.analysis.figures"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'shapeopt_hydrogel.analysis' has no attribute {name!r}")
