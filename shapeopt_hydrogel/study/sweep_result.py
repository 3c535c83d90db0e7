"""What a sweep produced: :class:`GridSweepResult` (one record per case, its rows, table and
summary) and the files rebuilt from the records (:func:`write_sweep_tables`: ``sweep.csv``,
the figures of ``c`` against the varied parameters, ``summary.json``)."""

import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import outputs
from .outputs import write_csv, write_json
from .record import jsonable
from .results import format_table, package_versions

__all__ = ["SWEEP_TABLE_COLUMNS", "SWEEP_SENSITIVITY_COLUMNS", "GridSweepResult", "write_sweep_tables"]

#: the columns of ``sweep.csv`` after the grid's (the varied parameters come first)
SWEEP_TABLE_COLUMNS = ("status", "c", "c_error", "V_i", "V_free", "V_conf", "converged", "criterion", "relative_force",
                       "iterations", "seconds", "closest_distance", "error", "hash")
#: the derivatives of ``c`` (:mod:`~.sensitivities`) after those, ``dc_d<name>``: empty for a
#: case without them
SWEEP_SENSITIVITY_COLUMNS = ("chi", "elastic", "swelling_ratio", "bead_radius", "bead_stiffness")


@dataclass
class GridSweepResult:
    """What :func:`~.sweep.sweep` (and :func:`~.sweep.run_sweep`) produced.

    Attributes
    ----------
    parameters : ConfinementParameters or None
        The base parameters (None for a scene sweep).
    axes : list of str
        The varied parameters (or scene keys), in grid order.
    cases : list of SweepCase
    records : list of RunRecord
        One per case, in grid order (None for a case that has not finished: an interrupted sweep).
    ran, skipped : int
        Cases run now, and cases that already had a record.
    seconds : float
    files : list of Path
    """

    parameters: object
    axes: list
    cases: list
    records: list
    ran: int = 0
    skipped: int = 0
    seconds: float = 0.0
    files: list = field(default_factory=list)

    @property
    def rows(self):
        """One dict per finished case: the grid values, then :data:`SWEEP_TABLE_COLUMNS`
        and the derivatives of c (``dc_d<name>``, :data:`SWEEP_SENSITIVITY_COLUMNS`; None
        without them), and ``beads``, as a sweep over bead counts always had."""
        out = []
        for case, record in zip(self.cases, self.records):
            if record is None:
                continue
            row = dict(case.grid)
            if self.parameters is not None:
                row.setdefault("beads", case.parameters.beads)
            data = record.to_json()
            row.update({k: data.get(k) for k in SWEEP_TABLE_COLUMNS})
            rates = (data.get("sensitivities") or {}).get("dc_dp", {})
            row.update({f"dc_d{name}": rates.get(name) for name in SWEEP_SENSITIVITY_COLUMNS})
            out.append(row)
        return out

    @property
    def failed(self):
        """The finished cases that failed (their rows)."""
        return [r for r in self.rows if r["status"] == "failed"]

    @property
    def c(self):
        """``c`` per finished case (NaN where it failed)."""
        return np.array([np.nan if r["c"] is None else r["c"] for r in self.rows], dtype=float)

    @property
    def bead_counts(self):
        return np.array([r["beads"] for r in self.rows])

    def summary(self):
        """The JSON-ready content of ``summary.json``."""
        rows = self.rows
        return jsonable({
            "parameters": None if self.parameters is None else self.parameters.as_dict(), "axes": self.axes,
            "cases": len(self.cases), "done": sum(r["status"] == "done" for r in rows),
            "failed": sum(r["status"] == "failed" for r in rows), "ran": self.ran, "skipped": self.skipped,
            "rows": rows, "seconds": self.seconds, "versions": package_versions()})

    def table(self):
        """The terminal table: one line per case."""
        def line(r):
            if r["status"] == "failed":
                return f"FAILED ({r['criterion']}): {r['error']}"
            flag = "" if r["converged"] else f"  NOT CONVERGED ({r['criterion']})"
            c = "c = n/a" if r["c"] is None else f"c = {r['c']:6.2f} %"
            if r["c"] is not None and r.get("c_error") is not None:
                c = f"c = {r['c']:6.2f} % +- {r['c_error']:.2f}"
            return f"{c}   {r['iterations']} it  {r['seconds']:.1f} s{flag}"

        def name(case):
            return ", ".join(f"{k} = {v}" for k, v in case.grid.items()) or "case"

        lines = [(name(case), line(row)) for case, row in zip([c for c, r in zip(self.cases, self.records) if r],
                                                               self.rows)]
        missing = sum(r is None for r in self.records)
        if missing:
            lines.append(("not finished", f"{missing} cases"))
        lines.append(("cases", f"{self.ran} run now, {self.skipped} finished before"))
        lines.append(("wall time", f"{self.seconds:.1f} s"))
        return format_table(lines, f"hydrogel sweep: {len(self.cases)} cases over {', '.join(self.axes) or 'none'}")


def _group_label(key, names):
    symbols = {"bead_radius": "$R_b$", "swelling_ratio": "$r_{sw}$", "mesh_size": "$h$", "network": "network",
               "beads": "$N_b$", "bead_stiffness": "$K$"}
    return ", ".join(f"{symbols.get(n, n)} = {v:g}" if isinstance(v, float) else f"{symbols.get(n, n)} = {v}"
                     for n, v in zip(names, key))


def _plot_against(rows, x_name, group_names, path, xlabel):
    """``c`` against ``x_name``, one curve per value of ``group_names``, the mean over seeds;
    the error bars join the cases' mesh errors (``c_error``, their mean over seeds) and the
    seeds' standard deviation in quadrature."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.5, 4), dpi=150)
    ax = fig.add_subplot()
    groups, errors = {}, {}
    for r in rows:
        key = tuple(r[n] for n in group_names)
        groups.setdefault(key, {}).setdefault(r[x_name], []).append(np.nan if r["c"] is None else r["c"])
        errors.setdefault(key, {}).setdefault(r[x_name], []).append(
            np.nan if r.get("c_error") is None else r["c_error"])
    for key, by_x in sorted(groups.items(), key=lambda kv: str(kv[0])):
        xs = np.array(sorted(by_x))
        values = [np.array(by_x[x], dtype=float) for x in xs]
        mean = np.array([np.nanmean(v) if np.isfinite(v).any() else np.nan for v in values])
        spread = np.array([np.nanstd(v) if np.isfinite(v).sum() > 1 else 0.0 for v in values])
        mesh = np.array([np.nanmean(e) if np.isfinite(e).any() else 0.0
                         for e in (np.array(errors[key][x], dtype=float) for x in xs)])
        bars = np.hypot(spread, mesh)
        ax.errorbar(xs, mean, yerr=bars if bars.any() else None, marker="o", capsize=3,
                    label=_group_label(key, group_names) or None)
    if x_name == "bead_stiffness":
        ax.set_xscale("log")  # tethers span decades
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"swelling suppression $c$ (%)")
    seeds = {r["seed"] for r in rows}
    meshed = any(r.get("c_error") is not None for r in rows)
    if len(seeds) > 1:
        bars = "mesh error and seeds' standard deviation" if meshed else "standard deviation"
        ax.set_title(f"mean over {len(seeds)} seeds (error bars: {bars})", fontsize=9)
    elif meshed:
        ax.set_title("error bars: the estimated mesh error of c", fontsize=9)
    if groups and any(group_names):
        ax.legend(fontsize=8)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def _figure_rows(result):
    rows = []
    for case, record in zip(result.cases, result.records):
        if record is None:
            continue
        p = case.parameters
        rows.append({"beads": p.beads, "bead_radius": p.bead_radius, "swelling_ratio": p.swelling_ratio,
                     "mesh_size": p.mesh_size, "network": p.network, "seed": p.seed, "c": record.c,
                     "c_error": record.c_error,
                     # fixed beads (None) sort and plot as an infinitely stiff tether
                     "bead_stiffness": np.inf if p.bead_stiffness is None else p.bead_stiffness,
                     "converged": record.converged, "status": record.status, "criterion": record.criterion})
    return rows


def write_sweep_tables(result, out_dir):
    """``sweep.csv``, ``sweep.png`` (c vs N_b, one curve per (R_b, r_sw), network and tether
    stiffness, error bars over seeds), ``sweep_mesh_size.png`` when h varies,
    ``sweep_bead_stiffness.png`` (c vs K) when the tethers' stiffness does, ``summary.json``
    and ``index.html`` (one page over the cases, :func:`~.report.write_sweep_index`), rebuilt
    from the records; each file replaces its previous version whole.  Returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.tmp"):  # a previous sweep killed while writing its tables
        shutil.rmtree(stale, ignore_errors=True) if stale.is_dir() else stale.unlink(missing_ok=True)
    rows = result.rows
    staging = Path(tempfile.mkdtemp(prefix=".tables-", suffix=".tmp", dir=out))
    try:
        columns = list(dict.fromkeys([*result.axes, *(["beads"] if result.parameters is not None else []),
                                      *SWEEP_TABLE_COLUMNS, *(f"dc_d{n}" for n in SWEEP_SENSITIVITY_COLUMNS)]))
        files = [write_csv(staging / "sweep.csv", columns, [[r.get(k) for r in rows] for k in columns])]
        figure_rows = _figure_rows(result) if result.parameters is not None else []
        if figure_rows:
            varying = [n for n in ("bead_radius", "swelling_ratio", "mesh_size", "network", "bead_stiffness")
                       if len({r[n] for r in figure_rows}) > 1]
            figures = [(_plot_against(figure_rows, "beads", varying, staging / "sweep.png", r"number of beads $N_b$"),
                        "beads")]
            if "bead_stiffness" in varying:
                finite = [r for r in figure_rows if np.isfinite(r["bead_stiffness"])]
                figures.append((_plot_against(finite, "bead_stiffness",
                                              ["beads"] + [n for n in varying if n != "bead_stiffness"],
                                              staging / "sweep_bead_stiffness.png", r"tether stiffness $K$"),
                                "bead_stiffness"))
            if "mesh_size" in varying:
                figures.append((_plot_against(figure_rows, "mesh_size", ["beads"] + [n for n in varying if n != "mesh_size"],
                                              staging / "sweep_mesh_size.png", r"mesh size $h$"), "mesh_size"))
            note = getattr(result.parameters, "protocol_note", None)
            reasons = [", ".join(f"{k} = {v}" for k, v in case.grid.items()) + f": {rec.criterion}"
                       for case, rec in zip(result.cases, result.records)
                       if rec is not None and not (rec.status == "done" and rec.converged)]
            for path, _ in figures:
                if note or reasons:
                    outputs.mark_not_converged(path, [note] if note else reasons,
                                               "NOT AN EQUILIBRIUM" if note else "NOT CONVERGED")
                files.append(path)
        files.append(write_json(staging / "summary.json", result.summary()))
        from .report import write_sweep_index

        files.append(write_sweep_index(staging, rows, axes=result.axes,
                                       figures=[p for p in files if p.suffix == ".png"], title="Sweep: c per case"))
        for f in files:
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    if result.parameters is not None and "mesh_size" not in {n for n in result.axes}:
        (out / "sweep_mesh_size.png").unlink(missing_ok=True)  # a previous sweep's, over other meshes
    return [out / f.name for f in files]
