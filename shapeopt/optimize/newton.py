"""Constrained Newton: the regularized KKT system of the Lagrangian, solved sparsely.

At an accepted point with active constraint rows ``J`` (equalities and the one-sided rows
at their bound, after release), residuals ``r`` and multipliers ``lambda`` (from the force
projection, ``g = J^T lambda + projected``), the step solves

    [ H + mu I   J^T ] [dx]   [-g]
    [ J          0   ] [nu] = [-r]

on the free degrees of freedom, with ``H`` the Hessian of the Lagrangian
``E - lambda . c`` (energy Hessians plus constraint curvature).  ``mu`` is a
Levenberg–Marquardt shift: tiny near a minimum (full steps, quadratic convergence), raised
by factors of 10 when the solve fails or the step is not a descent direction (singular or
indefinite Hessians: rigid-body zero modes, the volume-only Hydrogel energy, saddles).  A
backtracking line search on the energy of the reprojected trial point keeps it globally
convergent.
"""

import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .linesearch import backtrack
from .relax import Stepper

__all__ = ["NewtonStepper", "newton_available"]


def newton_available(driver):
    """``(ok, reason)``: whether every energy has an exact Hessian."""
    target = driver.target
    if not target.has_hessian:
        missing = [type(e.functional).__name__ for e in driver.problem.energies if not e.functional.has_hessian]
        missing += [type(c.functional).__name__ for c in driver.problem.constraints if not c.functional.has_hessian]
        what = ", ".join(sorted(set(missing))) or "the field target"
        return False, f"no exact Hessian for {what}"
    return True, ""


class NewtonStepper(Stepper):
    name = "newton"

    def __init__(self, driver):
        super().__init__(driver)
        self.shift = 0.0  # relative LM shift, adapted between iterations
        self.full_step = False
        self.fallback = None

    def _lagrangian_hessian(self, point):
        target = self.driver.target
        H = target.hessian(point.x)
        if point.multipliers.size and np.any(point.multipliers != 0):
            Hc = target.constraint_curvature(point.x, point.multipliers, point.active)
            if Hc is None:
                return None
            H = H - Hc
        return H

    def _solve(self, H, J, g, r, mu):
        n, m = H.shape[0], J.shape[0]
        K = sp.bmat([[H + mu * sp.identity(n), J.T], [J, None]], format="csc") if m else (
            H + mu * sp.identity(n)
        ).tocsc()
        rhs = np.concatenate([-g, -r]) if m else -g
        with warnings.catch_warnings():
            warnings.simplefilter("error", spla.MatrixRankWarning)
            try:
                sol = spla.spsolve(K, rhs)
            except (RuntimeError, spla.MatrixRankWarning, ValueError):
                return None
        sol = np.atleast_1d(sol)
        if not np.all(np.isfinite(sol)):
            return None
        return sol[:n]

    def _positive_definite(self, Hf, Jl, Jg, mu, rho):
        """Whether ``Hf + mu I`` is positive definite on the tangent space of the rows.

        The sparse part ``A = Hf + mu I + rho Jl^T Jl`` (local rows are sparse) is factorized
        with diagonal pivots in a symmetric ordering, so the signs of U's diagonal are its
        inertia.  The dense global rows enter as ``rho Jg^T Jg`` through Haynsworth's
        inertia additivity: ``neg(A + rho Jg^T Jg) = neg(A) + neg(-I/rho - Jg A^-1 Jg^T) - m``.
        Positive definiteness of the augmented matrix for a large ``rho`` is positive
        definiteness of ``Hf + mu I`` on the null space of the rows.
        """
        n = Hf.shape[0]
        A = Hf + mu * sp.identity(n, format="csr")
        if Jl.shape[0]:
            A = A + rho * (Jl.T @ Jl)
        try:
            lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError:
            return False
        if not np.array_equal(lu.perm_r, lu.perm_c):
            return False  # off-diagonal pivoting: the diagonal no longer gives the inertia
        pivots = lu.U.diagonal()
        if not np.all(np.isfinite(pivots)):
            return False
        negative = int(np.sum(pivots <= 0))
        m = Jg.shape[0]
        if m:
            W = lu.solve(np.ascontiguousarray(Jg.T))
            S = -np.eye(m) / rho - Jg @ W
            negative += int(np.sum(np.linalg.eigvalsh(0.5 * (S + S.T)) < 0)) - m
        return negative == 0

    def step(self, point):
        driver = self.driver
        if point.force_norm == 0.0:
            return None
        if self.fallback is not None:
            return self.fallback.step(point)
        try:
            H = self._lagrangian_hessian(point)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            # a Hessian that cannot be evaluated here: take a safe gradient step instead
            return backtrack(driver, point, -point.projected, driver.stepsize)
        if H is None:
            from .lbfgs import LBFGSStepper

            self.fallback = LBFGSStepper(driver)
            return self.fallback.step(point)
        free = driver.target.free
        Hf = H[free][:, free].tocsr()
        J = point.rows.jacobian[point.active][:, free].tocsr()
        n_global = min(driver.target.n_global, J.shape[0])  # global rows come first and are always active
        Jg = J[:n_global].toarray()
        Jl = J[n_global:]
        r = point.rows.residual[point.active]
        gf = point.gradient[free]
        pf = point.projected[free]
        diag = np.abs(Hf.diagonal())
        scale = float(diag.mean()) if diag.size and diag.mean() > 0 else 1.0
        row_norms = np.asarray(J.multiply(J).sum(axis=1)).ravel()
        rho = 10.0 * scale / float(row_norms.mean()) if row_norms.size and row_norms.mean() > 0 else 1.0
        # after a full step the quadratic model was good: try the unshifted Newton step first
        shift = 0.0 if self.full_step else self.shift
        for _ in range(20):
            mu = max(shift, 1e-10) * scale
            dxf = None
            if self._positive_definite(Hf, Jl, Jg, mu, rho):
                dxf = self._solve(Hf, J, gf, r, mu)
            if dxf is not None and float(pf @ dxf) < 0:
                break
            shift = max(10.0 * shift, 1e-8)
        else:
            return None
        d = np.zeros_like(point.x)
        d[free] = dxf
        t = backtrack(driver, point, d, 1.0)
        if t is None:
            self.shift = max(10.0 * shift, 1e-6)
            self.full_step = False
            return backtrack(driver, point, -point.projected, driver.stepsize)
        # a full step means the model is good: relax the shift; a short one: stiffen it
        self.full_step = t.alpha >= 0.99
        self.shift = shift / 10.0 if self.full_step else max(4.0 * shift, 1e-6)
        if self.shift < 1e-10:
            self.shift = 0.0
        return t

    def accepted(self, old, new):
        if self.fallback is not None:
            self.fallback.accepted(old, new)
