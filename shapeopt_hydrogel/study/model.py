"""The gel that a :class:`~.parameters.ConfinementParameters` describes: its reference ball,
its Flory–Rehner functional and the network energies that go with it."""

__all__ = ["initial_phi", "reference_ball", "gel_functional", "network_energies"]


def initial_phi(params):
    """``phi0`` of ``params``: the initial polymer fraction that free swelling turns into
    ``params.swelling_ratio``."""
    from ..hydrogel import phi0_for_swelling_ratio

    return phi0_for_swelling_ratio(params.swelling_ratio, chi=params.chi, phi_ref=params.phi_ref,
                                   elastic=params.elastic)


def reference_ball(params):
    """The reference (initial) gel: ``so.meshgen.ball(R, h)`` for the parameters."""
    import shapeopt as so

    return so.meshgen.ball(radius=params.gel_radius, h=params.mesh_size, seed=params.seed,
                           surface_h=params.surface_mesh_size)


def gel_functional(reference, params):
    """The Flory–Rehner gel of ``params`` on ``reference``, with ``phi0`` giving ``r_sw``."""
    from ..hydrogel import Hydrogel

    return Hydrogel.flory_rehner(reference, chi=params.chi, phi_initial=initial_phi(params),
                                 phi_ref=params.phi_ref, elastic=params.elastic)


def network_energies(gel, network):
    """The energies besides ``gel`` that its ``network`` (a name in
    :data:`~.parameters.NETWORKS`, or parameters carrying one) asks for, as ``(functional,
    prefactor)`` pairs: the network's shear stiffness for ``"neo-hookean"``."""
    network = getattr(network, "network", network)
    if network == "neo-hookean":
        from ..shear import NetworkShear

        return [(NetworkShear.for_gel(gel), 1.0)]
    return []
