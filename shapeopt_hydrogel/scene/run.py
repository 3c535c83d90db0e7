"""Running a validated scene: its case through the study's one pipeline, into its output
directory."""

import time
from pathlib import Path

from ..progress import StageProgress
from ..study.analyze import swelling_suppression
from ..study.pipeline import run_case
from ..study.results import SceneResult
from .build import build_case

__all__ = ["output_directory", "run_scene"]


def output_directory(scene, out_dir=None):
    """Where ``scene`` writes: ``out_dir``, else its ``output.dir`` (relative to the scene
    file), else ``results/<scene name>``."""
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

    The output directory is :func:`output_directory`'s.  It is created only after the whole
    scene is built (every error in the scene comes before any file is written).
    """
    started = time.perf_counter()
    timings = {}
    out_dir = output_directory(scene, out_dir)
    with StageProgress("build", None, progress) as bar:
        case, built = build_case(scene, progress)
    timings["build"] = bar.seconds

    def result(run):
        c = (swelling_suppression(run.V_i, run.V_free, run.V_conf)
             if run.free is not None and run.V_free > run.V_i else None)
        return SceneResult(scene, out_dir, case.reference, run.free, run.confined, case.bead_centers, run.V_i,
                           run.V_free, run.V_conf, c, run.stages, run.analysis, run.timings, built=built,
                           geometry=run.geometry, untouched=run.untouched)

    return run_case(case, result, out_dir, progress, timings, started)
