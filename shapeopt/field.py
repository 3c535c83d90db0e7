"""Fields: scalars, vectors or matrices attached to every element of one grade."""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from ._typing import FloatArray

from .errors import FieldError

if TYPE_CHECKING:  # annotations only: the functionals that meshes know read fields
    from .mesh import Mesh

__all__ = ["Field"]


class Field:
    """Values on every element of one grade of a mesh.

    Parameters
    ----------
    mesh : Mesh
    values : number, array_like or callable
        An array of shape ``(n_grade, *shape)``; a number or a small array of shape ``shape``
        (copied to every element); or, for grade 0, a callable ``f(x)`` on the ``(nv, dim)``
        vertex coordinates returning ``(nv, *shape)``.
    grade : int
        0 for vertices (the default), up to the mesh's top grade.
    shape : tuple, optional
        The shape of one element's value.  Needed only when a single value's leading
        axis happens to equal the element count (e.g. one 2x2 matrix on two triangles).
    """

    __array_priority__ = 100  # numpy defers to our operators

    def __init__(
        self,
        mesh: Mesh,
        values: ArrayLike | Callable[[FloatArray], ArrayLike] = 0.0,
        grade: int = 0,
        *,
        shape: tuple[int, ...] | None = None,
    ) -> None:
        self.mesh: Mesh = mesh
        self.grade: int = int(grade)
        if self.grade < 0 or self.grade > mesh.max_grade:
            raise FieldError(f"field grade must be between 0 and {mesh.max_grade}, got {grade}")
        n = mesh.count(self.grade)
        if callable(values):
            if self.grade != 0:
                raise FieldError("a callable initializer is evaluated at vertices: use grade=0")
            values = values(mesh.vertices)
        arr = np.array(values, dtype=float)
        if shape is not None:
            arr = np.broadcast_to(arr, (n,) + tuple(shape)).copy()
        elif arr.ndim == 0 or arr.shape[0] != n:
            # one value for every element (an array whose first axis is n is per-element)
            arr = np.broadcast_to(arr, (n,) + arr.shape).copy()
        if not np.all(np.isfinite(arr)):
            bad = int(np.flatnonzero(~np.isfinite(arr.reshape(n, -1)).all(axis=1))[0])
            raise FieldError(f"field value at grade-{self.grade} element {bad} is not finite")
        self.values: FloatArray = arr

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the value on one element: ``()`` scalar, ``(d,)`` vector, ``(r, c)`` matrix."""
        return self.values.shape[1:]

    @property
    def size(self) -> int:
        return self.values.size

    def copy(self) -> Field:
        return Field(self.mesh, self.values.copy(), grade=self.grade)

    def _same_layout(self, other):
        return other.grade == self.grade and other.values.shape == self.values.shape

    def _binary(self, other, op, name):
        if isinstance(other, Field):
            if not self._same_layout(other):
                raise FieldError(
                    f"cannot {name} fields of different layouts: grade {self.grade} {self.values.shape} "
                    f"vs grade {other.grade} {other.values.shape}"
                )
            return Field(self.mesh, op(self.values, other.values), grade=self.grade)
        if isinstance(other, numbers.Number):
            return Field(self.mesh, op(self.values, float(other)), grade=self.grade)
        return NotImplemented

    def __add__(self, other: Field | float) -> Field:
        return self._binary(other, np.add, "add")

    def __radd__(self, other: Field | float) -> Field:
        return self._binary(other, lambda a, b: b + a, "add")

    def __sub__(self, other: Field | float) -> Field:
        return self._binary(other, np.subtract, "subtract")

    def __rsub__(self, other: Field | float) -> Field:
        return self._binary(other, lambda a, b: b - a, "subtract")

    def __mul__(self, other: Field | float) -> Field:
        return self._binary(other, np.multiply, "multiply")

    def __rmul__(self, other: Field | float) -> Field:
        return self._binary(other, lambda a, b: b * a, "multiply")

    def __truediv__(self, other: Field | float) -> Field:
        return self._binary(other, np.divide, "divide")

    def __rtruediv__(self, other: Field | float) -> Field:
        return self._binary(other, lambda a, b: b / a, "divide")

    def __neg__(self) -> Field:
        return Field(self.mesh, -self.values, grade=self.grade)

    def __getitem__(self, index: Any) -> Any:
        return self.values[index]

    def __setitem__(self, index: Any, value: ArrayLike) -> None:
        self.values[index] = value

    def __len__(self) -> int:
        return self.values.shape[0]

    def __array__(self, dtype: DTypeLike | None = None, copy: bool | None = None) -> NDArray[Any]:
        return np.asarray(self.values, dtype=dtype)

    def __repr__(self) -> str:
        kind = {0: "scalar", 1: "vector", 2: "matrix"}.get(len(self.shape), "tensor")
        return f"Field({kind} {self.shape} on {len(self)} grade-{self.grade} elements)"
