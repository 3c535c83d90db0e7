"""Running a validated scene: its case through the study's one pipeline, into its output
directory."""

import time
from pathlib import Path

from ..progress import StageProgress
from ..study.analyze import swelling_suppression
from ..study.output_dir import check_output_directory
from ..study.pipeline import run_case
from ..study.results import SceneResult
from .build import build_case

__all__ = ["output_directory", "run_scene"]


def output_directory(scene, out_dir=None):
    """Where ``scene`` writes: ``out_dir``, else its ``output.dir`` (a relative one is
    relative to the scene file's folder, or to the working directory for a scene parsed
    from text), else ``results/<scene name>`` (relative to the working directory)."""
    if out_dir is not None:
        return Path(out_dir)
    out = scene.get("output", default={})
    if "dir" in out:
        path = Path(out["dir"])
        if not path.is_absolute() and scene.path is not None:
            path = scene.path.parent / path
        return path
    return Path("results") / scene.name


def run_scene(scene, out_dir=None, progress=True):
    """Build and run a validated :class:`~.document.Scene`; returns a
    :class:`~shapeopt_hydrogel.study.results.SceneResult`.

    The output directory is :func:`output_directory`'s.  It is checked before the scene is
    built and written whole once the run is complete (every error in the scene comes before
    any file is written; see :mod:`~shapeopt_hydrogel.study.output_dir`).
    """
    started = time.perf_counter()
    timings = {}
    out_dir = output_directory(scene, out_dir)
    check_output_directory(out_dir, "output directory")
    with StageProgress("build", None, progress) as bar:
        case, built = build_case(scene, progress)
    timings["build"] = bar.seconds

    def result(run):
        c = (swelling_suppression(run.V_i, run.V_free, run.V_conf)
             if run.free is not None and run.V_free > run.V_i else None)
        centers = case.bead_centers if run.bead_centers is None else run.bead_centers
        moved = {"placed": case.bead_centers.tolist(), **run.beads} if run.beads else {}
        return SceneResult(scene, out_dir, case.reference, run.free, run.confined, centers, run.V_i,
                           run.V_free, run.V_conf, c, run.stages, run.analysis, run.timings, built=built,
                           geometry=run.geometry, untouched=run.untouched, moved_beads=moved)

    return run_case(case, result, out_dir, progress, timings, started)
