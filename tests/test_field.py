import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import FieldError


def mesh():
    return so.Mesh([[0, 0], [1, 0], [0, 1], [1, 1]], [[0, 1, 2], [1, 3, 2]])


def test_scalar_vector_matrix_fields():
    m = mesh()
    s = so.Field(m, 2.0)
    assert s.values.shape == (4,) and s.shape == ()
    v = so.Field(m, [1.0, 2.0])
    assert v.values.shape == (4, 2) and v.shape == (2,)
    M = so.Field(m, np.eye(2), grade=2, shape=(2, 2))
    assert M.values.shape == (2, 2, 2) and len(M) == 2
    f = so.Field(m, lambda x: x[:, 0] + 10 * x[:, 1])
    assert f.values.tolist() == [0, 1, 10, 11]


def test_arithmetic():
    m = mesh()
    a = so.Field(m, [1.0, 2, 3, 4])
    b = so.Field(m, 2.0)
    assert (a + b).values.tolist() == [3, 4, 5, 6]
    assert (a * 2).values.tolist() == [2, 4, 6, 8]
    assert (1 - a).values.tolist() == [0, -1, -2, -3]
    assert (a / b).values.tolist() == [0.5, 1, 1.5, 2]
    assert (-a).values.tolist() == [-1, -2, -3, -4]
    with pytest.raises(FieldError, match="different layouts"):
        a + so.Field(m, 1.0, grade=2)


def test_invalid_fields():
    m = mesh()
    with pytest.raises(FieldError, match="not finite"):
        so.Field(m, [1.0, np.nan, 0, 0])
    with pytest.raises(FieldError, match="grade"):
        so.Field(m, 1.0, grade=3)
