"""Restarts from a displaced answer: is a confined equilibrium the lowest one nearby?

A converged solve ends at *a* local minimum: the force test says the gel is in equilibrium,
not that no lower equilibrium lies a small push away.  A gel pressed into many beads has
several equilibria a few tenths of a point of ``c`` apart (which contact pattern the gel
settles into depends on the path the solver took), so the check that an answer is not
merely where the path happened to stop is to push it and solve again.

``restart_confined`` displaces the answer by a smooth random field (a few long-wave sine
modes, largest displacement ``amplitude``, seeded: the same run gives the same pushes),
solves the confined problem again from there, and compares the equilibria by energy: the
same equilibrium (within :data:`SAME_ENERGY` relative), a lower one, or a higher one.  A
lower equilibrium that converged and passes the geometric checks becomes the answer; the
first solve stays in the record.  A push that leaves the mesh unusable (elements squeezed
out of the energy's domain against a bead) is halved, up to :data:`HALVINGS` times.
"""

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from shapeopt.errors import ShapeOptError

__all__ = ["RESTART_AMPLITUDE", "SAME_ENERGY", "HALVINGS", "Restart", "RestartCheck", "smooth_displacement",
           "restart_confined"]

#: largest displacement of a restart's push, in edge lengths of the mesh: a quarter edge
#: left the draft and default answers to return to themselves (to 1e-12) and moved the
#: once-refined ball's answer into the lower equilibrium next to it (docs/study.md)
RESTART_AMPLITUDE = 0.25

#: two equilibria are the same when their energies agree to this, relative
SAME_ENERGY = 1e-9

#: times a push that leaves the start unusable is halved before the restart is given up
HALVINGS = 3


def smooth_displacement(points, rng, modes=4):
    """A smooth random displacement of ``points`` (n, 3), largest length 1: a sum of
    ``modes`` sine waves, each along a random direction with a random wave vector of
    between half and one wavelength across the body, so neighbouring vertices move
    together (no element is sheared by it) and the whole surface shifts its contacts."""
    points = np.asarray(points, dtype=float)
    center = points.mean(axis=0)
    size = float(np.max(np.linalg.norm(points - center, axis=1))) or 1.0
    u = np.zeros_like(points)
    for _ in range(int(modes)):
        direction = rng.standard_normal(points.shape[1])
        direction /= np.linalg.norm(direction)
        wave = rng.standard_normal(points.shape[1])
        wave *= math.pi * rng.uniform(1.0, 2.0) / (size * np.linalg.norm(wave))
        u += direction * np.sin((points - center) @ wave + rng.uniform(0.0, 2.0 * math.pi))[:, None]
    largest = float(np.max(np.linalg.norm(u, axis=1)))
    return u / largest if largest > 0 else u


@dataclass(frozen=True)
class Restart:
    """One restart: how far it was pushed and where it ended.

    ``outcome`` is ``"same"``, ``"lower"`` or ``"higher"`` (its equilibrium against the first
    solve's), ``"not converged"``, or ``"failed"`` (``message`` says why)."""

    index: int
    amplitude: float
    outcome: str
    energy: float | None = None
    volume: float | None = None
    converged: bool = False
    iterations: int = 0
    seconds: float = 0.0
    message: str = ""

    def as_dict(self):
        return asdict(self)


@dataclass
class RestartCheck:
    """The restarts of one confined solve.

    Attributes
    ----------
    energy, volume : float
        The first solve's equilibrium.
    restarts : list of Restart
    adopted : int or None
        The restart whose lower equilibrium became the answer (None: the first solve's).
    tolerance : float
        :data:`SAME_ENERGY`.
    """

    energy: float
    volume: float
    restarts: list = field(default_factory=list)
    adopted: int | None = None
    tolerance: float = SAME_ENERGY

    @property
    def verdict(self):
        """``"stable"`` (every restart came back to the first equilibrium or a higher one),
        ``"lower equilibrium found"``, or ``"inconclusive"`` (no restart converged)."""
        outcomes = [r.outcome for r in self.restarts]
        if "lower" in outcomes:
            return "lower equilibrium found"
        if any(o in ("same", "higher") for o in outcomes):
            return "stable"
        return "inconclusive"

    def volumes(self):
        """The volumes of the converged restarts (the first solve's first)."""
        return [self.volume] + [r.volume for r in self.restarts if r.converged and r.volume is not None]

    def summary(self, c_of=None):
        """The summary.json entry; ``c_of(volume)`` adds each equilibrium's ``c``."""
        out = {"verdict": self.verdict, "first_energy": self.energy, "adopted": self.adopted,
               "tolerance": self.tolerance, "restarts": [r.as_dict() for r in self.restarts]}
        if c_of is not None:
            for entry, r in zip(out["restarts"], self.restarts):
                entry["c"] = None if r.volume is None or not r.converged else float(c_of(r.volume))
            cs = [float(c_of(v)) for v in self.volumes()]
            out["first_c"] = float(c_of(self.volume))
            out["c_spread"] = max(cs) - min(cs)
        return out

    def row(self, c_of=None):
        """The terminal table's row."""
        counts = {}
        for r in self.restarts:
            counts[r.outcome] = counts.get(r.outcome, 0) + 1
        told = ", ".join(f"{n} {o}" for o, n in counts.items())
        text = f"{self.verdict} ({len(self.restarts)} restart(s): {told})"
        if self.adopted is not None:
            lower = self.restarts[self.adopted]
            text += f"; restart {self.adopted + 1}'s equilibrium adopted, {self.energy - lower.energy:.3g} lower"
            if c_of is not None:
                text += f" (first solve's c {c_of(self.volume):.2f} %)"
        elif c_of is not None and len(self.volumes()) > 1:
            cs = [c_of(v) for v in self.volumes()]
            text += f"; c spread {max(cs) - min(cs):.2g} points"
        return "restarts", text


def _classify(energy, first, tolerance):
    scale = max(abs(first), 1e-300)
    if abs(energy - first) <= tolerance * scale:
        return "same"
    return "lower" if energy < first else "higher"


def restart_confined(confined, stage, solve, count, amplitude, seed=0, check=None):
    """Restart the confined solve ``count`` times from ``confined`` (its answer) pushed by
    :func:`smooth_displacement` of largest length ``amplitude``.

    ``solve(start, index)`` solves from vertex positions ``start`` and returns
    ``(mesh, StageResult)``; ``check(mesh)`` raises a ``ShapeOptError`` for a state that is
    not a result (the geometric checks).  Returns ``(mesh, stage, report, RestartCheck)``:
    the lowest converged equilibrium found (the first solve's unless a restart found a lower
    one), its stage, the report ``check`` returned for it (None for the first solve's) and
    the record."""
    import shapeopt as so

    volume = so.Volume()
    record = RestartCheck(float(stage.energy), float(volume.total(confined)))
    best, best_stage, best_report = confined, stage, None
    rng = np.random.default_rng([int(seed), 7])
    x = confined.vertices
    for index in range(int(count)):
        push = smooth_displacement(x, rng)
        size, restart = float(amplitude), None
        for _ in range(HALVINGS + 1):
            try:
                mesh, st = solve(x + size * push, index)
            except ShapeOptError as error:
                restart = Restart(index, size, "failed", message=str(error))
                size *= 0.5
                continue
            report = None
            if st.converged and check is not None:
                try:
                    report = check(mesh)
                except ShapeOptError as error:
                    restart = Restart(index, size, "failed", float(st.energy), float(volume.total(mesh)), True,
                                      int(st.iterations), float(st.seconds), f"geometry: {error}")
                    break
            outcome = _classify(float(st.energy), record.energy, record.tolerance) if st.converged else "not converged"
            restart = Restart(index, size, outcome, float(st.energy), float(volume.total(mesh)), bool(st.converged),
                              int(st.iterations), float(st.seconds), "" if st.converged else st.message)
            if outcome == "lower" and st.energy < best_stage.energy:
                best, best_stage, best_report = mesh, st, report
                record.adopted = index
            break
        record.restarts.append(restart)
    return best, best_stage, best_report, record
