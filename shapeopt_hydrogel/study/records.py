"""A sweep's results store: one JSON record per finished case, written atomically.

A sweep's directory accumulates: ``OUT/records/<hash>.json`` holds one case, a
:class:`~.record.RunRecord` (its parameters, ``c``, the volumes, the solver report, the
checks and the timings, or the error it raised), named by the hash of its fully resolved
parameters and the package version (:func:`parameter_hash`).  A record is written into a
temporary file in the same directory and renamed into place (:func:`write_record`), so a
sweep killed at any instant leaves every record either whole or absent: rerunning the same
sweep reads them (:func:`read_records`) and runs only the cases that have none.
``sweep.csv`` and the figures are rebuilt from the records, so they always describe every
case finished so far.

Unlike a single run's directory (:mod:`~.output_dir`, replaced whole), a sweep's directory
is never replaced: :func:`check_sweep_directory` accepts a missing or empty directory, or one
that holds only what sweeps write (:data:`SWEEP_FILES` and ``records/``).
"""

import hashlib
import json
from fnmatch import fnmatch
from pathlib import Path

from .output_dir import checked_directory, write_atomically
from .record import RunRecord, jsonable

__all__ = ["RECORDS_DIRECTORY", "SWEEP_FILES", "parameter_hash", "write_record", "read_records", "write_atomic",
           "check_sweep_directory", "package_version"]

#: where a sweep's records live, inside its directory
RECORDS_DIRECTORY = "records"

#: the files a sweep writes beside ``records/`` (rebuilt from the records on every run)
SWEEP_FILES = ("sweep.csv", "sweep.png", "sweep_mesh_size.png", "sweep_bead_stiffness.png", "summary.json", "index.html")

# the temporary files write_atomic makes: hidden, so a reader never mistakes one for a record
_TEMPORARY = ".*.tmp"


def package_version():
    """The installed version of the package (part of every record's hash)."""
    from .. import __version__

    return __version__


def parameter_hash(parameters, version=None):
    """The name of a case's record: the SHA-256 (first 20 hex digits) of its fully resolved
    parameters (a dict, e.g. ``ConfinementParameters.identity()``) as JSON-ready data
    (:func:`~.record.jsonable`: numpy scalars as Python numbers, so equal parameters always
    hash alike), serialised with sorted keys, together with the package version (a new
    version runs every case again)."""
    payload = {"parameters": jsonable(parameters), "version": version or package_version()}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def write_atomic(path, text):
    """Write ``text`` to ``path`` whole or not at all (:func:`~.output_dir.write_atomically`)."""
    return write_atomically(path, lambda f: f.write(text.encode()))


def write_record(out_dir, record):
    """Write ``record`` (a :class:`~.record.RunRecord` with its ``hash``) as
    ``out_dir/records/<hash>.json``, atomically; returns the path."""
    directory = Path(out_dir) / RECORDS_DIRECTORY
    directory.mkdir(parents=True, exist_ok=True)
    text = json.dumps(record.to_json(), indent=1, sort_keys=True) + "\n"
    return write_atomic(directory / f"{record.hash}.json", text)


def read_records(out_dir):
    """``{hash: RunRecord}`` of every record in ``out_dir/records`` (empty if there is none).

    Temporary files a killed sweep left behind are removed; a record that cannot be read
    (edited by hand, say) is left out, so its case runs again and rewrites it.
    """
    directory = Path(out_dir) / RECORDS_DIRECTORY
    if not directory.is_dir():
        return {}
    records = {}
    for entry in sorted(directory.iterdir()):
        if fnmatch(entry.name, _TEMPORARY):
            entry.unlink(missing_ok=True)
            continue
        if entry.suffix != ".json":
            continue
        try:
            data = json.loads(entry.read_text())
            if isinstance(data, dict) and data.get("hash") == entry.stem:
                records[entry.stem] = RunRecord.from_json(data)
        except (OSError, ValueError, TypeError, AttributeError):  # not a record this version can read
            continue
    return records


def _is_sweep_entry(entry):
    if fnmatch(entry.name, _TEMPORARY):  # left by a sweep killed while writing; removed by the next
        return True
    if entry.is_dir():
        return entry.name == RECORDS_DIRECTORY and all(
            e.is_file() and (e.suffix == ".json" or fnmatch(e.name, _TEMPORARY)) for e in entry.iterdir())
    return entry.is_file() and entry.name in SWEEP_FILES


def check_sweep_directory(path, option="--out"):
    """Check that a sweep can write (and accumulate records in) the directory ``path``;
    returns it as a :class:`Path`.

    ``path`` may be missing, empty, or a directory a sweep wrote (holding only
    :data:`SWEEP_FILES` and ``records/`` with its JSON records): its records are kept and
    the finished cases are not run again.  Raises
    :class:`~.output_dir.OutputDirectoryError` naming ``option`` and what to change, for a
    file, a path under a file, a directory holding anything else, the working directory, or
    a place this process cannot write.
    """
    return checked_directory(
        path, option, _is_sweep_entry, write_in_parent=False,
        working_directory=f": give a directory of its own for the sweep, e.g. {option} results/sweep",
        foreign=(", which no sweep writes: give a new or empty directory, or one a sweep wrote (its records are "
                 "kept and its finished cases skipped)"))