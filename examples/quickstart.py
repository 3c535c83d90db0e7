"""Quick start: the volume and surface area of a unit tetrahedron and their gradients."""

import numpy as np

import shapeopt as so


def main():
    m = so.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2, 3]])
    for functional in (so.Volume(), so.SurfaceTension(1.0)):
        value, grad = functional.value_and_gradient(m)
        print(f"{type(functional).__name__:>15s}: {value:.6f}  |gradient| = {np.linalg.norm(grad):.6f}")


if __name__ == "__main__":
    main()
