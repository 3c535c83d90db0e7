"""A run's report: one self-contained HTML page per output directory, and an index page
over a sweep's runs.

:func:`write_report` writes ``report.html``: the case and its answer (``c`` with its error
bar), the solver's stages and residuals, the mesh, the timings (all read from the summary
dict that ``summary.json`` holds), every figure the run wrote (PNG files embedded as base64
data URIs), the convergence history of each solve (an inline SVG drawn by matplotlib) and an
interactive 3D view of the confined gel with its beads (drag to rotate, wheel to zoom,
coloured by any per-vertex field: the strain ``tr CG`` or the contact pressure).  The page
loads nothing: no script, style or font from elsewhere, so it works offline from the file
alone, mailed or archived.

The 3D view is a small viewer written here (:data:`VIEWER_JS`, 6.5 kB of JavaScript):
an orthographic camera and a 2D canvas filling the triangles back to front, translucent
beads among them.  It was chosen by measurement over plotly (its ``include_plotlyjs=True``
embeds 4.8 MB of JavaScript in every report, and adds a dependency) and pyvista's
``export_html`` (which needs the ``trame`` packages); ``docs/study.md`` (Reports) has the
figures.  The gel's surface goes in as float32 arrays in base64, a few tens of kB.

Everything takes plain data (arrays, the summary dict, paths), so the output stage can call
it with what it has; :func:`write_report_from_directory` builds the same page from a run's
directory alone (``summary.json``, ``confined_surface.vtu``, ``beads.vtu``, the history CSVs
and the PNG files).  :func:`write_sweep_index` writes a sweep's ``index.html``: a table of
each run's parameters and ``c`` +- ``c_error``, linking to the runs' reports.
"""

import base64
import csv
import html
import io
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError

__all__ = ["REPORT_NAME", "INDEX_NAME", "VIEWER_JS", "write_report", "write_report_from_directory",
           "read_histories", "surface_from_directory", "write_sweep_index"]

#: the report's file name in a run's output directory
REPORT_NAME = "report.html"
#: the sweep index's file name
INDEX_NAME = "index.html"

_STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 72em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; } td, th { padding: 0.2em 0.8em; border-bottom: 1px solid #eee;
text-align: left; } th { background: #f4f4f4; } .num { font-family: monospace; text-align: right; }
.answer { font-size: 1.3em; } .bad { color: #c00; font-weight: bold; } .ok { color: #070; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; } figure img { max-width: 34em; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; } #view3d { border: 1px solid #ccc; cursor: grab; touch-action: none; }
.controls { margin: 0.4em 0; } .note { color: #555; font-size: 0.9em; }
"""

#: the 3D viewer: reads the JSON in ``#view3d-data`` and draws on ``canvas#view3d``
VIEWER_JS = r"""
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("view3d-data").textContent);
  var canvas = document.getElementById("view3d"), ctx = canvas.getContext("2d");
  function decode(b64, Type) {
    var bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer);
  }
  var V = decode(data.vertices, Float32Array), T = decode(data.triangles, Uint32Array);
  var fields = data.fields.map(function (f) { return {name: f.name, label: f.label, min: f.min, max: f.max,
                                                      values: decode(f.values, Float32Array)}; });
  // the beads as UV spheres
  var B = [], BT = [], nLat = 10, nLon = 16;
  data.beads.centers.forEach(function (c) {
    var base = B.length / 3;
    for (var i = 0; i <= nLat; i++) {
      var th = Math.PI * i / nLat;
      for (var j = 0; j < nLon; j++) {
        var ph = 2 * Math.PI * j / nLon;
        B.push(c[0] + data.beads.radius * Math.sin(th) * Math.cos(ph),
               c[1] + data.beads.radius * Math.sin(th) * Math.sin(ph), c[2] + data.beads.radius * Math.cos(th));
      }
    }
    for (var i = 0; i < nLat; i++) for (var j = 0; j < nLon; j++) {
      var a = base + i * nLon + j, b = base + i * nLon + (j + 1) % nLon;
      BT.push(a, a + nLon, b, b, a + nLon, b + nLon);
    }
  });
  var nGel = T.length / 3, nBead = BT.length / 3;
  var yaw = 0.6, pitch = -0.5, zoom = 1.0, current = 0;
  var center = data.center, extent = data.extent;
  function colour(t) {
    var cm = data.colormap, x = Math.max(0, Math.min(1, t)) * (cm.length - 1), i = Math.floor(x);
    return cm[Math.min(i, cm.length - 1)];
  }
  function shade(hex, s) {
    var r = parseInt(hex.slice(1, 3), 16), g = parseInt(hex.slice(3, 5), 16), b = parseInt(hex.slice(5, 7), 16);
    return "rgb(" + Math.round(r * s) + "," + Math.round(g * s) + "," + Math.round(b * s) + ")";
  }
  function rotate(P) {
    var cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    var out = new Float32Array(P.length);
    for (var i = 0; i < P.length; i += 3) {
      var x = P[i] - center[0], y = P[i + 1] - center[1], z = P[i + 2] - center[2];
      var x1 = cy * x + sy * y, y1 = -sy * x + cy * y;      // about z
      out[i] = x1; out[i + 1] = cp * z - sp * y1; out[i + 2] = sp * z + cp * y1;  // about x: z towards the eye
    }
    return out;
  }
  function draw() {
    var w = canvas.width, h = canvas.height, barW = 90;
    var scale = zoom * 0.9 * Math.min(w - barW, h) / (2 * extent);
    var cx = (w - barW) / 2, cy = h / 2;
    ctx.fillStyle = "#ffffff"; ctx.fillRect(0, 0, w, h);
    var R = rotate(V), RB = rotate(new Float32Array(B)), f = fields[current];
    var order = [], depth = new Float32Array(nGel + nBead);
    for (var t = 0; t < nGel + nBead; t++) {
      var P = t < nGel ? R : RB, I = t < nGel ? T : BT, k = t < nGel ? 3 * t : 3 * (t - nGel);
      depth[t] = P[3 * I[k] + 2] + P[3 * I[k + 1] + 2] + P[3 * I[k + 2] + 2];
      order.push(t);
    }
    order.sort(function (a, b) { return depth[a] - depth[b]; });  // far first
    var span = f && f.max > f.min ? f.max - f.min : 1;
    for (var n = 0; n < order.length; n++) {
      var t = order[n], gel = t < nGel, P = gel ? R : RB, I = gel ? T : BT, k = gel ? 3 * t : 3 * (t - nGel);
      var a = 3 * I[k], b = 3 * I[k + 1], c = 3 * I[k + 2];
      var ux = P[b] - P[a], uy = P[b + 1] - P[a + 1], uz = P[b + 2] - P[a + 2];
      var vx = P[c] - P[a], vy = P[c + 1] - P[a + 1], vz = P[c + 2] - P[a + 2];
      var nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      var len = Math.sqrt(nx * nx + ny * ny + nz * nz) || 1, light = 0.45 + 0.55 * Math.abs(nz / len);
      ctx.beginPath();
      ctx.moveTo(cx + scale * P[a], cy - scale * P[a + 1]);
      ctx.lineTo(cx + scale * P[b], cy - scale * P[b + 1]);
      ctx.lineTo(cx + scale * P[c], cy - scale * P[c + 1]);
      ctx.closePath();
      if (gel) {
        var v = f ? (f.values[I[k]] + f.values[I[k + 1]] + f.values[I[k + 2]]) / 3 : 0;
        ctx.globalAlpha = 1.0;
        ctx.fillStyle = shade(f ? colour((v - f.min) / span) : "#6fa8dc", light);
        ctx.strokeStyle = ctx.fillStyle; ctx.lineWidth = 0.5; ctx.stroke();
      } else {
        ctx.globalAlpha = 0.28; ctx.fillStyle = shade("#b0b0b0", light);
      }
      ctx.fill();
    }
    ctx.globalAlpha = 1.0;
    // the colour bar
    if (f) {
      var x0 = w - barW + 20, y0 = 40, bh = h - 120;
      for (var i = 0; i < bh; i++) { ctx.fillStyle = colour(1 - i / bh); ctx.fillRect(x0, y0 + i, 16, 1); }
      ctx.fillStyle = "#000"; ctx.font = "12px sans-serif"; ctx.textAlign = "left";
      ctx.fillText(f.max.toPrecision(3), x0 + 20, y0 + 8); ctx.fillText(f.min.toPrecision(3), x0 + 20, y0 + bh);
    }
    // the scale bar: the longest 1, 2 or 5 times a power of ten within a fifth of the width
    var limit = 0.2 * (w - barW) / scale, p = Math.pow(10, Math.floor(Math.log10(limit))), L = p;
    [1, 2, 5].forEach(function (m) { if (m * p <= limit) L = m * p; });
    ctx.fillStyle = "#000"; ctx.fillRect(20, h - 30, L * scale, 4);
    ctx.font = "13px sans-serif"; ctx.textAlign = "left";
    ctx.fillText(+L.toPrecision(3) + " " + data.length_unit, 20, h - 38);
    canvas.setAttribute("data-drawn-triangles", String(order.length));
  }
  var select = document.getElementById("view3d-field");
  fields.forEach(function (f, i) {
    var o = document.createElement("option"); o.value = String(i); o.textContent = f.label; select.appendChild(o);
  });
  select.addEventListener("change", function () { current = +select.value; draw(); });
  document.getElementById("view3d-reset").addEventListener("click", function () {
    yaw = 0.6; pitch = -0.5; zoom = 1.0; draw();
  });
  var dragging = null;
  canvas.addEventListener("pointerdown", function (e) {
    dragging = [e.clientX, e.clientY];
    try { canvas.setPointerCapture(e.pointerId); } catch (err) { /* a synthetic event has no pointer */ }
  });
  canvas.addEventListener("pointerup", function () { dragging = null; });
  canvas.addEventListener("pointermove", function (e) {
    if (!dragging) return;
    yaw += 0.01 * (e.clientX - dragging[0]); pitch += 0.01 * (e.clientY - dragging[1]);
    dragging = [e.clientX, e.clientY]; draw();
  });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault(); zoom *= Math.exp(-0.001 * e.deltaY); draw();
  }, {passive: false});
  draw();
})();
"""


# ---------------------------------------------------------------------------------------
# pieces of the page
# ---------------------------------------------------------------------------------------
def _esc(value):
    return html.escape(str(value), quote=True)


def _number(value, key=None, digits=4):
    """A number as the page shows it, with its exact value in ``data-value`` (and its
    summary key in ``data-key``) so that a reader, or a test, can compare it with
    ``summary.json``."""
    if value is None:
        return '<span class="num">n/a</span>'
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return _esc(value)
    v = float(value)
    if isinstance(value, (int, np.integer)):
        text = str(int(value))
    elif v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
        text = f"{v:.{digits - 1}e}"
    else:
        text = f"{v:.{digits}g}"
    attrs = f' data-value="{v!r}"' + (f' data-key="{_esc(key)}"' if key else "")
    return f'<span class="num"{attrs}>{text}</span>'


def _rows(pairs):
    return "".join(f"<tr><th>{_esc(k)}</th><td>{v}</td></tr>" for k, v in pairs)


def _answer(summary):
    c, err = summary.get("c"), summary.get("c_error")
    if c is None:
        return '<p class="answer">c = n/a (no confined state)</p>'
    bar = f" &plusmn; {_number(err, 'c_error')}" if err is not None else " (no error bar)"
    method = (summary.get("mesh_error") or {}).get("method")
    how = f' <span class="note">(error bar: {_esc(method)})</span>' if err is not None and method else ""
    return f'<p class="answer">swelling suppression c = {_number(c, "c")} %{bar}{how}</p>'


def _status(summary):
    converged = summary.get("converged")
    if converged is None:
        return ""
    if converged:
        return '<p class="ok">converged: every solve met its tolerance</p>'
    reasons = "; ".join(f"{k}: {v}" for k, v in (summary.get("not_converged") or {}).items())
    return f'<p class="bad">NOT CONVERGED ({_esc(reasons)})</p>'


def _case_table(summary):
    p = summary.get("parameters") or {}
    tethered = p.get("bead_stiffness")
    beads = "fixed" if tethered is None else f"tethered, K = {tethered:g}"
    pairs = [("beads N_b", _number(p.get("beads"), "parameters.beads")),
             ("bead radius R_b", _number(p.get("bead_radius"), "parameters.bead_radius")),
             ("beads are", _esc(beads)),
             ("swelling ratio r_sw", _number(p.get("swelling_ratio"), "parameters.swelling_ratio")),
             ("gel radius (the length unit L)", _number(p.get("gel_radius"), "parameters.gel_radius")),
             ("protocol", _esc((summary.get("protocol") or {}).get("name", p.get("protocol", "n/a"))))]
    pairs += [(name, _number(summary.get(name), name)) for name in ("V_i", "V_free", "V_conf")
              if name in summary]
    return f"<table>{_rows(pairs)}</table>"


def _solver_table(summary):
    stages = summary.get("solver") or {}
    if not stages:
        return "<p>no solver stages recorded</p>"
    cols = ("method", "converged", "iterations", "criterion", "force", "relative_force", "constraint_violation",
            "active_contacts", "seconds")
    head = "".join(f"<th>{c}</th>" for c in ("stage",) + cols)
    body = ""
    for name, st in stages.items():
        cells = "".join(f"<td>{_number(st.get(c), f'solver.{name}.{c}') if c not in ('method', 'criterion', 'converged') else _esc(st.get(c))}</td>"
                        for c in cols)
        body += f"<tr><td>{_esc(name)}</td>{cells}</tr>"
    residual = summary.get("solver_residual")
    line = f"<p>solver residual (last solve's projected force over its scale): {_number(residual, 'solver_residual')}</p>"
    return f"{line}<table><tr>{head}</tr>{body}</table>"


def _flat_table(data, prefix):
    if not data:
        return "<p>not recorded</p>"
    return "<table>" + _rows((k, _number(v, f"{prefix}.{k}")) for k, v in data.items()
                             if not isinstance(v, (dict, list))) + "</table>"


def _figures_html(figures):
    parts = []
    for path in figures:
        path = Path(path)
        if path.suffix.lower() != ".png":
            raise ParameterError(f"a report embeds PNG figures: {str(path)!r} is not one; give the .png files")
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        parts.append(f'<figure><img alt="{_esc(path.name)}" src="data:image/png;base64,{data}">'
                     f"<figcaption>{_esc(path.name)}</figcaption></figure>")
    return "".join(parts) or "<p>no figures written</p>"


def read_histories(out_dir):
    """The per-iteration histories of a run's solves from its ``history_<stage>.csv`` files:
    ``{stage: {column: ndarray}}`` (none: an empty dict)."""
    out = {}
    for path in sorted(Path(out_dir).glob("history_*.csv")):
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if len(rows) < 2:
            continue
        columns = np.array(rows[1:], dtype=float).T
        out[path.stem[len("history_"):]] = dict(zip(rows[0], columns))
    return out


def _history_svg(histories):
    """The convergence of each solve: the projected force (the KKT residual the solver
    stops on) per iteration, log scale, and the energy; an inline SVG string."""
    from matplotlib.backends.backend_svg import FigureCanvasSVG
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 3.4), layout="constrained")
    FigureCanvasSVG(fig)
    force_ax, energy_ax = fig.subplots(1, 2)
    for name, h in histories.items():
        it = h.get("iteration", np.arange(len(h.get("energy", []))))
        if "projected_force" in h:
            force = np.asarray(h["projected_force"], dtype=float)
            good = force > 0
            force_ax.semilogy(np.asarray(it)[good], force[good], marker=".", markersize=3, label=name)
        if "energy" in h:
            energy_ax.plot(it, h["energy"], marker=".", markersize=3, label=name)
    force_ax.set_xlabel("iteration")
    force_ax.set_ylabel("projected force (k_B T L^2 / nu_s)")
    force_ax.set_title("residual of each solve")
    energy_ax.set_xlabel("iteration")
    energy_ax.set_ylabel("energy (k_B T L^3 / nu_s)")
    energy_ax.set_title("energy of each solve")
    for ax in (force_ax, energy_ax):
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize="small")
    buf = io.StringIO()
    fig.savefig(buf, format="svg")
    svg = buf.getvalue()
    return svg[svg.index("<svg"):]  # no XML prologue inside HTML


def _b64(array, dtype):
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _colormap(name="viridis", n=64):
    import matplotlib

    cmap = matplotlib.colormaps[name]
    return [matplotlib.colors.to_hex(cmap(x)) for x in np.linspace(0.0, 1.0, n)]


def _viewer_data(vertices, triangles, fields, bead_centers, bead_radius, length_unit):
    V = np.asarray(vertices, dtype=float)
    T = np.asarray(triangles)
    if V.ndim != 2 or V.shape[1] != 3:
        raise ParameterError(f"gel_vertices must be (n, 3), got shape {V.shape}")
    if T.ndim != 2 or T.shape[1] != 3 or T.size == 0 or T.min() < 0 or T.max() >= len(V):
        raise ParameterError(f"gel_triangles must be (m, 3) indices into the {len(V)} gel vertices, "
                             f"got shape {T.shape}")
    encoded = []
    for name, (values, label) in (fields or {}).items():
        v = np.asarray(values, dtype=float).ravel()
        if v.shape != (len(V),):
            raise ParameterError(f"the field {name!r} must have one value per gel vertex ({len(V)}), got {v.size}")
        finite = v[np.isfinite(v)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        encoded.append({"name": name, "label": label, "min": lo, "max": hi,
                        "values": _b64(np.nan_to_num(v, nan=lo), np.float32)})
    C = np.zeros((0, 3)) if bead_centers is None else np.atleast_2d(np.asarray(bead_centers, dtype=float))
    if C.size and bead_radius is None:
        raise ParameterError("bead_radius is needed to draw the beads")
    points = np.concatenate([V, C]) if C.size else V
    lo, hi = points.min(axis=0), points.max(axis=0)
    if C.size:
        lo, hi = np.minimum(lo, (C - bead_radius).min(axis=0)), np.maximum(hi, (C + bead_radius).max(axis=0))
    centre = 0.5 * (lo + hi)
    return {"vertices": _b64(V, np.float32), "triangles": _b64(T, np.uint32), "fields": encoded,
            "beads": {"centers": C.tolist(), "radius": float(bead_radius or 0.0)},
            "center": centre.tolist(), "extent": float(0.5 * np.linalg.norm(hi - lo)) or 1.0,
            "colormap": _colormap(), "length_unit": length_unit}


def _viewer_html(data):
    payload = json.dumps(data).replace("</", "<\\/")  # nothing in the data closes the script
    return (f'<div class="controls">colour by <select id="view3d-field"></select> '
            f'<button id="view3d-reset" type="button">reset view</button> '
            f'<span class="note">drag to rotate, wheel to zoom; beads translucent grey; lengths in '
            f'{_esc(data["length_unit"])}, the unit of the gel\'s reference radius</span></div>'
            f'<canvas id="view3d" width="760" height="560"></canvas>'
            f'<script type="application/json" id="view3d-data">{payload}</script>'
            f"<script>{VIEWER_JS}</script>")


# ---------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------
def write_report(out_dir, summary, figures=None, histories=None, gel_vertices=None, gel_triangles=None,
                 gel_fields=None, bead_centers=None, bead_radius=None, *, title=None, length_unit="L",
                 name=REPORT_NAME):
    """Write ``report.html`` into ``out_dir``; returns its path.

    Parameters
    ----------
    out_dir : str or Path
        The run's output directory (made if missing).
    summary : dict
        The run's summary, as written to ``summary.json``
        (:meth:`~.results.ConfinementResult.summary`): ``c``, ``c_error``, ``mesh_error``,
        ``solver`` (each stage), ``solver_residual``, ``mesh``, ``timings``, ``parameters``,
        ``converged``... whatever of these it has is shown.
    figures : list of paths, optional
        The PNG files to embed (default: every ``*.png`` in ``out_dir``, sorted).
    histories : dict, optional
        ``{stage: {"iteration", "energy", "projected_force", ...: array}}`` (the columns of
        the history CSVs); default: read from ``out_dir``'s ``history_*.csv``
        (:func:`read_histories`).
    gel_vertices, gel_triangles : array_like (n, 3), (m, 3), optional
        The confined gel's boundary surface, for the 3D view (none without them).
    gel_fields : dict, optional
        ``{name: (values (n,), label with unit)}``: what the 3D view can colour the surface
        by (e.g. ``tr CG`` per vertex and the contact pressure).
    bead_centers : array_like (N_b, 3), optional
    bead_radius : float, optional
    title : str, optional
        The page's heading (default: from the summary's parameters).
    length_unit : str
        The name of the length unit (the unit of the gel's reference radius).

    Returns
    -------
    Path
    """
    if not isinstance(summary, dict):
        raise ParameterError(f"summary must be the run's summary dict (as in summary.json), got {type(summary).__name__}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if figures is None:
        figures = sorted(out.glob("*.png"))
    if histories is None:
        histories = read_histories(out)
    p = summary.get("parameters") or {}
    if title is None:
        kind = "fixed" if p.get("bead_stiffness") is None else "tethered"
        title = (f"Confined hydrogel: {p['beads']} {kind} beads, R_b = {p.get('bead_radius'):g}, "
                 f"r_sw = {p.get('swelling_ratio'):g}" if "beads" in p else "Hydrogel run")
    state = "confined gel" if summary.get("c") is not None or "V_conf" in summary else "gel"
    sections = [f"<h1>{_esc(title)}</h1>", _answer(summary), _status(summary),
                "<h2>Case</h2>", _case_table(summary),
                "<h2>Solver</h2>", _solver_table(summary),
                "<h2>Mesh</h2>", _flat_table(summary.get("mesh"), "mesh"),
                "<h2>Timings (wall seconds)</h2>", _flat_table(summary.get("timings"), "timings"),
                "<h2>Convergence history</h2>",
                _history_svg(histories) if histories else "<p>no history recorded (the run wrote no history CSV)</p>",
                f"<h2>3D view of the {state}{' and its beads' if bead_centers is not None else ''}</h2>"]
    if gel_vertices is not None and gel_triangles is not None:
        sections.append(_viewer_html(_viewer_data(gel_vertices, gel_triangles, gel_fields, bead_centers,
                                                  bead_radius, length_unit)))
    else:
        sections.append("<p>no surface given</p>")
    sections += ["<h2>Figures</h2>", _figures_html(figures)]
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_esc(title)}</title><style>{_STYLE}</style></head><body>\n"
            + "\n".join(sections)
            + f'\n<p class="note">written {_esc(time.strftime("%Y-%m-%d %H:%M:%S"))}; '
              "self-contained: this file loads nothing from elsewhere.</p></body></html>\n")
    path = out / name
    path.write_text(page, encoding="utf-8")
    return path


def surface_from_directory(out_dir, state="confined"):
    """The gel's surface and its fields from a run's ``<state>_surface.vtu`` (and the
    volume file ``<state>.vtu`` for the strain): ``(vertices, triangles, fields)``, with
    ``fields`` holding ``tr_CG`` (the tetrahedra's ``I1`` averaged to the vertices, weighted
    by volume) and ``contact_pressure`` where the files have them."""
    import meshio

    from ..analysis import figures
    from ..analysis.strain import vertex_average

    out = Path(out_dir)
    if not (out / f"{state}_surface.vtu").is_file():
        raise ParameterError(f"{str(out)!r} has no {state}_surface.vtu: give the directory of a run that wrote its "
                             "meshes (the meshes output)")
    surface = meshio.read(out / f"{state}_surface.vtu")
    vertices, triangles = surface.points, surface.cells_dict["triangle"]
    fields = {}
    volume_path = out / f"{state}.vtu"
    if volume_path.is_file():
        import shapeopt as so

        volume = meshio.read(volume_path)
        I1 = volume.cell_data_dict.get("I1", {}).get("tetra")
        if I1 is not None:
            mesh = so.Mesh(volume.points, volume.cells_dict["tetra"])
            ids = np.asarray(surface.point_data["vertex"], dtype=np.int64)
            fields["tr_CG"] = (vertex_average(mesh, I1)[ids], "tr CG (strain vs the free gel; 3: none)")
    if "contact_pressure" in surface.point_data:
        fields["contact_pressure"] = (surface.point_data["contact_pressure"], figures.PRESSURE_LABEL)
    return vertices, triangles, fields


def write_report_from_directory(out_dir, name=REPORT_NAME):
    """``report.html`` from a finished run's directory alone: ``summary.json``, the surface
    (:func:`surface_from_directory`: the confined state's, or the free state's for a run of
    the free state alone; none if the meshes were not written), the beads (``beads.vtu``),
    the history CSVs and every PNG; returns its path."""
    out = Path(out_dir)
    summary_path = out / "summary.json"
    if not summary_path.is_file():
        raise ParameterError(f"{str(out)!r} has no summary.json: give the directory a run wrote (with the summary output)")
    summary = json.loads(summary_path.read_text())
    vertices = triangles = fields = centers = radius = None
    state = next((s for s in ("confined", "free") if (out / f"{s}_surface.vtu").is_file()), None)
    if state is not None:
        vertices, triangles, fields = surface_from_directory(out, state)
    if (out / "beads.vtu").is_file():
        import meshio

        beads = meshio.read(out / "beads.vtu")
        centers, radius = beads.points, float(beads.point_data["radius"][0])
    return write_report(out, summary, gel_vertices=vertices, gel_triangles=triangles, gel_fields=fields,
                        bead_centers=centers, bead_radius=radius, name=name)


# ---------------------------------------------------------------------------------------
# a sweep's index
# ---------------------------------------------------------------------------------------
def _plain_value(value):
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    return str(value)


def write_sweep_index(out_dir, rows, axes=None, reports=None, *, figures=(), title="Sweep", name=INDEX_NAME):
    """Write a sweep's ``index.html`` into ``out_dir``: one table row per run with its
    parameters (``axes``, the varied ones), its status and ``c`` +- ``c_error``, linking to
    the run's report; returns its path.

    Parameters
    ----------
    out_dir : str or Path
    rows : list of dict
        One per run: the grid values and ``status``, ``c``, ``c_error``, ``hash`` (e.g.
        :attr:`~.sweep_result.GridSweepResult.rows`); a row's ``report`` (a path) is its
        report.
    axes : list of str, optional
        The parameter columns, in order (default: the keys of the first row before
        ``status``).
    reports : dict, optional
        ``{hash: path of the run's report.html}`` (rows without one get no link).  Links are
        written relative to ``out_dir`` when they lie under it.
    figures : list of paths
        PNG files to embed beneath the table (e.g. the sweep's ``sweep.png``).

    Returns
    -------
    Path
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = list(rows)
    if axes is None:
        axes = []
        for key in (rows[0] if rows else {}):
            if key == "status":
                break
            axes.append(key)
    reports = reports or {}
    head = "".join(f"<th>{_esc(a)}</th>" for a in axes) + "<th>status</th><th>c (%)</th><th>c_error</th><th>report</th>"
    body = []
    for i, row in enumerate(rows):
        cells = "".join(f"<td>{_esc(_plain_value(row.get(a)))}</td>" for a in axes)
        link = row.get("report") or reports.get(row.get("hash"))
        if link is not None:
            # relative to the index, so the sweep's folder can be moved or copied whole
            target = Path(os.path.relpath(Path(link).resolve(), out.resolve()))
            link_html = f'<a href="{_esc(target.as_posix())}">report</a>'
        else:
            link_html = "&mdash;"
        status = row.get("status", "n/a")
        if row.get("converged") is False and status == "done":
            status = "not converged"
        cells += (f"<td>{_esc(status)}</td><td>{_number(row.get('c'), f'rows.{i}.c')}</td>"
                  f"<td>{_number(row.get('c_error'), f'rows.{i}.c_error')}</td><td>{link_html}</td>")
        body.append(f"<tr>{cells}</tr>")
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_esc(title)}</title><style>{_STYLE}</style></head><body>\n"
            f"<h1>{_esc(title)}</h1><p>{len(rows)} runs; c is the swelling suppression in percent, c_error its "
            "error bar from the mesh (n/a without an estimate).</p>"
            f"<table><tr>{head}</tr>{''.join(body)}</table>"
            + (f"<h2>Figures</h2>{_figures_html(figures)}" if figures else "") + "</body></html>\n")
    path = out / name
    path.write_text(page, encoding="utf-8")
    return path
