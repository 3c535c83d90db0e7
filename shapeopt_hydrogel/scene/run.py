"""Running a validated scene: its case through the study's one pipeline, into its output
directory."""

import time
from pathlib import Path

from ..progress import StageProgress
from ..study.checkpoint import CheckpointOptions
from ..study.output_dir import check_output_directory
from ..study.pipeline import run_case
from .build import build_case
from .result import SceneResult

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


def run_scene(scene, out_dir=None, progress=True, checkpoint_every=None, resume=False):
    """Build and run a validated :class:`~.document.Scene`; returns a
    :class:`~.result.SceneResult`.

    The output directory is :func:`output_directory`'s.  It is checked before the scene is
    built and written whole once the run is complete (every error in the scene comes before
    any file is written; see :mod:`~shapeopt_hydrogel.study.output_dir`).
    ``checkpoint_every`` and ``resume``: checkpoints beside it, and a resumed run, as for
    :func:`~shapeopt_hydrogel.study.run_confinement` (the scene's content is the run's
    identity).
    """
    started = time.perf_counter()
    timings = {}
    out_dir = output_directory(scene, out_dir)
    check_output_directory(out_dir, "output directory")
    checkpoint = CheckpointOptions.of(out_dir, {"scene": scene.data}, checkpoint_every, resume)
    with StageProgress("build", None, progress) as bar:
        case, built = build_case(scene, progress)
    timings["build"] = bar.seconds

    def result(run):
        return SceneResult(scene, out_dir, case.reference, run.free, run.confined, run.bead_centers, run.record(),
                           run.analysis, built=built, geometry=run.geometry, continuation=run.continuation,
                           resumed=run.resumed)

    return run_case(case, result, out_dir, progress, timings, started, checkpoint)
