"""The gel that a :class:`~.parameters.ConfinementParameters` describes: its reference ball,
its Flory–Rehner functional and the network energies that go with it."""

__all__ = ["initial_phi", "surface_mesh_size", "reference_ball", "gel_functional", "network_energies"]


def initial_phi(params):
    """``phi0`` of ``params``: the initial polymer fraction that free swelling turns into
    ``params.swelling_ratio``."""
    from ..hydrogel import phi0_for_swelling_ratio

    return phi0_for_swelling_ratio(params.swelling_ratio, chi=params.chi, phi_ref=params.phi_ref,
                                   elastic=params.elastic)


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


def reference_ball(params, seed=None):
    """The reference (initial) gel: ``so.meshgen.ball(R, h)`` for the parameters, its surface
    fine enough for the beads (:func:`surface_mesh_size`), refined ``params.refinements``
    times (boundary vertices projected onto the sphere: a nested family).  ``params`` is a
    :class:`~.parameters.ConfinementParameters` or anything with its mesh attributes;
    ``seed`` overrides ``params.seed``."""
    import shapeopt as so

    ball = so.meshgen.ball(radius=params.gel_radius, h=params.mesh_size, seed=params.seed if seed is None else seed,
                           surface_h=surface_mesh_size(params))
    refinements = int(getattr(params, "refinements", 0) or 0)
    if refinements:
        ball = so.meshgen.refine(ball, project=so.meshgen.onto_sphere(params.gel_radius), times=refinements)
    return ball


def gel_functional(reference, params):
    """The Flory–Rehner gel of ``params`` on ``reference``, with ``phi0`` giving ``r_sw``."""
    from ..hydrogel import Hydrogel

    return Hydrogel.flory_rehner(reference, chi=params.chi, phi_initial=initial_phi(params),
                                 phi_ref=params.phi_ref, elastic=params.elastic)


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
