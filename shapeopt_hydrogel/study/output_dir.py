"""Output directories written whole.

A run's directory is checked before any work (:func:`check_output_directory`: a bad path
fails at once, not after the solve), filled in a hidden temporary sibling and moved into
place only when every file is written (:func:`staged_directory`).  So an interrupted or
failed write leaves no half-written folder, and a new run's files are never mixed with an
old run's: an existing directory that a previous run wrote is kept untouched until the new
one is complete, then replaced by it as a whole.  A directory that holds anything a run
does not write (or the working directory itself) is never replaced: the check refuses it.
"""

import os
import shutil
import signal
import tempfile
import threading
import uuid
from contextlib import contextmanager, suppress
from fnmatch import fnmatch
from pathlib import Path

from shapeopt.errors import ParameterError

__all__ = ["OutputDirectoryError", "RUN_FILES", "RUN_FOLDERS", "check_output_directory", "checked_directory",
           "staged_directory", "write_atomically"]

#: names (and patterns) of the files a run writes: a directory holding only these is a
#: previous run's, and may be replaced by a new run's
RUN_FILES = (
    "summary.json", "free.vtu", "confined.vtu", "free_surface.vtu", "confined_surface.vtu", "beads.vtu",
    "beads_surface.vtu", "history_*.csv", "image.csv", "slice_trCG.csv", "profiles.csv", "contact_profile.csv",
    "render.png", "image.png", "slice_trCG.png", "profiles.png", "forces.png", "contact.png", "sweep.csv",
    "sweep.png", "convergence.csv", "refused_confined.vtu", "refused.json", "report.html", "index.html",
    "kinetics.csv", "kinetics_beads.csv", "kinetics_free.csv", "kinetics.json", "kinetics.png", "kinetics.pvd",
    "kinetics.gif",
)

#: folders a run writes (name -> patterns of the files in them): a folder holding only such
#: files is a previous run's too (the ParaView time series of a kinetics run)
RUN_FOLDERS = {"kinetics": ("step_*.vtu", "beads*.vtu")}


class OutputDirectoryError(ParameterError):
    """An output directory that cannot be written, or that holds files a run did not write;
    the message names the path and what to change."""


def _is_run_file(entry):
    if entry.is_dir() and not entry.is_symlink() and entry.name in RUN_FOLDERS:
        patterns = RUN_FOLDERS[entry.name]
        return all(e.is_file() and any(fnmatch(e.name, p) for p in patterns) for e in entry.iterdir())
    return entry.is_file() and any(fnmatch(entry.name, pattern) for pattern in RUN_FILES)


def _nearest_existing(path):
    for p in (path, *path.parents):
        if os.path.lexists(p):
            return p
    return Path(path.anchor or ".")


def _probe(directory):
    """Make and remove a directory in ``directory``: the one test of writability that holds
    for every user and file system."""
    try:
        Path(tempfile.mkdtemp(prefix=".hydrogel-probe-", dir=directory)).rmdir()
    except OSError as err:
        return err.strerror or str(err)
    return None


def checked_directory(path, option, allowed, *, working_directory, foreign, write_in_parent):
    """The checks every output directory shares; returns ``path`` as a :class:`Path`.

    ``allowed(entry)``: whether an entry of an existing directory may be there.
    ``working_directory`` and ``foreign``: the ends of the messages for the working
    directory and for entries not allowed.  ``write_in_parent``: the writes happen beside
    the directory (a staged sibling replaces it) rather than inside it.  Raises
    :class:`OutputDirectoryError` naming ``option`` and what to change.
    """
    out = Path(path).expanduser()
    if str(path).strip() == "":
        raise OutputDirectoryError(f"{option} is empty: give a directory to write into")
    resolved = out.resolve()
    if resolved == Path.cwd().resolve() or resolved in Path.cwd().resolve().parents:
        raise OutputDirectoryError(f"{option} {path} is the working directory (or contains it){working_directory}")
    if os.path.lexists(out):
        if not out.is_dir():
            raise OutputDirectoryError(f"{option} {path} is a file, not a directory: give a directory "
                                       f"(it is made if missing)")
        entries = sorted((e for e in out.iterdir() if not allowed(e)), key=lambda e: e.name)
        if entries:
            names = ", ".join(repr(e.name + ("/" if e.is_dir() else "")) for e in entries[:3])
            more = f" and {len(entries) - 3} more" if len(entries) > 3 else ""
            raise OutputDirectoryError(f"{option} {path} holds {names}{more}{foreign}")
        where = resolved.parent if write_in_parent else resolved
    else:
        where = _nearest_existing(resolved.parent)
        if not where.is_dir():
            raise OutputDirectoryError(f"{option} {path}: {where} is a file, so no directory can be made under it: "
                                       f"give a directory path")
    problem = _probe(where)
    if problem is not None:
        raise OutputDirectoryError(f"{option} {path}: cannot write in {where} ({problem}): give a directory you can "
                                   f"write")
    return out


def check_output_directory(path, option="--out"):
    """Check that a run can write the directory ``path``; returns it as a :class:`Path`.

    ``path`` may be missing (it and its parents are made when the run writes), empty, or a
    directory a previous run wrote (holding only :data:`RUN_FILES` and :data:`RUN_FOLDERS`; it
    is replaced when the new run is complete).  Raises :class:`OutputDirectoryError` naming ``option`` and what
    to change: for a file, a path under a file, a directory holding anything else, the
    working directory, or a place this process cannot write.  Quick (no solve is started
    before it), and safe to call again just before writing.
    """
    return checked_directory(
        path, option, _is_run_file, write_in_parent=True,
        working_directory=f", which a run does not replace: give a new directory, e.g. {option} results/run",
        foreign=(", which no run writes, and a run replaces its directory as a whole: give a new or empty "
                 "directory, or one a previous run wrote"))


def write_atomically(path, write):
    """Write a file whole or not at all: ``write(f)`` fills a temporary file (binary) in
    the same directory, which is flushed to disk and renamed over ``path`` (``os.replace``
    is atomic), so a reader never sees a partial file.  Returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(temporary, 0o666 & ~_umask())  # an ordinary file once in place, not mkstemp's 0600
        os.replace(temporary, path)
    except BaseException:
        with suppress(FileNotFoundError):
            os.unlink(temporary)
        raise
    return path


@contextmanager
def _signals_deferred():
    """Ctrl-C held back (delivered right after) while the finished directory moves into place."""
    blockable = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
    if blockable:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        if blockable:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _umask():
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _move_into_place(staging, out):
    """``staging`` becomes ``out``; a previous ``out`` is removed only once it has."""
    old = None
    try:
        with _signals_deferred():
            if os.path.lexists(out):
                old = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
                os.rename(out, old)
            try:
                os.rename(staging, out)
            except OSError:
                if old is not None:
                    os.rename(old, out)
                raise
    finally:
        # the previous run's directory goes only once the new one is in its place
        if old is not None and not os.path.lexists(staging):
            shutil.rmtree(old, ignore_errors=True)


@contextmanager
def staged_directory(path, option="--out"):
    """Write a run's directory whole: yields a temporary directory beside ``path`` (hidden,
    ``.NAME.partial-*``) to write every file into; when the block ends normally it replaces
    ``path`` (an existing one is kept until then), and when it raises (an error, Ctrl-C) it
    is removed and ``path`` is left as it was.

    ``path`` is checked first (:func:`check_output_directory`), so a directory that changed
    during the run is still never replaced unless a run wrote it.
    """
    out = check_output_directory(path, option).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        os.chmod(staging, 0o777 & ~_umask())  # a plain directory once in place, not mkdtemp's 0700
        yield staging
        _move_into_place(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
