"""Rows of one vertex each held by projection (shapeopt.optimize.tangent): the projector,
the normal step, which rows qualify, and Newton holding contacts with it."""

import numpy as np
import pytest
import scipy.sparse as sp

from shapeopt.optimize.tangent import VertexRows
from test_contact_strategy import _gel_beside_a_wall, swelling_gel

DIM = 3


def _rows(normals_of_vertex, n_vertices):
    """Sparse rows (free columns = every coordinate of ``n_vertices`` vertices): one row per
    ``(vertex, normal)``."""
    data, rows, cols = [], [], []
    for k, (v, normal) in enumerate(normals_of_vertex):
        for i in range(DIM):
            rows.append(k)
            cols.append(DIM * v + i)
            data.append(normal[i])
    return sp.csr_matrix((data, (rows, cols)), shape=(len(normals_of_vertex), DIM * n_vertices))


def _all_free(n_vertices):
    vertex = np.repeat(np.arange(n_vertices), DIM)
    first = DIM * np.arange(n_vertices)
    return vertex, first


def test_the_projection_removes_the_normals_and_the_normal_step_meets_the_rows():
    rng = np.random.default_rng(0)
    n_vertices = 6
    # vertex 1 on one bead, vertex 3 in a crease between two, vertex 4 on three planes
    normals = [(1, rng.normal(size=3)), (3, rng.normal(size=3)), (3, rng.normal(size=3)),
               (4, rng.normal(size=3)), (4, rng.normal(size=3)), (4, rng.normal(size=3))]
    J = _rows(normals, n_vertices)
    r = rng.normal(size=J.shape[0])
    held = VertexRows(J, r, *_all_free(n_vertices), DIM)
    v = rng.normal(size=DIM * n_vertices)
    Pv = held.project(v)
    np.testing.assert_allclose(J @ Pv, 0.0, atol=1e-12)  # tangent to every held row
    np.testing.assert_allclose(held.project(Pv), Pv, atol=1e-12)  # a projector
    free_vertices = [0, 2, 5]
    for u in free_vertices:
        np.testing.assert_array_equal(Pv[DIM * u:DIM * u + DIM], v[DIM * u:DIM * u + DIM])
    np.testing.assert_allclose(Pv[12:15], 0.0, atol=1e-12)  # three independent rows pin vertex 4
    assert (Pv - v) @ Pv == pytest.approx(0.0, abs=1e-12)  # orthogonal: the nearest tangent vector
    dx = held.normal_step(v.size)
    np.testing.assert_allclose(J @ dx, -r, atol=1e-12)  # onto the (linearized) bounds
    np.testing.assert_allclose(held.project(dx), 0.0, atol=1e-12)  # and nothing tangential: least norm


def test_parallel_rows_in_a_crease_do_not_blow_up():
    n = np.array([0.0, 0.0, 1.0])
    J = _rows([(0, n), (0, n * (1 + 1e-14))], 1)
    held = VertexRows(J, np.array([0.1, 0.1]), *_all_free(1), DIM)
    np.testing.assert_allclose(held.project(np.array([1.0, 2.0, 3.0])), [1.0, 2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(held.normal_step(3), [0.0, 0.0, -0.1], atol=1e-9)


def test_only_rows_of_one_whole_free_vertex_qualify():
    n_vertices = 4
    vertex, first = _all_free(n_vertices)
    vertex = vertex.copy()
    vertex[DIM * 2:DIM * 3] = -1  # vertex 2 has a fixed coordinate
    one = _rows([(0, (1.0, 0.0, 0.0))], n_vertices)
    two = sp.csr_matrix(np.r_[np.ones(3), np.ones(3), np.zeros(6)][None, :])  # couples vertices 0 and 1
    fixed = _rows([(2, (0.0, 1.0, 0.0))], n_vertices)
    empty = sp.csr_matrix((1, DIM * n_vertices))
    J = sp.vstack([one, two, fixed, empty]).tocsr()
    np.testing.assert_array_equal(VertexRows.local(J, vertex), [True, False, False, False])


def test_newton_holding_contacts_by_projection_reaches_the_penalty_equilibrium():
    """A gel pressed between two walls: holding the contacts by projection ends where the
    penalty does (energy to 1e-11, volume to 1e-8), both converged and pressed on both walls."""
    import shapeopt as so

    ends = {}
    for mode in ("project", "penalty"):
        mesh, opt = _gel_beside_a_wall(both_sides=True)
        result = opt.newton(300, vertex_rows=mode)
        assert result.converged and result.criterion == "gtol" and result.relative_force <= 1e-8
        x = mesh.vertices[:, 0]
        assert np.abs(x).max() <= 1.0 + 1e-10
        assert np.count_nonzero(x < -1.0 + 1e-8) >= 3 and np.count_nonzero(x > 1.0 - 1e-8) >= 3
        ends[mode] = result.energy, so.Volume().total(mesh)
    assert ends["project"][0] == pytest.approx(ends["penalty"][0], rel=1e-11)
    assert ends["project"][1] == pytest.approx(ends["penalty"][1], rel=1e-8)


def test_a_bad_vertex_rows_option_is_refused():
    import shapeopt as so
    from shapeopt.optimize.methods import NewtonOptions

    with pytest.raises(so.ShapeOptError, match="vertex_rows"):
        NewtonOptions(vertex_rows="eliminate")


def test_contacts_held_by_projection_keep_the_factorization(monkeypatch):
    """With the contacts held by projection, a change of the held rows does not make the
    factorization stale: the active-set run of the gel between two walls factors fewer times
    than with the penalty (which must factor again whenever they change), and still at the
    same equilibrium."""
    from shapeopt.optimize import newton

    counts = {}
    original = newton._System.factor

    def counting(self, solver):
        counts[mode] = counts.get(mode, 0) + 1
        return original(self, solver)

    monkeypatch.setattr(newton._System, "factor", counting)
    energies = {}
    for mode in ("project", "penalty"):
        _, opt = _gel_beside_a_wall(both_sides=True)
        result = opt.newton(200, contact="active-set", vertex_rows=mode)
        assert result.converged
        energies[mode] = result.energy
    assert counts["project"] < counts["penalty"]
    assert energies["project"] == pytest.approx(energies["penalty"], rel=1e-11)


def test_a_gel_pressed_into_beads_ends_where_the_penalty_ends(monkeypatch):
    """Curved obstacles, whose normals turn as the held vertices slide: a gel swelling into a
    shell of twelve beads ends at the penalty's equilibrium with its contacts held by
    projection (energy to 1e-10, volume to 1e-8), converged by the force test, and the
    projection did hold them (every bead row is local).  (At the default settings the
    penalty run stopped on the energy-change test at a relative force of 1.9e-6; it is run
    here to the force test alone, etol = 0.)  The surface is fine enough (h = 0.2) for
    vertex contact to keep every face out of the beads: on one of h = 0.3 the gel closes over
    four of them, which the solve's geometric check reports."""
    import shapeopt as so
    from shapeopt.optimize import tangent
    from shapeopt_hydrogel import Beads, place_beads

    projected = []
    original = tangent.VertexRows.__init__

    def recording(self, J, *args, **kwargs):
        projected.append(J.shape[0])
        original(self, J, *args, **kwargs)

    monkeypatch.setattr(tangent.VertexRows, "__init__", recording)
    ends = {}
    for mode in ("project", "penalty"):
        mesh, prob = swelling_gel(surface_h=0.2)
        beads = Beads(place_beads(12, 0.5, seed=0), 0.5)
        prob.add_constraint(beads.constraint(so.Selection(mesh, boundary=True)))
        opt = so.ShapeOptimizer(prob, mesh)
        opt.quiet = True
        result = opt.newton(300, vertex_rows=mode, gtol=1e-10, **({} if mode == "project" else {"etol": 0.0}))
        assert result.converged and result.criterion == "gtol" and result.relative_force <= 1e-10
        assert result.geometry.ok
        assert result.active >= 10  # pressed on the beads (19 contact vertices)
        surface = mesh.boundary(0)  # the constrained vertices
        assert beads.values_at(mesh.vertices[surface]).min() >= -1e-9  # none inside a bead
        ends[mode] = result.energy, so.Volume().total(mesh)
        if mode == "project":
            assert projected and max(projected) >= result.active
    assert ends["project"][0] == pytest.approx(ends["penalty"][0], rel=1e-10)
    assert ends["project"][1] == pytest.approx(ends["penalty"][1], rel=1e-8)

