"""Kernels reuse scratch arrays for their temporaries (shapeopt.mesh.scratch): per thread, one
per name, and never part of a result, so a result kept from one call is not changed by the
next, and evaluations in threads do not disturb each other."""

import threading

import numpy as np
import pytest

import shapeopt as so
import shapeopt.mesh.mesh as mesh_module
from shapeopt.mesh.mesh import signed_tet_volumes
from shapeopt.mesh.scratch import scratch
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import Hydrogel, NetworkShear

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)


def _meshes():
    ref = so.meshgen.box([0.0, 0.0, 0.0], [1.0, 1.2, 0.9], 0.25)
    first = random_perturbation(ref.with_vertices(1.3 * ref.vertices), 0.1, seed=1)
    second = random_perturbation(ref.with_vertices(1.2 * ref.vertices), 0.1, seed=2)
    return ref, first, second


def test_one_array_per_name_and_shape_and_thread():
    a = scratch("test buffer", (3, 5))
    assert scratch("test buffer", (3, 5)) is a
    assert scratch("another test buffer", (3, 5)) is not a
    b = scratch("test buffer", (2, 5))  # a new shape replaces the array
    assert b.shape == (2, 5) and b is not a
    seen = []
    thread = threading.Thread(target=lambda: seen.append(scratch("test buffer", (2, 5))))
    thread.start()
    thread.join()
    assert seen[0] is not b


def _results(ref, mesh):
    """What the kernels that use scratch arrays give on ``mesh``, as the caller keeps it."""
    out = {"signed volumes": signed_tet_volumes(mesh.vertices, np.ascontiguousarray(mesh.cells(3).T))}
    for name, f in {"Hydrogel": Hydrogel(ref, phi0=0.3, **PAPER), "NetworkShear": NetworkShear(ref, 1.0),
                    "Volume": so.Volume(), "SurfaceTension": so.SurfaceTension(1.3)}.items():
        el = f.elements(mesh)
        out[name + " values"] = f.element_values(el)
        value, gradient = f.element_gradients(el)
        out[name + " element values"], out[name + " element gradients"] = value, gradient
        out[name + " value and gradient"] = f.value_and_gradient(mesh)[1]
    out["Hydrogel hessian"] = Hydrogel(ref, phi0=0.3, **PAPER).hessian(mesh).toarray()
    return out


def test_results_kept_from_one_call_are_not_changed_by_the_next():
    ref, first, second = _meshes()
    kept = _results(ref, first)
    copies = {k: np.array(v, copy=True) for k, v in kept.items()}
    again = _results(ref, second)  # the same sizes: every scratch array is reused
    for name, value in kept.items():
        np.testing.assert_array_equal(value, copies[name], err_msg=name)
        assert not np.array_equal(again[name], value), name  # a different mesh, different numbers


def test_threads_evaluating_at_once_give_the_serial_results():
    ref, first, second = _meshes()
    gel = Hydrogel(ref, phi0=0.3, **PAPER)
    meshes = [first, second] * 4
    serial = [gel.value_and_gradient(m)[1] for m in meshes]
    results = [None] * len(meshes)
    barrier = threading.Barrier(len(meshes))

    def work(i):
        barrier.wait()
        for _ in range(20):
            results[i] = gel.value_and_gradient(meshes[i])[1]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(meshes))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for got, expected in zip(results, serial):
        np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("chunked", [False, True])
def test_signed_volumes_whole_and_in_chunks_do_not_alias(chunked, monkeypatch):
    n = 500
    if chunked:
        monkeypatch.setattr(mesh_module, "WHOLE_BATCH", 0)
        monkeypatch.setattr(mesh_module, "ELEMENT_CHUNK", 97)
    rng = np.random.default_rng(0)
    vertices = rng.normal(size=(4 * n, 3))
    cells_T = np.ascontiguousarray(rng.permutation(4 * n).reshape(4, n))
    v1 = signed_tet_volumes(vertices, cells_T)
    kept = v1.copy()
    signed_tet_volumes(2.0 * vertices, cells_T)
    np.testing.assert_array_equal(v1, kept)
