"""The swelling kinetics of the confined-bead study: the gel of a
:class:`~.parameters.ConfinementParameters` swelling in time from its reference state, among
its beads and freely beside them.

Both flows are gradient flows of the study's own energy (the Flory–Rehner gel and its
network, :func:`~.model.gel_functional`, :func:`~.model.network_energies`) through the
network–solvent friction of Tanaka and Fillmore (:class:`shapeopt.Friction`, ``f`` per
reference volume), solved by implicit Euler steps (:class:`shapeopt.GradientFlow`: each step
``min E + D / dt``, adaptive in ``dt``).  The confined flow is the static study's confined
problem (:func:`~.solver.confined_problem`: the beads as obstacles with ``params.contact``,
tethered beads with ``params.bead_stiffness``, the mean rotation held as
``params.hold_rotation`` says), the free flow the same mesh without beads.  The gel starts
in its reference state, apart from the beads, so no swelling continuation is needed: the
flow swells it into them.

Time is measured in ``tau``, Tanaka and Fillmore's time ``a^2 / (pi^2 D)`` of the free gel
(:func:`shapeopt_hydrogel.kinetics.linear_swelling`, with the network's shear modulus), so a
run reads the same whatever the friction: ``t_end`` and ``dt`` are given in ``tau``.  The
confined flow runs first; the free flow then lands on every time the confined flow stepped
to (``GradientFlow.run(times=...)``), so ``c(t)`` is computed from two volumes at the same
time at every confined state (``free_exact`` true in the outputs), and both gels take the
same steps until the first contact, so ``c`` is 0 there to the solver's tolerance rather
than the difference of two time discretizations (with steps of their own, that difference
over the small early ``dV_free`` was half a point of ``c`` on the draft mesh).  Were the free
volume missing at a confined time, it would be interpolated, monotone cubic in ``t``
(``free_exact`` false).

At every step the record holds the time, the volume, the energy, the step's dissipation,
its residual (the final projected force of its minimization), Newton iterations, retries
(failed solves redone with a quarter of the step, each reason kept) and wall time; with
beads also ``c(t)`` (:func:`~.record.swelling_suppression` against the free volume at that
time), the load on each bead and its contact area.  A flow step is an equilibrium of its
whole objective, so the contact reaction balances the gradient of ``E + D(x, x_n) / dt``
(the friction included), not of the energy alone: the friction's part is added from the
step's own previous state.  What follows from the series: the half-time of the volume
change confined and free, whether the volume overshoots its final value, and the order in
which the beads first take load.

The files (``--out``, written whole: :func:`~.output_dir.staged_directory`) are written by
:mod:`~.kinetics_outputs`.
"""

import time
from dataclasses import dataclass, field, replace

import numpy as np

from shapeopt.arguments import positive
from shapeopt.errors import ParameterError

from ..progress import StageProgress
from .output_kinds import KINETICS_OUTPUTS, select_outputs
from .parameters import ConfinementParameters

__all__ = ["FlowSeries", "KineticsResult", "run_kinetics", "DEFAULT_T_END", "DEFAULT_DT", "DEFAULT_FRAMES",
           "half_time", "overshoot"]

#: the default end of a run: this many of the free gel's slowest relaxation times (the
#: slowest mode has decayed to e^-10 of its start: the volume is within about 3e-5 of its
#: change from equilibrium)
DEFAULT_T_END = 10.0

#: the default first time step, in units of tau (the first steps see the surface swell
#: as sqrt(t): short, and the adaptive rule lengthens them)
DEFAULT_DT = 1e-4

#: the default number of output times (ParaView series and animation frames) after t = 0
DEFAULT_FRAMES = 40

#: the adaptive steps' local error bound, relative to each step's largest change.  Measured on
#: the default scene at draft (benchmarks/bench_kinetics.py, docs/kinetics.md): the confined
#: volume's half-time within 1.1 % of rtol 0.005's and c at the end within 0.001 points, in
#: 170 steps (70 s) where rtol 0.05 took 677 (0.2 % on the half-time)
DEFAULT_RTOL = 0.2

#: the first output time after t = 0, as a fraction of t_end (the frames are spaced
#: geometrically from it to t_end, as the swelling slows like sqrt(t) and then exponentially)
FIRST_FRAME = 1e-3

#: a volume above its final value by more than this fraction of its change is an overshoot
OVERSHOOT_TOLERANCE = 1e-6

#: how each flow step's Newton holds the contacts: by its active set alone.  A static solve
#: finds them by barriers first (:class:`shapeopt.optimize.contact.BarrierContact`), as the gel
#: swells into the beads from far away in one solve; a flow step moves the gel little, so its
#: contacts are the previous step's and the few its linearization predicts.  Measured on the
#: draft case (6 beads, 1,390 tetrahedra): 3-5 Newton iterations per step against 35-55 with
#: the barrier phases, the same states (a step whose solve fails is retried smaller).
STEP_CONTACT = "active-set"


@dataclass
class FlowSeries:
    """One flow's record: one entry per state, the start (t = 0) first, then every step.

    Attributes
    ----------
    name : str
        ``"confined"`` or ``"free"``.
    t, dt : ndarray
        Time (model units) and the step that ended there (0 at the start).
    volume, energy, dissipation : ndarray
        ``V``, ``E`` (without the dissipation) and the step's ``D / dt``.
    residual : ndarray
        The step's final projected force (its minimization's residual; the start's: the
        force of ``E``, the flow's scale).
    iterations, retries, rejected : ndarray of int
        Newton iterations of the step, the failed solves retried smaller before it, and the
        times the adaptive rule took it again shorter for its error.
    error, seconds : ndarray
        The step's local error estimate (a length; nan where none) and wall time.
    failures : list of (int, str)
        ``(step, why)`` of every retry.
    free_volume : ndarray, optional
        With beads: the free gel's volume at the same time.
    free_exact : ndarray of bool, optional
        Whether the free flow stepped to that time (else its volume is interpolated).
    c : ndarray, optional
        Swelling suppression in percent (nan at t = 0, where neither gel has swollen).
    bead_force, bead_area : ndarray (n, N_b), optional
        The magnitude of each bead's load (the sum of the contact forces on the vertices
        touching it) and its contact area (their boundary areas).
    contact_vertices : ndarray of int, optional
        Vertices touching a bead.
    free_surface_force : ndarray, optional
        The largest force of the step's objective on the boundary vertices that touch
        nothing (its residual there).
    frames : list of (float, ndarray, ndarray or None)
        ``(t, vertices, bead centres)`` at the output times.
    converged, equilibrium, monotone : bool
        Every step converged; the final state is an equilibrium of ``E`` alone; the energy
        never rose.
    message : str
    force, force_scale : float
        The final force of ``E`` and its force at the start.
    retried : int
        Steps retried smaller.
    wall : float
        Wall seconds of the flow, its measurements included.
    """

    name: str
    t: np.ndarray
    dt: np.ndarray
    volume: np.ndarray
    energy: np.ndarray
    dissipation: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    retries: np.ndarray
    rejected: np.ndarray
    error: np.ndarray
    seconds: np.ndarray
    failures: list = field(default_factory=list)
    free_volume: np.ndarray | None = None
    free_exact: np.ndarray | None = None
    c: np.ndarray | None = None
    bead_force: np.ndarray | None = None
    bead_area: np.ndarray | None = None
    contact_vertices: np.ndarray | None = None
    free_surface_force: np.ndarray | None = None
    frames: list = field(default_factory=list)
    converged: bool = True
    equilibrium: bool = False
    monotone: bool = True
    message: str = ""
    force: float = float("nan")
    force_scale: float = float("nan")
    retried: int = 0
    wall: float = 0.0

    @property
    def steps(self):
        """Accepted steps."""
        return len(self.t) - 1

    @property
    def contact_force(self):
        """The total load on the beads at each state: the sum of their loads (None without beads)."""
        return None if self.bead_force is None else self.bead_force.sum(axis=1)

    @property
    def contact_area(self):
        """The total contact area at each state (None without beads)."""
        return None if self.bead_area is None else self.bead_area.sum(axis=1)

    def first_contact(self):
        """Each bead's first time with a load (its contact area and force both positive),
        nan for a bead never touched (None without beads)."""
        if self.bead_force is None:
            return None
        loaded = (self.bead_force > 0) & (self.bead_area > 0)
        first = np.argmax(loaded, axis=0)
        return np.where(loaded.any(axis=0), self.t[first], np.nan)

    def solver_summary(self):
        """The flow's solver in numbers (JSON-ready)."""
        steps = self.iterations[1:]
        return {"steps": self.steps, "converged": self.converged, "equilibrium": self.equilibrium,
                "energy_monotone": self.monotone, "message": self.message, "retried_steps": self.retried,
                "retries": int(self.retries.sum()),
                "rejected": int(self.rejected.sum()), "failures": [{"step": s, "why": w} for s, w in self.failures],
                "iterations": int(steps.sum()), "iterations_per_step": float(steps.mean()) if steps.size else 0.0,
                "max_iterations_of_a_step": int(steps.max()) if steps.size else 0,
                "largest_step_residual": float(self.residual[1:].max()) if steps.size else 0.0,
                "final_energy_force": self.force, "force_scale": self.force_scale, "seconds": self.wall}


def half_time(t, volume):
    """The first time at which the volume has made half of its change from the start to the
    end of the series, linearly interpolated between the states around it (nan if the volume
    does not change)."""
    t, volume = np.asarray(t, dtype=float), np.asarray(volume, dtype=float)
    change = volume[-1] - volume[0]
    if change == 0:
        return float("nan")
    done = (volume - volume[0]) / change
    k = int(np.argmax(done >= 0.5))
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (0.5 - done[k - 1]) / (done[k] - done[k - 1]) * (t[k] - t[k - 1]))


def overshoot(volume):
    """How far the volume rises above its final value, as a fraction of its change from the
    start (0 when it approaches from below; an overshoot when above
    :data:`OVERSHOOT_TOLERANCE`)."""
    volume = np.asarray(volume, dtype=float)
    change = volume[-1] - volume[0]
    if change == 0:
        return 0.0
    return float(max(0.0, (np.max(volume) - volume[-1]) / abs(change)))


@dataclass
class KineticsResult:
    """Everything one kinetics run produced.

    Attributes
    ----------
    parameters : ConfinementParameters
    friction : float
        ``f``, per reference volume (model units: energy density times time per area).
    tau, slowest_time, linear_half_time : float
        The free gel's Tanaka–Fillmore time, the slowest mode's time and the half-time of
        its radius, of the linear theory (model time units).
    t_end : float
        The end of the run (model time).
    free : FlowSeries
    confined : FlowSeries, optional
        None for the free gel alone.
    V_i, V_free_eq : float
        The reference volume and the free equilibrium's ``r_sw V_i``.
    static_c : float, optional
        Not computed here; a caller comparing with :func:`~.protocol.run_confinement` may set it.
    bead_centers : ndarray (N_b, 3)
    bead_radius : float
    reference : Mesh
    files : list of Path
    seconds : float
    """

    parameters: ConfinementParameters
    friction: float
    tau: float
    slowest_time: float
    linear_half_time: float
    t_end: float
    free: FlowSeries
    confined: FlowSeries | None
    V_i: float
    V_free_eq: float
    bead_centers: np.ndarray
    bead_radius: float
    reference: object = None
    files: list = field(default_factory=list)
    seconds: float = 0.0

    @property
    def flows(self):
        return [s for s in (self.confined, self.free) if s is not None]

    @property
    def converged(self):
        """Every step of every flow converged (no step failed beyond its retries, no budget hit)."""
        return all(s.converged for s in self.flows)

    @property
    def c_end(self):
        """c at the end of the confined flow (None for the free gel alone)."""
        return None if self.confined is None else float(self.confined.c[-1])

    def half_times(self):
        """``{"free": ..., "confined": ...}``: the half-time of each flow's volume change, in tau."""
        return {s.name: half_time(s.t, s.volume) / self.tau for s in self.flows}

    def overshoots(self):
        """``{name: fraction}`` of :func:`overshoot` for each flow."""
        return {s.name: overshoot(s.volume) for s in self.flows}

    def load_order(self):
        """The beads in the order they first take load (never-touched beads left out), each
        ``(bead, time in tau)``; empty for the free gel alone."""
        if self.confined is None:
            return []
        first = self.confined.first_contact()
        touched = np.flatnonzero(np.isfinite(first))
        order = touched[np.argsort(first[touched], kind="stable")]
        return [(int(k), float(first[k] / self.tau)) for k in order]

    def summary(self):
        """The results in numbers (JSON-ready), without the series."""
        from .record import jsonable

        out = {"tau": self.tau, "slowest_time": self.slowest_time, "linear_half_time": self.linear_half_time,
               "friction": self.friction, "t_end": self.t_end, "t_end_over_tau": self.t_end / self.tau,
               "V_i": self.V_i, "V_free_equilibrium": self.V_free_eq,
               "half_time_over_tau": self.half_times(), "overshoot": self.overshoots(),
               "overshoots": {k: v > OVERSHOOT_TOLERANCE for k, v in self.overshoots().items()},
               "final_volume_over_free_equilibrium": {s.name: float(s.volume[-1] / self.V_free_eq)
                                                      for s in self.flows},
               "converged": self.converged,
               "solver": {s.name: s.solver_summary() for s in self.flows}, "seconds": self.seconds}
        if self.confined is not None:
            out["c_end"] = self.c_end
            out["load_order"] = [{"bead": k, "first_contact_over_tau": t} for k, t in self.load_order()]
            out["first_contact_over_tau"] = self.confined.first_contact() / self.tau
            out["final_bead_force"] = self.confined.bead_force[-1]
            out["final_bead_area"] = self.confined.bead_area[-1]
        return jsonable(out)

    def table(self):
        """The terminal table: tau, half-times, final volumes, c, steps, retries, wall time."""
        halves, rows = self.half_times(), [("tau", f"{self.tau:.6g} (model time; friction f = {self.friction:g})")]
        rows.append(("t_end", f"{self.t_end / self.tau:.4g} tau"))
        for s in self.flows:
            note = "" if s.converged else "  NOT CONVERGED"
            rows.append((f"{s.name} flow", f"{s.steps} steps, {s.iterations[1:].mean() if s.steps else 0:.1f} "
                                           f"iterations per step, {int(s.retries.sum())} retries, "
                                           f"{s.wall:.1f} s{note}"))
            rows.append((f"{s.name} half-time", f"{halves[s.name]:.4g} tau"))
            rows.append((f"{s.name} V/V_free", f"{s.volume[-1] / self.V_free_eq:.5f} at the end"
                                               + (", overshoots" if overshoot(s.volume) > OVERSHOOT_TOLERANCE
                                                  else "")))
        if self.confined is not None:
            rows.append(("c at the end", f"{self.c_end:.2f} %"))
            order = self.load_order()
            shown = ", ".join(f"{k} ({t:.3g})" for k, t in order[:8]) + (" ..." if len(order) > 8 else "")
            rows.append(("first loads", f"bead (t/tau): {shown}" if order else "no bead touched"))
        rows.append(("wall time", f"{self.seconds:.1f} s"))
        width = max(len(r[0]) for r in rows)
        return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)

    def answer(self):
        """The run in one line (the CLI's last)."""
        halves = self.half_times()
        text = ", ".join(f"{k} half-time {v:.3g} tau" for k, v in halves.items())
        if self.confined is not None:
            text += f"; c = {self.c_end:.2f} % at t = {self.t_end / self.tau:.3g} tau"
        steps = sum(s.steps for s in self.flows)
        retries = sum(int(s.retries.sum()) for s in self.flows)
        return f"{text}; {steps} steps, {retries} retries, {self.seconds:.1f} s"


def check_kinetics_options(params, friction, t_end, dt, frames):
    """Raise :class:`~shapeopt.errors.ParameterError` naming the first bad option (before
    any mesh is built): the paper's fixed-step protocol has no time, and the linear theory
    that gives the time unit is for neutral gels."""
    positive("friction", friction)
    if t_end is not None:
        positive("t_end (in units of tau)", t_end)
    if dt is not None:
        positive("dt (in units of tau)", dt)
        if t_end is not None and dt >= t_end:
            raise ParameterError(f"dt ({dt:g} tau) must be shorter than t_end ({t_end:g} tau)")
    if not (isinstance(frames, (int, np.integer)) and not isinstance(frames, bool) and frames >= 1):
        raise ParameterError(f"frames must be a whole number of output times >= 1, got {frames!r}")
    if params.protocol == "paper":
        raise ParameterError("the kinetics is a gradient flow to equilibrium; protocol 'paper' is a fixed number of "
                             "relaxation steps without time: leave the protocol at 'equilibrium'")
    if params.charge_fraction:
        raise ParameterError("the kinetics measures time in the linear theory's tau, which is for a neutral gel: "
                             "leave charge_fraction at 0")


def shear_modulus(energies):
    """The network's shear modulus per reference volume in ``energies`` (``(functional,
    prefactor)`` pairs of :func:`~.model.network_energies`): ``NetworkShear.modulus`` times
    its prefactor, 0 without a network."""
    from ..shear import NetworkShear

    return float(sum(float(f.modulus) * p for f, p in energies if isinstance(f, NetworkShear)))


def output_times(t_end, frames):
    """The ``frames`` output times after 0: geometric from ``FIRST_FRAME t_end`` to ``t_end``."""
    if frames == 1:
        return np.array([t_end])
    return t_end * np.geomspace(FIRST_FRAME, 1.0, frames)


class _Recorder:
    """The measurements of a flow's states, one call per accepted step (a GradientFlow
    callback), and a progress bar in time."""

    def __init__(self, name, flow, obstacles, held, frame_times, bar, tau, free_volume=None):
        import shapeopt as so

        self.name, self.flow, self.obstacles, self.bar, self.tau = name, flow, list(obstacles), bar, tau
        self.volume = so.Volume()
        self.rows = []
        self.failures = []
        self.frames = []
        self.frame_times = list(frame_times)
        self.free_volume = free_volume  # (exact times, volumes, interpolant) of the free flow
        self.held = held
        beads = [o for o in self.obstacles if o.kind == "bead"]
        self.beads = beads[0] if beads else None
        self.n_beads = 0 if self.beads is None else self.beads.n_parts
        mesh = flow.mesh
        self.record(t=0.0, dt=0.0, energy=flow.energy(), dissipation=0.0, residual=flow.force_scale,
                    iterations=0, retries=0, rejected=0, error=float("nan"), seconds=0.0, state=None)
        self._frame(0.0, mesh)

    def __call__(self, state):
        step = state.step
        for reason in step.failures:
            self.failures.append((step.index, reason))
        self.record(t=step.t, dt=step.dt, energy=step.energy, dissipation=step.dissipation, residual=step.force,
                    iterations=step.iterations, retries=step.retries, rejected=step.rejected, error=step.error,
                    seconds=step.seconds,
                    state=state)
        if any(abs(step.t - f) <= 1e-9 * max(f, 1e-300) for f in self.frame_times):
            self._frame(step.t, self.flow.mesh)
        self.bar.update(step.dt / self.tau, t=f"{step.t / self.tau:.3g} tau",
                        V=f"{self.rows[-1]['volume']:.5g}", it=step.iterations)
        return None

    def _frame(self, t, mesh):
        centers = None if self.beads is None else self.beads.interior_points()[0].copy()
        self.frames.append((float(t), mesh.vertices.copy(), centers))

    def record(self, t, dt, energy, dissipation, residual, iterations, retries, rejected, error, seconds, state):
        mesh = self.flow.mesh
        row = dict(t=float(t), dt=float(dt), volume=float(self.volume.total(mesh)), energy=float(energy),
                   dissipation=float(dissipation), residual=float(residual), iterations=int(iterations),
                   retries=int(retries), rejected=int(rejected), error=float(error), seconds=float(seconds))
        if self.obstacles:
            row.update(self._contacts(mesh, state))
        self.rows.append(row)

    def _contacts(self, mesh, state):
        """Each bead's load and contact area now: the reaction balancing the gradient of the
        step's objective ``E + D(x, x_prev) / dt`` on the vertices touching it
        (:meth:`shapeopt.optimize.flow.FlowState.objective_gradient`; at the start, before any
        step, the energy's alone), the held rotation's reaction taken out first, fitted where
        nothing touches."""
        from .. import analysis as an

        if state is not None:
            gradient = state.objective_gradient()
        else:
            target = self.flow.energy_optimizer.target
            layout = target.layout
            gradient = target.energy_and_gradient(target.get())[1][layout.slice(layout.vertex_block)]
            gradient = gradient.reshape(mesh.vertices.shape)
        touching = np.zeros((mesh.nv, self.n_beads), dtype=bool)
        others = np.zeros(mesh.nv, dtype=bool)
        for obstacle in self.obstacles:
            parts = an.touching_parts(mesh, obstacle)
            if obstacle is self.beads:
                touching |= parts
            else:
                others |= parts.any(axis=1)
        contacts = touching.any(axis=1) | others
        if self.held:
            from scipy import sparse

            reaction, _ = an.held_reaction(gradient, sparse.vstack(list(self.held)), contacts)
            gradient = gradient - reaction
        forces = an.contact_forces(gradient, mesh)  # -gradient on the boundary
        boundary = np.any(forces != 0, axis=1)
        free = np.linalg.norm(forces[boundary & ~contacts], axis=1)
        areas = an.vertex_areas(mesh)
        # a vertex touching k beads gives each 1/k of its force and area
        share = np.divide(touching, touching.sum(axis=1, keepdims=True), out=np.zeros(touching.shape),
                          where=touching.any(axis=1, keepdims=True))
        loads = share.T @ forces  # (N_b, 3)
        return dict(bead_force=np.linalg.norm(loads, axis=1), bead_area=share.T @ areas,
                    contact_vertices=int(np.count_nonzero(contacts)),
                    free_surface_force=float(free.max()) if free.size else 0.0)

    def series(self, result):
        rows = self.rows
        column = lambda k, dtype=float: np.array([r[k] for r in rows], dtype=dtype)  # noqa: E731
        out = FlowSeries(
            name=self.name, t=column("t"), dt=column("dt"), volume=column("volume"), energy=column("energy"),
            dissipation=column("dissipation"), residual=column("residual"), iterations=column("iterations", int),
            retries=column("retries", int), rejected=column("rejected", int), error=column("error"),
            seconds=column("seconds"),
            failures=list(self.failures), frames=self.frames, converged=bool(result.converged),
            equilibrium=bool(result.equilibrium), monotone=bool(result.monotone), message=result.message,
            force=float(result.force), force_scale=float(result.force_scale), retried=int(result.retried))
        if self.obstacles:
            out.bead_force = np.array([r["bead_force"] for r in rows]).reshape(len(rows), self.n_beads)
            out.bead_area = np.array([r["bead_area"] for r in rows]).reshape(len(rows), self.n_beads)
            out.contact_vertices = column("contact_vertices", int)
            out.free_surface_force = column("free_surface_force")
        return out


def _free_volume_at(free, t):
    """The free flow's volume at the times ``t``: its own where it stepped there, monotone
    cubic (PCHIP) in ``t`` between its states elsewhere; and whether each was its own."""
    from scipy.interpolate import PchipInterpolator

    index = np.searchsorted(free.t, t)
    index = np.minimum(index, len(free.t) - 1)
    exact = np.abs(free.t[index] - t) <= 1e-12 * np.maximum(np.abs(t), 1e-300)
    values = PchipInterpolator(free.t, free.volume)(t)
    values[exact] = free.volume[index[exact]]
    return values, exact


def _run_flow(name, problem, mesh, reference, friction, obstacles, held, t_end, dt, times, frame_times, tau, progress,
              settings, rtol):
    """One flow from ``mesh``'s state to ``t_end``, recorded at every step; returns its
    :class:`FlowSeries`.  A step that fails even retried down to the smallest step
    (:class:`shapeopt.optimize.flow.FlowError`) ends the series there, marked not converged
    with the reason as its message: what was computed is kept, never hidden."""
    import shapeopt as so
    from shapeopt.optimize.flow import FlowError, FlowResult

    started = time.perf_counter()
    flow = so.GradientFlow(problem, so.Friction(friction, reference=reference), mesh, **settings)
    with StageProgress(f"{name} flow", round(t_end / tau, 6), progress, unit="tau") as bar:
        recorder = _Recorder(name, flow, obstacles, held, frame_times, bar, tau)
        try:
            result = flow.run(t_end, dt, steps="adaptive", rtol=rtol, times=times, callback=recorder)
        except FlowError as error:
            force = flow.energy_force()
            result = FlowResult(steps=[], t=np.array([r["t"] for r in recorder.rows]),
                                energy=np.array([r["energy"] for r in recorder.rows]), converged=False,
                                equilibrium=False, force=force, force_scale=flow.force_scale,
                                message=f"failed at t = {flow.t / tau:.4g} tau: {error}",
                                retried=int(sum(r["retries"] > 0 for r in recorder.rows)))
    series = recorder.series(result)
    series.wall = time.perf_counter() - started
    return series


def run_kinetics(params=None, out_dir=None, free_only=False, friction=1.0, t_end=None, dt=None,
                 frames=DEFAULT_FRAMES, progress=True, outputs=None, rtol=DEFAULT_RTOL):
    """The swelling kinetics of ``params``' gel, confined by its beads and free beside them
    (module docstring); returns a :class:`KineticsResult`.

    Parameters
    ----------
    params : ConfinementParameters, optional
        The gel, its mesh and its beads, as for :func:`~.protocol.run_confinement` (default:
        the paper's Fig. 3 case); its solver settings (``method``, ``gtol``, ``ctol``,
        ``max_iterations``) are each step's, ``gtol`` relative to the energy's force at the
        start of the flow (:class:`shapeopt.GradientFlow`).  The reporting parameters (``error_estimate``,
        ``sensitivities``, ``restarts``, ``image_resolution``) and ``continuation`` do not
        apply: the flow swells the gel into its beads from the reference state.
    out_dir : str or Path, optional
        Where to write ``outputs`` (whole: a new directory, or one a previous run wrote).
    free_only : bool
        The free gel alone (also without beads, ``params.beads == 0``).
    friction : float
        ``f`` per reference volume (> 0); time scales with it, so results in ``tau`` do not.
    t_end : float, optional
        The end, in units of tau (default :data:`DEFAULT_T_END` slowest times of the free gel).
    dt : float, optional
        The first time step, in units of tau (default :data:`DEFAULT_DT`).
    frames : int
        Output times after t = 0 for the ParaView series and the animation, spaced
        geometrically from ``1e-3 t_end`` (both flows land on them).
    progress : bool
        A progress bar in time per flow on stderr.
    outputs : iterable of str, optional
        Names of :data:`~.output_kinds.KINETICS_OUTPUTS` (default: all).
    rtol : float
        The adaptive steps' error bound, relative to each step's largest change
        (``GradientFlow.run``); looser is fewer steps and a coarser curve.

    A step of the free flow that fails even retried smaller raises
    :class:`shapeopt.optimize.flow.FlowError` (without the free gel there is no ``c``); the
    confined flow's ends its series there, marked not converged (:class:`FlowSeries`).
    """
    from ..kinetics import linear_swelling
    from .output_dir import check_output_directory
    from .pipeline import _held_rows
    from .protocol import confinement_case
    from .solver import confined_problem

    params = params or ConfinementParameters()
    check_kinetics_options(params, friction, t_end, dt, frames)
    outputs = tuple(KINETICS_OUTPUTS) if outputs is None else tuple(outputs)
    if outputs:
        outputs = select_outputs(outputs, tuple(KINETICS_OUTPUTS))
    if out_dir is not None:
        check_output_directory(out_dir)  # before any work: a bad directory fails now
    started = time.perf_counter()
    friction = float(friction)
    case, centers = confinement_case(replace(params, error_estimate="none", sensitivities=False), outputs=(),
                                     progress=progress)
    rtol = positive("rtol", rtol)
    reference, gel, energies = case.reference, case.gel, case.energies
    theory = linear_swelling(gel, friction, params.gel_radius, shear_modulus=shear_modulus(energies))
    tau = theory.tau
    t_end = (DEFAULT_T_END * theory.slowest_time / tau if t_end is None else float(t_end)) * tau
    dt = (DEFAULT_DT if dt is None else float(dt)) * tau
    frame_times = output_times(t_end, int(frames))
    confined = bool(case.obstacles) and not free_only
    settings = dict(method=params.method, gtol=params.gtol, max_iterations=params.max_iterations, ctol=params.ctol)
    if params.method == "newton":
        settings["contact"] = STEP_CONTACT

    conf = None
    if confined:
        mesh = reference.copy()
        problem = confined_problem(mesh, reference, gel, case.obstacles, extra_energies=energies,
                                   hold_rotation=case.hold_rotation, contact=case.contact,
                                   self_contact=case.self_contact)
        conf = _run_flow("confined", problem, mesh, reference, friction, case.obstacles, _held_rows(case), t_end,
                         dt, frame_times, frame_times, tau, progress, settings, rtol)
    free_mesh = reference.copy()
    free_problem = confined_problem(free_mesh, reference, gel, (), extra_energies=energies)
    # beside the confined flow, the free one lands on every time it stepped to (taking its steps
    # where they are finer): c compares two computed volumes at each confined state
    free = _run_flow("free", free_problem, free_mesh, reference, friction, (), (), t_end, dt,
                     frame_times if conf is None else conf.t[1:], frame_times, tau, progress, settings, rtol)
    if not free.converged:
        from shapeopt.optimize.flow import FlowError

        raise FlowError(f"the free flow {free.message}: without it the confined gel has no c")
    if conf is not None:
        conf.free_volume, conf.free_exact = _free_volume_at(free, conf.t)
        conf.c = np.full(len(conf.t), np.nan)
        V_i = float(conf.volume[0])
        swollen = conf.free_volume > V_i  # c = swelling_suppression(V_i, V_free(t), V(t)), at every state
        conf.c[swollen] = (conf.free_volume[swollen] - conf.volume[swollen]) / (conf.free_volume[swollen] - V_i) * 100
    V_i = float(free.volume[0])
    result = KineticsResult(parameters=params, friction=friction, tau=tau, slowest_time=theory.slowest_time,
                            linear_half_time=theory.half_time(), t_end=t_end, free=free, confined=conf, V_i=V_i,
                            V_free_eq=V_i * params.swelling_ratio, bead_centers=centers,
                            bead_radius=params.bead_radius, reference=reference)
    result.seconds = time.perf_counter() - started
    if out_dir is not None and outputs:
        from .kinetics_outputs import write_kinetics

        with StageProgress("output", None, progress):
            result.files = write_kinetics(result, out_dir, outputs)
        result.seconds = time.perf_counter() - started
    return result
