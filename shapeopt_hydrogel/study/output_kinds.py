"""The outputs a run can write, in one table (:data:`OUTPUT_KINDS`): each one's name (as
``hydrogel confine --outputs`` and a scene's ``[output] write`` list give it), the files it
writes and the analyses it needs, so that a run computes only what its outputs use
(:func:`needed_analyses`, read by :func:`~.analyze.analyze`) and loads the plotting
libraries only for a figure.

Adding an output is an entry here and its writer in :func:`~.outputs.write_outputs`; the
command line, the scene schema and the analysis take the names from this table.  The module
imports nothing heavy, so that the command line builds its parser from it.
"""

import difflib
from dataclasses import dataclass

from shapeopt.errors import ParameterError

__all__ = ["ANALYSES", "OutputKind", "OUTPUT_KINDS", "OUTPUTS", "FIGURES", "FREE_OUTPUTS", "FREE_DEFAULT_OUTPUTS",
           "KINETICS_OUTPUTS", "needed_analyses", "select_outputs"]

#: the analyses of a confined state an output can need (what :func:`~.analyze.analyze` computes):
#: the strain invariants against the free state, their radial profiles, their slice through
#: z = 0, the contact forces (and pressures), the contact-pressure profile with its Hertz fit,
#: the simulated camera image
ANALYSES = ("strain", "profiles", "slice", "forces", "contact_profile", "image")


@dataclass(frozen=True)
class OutputKind:
    """One output a run can write.

    Attributes
    ----------
    name : str
        Its name in ``--outputs`` and a scene's ``[output] write``.
    files : str
        What it writes (for the help and the docs).
    needs : tuple of str
        The :data:`ANALYSES` its files are made of.
    figure : str, optional
        The PNG file, for a figure (what :data:`FIGURES` lists).
    free : bool
        Whether a run of the free gel alone (``hydrogel free``) can write it.
    """

    name: str
    files: str
    needs: tuple = ()
    figure: str | None = None
    free: bool = False


#: every output, in the order runs write them (the figures after the data)
OUTPUT_KINDS = {k.name: k for k in (
    # the summary reports the strain's extremes, the contact forces and the Hertz fit
    OutputKind("summary", "summary.json", ("strain", "forces", "contact_profile"), free=True),
    OutputKind("meshes", "free.vtu, free_surface.vtu, confined.vtu, confined_surface.vtu", ("strain", "forces"),
               free=True),
    OutputKind("beads", "beads.vtu, beads_surface.vtu"),
    OutputKind("history", "history_<stage>.csv (each solve's iterations)", free=True),
    OutputKind("render", "render.png (the swollen gel, 3D)", figure="render.png", free=True),  # Fig. 1B
    OutputKind("image", "image.png, image.csv (the simulated camera image)", ("image",), figure="image.png"),  # Fig. 1C
    OutputKind("slice", "slice_trCG.png, slice_trCG.csv (tr CG on z = 0)", ("strain", "slice"),
               figure="slice_trCG.png"),  # Fig. 3D-F
    OutputKind("profiles", "profiles.png, profiles.csv (angular averages of I1, I3)", ("strain", "profiles"),
               figure="profiles.png"),  # Fig. 3H-I
    OutputKind("forces", "forces.png (the boundary force field, 3D)", ("forces",), figure="forces.png"),  # Fig. 4A-C
    OutputKind("contact", "contact.png, contact_profile.csv (contact pressure, Hertz fit)",
               ("forces", "contact_profile"), figure="contact.png"),  # Fig. 4D
    # last: it embeds what the others wrote (its 3D view needs the meshes output)
    OutputKind("report", "report.html (the summary, every figure, the solves' histories and a 3D view, offline)",
               ("strain", "forces", "contact_profile"), free=True),
)}

#: every output name, in the order of :data:`OUTPUT_KINDS`
OUTPUTS = tuple(OUTPUT_KINDS)

#: figure output name -> the PNG file it writes
FIGURES = {k.name: k.figure for k in OUTPUT_KINDS.values() if k.figure is not None}

#: the outputs a run of the free gel alone can write, and those it writes unless told
FREE_OUTPUTS = tuple(k.name for k in OUTPUT_KINDS.values() if k.free)
FREE_DEFAULT_OUTPUTS = ("summary", "meshes", "render")


#: the outputs of a kinetics run (``hydrogel kinetics --outputs``, :mod:`~.kinetics`): name -> the
#: files it writes
KINETICS_OUTPUTS = {
    "csv": "kinetics.csv (every step), kinetics_beads.csv (each bead's load and contact area), kinetics_free.csv "
           "(the free flow beside the confined one)",
    "json": "kinetics.json (the series, tau, half-times, overshoot, load order, the solver's summary, the parameters)",
    "plot": "kinetics.png (V / V_free and c against t / tau, each bead's load)",
    "paraview": "kinetics.pvd, kinetics/step_NNNN.vtu (the gel at the output times; the beads beside it)",
    "animation": "kinetics.gif (the swelling gel among its beads)",
}


def needed_analyses(outputs):
    """The set of :data:`ANALYSES` the output names ``outputs`` need (unknown names need none)."""
    return {a for name in outputs if name in OUTPUT_KINDS for a in OUTPUT_KINDS[name].needs}


def select_outputs(names, allowed=OUTPUTS, what="--outputs"):
    """The output names of ``names`` (a comma-separated string, or a list of names) checked
    against ``allowed``, each once, in the order given; raises
    :class:`~shapeopt.errors.ParameterError` naming an unknown one (with the closest known
    name) or an empty list.  ``what`` is how the message names the option."""
    if isinstance(names, str):
        names = names.split(",")
    chosen = []
    for name in (str(n).strip() for n in names):
        if not name:  # "summary," or a doubled comma
            continue
        if name not in allowed:
            close = difflib.get_close_matches(name, sorted(allowed), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            elsewhere = " (not written by this command)" if name in OUTPUT_KINDS else ""
            raise ParameterError(f"{what}: unknown output {name!r}{elsewhere}{hint}; give a comma-separated list of "
                                 f"{', '.join(allowed)}")
        if name not in chosen:
            chosen.append(name)
    if not chosen:
        raise ParameterError(f"{what}: give at least one output ({', '.join(allowed)})")
    return tuple(chosen)
