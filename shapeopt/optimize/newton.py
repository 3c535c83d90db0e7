"""Constrained Newton–Krylov with a lagged sparse factorization as preconditioner.

At an accepted point with active constraint rows ``J`` (equalities, and one-sided rows at
their bound after release), residuals ``r``, multipliers ``lambda`` and projected gradient
``p = g - J^T lambda``, the step solves the augmented-Lagrangian Newton system

    (H + mu I + rho J^T J) dx = -p - rho J^T r

on the free degrees of freedom, with ``H`` the Hessian of the Lagrangian (energy Hessians
minus multiplier-weighted constraint curvature).  ``rho`` is a large penalty: the solution is
the tangent-space Newton step up to ``O(|delta lambda| / rho)``, and the engine reprojects
every trial point onto the constraints anyway.  Rows that each constrain one vertex
(contacts with fixed obstacles) are held without it by default
(``NewtonOptions.vertex_rows``): the step's normal part is fixed per vertex and CG solves in
their tangent space (:mod:`shapeopt.optimize.tangent`), so the factorization does not depend
on which contacts are held.  ``mu`` is a small Levenberg–Marquardt shift that keeps zero
modes (rigid motions of a free body; the many volume-preserving modes of the
Hydrogel energy) harmless.

The system is solved by preconditioned conjugate gradients.  The preconditioner is a sparse
LU factorization of the *convex model* of the same matrix — every element's Hessian block
projected onto the positive semidefinite cone (``Functional.hessian(..., psd=True)``), no
concave constraint curvature — computed once and reused while it keeps CG short; it is
refactored when CG stalls, and when the constraint rows held by the penalty change (their
large penalty makes a factorization with other rows useless).  Most iterations therefore
cost a Hessian assembly and a few triangular solves, not a factorization.  Where the exact
Hessian has negative curvature (far from a minimum, P * d2V terms of a swelling gel), CG
detects it and the iteration takes CG's iterate before it (truncated Newton), or, when that
does not descend, a step on the convex model, which always does.  Near a minimum the exact
Hessian is positive definite and convergence is quadratic.
"""

import logging

import numpy as np
import scipy.sparse as sp

from .linalg import get_linear_solver
from .linesearch import backtrack
from .stepper import Stepper
from .tangent import VertexRows, vertex_of_free_dofs

__all__ = ["NewtonStepper", "newton_available", "pcg"]

logger = logging.getLogger("shapeopt.optimize")


def newton_available(target):
    """``(ok, reason)``: whether every term and equality constraint has exact second
    derivatives on the target's unknowns (``reason`` names those without)."""
    from .target import describe_constraint

    reasons = []
    terms = target.terms_without_hessian()
    if terms:
        reasons.append(f"no exact Hessian for {', '.join(terms)}")
    constraints = target.constraints_without_curvature(onesided=False)
    if constraints:
        names = "; ".join(describe_constraint(c) for c in constraints)
        reasons.append(f"no curvature for the equality constraint{'s' if len(constraints) > 1 else ''} ({names})")
    return not reasons, " and ".join(reasons)


def pcg(matvec, b, precondition, rtol, maxiter):
    """Preconditioned conjugate gradients for ``A x = b``.

    Returns ``(x, iterations, status)`` with status ``"converged"``, ``"maxiter"`` or
    ``"negative curvature"`` (``A`` is not positive definite along a search direction).  On
    negative curvature ``x`` is the last iterate before it (None if there was none): as in
    truncated Newton (Steihaug), it is still a descent direction of the quadratic model.
    """
    x = np.zeros_like(b)
    r = b.copy()
    z = precondition(r)
    p = z.copy()
    rz = float(r @ z)
    target = rtol * float(np.linalg.norm(b))
    if rz <= 0 or not np.isfinite(rz):
        return None, 0, "negative curvature"
    for k in range(1, maxiter + 1):
        Ap = matvec(p)
        pAp = float(p @ Ap)
        if not pAp > 0:
            return (x if k > 1 else None), k, "negative curvature"
        alpha = rz / pAp
        x += alpha * p
        r -= alpha * Ap
        if float(np.linalg.norm(r)) <= target:
            return x, k, "converged"
        z = precondition(r)
        rz_new = float(r @ z)
        if not rz_new > 0:
            return None, k, "negative curvature"
        p = z + (rz_new / rz) * p
        rz = rz_new
    return x, maxiter, "maxiter"


class _System:
    """The Newton matrix at one point, for one Hessian model, applied without forming the
    dense low-rank part of the global constraint rows."""

    def __init__(self, Hf, Jl, Jg, mu, rho, projected=None):
        n = Hf.shape[0]
        A = Hf + (sp.identity(n, format="csr") * mu if np.ndim(mu) == 0 else sp.diags(mu, format="csr"))
        if Jl.shape[0]:
            A = A + (Jl.T @ Jl) * rho
        if projected is not None and projected[0].shape[0]:
            # rows held by projection: a moderate penalty (NewtonStepper.PROJECTED_PENALTY),
            # which the projected operator does not see (J P = 0) and which keeps the
            # factorization of an exact Hessian curving down along the normals definite
            A = A + (projected[0].T @ projected[0]) * projected[1]
        self.sparse = A.tocsr()
        self.Jg = Jg
        self.rho = rho
        self.penalized_rows = Jl.shape[0]  # in the sparse matrix (the dense rows go by Woodbury)

    def factor(self, solver):
        """The preconditioner: the factorization of this whole matrix by ``solver``'s
        backend for it (:meth:`~shapeopt.optimize.linalg.LinearSolver.for_system`)."""
        backend = solver.for_system(self.sparse.shape[0], self.penalized_rows)
        return backend.setup(self.sparse, low_rank=(self.Jg, self.rho) if self.Jg.shape[0] else None)

    def matvec(self, v):
        out = self.sparse @ v
        if self.Jg.shape[0]:
            out += self.rho * (self.Jg.T @ (self.Jg @ v))
        return out


class NewtonStepper(Stepper):
    """See the module docstring; its tunables are :class:`~shapeopt.optimize.methods.NewtonOptions`.

    ``fallback(engine)`` makes the stepper that takes over when a constraint turns out to
    have no curvature where it is active (None: Newton then takes gradient steps).

    ``carry`` is a dict the stepper leaves its state in (the preconditioner, the shift, the
    first residual its forcing terms are relative to) and resumes from, when it is for the
    same problem with the same options: the next call on the optimizer continues this solve
    instead of starting one (a loop of ``newton(1)`` calls costs about one ``newton(n)``)."""

    name = "newton"
    fast_local_convergence = True
    #: linear solves per step for the direction's contacts (NewtonOptions.contact_rounds)
    CONTACT_ROUNDS = 12
    #: the penalty of the rows held by projection in the factored matrix, relative to the
    #: others' (``penalty``, 1e6): 100 times the Hessian's scale (shapeopt.optimize.tangent)
    PROJECTED_PENALTY = 1e-4
    #: the largest relative shift at which a contact on its bound that the direction pushes
    #: back in is held and the direction solved again (:meth:`_direction_with_contacts`)
    RELEASE_SHIFT = 1e-6
    #: the largest relative shift: there the direction is a short gradient step already, and a
    #: larger one only shortens it further (refused directions once raised it to 1e160)
    MAX_SHIFT = 1e2

    def __init__(self, engine, options, fallback=None, carry=None):
        super().__init__(engine, options)
        self.make_fallback = fallback
        self.roundoff = False  # set when a step stops because no decrease is measurable
        self.cg_maxiter = options.cg_maxiter
        self.min_shift = options.min_shift  # relative floor: keeps zero modes (rigid motions) from swamping the LU
        self.penalty = options.penalty
        self.rel_shift = options.shift
        self.contact_rounds = self.CONTACT_ROUNDS if options.contact_rounds is None else options.contact_rounds
        self.solver = get_linear_solver(options.linear_solver)
        self.fallback = None
        self.failure = None  # why the last Newton direction could not be computed (the solver failed)
        self.warned_failure = False  # a run says once that it took a gradient step for it
        self.preconditioner = None
        self.rhs0 = None
        self.cg_iterations = 0
        self.factorizations = 0
        self.stalls = 0
        self.exact_was_convex = False  # has CG seen the exact matrix without negative curvature?
        self._hessians = {}
        self.held = None
        self.resolve = None  # the direction solved again, if the step along the first is cut (_resolved_step)
        self.factored_rows = None  # the penalized constraint rows held when the preconditioner was factored
        self._vertex_dofs = None  # (vertex of each free unknown, first free unknown of each vertex)
        self.carry = carry
        if carry is not None and carry.get("key") == self._carry_key():
            self.rhs0 = carry["rhs0"]
            self.rel_shift = carry["rel_shift"]
            self.exact_was_convex = carry["exact_was_convex"]
            self.preconditioner = carry["preconditioner"]
            self.factored_rows = carry.get("factored_rows")

    def _carry_key(self):
        """What the carried state is valid for: this target, its free unknowns, the problem's
        terms and these options."""
        target = self.engine.target
        problem = target.problem
        return (id(target), int(np.count_nonzero(target.free)), len(problem.energies), len(problem.constraints),
                repr(self.options))

    def _leave(self):
        if self.carry is not None:
            self.carry.update(key=self._carry_key(), rhs0=self.rhs0, rel_shift=self.rel_shift,
                              exact_was_convex=self.exact_was_convex, preconditioner=self.preconditioner,
                              factored_rows=self.factored_rows)

    # -- pieces ---------------------------------------------------------------------------
    def _hessian(self, point, convex):
        """The exact (Lagrangian) or convex-model Hessian on the free dofs, computed once per
        point: the contact rounds of one step reuse it."""
        key = (id(point), convex)
        if self._hessians.get("point") is not point:
            self._hessians = {"point": point}
        if key not in self._hessians:
            self._hessians[key] = self._assemble_hessian(point, convex)
        return self._hessians[key]

    def _assemble_hessian(self, point, convex):
        target = self.engine.target
        H = target.hessian(point.x, psd=convex)
        if not convex and point.multipliers.size and np.any(point.multipliers != 0):
            Hc = target.constraint_curvature(point.x, point.rows, point.weights())
            if Hc is None:
                return None
            H = H - Hc
        free = target.free
        if not free.all():
            H = H[free][:, free]
        return H.tocsr()

    def _penalty(self, J, scale):
        if not J.shape[0]:
            return 0.0
        row_norms = np.asarray(J.multiply(J).sum(axis=1)).ravel()
        mean = float(row_norms.mean()) if row_norms.size else 0.0
        return self.penalty * scale / mean if mean > 0 else 1.0

    @staticmethod
    def _system(H, J, dense, mu, rho, projected=None):
        """The Newton matrix; ``dense`` rows (global constraints) stay a low-rank term;
        ``projected`` ``(J, sigma)``: the rows held by projection and their penalty."""
        return _System(H, J[~dense], J[dense].toarray(), mu, rho, projected)

    def _shift_scale(self, diag, scale):
        """The scale of the Levenberg-Marquardt shift: the mean ``|diagonal|`` of the Hessian,
        per block of unknowns when there are several (one number for one block), so a stiff
        block (tethered beads) does not damp the steps of a soft one (the gel) to a crawl."""
        layout = self.engine.target.layout
        if len(layout.blocks) == 1:
            return scale
        free = self.engine.target.free
        full = np.zeros(layout.n)
        full[free] = diag
        per_dof = np.full(layout.n, scale)
        for block in layout.blocks:
            part = layout.slice(block)
            values = full[part][free[part]]
            if values.size and values.mean() > 0:
                per_dof[part] = values.mean()
        return per_dof[free]

    def _direction(self, point, active):
        """Newton direction on the free dofs with the rows ``active`` held, or None (then a
        gradient step is taken), or ``"fallback"`` when a Hessian is missing."""
        engine = self.engine
        target = engine.target
        free = target.free
        J = point.rows.jacobian[active]
        if not free.all():
            J = J[:, free]
        J = J.tocsr()
        dense = point.rows.dense[active]
        r = point.rows.residual[active]
        pf = point.projected[free]
        H_exact = self._hessian(point, convex=False)
        if H_exact is None:
            return "fallback"
        diag = np.abs(H_exact.diagonal())
        scale = float(diag.mean()) if diag.size and diag.mean() > 0 else 1.0
        shift_scale = self._shift_scale(diag, scale)
        # rows of one vertex each are held by projection, the others by a penalty
        tangent, penalized = None, active
        if self.options.vertex_rows == "project" and J.shape[0]:
            if self._vertex_dofs is None:
                self._vertex_dofs = vertex_of_free_dofs(target.layout, free)
            local = VertexRows.local(J, self._vertex_dofs[0]) & ~dense
            if local.any():
                tangent = VertexRows(J[local], r[local], *self._vertex_dofs, target.layout.vertex_block.mesh.dim)
                J_projected = J[local]
                J, dense, r = J[~local], dense[~local], r[~local]
                penalized = active.copy()
                penalized[np.flatnonzero(active)[local]] = False
        # the held rows' penalty on the scale of the softest block: a stiff block's scale would
        # make it swamp the soft block's own stiffness
        softest = scale if np.ndim(shift_scale) == 0 else float(shift_scale.min())
        rho = self._penalty(J, softest)
        projected = None if tangent is None else (J_projected, self._penalty(J_projected, softest) * self.PROJECTED_PENALTY)
        rhs_free = -pf - (rho * (J.T @ r) if J.shape[0] else 0.0)
        normal = None if tangent is None else tangent.normal_step(pf.size)

        def system_rhs(system):
            """The right-hand side CG solves with ``system``: in the tangent space, less what
            the normal step already does."""
            return rhs_free if tangent is None else tangent.project(rhs_free - system.matvec(normal))

        def solve(system, rhs):
            if tangent is None:
                return pcg(system.matvec, rhs, self.preconditioner, rtol, cg_maxiter)
            project = tangent.project
            preconditioner = self.preconditioner
            dx, its, status = pcg(lambda v: project(system.matvec(project(v))), rhs,
                                  lambda q: project(preconditioner(project(q))), rtol, cg_maxiter)
            return (None if dx is None else dx + normal), its, status

        norm = float(np.linalg.norm(rhs_free if tangent is None else tangent.project(rhs_free)))
        if norm == 0.0:
            return None
        if self.rhs0 is None:
            self.rhs0 = norm
        progress = min(1.0, norm / self.rhs0) if self.rhs0 > 0 else 1.0
        # Levenberg-Marquardt: a shift that shrinks with the residual squared keeps the zero
        # modes (rigid motions) harmless far away and vanishes fast enough near the minimum
        # not to slow the soft modes (a volume-only gel's stiffness is tiny in shear)
        mu = shift_scale * max(self.rel_shift, self.min_shift, 1e-3 * progress * progress)
        rtol = max(min(0.25, progress), 1e-12)  # forcing term ~ |residual|: quadratic convergence
        exact = self._system(H_exact, J, dense, mu, rho, projected)
        # far from the minimum a stale preconditioner is refreshed rather than iterated on;
        # near it, CG is allowed to converge (quadratic convergence needs the exact step)
        cg_maxiter = self.cg_maxiter if progress > 1e-3 else 4 * self.cg_maxiter
        convex = None
        for attempt in range(2):
            # a factorization with other rows held is stale at once: their penalty (rho J^T J,
            # rho ~1e6 times the Hessian's scale) dominates it, so CG with it makes no progress
            fresh = (self.preconditioner is None or not self.preconditioner.ok or self.preconditioner.size != pf.size
                     or not np.array_equal(self.factored_rows, penalized))
            if fresh:
                self.factored_rows = penalized.copy()
                # factor the exact matrix when it is positive definite (then CG converges at
                # once), otherwise the convex model; until CG has seen the exact matrix
                # without negative curvature, go straight to the convex model
                self.preconditioner = exact.factor(self.solver) if self.exact_was_convex else None
                self.factorizations += self.preconditioner is not None
                self.stalls = 0
                # (a backend that cannot tell definiteness, None, is trusted: CG finds any
                # negative curvature of the exact matrix itself)
                if not (self.preconditioner is not None and self.preconditioner.ok
                        and self.preconditioner.positive_definite is not False):
                    convex = convex or self._system(self._hessian(point, convex=True), J, dense, mu, rho, projected)
                    self.preconditioner = convex.factor(self.solver)
                    self.factorizations += 1
                if not self.preconditioner.ok:
                    self.preconditioner = None
                    self.failure = f"the linear solver {self.solver.name!r} could not factor the Newton matrix"
                    return None
            best = None
            for system_name in ("exact", "convex"):
                if system_name == "convex":
                    convex = convex or self._system(self._hessian(point, convex=True), J, dense, mu, rho, projected)
                system = exact if system_name == "exact" else convex
                dx, its, status = solve(system, system_rhs(system))
                self.cg_iterations += its
                if system_name == "exact":
                    self.exact_was_convex = status != "negative curvature"
                descent = dx is not None and float(pf @ dx) < 0
                if status == "converged" and descent:
                    self.stalls = 0
                    return dx
                if status == "negative curvature" and descent:
                    return dx  # truncated Newton: the exact model up to its negative curvature
                if status == "maxiter" and descent and system_name == "exact" and (fresh or self.stalls < 1):
                    # an inexact Newton step is still a good step; refactor when CG runs out
                    # of iterations twice in a row
                    self.stalls += 1
                    return dx
                if descent and best is None and system_name == "convex":
                    best = dx  # CG iterates on a positive definite system still descend
            if fresh:
                return best
            self.preconditioner = None  # stale: refactor from the current convex model
        return None

    def _direction_with_contacts(self, point):
        """The Newton direction, holding also the one-sided rows it would push past their
        bound (predicted by linearization): a primal-dual active-set loop of up to
        ``contact_rounds`` solves.

        Without it, a step that swells a gel into obstacles moves the interior freely while
        the reprojection holds the boundary back, and the elements between them invert.

        The rows the last round predicts get no solve of their own: the step's first trial
        holds them, and the reprojection reaches them (:meth:`_held_rows`).  The exception is a
        contact already on its bound, which the force's first-order multiplier released and
        the Newton direction, with the curvature, pushes back in.  Every trial would snap it
        back (it is reached at once), moving the point back against the step by as much as
        the step: on surface contact, whose faces tilt about their contacts, that made the
        steps crawl.  Such a direction is solved once more with those contacts held, as long
        as the shift is in Newton's range (:attr:`RELEASE_SHIFT`): a direction damped by a large
        shift is close to the force, whose own multipliers are then usually the right judge of
        release.  Beyond it the second solve is left in ``resolve``, for :meth:`_resolved_step`
        to take where the step along the first direction is cut.
        """
        rows = point.rows
        active = point.active.copy()
        free = self.engine.target.free
        tol = self.engine.settings.activetol
        dxf = None
        self.held = active
        self.resolve = None
        added = np.zeros(0, dtype=int)  # the rows the last round's prediction added
        for _ in range(self.contact_rounds):
            dxf = self._direction(point, active)
            if dxf is None or isinstance(dxf, str) or not rows.onesided.any():
                return dxf
            candidates = rows.onesided & ~active
            if not candidates.any():
                return dxf
            d = np.zeros(rows.jacobian.shape[1])
            d[free] = dxf
            alpha = self.engine.clip_step(d, 1.0)  # the step the line search will start from
            predicted = rows.residual[candidates] + alpha * (rows.jacobian[candidates][:, free] @ dxf)
            hit = predicted < -tol
            if not hit.any():
                return dxf
            index = np.flatnonzero(candidates)
            active[index[hit]] = True
            added = index[hit]
        if np.any(rows.residual[added] < tol):
            if self.rel_shift <= self.RELEASE_SHIFT:
                dxf = self._direction(point, active)
            else:
                self.resolve = lambda: self._direction(point, active)
        return dxf

    def _held_rows(self, point, d, alpha0):
        """The one-sided rows a trial of length ``alpha`` along ``d`` holds on their bound: a
        function of ``alpha`` (None without one-sided rows; a plain mask when it does not
        depend on ``alpha``).

        The rows at their bound at ``point`` are always held.  The rows the direction was
        computed to reach (predicted to be pushed past their bound) are held by the step's
        first trial, ``alpha0``: it is the direction projected onto its contacts, as an
        active-set step takes it (a body swelling into obstacles needs that).  Once that trial
        is rejected, a shorter one holds only the rows it reaches, to first order: snapping
        the others onto their bounds from wherever they are is a finite jump at any step
        length, which inverted elements next to them and made the line search halve down to
        nothing."""
        rows = point.rows
        if not rows.onesided.any():
            return None
        held = self.held & rows.onesided
        at_bound = held & point.active
        ahead = np.flatnonzero(held & ~point.active)
        if not ahead.size:
            return at_bound
        approach = rows.jacobian[ahead] @ d  # d(residual)/d(alpha): negative towards the bound
        with np.errstate(divide="ignore", invalid="ignore"):
            reach = np.where(approach < 0, rows.residual[ahead] / -approach, np.inf)

        def hold(alpha):
            if alpha >= alpha0:
                return held
            mask = at_bound.copy()
            mask[ahead[alpha >= (1.0 - 1e-6) * reach]] = True
            return mask

        return hold

    def _at_roundoff(self, point, d, slope):
        """Whether the full Newton step would change the energy by less than its round-off
        (the decrement) *and* move no unknown by more than round-off of its value: no step
        can then be told from this point (a converged start, say)."""
        eps = np.finfo(float).eps
        if self.rel_shift > 1e-6:
            # the shift was raised after rejected steps: a short direction then says nothing
            # about round-off, only about the damping
            return False
        feasible = point.violation <= self.engine.settings.ctol
        flat = -0.5 * slope <= 16.0 * eps * abs(point.energy)
        still = float(np.max(np.abs(d), initial=0.0)) <= 1e4 * eps * max(float(np.max(np.abs(point.x), initial=0.0)), 1.0)
        return feasible and flat and still

    # -- the step -------------------------------------------------------------------------
    def step(self, point):
        try:
            with self.solver.threads():
                return self._step(point)
        finally:
            self._leave()

    def _step(self, point):
        engine = self.engine
        if point.force_norm == 0.0:
            return None
        if self.fallback is not None:
            return self.fallback.step(point)
        free = engine.target.free
        self.failure = None
        for _ in range(4):
            try:
                dxf = self._direction_with_contacts(point)
            except (ArithmeticError, ValueError, np.linalg.LinAlgError, RuntimeError) as exc:
                dxf = None
                self.failure = f"the Newton direction could not be computed ({type(exc).__name__}: {exc})"
            if isinstance(dxf, str) and self.make_fallback is not None:
                self.fallback = self.make_fallback(engine)
                logger.info("newton: a constraint has no curvature here; continuing with %s", self.fallback.name)
                self._announce_fallback(point)
                return self.fallback.step(point)
            if isinstance(dxf, str):
                dxf = None
                self.failure = "a constraint has no curvature where its rows are held, and no fallback method was given"
            if dxf is None:
                break
            d = np.zeros_like(point.x)
            d[free] = dxf
            if self._at_roundoff(point, d, float(point.projected @ d)):
                self.roundoff = True
                return None
            t, alpha0 = self._line_search(point, d)
            if self.resolve is not None and (t is None or t.alpha < 0.5 * alpha0):
                t, alpha0 = self._resolved_step(point, t, alpha0)
            if t is not None:
                if t.alpha >= 0.99 * alpha0:
                    self.rel_shift = max(self.rel_shift / 4.0, 1e-12)  # the model is good
                elif t.alpha < 0.25 * alpha0:
                    # a much shortened step: the model trusts its soft modes too far
                    self.rel_shift = min(max(self.rel_shift * 4.0, 1e-6), self.MAX_SHIFT)
                return t
            self.rel_shift = min(max(self.rel_shift * 100.0, 1e-6), self.MAX_SHIFT)
        if self.failure is not None and not self.warned_failure:
            from .fallbacks import warn_fallback

            self.warned_failure = True
            warn_fallback(f"newton: {self.failure}; took a gradient step instead (said once per run: Newton "
                          "steps again where it can). If this repeats, choose another backend, e.g. "
                          "linear_solver='superlu' or 'dense' (small systems), or check the energy's Hessian "
                          "with shapeopt.testing.check_functional")
        return backtrack(engine, point, -point.projected, engine.settings.stepsize)

    def _line_search(self, point, d):
        """``(trial, alpha0)``: the accepted trial along ``d`` (None if every length was
        refused) and the length the search started from."""
        engine = self.engine
        slope = float(point.projected @ d)
        E0 = point.energy
        roundoff = 1e-12 * max(abs(E0), 1e-300)

        def accept(t):
            if t.energy <= E0 + 1e-4 * t.alpha * slope:
                return True
            # at the limit of double precision the energy cannot decrease measurably:
            # accept a step that stays within round-off of it and reduces the force
            return abs(t.energy - E0) <= roundoff and engine.evaluate(t.x, t).force_norm < point.force_norm

        # no vertex moves more than steplimit in one step (a trust radius): far from the
        # solution, and against obstacles, a full Newton step can be far too long
        alpha0 = engine.clip_step(d, 1.0)
        # the contacts this step is computed with stay on their bounds (an active set)
        hold = self._held_rows(point, d, alpha0)
        return engine.shortened_trial(point, d, alpha0, with_gradient=True, accept=accept, hold=hold), alpha0

    def _resolved_step(self, point, t, alpha0):
        """The step along the direction solved again with the released contacts it pushes
        back in held (:meth:`_direction_with_contacts`), taken where the first direction's
        step was refused or cut below half: the trial of lower energy wins.  ``(trial,
        alpha0)`` of the winner."""
        dxf, self.resolve = self.resolve(), None
        if dxf is None or isinstance(dxf, str):
            return t, alpha0
        d = np.zeros_like(point.x)
        d[self.engine.target.free] = dxf
        if not float(point.projected @ d) < 0:
            return t, alpha0
        t2, alpha2 = self._line_search(point, d)
        if t2 is not None and (t is None or t2.energy < t.energy):
            return t2, alpha2
        return t, alpha0

    def _announce_fallback(self, point):
        """Warn that a constraint gave no curvature where it is held, though its
        ``has_curvature`` promised one (a fallback announced before the run, or chosen by
        the user, is not repeated)."""
        from .fallbacks import choose_method_hint, fallback_chosen, warn_fallback
        from .target import describe_constraint

        if fallback_chosen(self.options):
            return
        target = self.engine.target
        missing = target.curvature_missing(point.x, point.rows, point.weights())
        names = "; ".join(describe_constraint(c) for c in missing) or "unnamed"
        warn_fallback(f"newton: a constraint ({names}) gave no curvature where its rows are held, although its "
                      f"has_curvature said it has one; continuing with {self.fallback.name} for the rest of the run. "
                      "To avoid this, give it a curvature there, or make has_curvature(layout) False where curvature "
                      "returns None (shapeopt.testing.check_constraint checks that they agree); "
                      + choose_method_hint(self.fallback.name))

    def accepted(self, old, new):
        if self.fallback is not None:
            self.fallback.accepted(old, new)
