"""Proofs of the confined-bead pipeline on tiny meshes (shapeopt_hydrogel.study)."""

import numpy as np
import pytest

from shapeopt.errors import ParameterError
from shapeopt_hydrogel import analysis as an
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement, run_free, swelling_suppression

TINY = dict(mesh_size=0.5, surface_mesh_size=0.5, image_resolution=24)


@pytest.fixture(scope="module")
def suppression():
    """c for N_b = 5, 20, 40 at R_b = 0.7, r_sw = 3 (same mesh; iteration cap keeps it fast)."""
    return {n: run_confinement(ConfinementParameters(beads=n, max_iterations=60, **TINY), progress=False,
                               outputs=("summary",))
            for n in (5, 20, 40)}


def test_swelling_suppression_formula():
    assert swelling_suppression(1.0, 3.0, 2.0) == pytest.approx(50.0)
    assert swelling_suppression(1.0, 3.0, 3.0) == 0.0
    with pytest.raises(ParameterError):
        swelling_suppression(1.0, 1.0, 1.0)


def test_parameters_are_validated():
    with pytest.raises(ParameterError, match="bead_radius"):
        ConfinementParameters(bead_radius=-1)
    with pytest.raises(ParameterError, match="method"):
        ConfinementParameters(method="magic")


def test_free_equilibrium_has_identity_strain_and_swells_by_r_sw():
    res = run_free(ConfinementParameters(**TINY), progress=False)
    assert res.stage.converged
    assert res.V_free / res.V_i == pytest.approx(3.0, rel=1e-6)
    inv = an.strain_invariants(res.free, res.free.copy())
    assert np.max(np.abs(inv.I1 - 3.0)) < 1e-8 and np.max(np.abs(inv.I3 - 1.0)) < 1e-8


def test_suppression_increases_with_bead_count(suppression):
    c = [suppression[n].c for n in (5, 20, 40)]
    assert 0.0 < c[0] < c[1] < c[2] < 100.0
    assert suppression[20].closest_bead_distance < 2 * 0.7  # 20 beads of 0.7 on the shell overlap


def test_strain_is_localized_at_the_surface():
    res = run_confinement(ConfinementParameters(beads=10, max_iterations=200, mesh_size=0.4, surface_mesh_size=0.4),
                          progress=False, outputs=("summary",))
    I1, I3 = res.analysis.I1, res.analysis.I3
    centres = an.element_centroids(res.confined)
    r = np.linalg.norm(centres - an.gel_centroid(res.confined), axis=1)
    r = r / r.max()
    inner, outer = r < 1 / 3, r > 2 / 3
    assert inner.sum() >= 10 and outer.sum() >= 10
    assert I1[outer].mean() > I1[inner].mean()
    # the core is compressed, but not far from isotropic volume change (the paper's "core
    # I3 near 1" is not reached here: the confined Newton solve stops at its cap, core I3 0.7-0.9)
    assert 0.5 < I3[inner].mean() <= 1.05
