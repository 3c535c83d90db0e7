"""What :func:`~.run.run_scene` returns: the scene's run record and what only the full run
has (its meshes, analysis and what the scene built), with its summary and table."""

from dataclasses import dataclass, field
from pathlib import Path

from ..study.record import RunRecord, jsonable
from ..study.sensitivities import sensitivity_rows
from ..study.results import (
    TRUST_KEYS,
    StagedRun,
    entries,
    format_table,
    mesh_statistics,
    moved_bead_rows,
    package_versions,
    timings_text,
    trust_rows,
)

__all__ = ["SceneResult"]


@dataclass
class SceneResult(StagedRun):
    """What :func:`~shapeopt_hydrogel.scene.run_scene` produced.

    Attributes
    ----------
    scene : shapeopt_hydrogel.scene.Scene
    out_dir : Path
    reference, free, confined : shapeopt.Mesh
        ``free`` is ``None`` unless the scene asked for the free reference state.
    bead_centers : ndarray or None
        The beads' centres (for tethered beads the solved ones).
    record : RunRecord
        What the run produced as data; its values are attributes of the result too:
        ``V_i``, ``V_free`` (None without a free state), ``V_conf``, ``c`` (swelling
        suppression in percent when the free state was computed), ``stages``, ``timings``,
        ``untouched``, ``moved_beads``.
    analysis : Analysis
    files : list of Path
    built : dict
        What the scene built: energies, constraints, phi0, network.
    geometry : dict
        The passing :class:`~shapeopt_hydrogel.analysis.GeometryReport` of each state.
    continuation : SwellingContinuation, optional
        The steps in the swelling ratio solved before the confined answer (None: it started
        from the reference).
    resumed : Checkpoint, optional
        The checkpoint the run resumed from (None: it started afresh).
    """

    scene: object
    out_dir: Path
    reference: object
    free: object
    confined: object
    bead_centers: object
    record: RunRecord
    analysis: object
    files: list = field(default_factory=list)
    built: dict = field(default_factory=dict)
    geometry: dict = field(default_factory=dict)
    continuation: object | None = None
    resumed: object | None = None

    def summary(self):
        """The JSON-ready summary written to ``summary.json``."""
        record = self.record.to_json()
        out = {"scene": self.scene.data, "scene_file": str(self.scene.path) if self.scene.path else None,
               "built": self.built, "mesh": mesh_statistics(self.reference),
               **entries(record, "V_i", "V_free", "V_conf", "c", "c_error", "mesh_error", "sensitivities", *TRUST_KEYS,
                         "timings"),
               "solver_residual": record["relative_force"],
               "versions": package_versions()}
        if self.bead_centers is not None:
            out["beads"] = {"centers": self.bead_centers, "closest_distance": record["closest_distance"],
                            **record["moved_beads"]}
        if self.analysis.hertz is not None:
            out["hertz"] = self.analysis.hertz_summary()
        if self.continuation is not None:
            out["continuation"] = self.continuation.summary()
        return jsonable(out)

    def table(self):
        """The terminal table."""
        rows = [("V_i", f"{self.V_i:.6f}")]
        if self.V_free is not None:
            rows.append(("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.4f})"))
        rows.append(("V_conf", f"{self.V_conf:.6f}  (V/V_i = {self.V_conf / self.V_i:.4f})"))
        if self.c is not None:
            rows.append(("c", f"{self.c:.2f} %" if self.mesh_error is None else self.mesh_error.text()))
        rows += sensitivity_rows(self.record.sensitivities)
        if self.continuation is not None:
            rows.append(self.continuation.row())
        rows += [(f"{name} solve", st.status()) for name, st in self.stages.items()]
        rows += trust_rows(self.record.geometry, self.untouched)
        rows += moved_bead_rows(self.moved_beads)
        rows.append(("wall time", timings_text(self.timings)))
        return format_table(rows, f"hydrogel run: {self.scene.name}")
