"""The tetrahedron kernels work through a large batch in chunks (``kernel_chunk``): with any
chunk size they give the same numbers as one whole-batch pass, with Field parameters, mixed
orientations and selections, and warn once for the whole batch."""

import warnings

import numpy as np
import pytest

import shapeopt as so
import shapeopt.mesh.mesh as mesh_module
from shapeopt.functionals import packed as packed_module
from shapeopt.functionals.packed import CHUNK
from shapeopt.mesh.measure import signed_measure
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import Hydrogel, NetworkShear

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)


def _meshes():
    ref = so.meshgen.box([0.0, 0.0, 0.0], [1.0, 1.2, 0.9], 0.2)
    cells = ref.cells(3).copy()
    cells[::3, [0, 1]] = cells[::3, [1, 0]]  # mixed reference orientations
    ref = so.Mesh(ref.vertices, cells)
    cur = random_perturbation(ref.with_vertices(1.3 * ref.vertices), 0.1, seed=3)
    return ref, cur


def _functionals(ref):
    n = ref.count(3)
    rng = np.random.default_rng(2)
    phi0 = so.Field(ref, rng.uniform(0.25, 0.35, n), grade=3)
    modulus = so.Field(ref, rng.uniform(0.5, 1.5, n), grade=3)
    return {"Hydrogel": Hydrogel(ref, phi0=phi0, **PAPER), "NetworkShear": NetworkShear(ref, modulus)}


def _small_chunks(monkeypatch, size):
    monkeypatch.setattr(mesh_module, "WHOLE_BATCH", 0)  # every batch in chunks
    monkeypatch.setattr(mesh_module, "ELEMENT_CHUNK", size)


@pytest.mark.parametrize("name", ["Hydrogel", "NetworkShear"])
def test_values_gradients_and_hessians_in_chunks_equal_one_pass(name, monkeypatch):
    ref, cur = _meshes()
    functional = _functionals(ref)[name]
    selection = so.Selection(cur, lambda x: x[:, 0] < 0.7)
    assert mesh_module.kernel_chunk(functional.elements(cur).n) == cur.count(3)  # one pass by default
    whole = [functional.value_and_gradient(cur), functional.value_and_gradient(cur, selection)]
    whole_H = functional.hessian(cur)
    whole_values = functional.integrand(cur)
    n = cur.count(3)
    _small_chunks(monkeypatch, 97)  # several chunks and a shorter last one
    assert n % 97
    for (value, gradient), (v, g) in zip(whole, [functional.value_and_gradient(cur),
                                                   functional.value_and_gradient(cur, selection)]):
        assert v == pytest.approx(value, rel=1e-14)
        np.testing.assert_array_equal(g, gradient)  # per element the same arithmetic, one scatter
    np.testing.assert_array_equal(functional.integrand(cur), whole_values)
    # packed Hessians are written in sections of whole packed chunks
    _small_chunks(monkeypatch, CHUNK // 8)
    monkeypatch.setattr(packed_module, "CHUNK", CHUNK // 8)
    chunked_H = functional.hessian(cur)
    assert abs(chunked_H - whole_H).max() <= 1e-14 * abs(whole_H).max()


def test_the_gel_warns_once_for_the_whole_batch(monkeypatch):
    ref, cur = _meshes()
    gel = Hydrogel(ref, phi0=0.5, **PAPER)
    n = ref.count(3)
    squeezed = ref.copy()
    # compress two elements in different chunks: phi >= 1 there
    _small_chunks(monkeypatch, 96)
    monkeypatch.setattr(packed_module, "CHUNK", 32)  # the Hessian's sections: 96 elements too
    far = n - 5
    for e in (3, far):
        a = ref.cells(3)[e]
        squeezed.vertices[a[0]] = squeezed.vertices[a[1:]].mean(axis=0) + 1e-3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bad = np.flatnonzero(np.isinf(gel.integrand(squeezed)))
    assert bad[0] == 3 and np.any(bad >= 96 * (far // 96))  # in the first chunk and in a later one
    for evaluate in (gel.total, gel.value_and_gradient, gel.hessian):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            evaluate(squeezed)
        messages = [str(w.message) for w in caught if issubclass(w.category, so.ShapeOptWarning)]
        assert len(messages) == 1
        assert messages[0].startswith("Hydrogel element 3 ") and f"({bad.size} element(s)" in messages[0]


def test_signed_volumes_in_chunks_equal_one_pass(monkeypatch):
    ref, cur = _meshes()
    whole = cur.signed_measures()
    unsigned = cur.measures(3)
    _small_chunks(monkeypatch, 97)
    np.testing.assert_array_equal(cur.signed_measures(), whole)
    np.testing.assert_array_equal(cur.measures(3), unsigned)
    assert np.array_equal(np.sign(whole), np.sign(signed_measure(cur.element_coordinates(3))))
