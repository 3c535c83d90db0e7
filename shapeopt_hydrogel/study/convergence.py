"""Mesh convergence of a confined run: ``c`` on a nested family of meshes, extrapolated.

The family is the generated ball refined ``0, 1, ..., levels - 1`` times
(:attr:`~.parameters.ConfinementParameters.refinements`): each level halves every edge and
its elements tile the coarser ones, so ``c(h)`` follows one sequence.  With three levels
``h, h/2, h/4`` Richardson extrapolation gives the limit and the observed order:

    p = log2((c_h - c_{h/2}) / (c_{h/2} - c_{h/4})),
    c_inf = c_{h/4} + (c_{h/4} - c_{h/2}) / (2^p - 1),

and the error of the finest level is estimated by ``|c_inf - c_{h/4}|``.  When the
differences do not shrink (``p`` not positive, or the sequence oscillates) no limit is
claimed: :attr:`Extrapolation.converging` is False.
"""

import math
from dataclasses import dataclass, field, replace

import numpy as np

from shapeopt.errors import ParameterError

__all__ = ["Extrapolation", "richardson", "ConvergenceResult", "run_convergence"]


@dataclass(frozen=True)
class Extrapolation:
    """The limit of a sequence computed at ``h, h/r, h/r^2``.

    Attributes
    ----------
    limit : float or None
        The extrapolated value (None when the sequence is not converging).
    error : float or None
        Estimated error of the finest value: ``|limit - finest|``.
    order : float or None
        Observed order of convergence ``p``.
    converging : bool
        Whether the last differences shrink monotonically (the precondition of the formula).
    """

    limit: float | None = None
    error: float | None = None
    order: float | None = None
    converging: bool = False


def richardson(values, ratio=2.0):
    """Richardson extrapolation of the last three of ``values`` (computed at mesh sizes in
    geometric progression with ``ratio``: coarse to fine).

    Examples
    --------
    >>> e = richardson([1 + 0.4, 1 + 0.1, 1 + 0.025])   # 1 + 0.4 (h / h0)^2
    >>> round(e.limit, 12), round(e.order, 12), e.converging
    (1.0, 2.0, True)
    """
    values = [float(v) for v in values]
    if len(values) < 3:
        raise ParameterError(f"Richardson extrapolation needs three values (h, h/2, h/4), got {len(values)}")
    c0, c1, c2 = values[-3:]
    d1, d2 = c0 - c1, c1 - c2
    if d2 == 0.0:
        return Extrapolation(c2, 0.0, math.inf, True)
    q = d1 / d2
    if not q > 1.0:
        # the differences do not shrink with the same sign: no asymptotic regime yet
        return Extrapolation(None, abs(d2), None, False)
    order = math.log(q) / math.log(ratio)
    limit = c2 - d2 / (ratio ** order - 1.0)
    return Extrapolation(limit, abs(limit - c2), order, True)


@dataclass
class ConvergenceResult:
    """``c`` on each level of a nested family and its extrapolation.

    Attributes
    ----------
    levels : list of dict
        Per level: ``refinements``, ``edge_length``, ``tetrahedra``, ``c``, ``converged``,
        ``iterations``, ``seconds`` (the confined solve) and ``wall_time`` (the whole case).
    extrapolation : Extrapolation
    results : list of ConfinementResult
    """

    levels: list
    extrapolation: Extrapolation
    results: list = field(default_factory=list, repr=False)

    def table(self):
        """The levels and the limit, as text."""
        lines = [f"{'level':>5} {'h':>8} {'tetrahedra':>11} {'c %':>10} {'|c - c_inf|':>12} {'solve s':>8}"]
        limit = self.extrapolation.limit
        for row in self.levels:
            err = f"{abs(row['c'] - limit):12.4f}" if limit is not None else f"{'-':>12}"
            lines.append(f"{row['refinements']:>5} {row['edge_length']:8.4f} {row['tetrahedra']:>11} "
                         f"{row['c']:10.4f} {err} {row['seconds']:8.1f}")
        e = self.extrapolation
        if e.converging:
            lines.append(f"c_inf = {e.limit:.4f} % +- {e.error:.4f} (observed order {e.order:.2f})")
            if e.order < 1.0:
                lines.append("the observed order is below 1: the levels are probably not yet in the asymptotic "
                             "range, so the error bar is a rough bound")
        elif len(self.levels) < 3:
            lines.append("no limit: Richardson extrapolation needs three levels")
        else:
            lines.append(f"not in the asymptotic range: the last differences do not shrink (last {e.error:.4f})")
        return "\n".join(lines)


    def write_csv(self, out_dir):
        """``out_dir/convergence.csv``: one row per level, then the limit; returns its path.
        The directory is written whole (:func:`~.output_dir.staged_directory`)."""
        import csv
        from pathlib import Path

        from .output_dir import staged_directory

        keys = ["refinements", "edge_length", "tetrahedra", "c", "converged", "iterations", "seconds", "wall_time"]
        e = self.extrapolation
        with staged_directory(out_dir) as out:
            with open(out / "convergence.csv", "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(keys)
                for row in self.levels:
                    w.writerow([row[k] for k in keys])
                w.writerow([])
                w.writerow(["c_inf", "error", "order", "converging"])
                w.writerow([e.limit, e.error, e.order, e.converging])
        return Path(out_dir) / "convergence.csv"


def run_convergence(params, levels=3, progress=False, outputs=None):
    """Run the confined case of ``params`` on ``levels`` nested meshes (``params.refinements``
    is the coarsest level's) and extrapolate ``c``.  Returns a :class:`ConvergenceResult`.

    ``outputs``: the output names whose analyses each level's result carries (nothing is
    written; default all, :data:`~.output_kinds.OUTPUTS`); ``()`` computes ``c`` alone, as
    ``hydrogel converge`` does."""
    from .output_kinds import OUTPUTS
    from .protocol import run_confinement

    levels = int(levels)
    if levels < 1:
        raise ParameterError(f"levels must be >= 1, got {levels}")
    rows, results = [], []
    for level in range(levels):
        # the levels are each other's nested pairs: no partner of their own
        p = replace(params, refinements=params.refinements + level, error_estimate="none",
                    sensitivities=False)
        result = run_confinement(p, progress=progress, outputs=OUTPUTS if outputs is None else outputs)
        confined = result.stages["confined"]
        rows.append(dict(refinements=p.refinements, edge_length=p.edge_length,
                         tetrahedra=int(result.mesh_stats["tetrahedra"]), c=float(result.c),
                         converged=bool(result.converged), iterations=int(confined.iterations),
                         seconds=float(confined.seconds), wall_time=float(result.timings["total"])))
        results.append(result)
    c = np.array([r["c"] for r in rows])
    extrapolation = richardson(c) if levels >= 3 else Extrapolation(None, None, None, False)
    return ConvergenceResult(rows, extrapolation, results)
