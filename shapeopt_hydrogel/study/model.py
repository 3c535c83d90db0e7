"""The gel that a :class:`~.parameters.ConfinementParameters` describes: its reference ball,
its Flory–Rehner functional and the network energies that go with it."""

__all__ = ["initial_phi", "surface_mesh_size", "contact_patch_radius", "contact_sizing", "reference_ball",
           "gel_functional", "network_energies"]


def initial_phi(params):
    """``phi0`` of ``params``: the initial polymer fraction that free swelling turns into
    ``params.swelling_ratio``."""
    from ..thermodynamics import phi0_for_swelling_ratio

    return phi0_for_swelling_ratio(params.swelling_ratio, chi=params.chi, phi_ref=params.phi_ref,
                                   elastic=params.elastic, charge_fraction=params.charge_fraction,
                                   salt=params.salt)


def surface_mesh_size(params):
    """The edge length on the reference ball's sphere: ``params.surface_mesh_size`` if
    given, else the generator's default (``min(h, 0.18 R)``), refined where beads need it so
    the swollen surface has :data:`~.parameters.FACES_PER_BEAD_RADIUS` edges per bead radius."""
    from .parameters import bead_surface_bound

    if params.surface_mesh_size is not None:
        return float(params.surface_mesh_size)
    h = min(params.mesh_size, 0.18 * params.gel_radius)
    bound = bead_surface_bound(params)
    return h if bound is None else min(h, bound)


def contact_patch_radius(params):
    """The radius, on the reference sphere, of the patch around the point facing each bead
    that a graded ball keeps at ``params.contact_mesh_size``: ``params.contact_patch_radius``
    if given, else ``R_b / r_sw^(1/3)``, the bead's radius in reference lengths (the gel
    swells by ``r_sw^(1/3)`` in radius before it presses on the bead), which covers the contact
    vertices of the solved gel (the measurement: docs/speed-accuracy.md)."""
    if getattr(params, "contact_patch_radius", None) is not None:
        return float(params.contact_patch_radius)
    return params.bead_radius / params.swelling_ratio ** (1.0 / 3.0)


def contact_sizing(params, bead_centers):
    """The size field of the graded reference ball: ``params.contact_mesh_size`` within
    :func:`contact_patch_radius` of the reference surface points facing the beads (``R c_k /
    |c_k|``: the gel swells radially into its contacts), growing by 0.3 per unit distance to
    ``params.mesh_size`` in the interior (``so.meshgen.point_sizing``)."""
    import numpy as np

    import shapeopt as so

    centers = np.asarray(bead_centers, dtype=float)
    facing = params.gel_radius * centers / np.linalg.norm(centers, axis=1, keepdims=True)
    return so.meshgen.point_sizing(facing, near=params.contact_mesh_size, far=params.mesh_size,
                                   radius=contact_patch_radius(params))


def reference_ball(params, seed=None, bead_centers=None):
    """The reference (initial) gel: ``so.meshgen.ball(R, h)`` for the parameters, its surface
    fine enough for the beads (:func:`surface_mesh_size`), refined ``params.refinements``
    times (boundary vertices projected onto the sphere: a nested family).  ``params`` is a
    :class:`~.parameters.ConfinementParameters` or anything with its mesh attributes;
    ``seed`` overrides ``params.seed``.

    With ``params.contact_mesh_size`` the ball is graded (:func:`contact_sizing`): fine on the
    patches facing the beads, ``bead_centers`` (placed as the study places them when not
    given), and as coarse as ``mesh_size`` and ``surface_mesh_size`` say elsewhere.
    """
    import shapeopt as so
    from shapeopt.errors import ParameterError

    seed = params.seed if seed is None else seed
    surface_h = surface_mesh_size(params)
    size = None
    if getattr(params, "contact_mesh_size", None) is not None:
        if params.contact_mesh_size >= min(surface_h, params.mesh_size):
            raise ParameterError(
                f"contact_mesh_size {params.contact_mesh_size:g} is not finer than the ball's surface edge "
                f"{min(surface_h, params.mesh_size):g}: give a smaller contact_mesh_size, or leave it out for the "
                "ungraded mesh")
        if bead_centers is None:
            from ..beads import place_beads

            bead_centers = place_beads(params.beads, params.bead_radius, params.gel_radius, seed=params.seed)
        size = contact_sizing(params, bead_centers)
    ball = so.meshgen.ball(radius=params.gel_radius, h=params.mesh_size, seed=seed, surface_h=surface_h, size=size)
    refinements = int(getattr(params, "refinements", 0) or 0)
    if refinements:
        ball = so.meshgen.refine(ball, project=so.meshgen.onto_sphere(params.gel_radius), times=refinements)
    return ball


def gel_functional(reference, params):
    """The Flory–Rehner gel of ``params`` on ``reference``, with ``phi0`` giving ``r_sw``."""
    from ..hydrogel import Hydrogel

    return Hydrogel.flory_rehner(reference, chi=params.chi, phi_initial=initial_phi(params),
                                 phi_ref=params.phi_ref, elastic=params.elastic,
                                 charge_fraction=params.charge_fraction, salt=params.salt)


def network_energies(gel, network, scale=1.0):
    """The energies besides ``gel`` that its ``network`` asks for, as ``(functional,
    prefactor)`` pairs: the network's shear stiffness, times ``scale``, for
    ``"neo-hookean"``.  ``network`` is a name in :data:`~.parameters.NETWORKS`, or
    :class:`~.parameters.ConfinementParameters` (its modelled network and ``network_scale``)."""
    if hasattr(network, "model_network"):
        network, scale = network.model_network, network.network_scale
    if network == "neo-hookean" and scale > 0:
        from ..shear import NetworkShear

        return [(NetworkShear.for_gel(gel), float(scale))]
    return []
