"""Bead placement: spread N bead centres evenly on the shell around the gel (the Thomson
problem), as the paper does before adding each bead as a hard-sphere constraint."""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt.errors import OptimizationError, ParameterError, ShapeOptWarning

__all__ = ["place_beads", "random_packing", "bead_overlap", "closest_distance", "thomson_energy", "overlapping_pairs",
           "warn_if_overlapping"]


def thomson_energy(centers: ArrayLike) -> float:
    """``sum_{i<j} 1/|c_i - c_j|``: the Coulomb energy of the centres."""
    C = np.asarray(centers, dtype=float)
    i, j = np.triu_indices(C.shape[0], 1)
    return float(np.sum(1.0 / np.linalg.norm(C[i] - C[j], axis=1)))


def place_beads(
    n: int, bead_radius: float, gel_radius: float = 1.0, seed: int | None = None, iterations: int = 500,
    method: str = "auto",
) -> NDArray[np.float64]:
    """Centres of ``n`` beads of radius ``bead_radius`` touching a gel ball of radius
    ``gel_radius``: points on the shell ``|c| = gel_radius + bead_radius`` minimizing the
    Coulomb energy (the Thomson problem).

    Solved as in the paper's scripts — ``PairwisePotential(1/r)`` as the energy, a
    ``ScalarPotential`` shell level set as a local equality constraint, a few fixed steps
    from a random start — but with constrained Newton to full convergence and a seeded start,
    so the same ``seed`` gives the same beads.  ``seed=None`` draws a fresh start.

    The Coulomb energy does not change when every bead turns about the centre, and which
    turn of its minimum Newton ends at depends on the last bits of the arithmetic on the
    way (the processor, the linear-algebra library's kernels): a start perturbed in its last
    bits turned the beads, and the confinement study's c differed between two machines.  So
    the minimum is turned to the rotation closest to the random start (orthogonal Procrustes,
    :func:`_turned_to`): a minimum that the start's seed determines, on every machine, to the
    precision of the solve (where the path reaches the minimum with the beads in another
    order or reaches another local minimum, the beads still depend on the machine:
    docs/hydrogel.md; the measurements: docs/speed-accuracy.md).

    All pairs of beads interact, so memory and time grow as ``n^2``: above
    :data:`THOMSON_ALL_PAIRS_MAX` beads (``method="auto"``) the repulsion is cut off at
    :data:`CUTOFF_SPACINGS` mean spacings, shifted so energy and force vanish there, and
    only the pairs within it (found with a KD-tree) interact, from an even start (a
    Fibonacci lattice turned by the seed): memory linear in ``n``.  That is a different
    problem from Thomson's, so ``"auto"`` warns when it takes it; ``method="thomson"`` or
    ``"cutoff"`` choose.  Either way the memory is estimated first, and a size this machine
    cannot hold raises :class:`~shapeopt.errors.InsufficientMemoryError` with the estimate.

    Returns an array ``(n, 3)``.  Many large beads overlap one another on the shell (the
    paper's 120/0.3, 40/0.6 and 20/0.7 cases do: jammed beads); that is allowed, and
    :func:`bead_overlap` measures it (:func:`overlapping_pairs` names them).
    """
    import shapeopt as so
    from .potentials import PairwisePotential, ScalarPotential

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(f"place_beads needs a number of beads n >= 1, got {n!r}")
    for name, value in (("bead_radius", bead_radius), ("gel_radius", gel_radius)):
        if not (isinstance(value, (int, float, np.floating, np.integer)) and np.isfinite(value) and value > 0):
            raise ParameterError(f"place_beads {name} must be a finite number > 0, got {value!r}")
    if method not in ("auto", "thomson", "cutoff"):
        raise ParameterError(f"place_beads method must be 'auto', 'thomson' or 'cutoff', got {method!r}")
    n = int(n)
    shell_radius = float(gel_radius) + float(bead_radius)
    if method == "auto":
        method = "thomson" if n <= THOMSON_ALL_PAIRS_MAX else "cutoff"
        if method == "cutoff":
            warnings.warn(f"placing {n:,} beads: the Coulomb repulsion of all {n * (n - 1) // 2:,} pairs (the "
                          f"Thomson problem) grows as n^2, so it is cut off at {CUTOFF_SPACINGS:g} mean spacings "
                          f"(pairs found with a KD-tree, memory linear in n), from an even start; pass "
                          f"method='thomson' to solve all pairs", ShapeOptWarning, stacklevel=2)
    _require_placement_memory(n, float(bead_radius), shell_radius, method)
    rng = np.random.default_rng(seed)
    start = rng.normal(size=(n, 3)) if method == "thomson" else _fibonacci_sphere(n) @ _random_rotation(rng).T
    start *= shell_radius / np.linalg.norm(start, axis=1, keepdims=True)
    if n == 1:
        return start
    mesh = so.Mesh(start.copy())
    prob = so.OptimizationProblem(mesh)
    if method == "thomson":
        prob.add_energy(PairwisePotential("1/r"))
    else:
        rc = CUTOFF_SPACINGS * _mean_spacing(n, shell_radius)
        # shifted force: phi(rc) = phi'(rc) = 0, so pairs cross the cutoff smoothly
        prob.add_energy(PairwisePotential(f"1/r - {2.0 / rc!r} + r / {rc * rc!r}", cutoff=rc))
    R2 = shell_radius * shell_radius
    prob.add_local_constraint(ScalarPotential(lambda p: np.sum(p * p, axis=1) - R2, lambda p: 2.0 * p))
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = 1e-13
    opt.stepsize = 0.01 / np.sqrt(n)  # the paper's scripts' step for the first relaxation
    opt.relax(5)
    # to round-off, by the force alone, so the turn below does not depend on where the
    # solve happened to stop
    opt.gtol, opt.etol = THOMSON_GTOL, 0.0
    # the shell rows by the penalty: holding them by projection (Newton's default) takes
    # fewer iterations, but reaches some bead counts in a higher local minimum that a start
    # perturbed in its last bits moves away from, so the paper's 40-bead case would depend on
    # the machine again (docs/hydrogel.md, docs/speed-accuracy.md)
    result = opt.newton(iterations, vertex_rows="penalty")
    if not (result.converged or result.at_roundoff):  # round-off is as still as the start's turn needs
        result = opt.lbfgs(20 * iterations)
    centers = mesh.vertices.copy()
    if not np.all(np.isfinite(centers)):
        raise OptimizationError(f"the Thomson problem for {n} beads did not converge: {result}")
    centers = _turned_to(centers, start)
    warn_if_overlapping(centers, bead_radius)
    return centers


THOMSON_ALL_PAIRS_MAX = 400
"""Above this many beads ``place_beads(method="auto")`` cuts the repulsion off (KD-tree pairs):
all pairs take about 2 kB each while Newton assembles their Hessian, and the all-pairs solve
took tens of seconds at 120 beads on the 2-core benchmark machine."""

CUTOFF_SPACINGS = 3.0
"""The cut-off repulsion's range in mean bead spacings ``sqrt(4 pi R^2 / n)``: about 28
neighbours each."""

#: bytes per pair of the pair list and geometry, and while its Hessian is assembled
#: (PairwisePotential's estimates), plus what Newton's factorization holds per pair
_NEWTON_BYTES_PER_PAIR = 150 + 2200 + 400


def _mean_spacing(n, shell_radius):
    return float(np.sqrt(4.0 * np.pi * shell_radius**2 / n))


def _require_placement_memory(n, bead_radius, shell_radius, method):
    """Refuse, with the estimate, a placement this machine cannot hold."""
    from shapeopt.resources import require_memory

    pairs = n * (n - 1) / 2 if method == "thomson" else n * np.pi * CUTOFF_SPACINGS**2 / 2
    cover = n * bead_radius**2 / (4.0 * shell_radius**2)  # the beads' cross-sections over the shell's area
    advice = f"use fewer beads ({n:,} beads of radius {bead_radius:g} cover the shell {cover:.3g} times over)"
    if method == "thomson":
        advice += ", or the cut-off repulsion, which needs memory linear in the beads (method='cutoff')"
    require_memory(pairs * _NEWTON_BYTES_PER_PAIR + 2000.0 * n,
                   f"placing {n:,} beads ({'all pairs' if method == 'thomson' else 'cut-off pairs'})", advice)


def _fibonacci_sphere(n):
    """``n`` nearly evenly spread unit vectors (the golden-angle spiral)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    s = np.sqrt(1.0 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


THOMSON_GTOL = 1e-12
"""The Thomson solve's relative force tolerance: to round-off, so the turn to the start does not
depend on where the solve stopped; quadratic convergence makes it a step or two more than the
default 1e-8."""


def _turned_to(points: NDArray[np.float64], reference: NDArray[np.float64]) -> NDArray[np.float64]:
    """``points`` turned about the origin by the proper rotation that brings them closest to
    ``reference`` (point ``i`` to point ``i``, in the least-squares sense: Kabsch's SVD)."""
    U, _, Vt = np.linalg.svd(points.T @ reference)
    flip = np.ones(points.shape[1])
    flip[-1] = np.sign(np.linalg.det(U @ Vt))  # a rotation, not a reflection
    return points @ ((U * flip) @ Vt)


def closest_distance(centers: ArrayLike) -> float:
    """Smallest distance between two of the ``centers`` (inf for fewer than two)."""
    C = np.asarray(centers, dtype=float)
    if C.shape[0] < 2:
        return float("inf")
    from scipy.spatial import cKDTree

    d, _ = cKDTree(C).query(C, k=2)
    return float(d[:, 1].min())


def overlapping_pairs(centers: ArrayLike, bead_radius: float) -> NDArray[np.float64]:
    """Every pair of equal beads that overlap, deepest first: rows ``(i, j, overlap)`` with
    ``overlap = 2 R_b - |c_i - c_j| > 0`` (pairs found with a KD-tree: memory linear in the
    beads)."""
    C = np.asarray(centers, dtype=float)
    if C.shape[0] < 2:
        return np.empty((0, 3))
    from scipy.spatial import cKDTree

    pairs = cKDTree(C).query_pairs(2.0 * float(bead_radius), output_type="ndarray").reshape(-1, 2)
    overlap = 2.0 * float(bead_radius) - np.linalg.norm(C[pairs[:, 0]] - C[pairs[:, 1]], axis=1)
    keep = overlap > 0
    order = np.argsort(-overlap[keep], kind="stable")
    return np.column_stack([pairs[keep][order].astype(float), overlap[keep][order]])


def warn_if_overlapping(centers: ArrayLike, bead_radius: float) -> None:
    """A :class:`~shapeopt.errors.ShapeOptWarning` naming the deepest overlapping pair of beads
    and how many pairs overlap.  Overlapping beads are allowed (the paper's jammed cases
    have them) but act on the gel as one obstacle, so a user should know."""
    found = overlapping_pairs(centers, bead_radius)
    if found.shape[0] == 0:
        return
    i, j, depth = int(found[0, 0]), int(found[0, 1]), float(found[0, 2])
    C = np.asarray(centers, dtype=float)
    others = f"; {found.shape[0] - 1:,} more pair(s) overlap" if found.shape[0] > 1 else ""
    warnings.warn(f"beads {i} and {j} overlap by {depth:.4g} (centres {np.linalg.norm(C[i] - C[j]):.4g} apart, "
                  f"2 R_b = {2.0 * float(bead_radius):.4g}){others}: overlapping beads act on the gel as one "
                  f"obstacle (jammed beads, as in the paper's large cases); fewer or smaller beads avoid it",
                  ShapeOptWarning, stacklevel=2)


def bead_overlap(centers: ArrayLike, bead_radius: float) -> float:
    """Largest overlap ``2 R_b - min_{i<j} |c_i - c_j|`` of equal beads (``<= 0``: none overlap)."""
    return float(2.0 * bead_radius - closest_distance(centers))


def random_packing(n: int, bead_radius: float, gel_radius: float = 1.0, thickness: float | None = None,
                   seed: int | None = 0, attempts: int = 200_000) -> NDArray[np.float64]:
    """Centres of ``n`` non-overlapping beads at random in the shell around a gel ball:
    ``gel_radius + R_b <= |c| <= gel_radius + R_b + thickness`` (default ``thickness = 2 R_b``),
    every pair at least ``2 R_b`` apart (random sequential addition, uniform in the shell's
    volume, seeded).  The beads nearest the gel just touch it or stand clear of it; a
    random packing, unlike the Thomson shell of :func:`place_beads`, is irregular and loose.

    Raises :class:`~shapeopt.errors.ParameterError` when ``n`` beads do not fit after
    ``attempts`` candidates (give a thicker shell or fewer beads).
    """
    n, R = int(n), float(bead_radius)
    inner = float(gel_radius) + R
    outer = inner + (2.0 * R if thickness is None else float(thickness))
    rng = np.random.default_rng(seed)
    centers = np.empty((n, 3))
    placed = tried = 0
    while placed < n and tried < attempts:
        batch = 1024
        tried += batch
        direction = rng.normal(size=(batch, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        radius = np.cbrt(rng.uniform(inner**3, outer**3, size=batch))  # uniform in the shell's volume
        for candidate in direction * radius[:, None]:
            if placed and np.min(np.linalg.norm(centers[:placed] - candidate, axis=1)) < 2.0 * R:
                continue
            centers[placed] = candidate
            placed += 1
            if placed == n:
                break
    if placed < n:
        raise ParameterError(f"only {placed} of {n} beads of radius {R:g} fit without overlap in the shell "
                             f"{inner:g} <= |c| <= {outer:g}; give a thicker shell or fewer beads")
    return centers
