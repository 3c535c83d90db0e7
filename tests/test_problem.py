"""OptimizationProblem: records, frozen targets, fixed vertices, printing, input errors."""

import numpy as np
import pytest

import shapeopt as so


def triangle():
    return so.Mesh([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]], [[0, 1, 2]])


def test_records_are_inspectable_and_targets_frozen_when_added():
    m = triangle()
    prob = so.OptimizationProblem(m)
    e = prob.add_energy(so.Length(), prefactor=2.5)
    c = prob.add_constraint(so.Area())
    lc = prob.add_local_constraint(so.Area(), onesided=True, target=0.1)
    m.vertices = m.vertices * 2.0  # a later change must not move the frozen target
    assert prob.energies == [e] and e.prefactor == 2.5 and e.selection is None
    assert c.target == pytest.approx(1.0)
    assert lc.onesided and lc.target == 0.1
    text = str(prob)
    assert "Length" in text and "== 1" in text and ">= 0.1" in text


def test_energy_record_applies_prefactor_and_selection():
    m = triangle()
    prob = so.OptimizationProblem(m)
    sel = so.Selection(m, lambda x: x[:, 1] == 0)  # only the bottom edge
    e = prob.add_energy(so.Length(), sel, prefactor=3.0)
    value, grad = e.value_and_gradient(m)
    assert value == pytest.approx(6.0)
    assert grad.shape == m.vertices.shape
    assert np.allclose(grad[2], 0.0)


def test_target_frozen_by_optimizer_when_problem_has_no_mesh():
    m = triangle()
    prob = so.OptimizationProblem()
    c = prob.add_constraint(so.Area())
    assert c.target is None
    so.ShapeOptimizer(prob, m)
    assert c.target == pytest.approx(1.0)


def test_fix_accepts_selections_masks_and_ids():
    m = triangle()
    prob = so.OptimizationProblem(m)
    prob.fix(so.Selection(m, lambda x: x[:, 0] > 1))
    prob.fix(np.array([False, False, True]))
    prob.fix([0])
    assert prob.fixed_vertices(m).tolist() == [0, 1, 2]
    with pytest.raises(so.SelectionError):
        prob.fix(np.array([[0, 1]]))


def test_bad_input_raises_shapeopt_errors():
    prob = so.OptimizationProblem(triangle())
    with pytest.raises(so.ParameterError, match="instance"):
        prob.add_energy(so.Area)
    with pytest.raises(so.ParameterError, match="finite"):
        prob.add_energy(so.Area(), prefactor=float("nan"))
    with pytest.raises(so.SelectionError):
        prob.add_energy(so.Area(), selection=[0, 1])
    with pytest.raises(so.ParameterError):
        prob.add_field(np.zeros(3))


def test_a_term_with_a_zero_prefactor_is_never_assembled():
    class Exploding(so.Area):
        calls = 0

        def element_values(self, el):
            Exploding.calls += 1
            return super().element_values(el)

        def element_gradients(self, el):
            Exploding.calls += 1
            return super().element_gradients(el)

        def element_hessians(self, el):
            Exploding.calls += 1
            return super().element_hessians(el)

    mesh = so.meshgen.sphere(1.0, h=0.5)
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Area())
    prob.add_energy(Exploding(), prefactor=0.0)
    prob.add_constraint(so.VolumeEnclosed())
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.newton(5)
    assert Exploding.calls == 0
