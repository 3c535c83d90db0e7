"""What the free equilibrium of a :class:`~.parameters.ConfinementParameters` depends on
(:func:`free_key`: the gel, its mesh and the solver; not the beads), and the free equilibria
this process keeps by that key, so that runs which vary only the beads solve each gel once
(:func:`~.protocol.run_confinement`; a sweep shares one per key the same way)."""

from .model import surface_mesh_size
from .solver import SolverSettings

__all__ = ["free_key", "kept_free_state", "keep_free_state", "clear_free_states"]

# free equilibria solved in this process, by free_key, oldest first
_FREE_STATES: dict = {}
_FREE_STATES_KEPT = 4


def free_key(params):
    """The values of ``params`` the free equilibrium depends on (hashable)."""
    # a graded mesh follows the beads' placement, so it depends on the beads too
    graded = ((params.contact_mesh_size, params.contact_patch_radius, params.beads, params.bead_radius)
              if params.contact_mesh_size is not None else None)
    return (params.gel_radius, params.mesh_size, params.refinements, surface_mesh_size(params), graded, params.seed,
            params.chi, params.phi_ref, params.elastic, params.charge_fraction, params.salt, params.swelling_ratio,
            params.model_network, params.network_scale, SolverSettings.of(params))


def kept_free_state(key):
    """``(reference, free equilibrium, StageResult, GeometryReport)`` kept for ``key``
    (copies of the meshes: a run may move them), or None."""
    if key not in _FREE_STATES:
        return None
    reference, vertices, stage, geometry = _FREE_STATES[key]
    return reference.copy(), reference.with_vertices(vertices.copy()), stage, geometry


def keep_free_state(key, reference, free, stage, geometry):
    """Keep the free equilibrium ``free`` of ``reference`` for ``key`` (the last four are kept)."""
    while len(_FREE_STATES) >= _FREE_STATES_KEPT:
        _FREE_STATES.pop(next(iter(_FREE_STATES)))
    _FREE_STATES[key] = (reference.copy(), free.vertices.copy(), stage, geometry)


def clear_free_states():
    """Forget the free equilibria kept for reuse."""
    _FREE_STATES.clear()
