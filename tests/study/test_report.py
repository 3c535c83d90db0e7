"""A run's report.html and a sweep's index.html: self-contained pages, checked as written and
in a real headless browser (Chromium, skipped where it is not installed): no console
errors, the 3D view draws and turns, the numbers are summary.json's."""

import json
import os
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel.study import report
from shapeopt_hydrogel.study.outputs import write_beads, write_csv, write_surface, write_volume

BEADS = np.array([[0.0, 0.0, 1.6], [1.6, 0.0, 0.0], [0.0, -1.6, 0.0]])
BEAD_RADIUS = 0.6


def summary_of(mesh):
    """A summary with the shape of summary.json's (the keys the report reads)."""
    return {
        "parameters": {"beads": 3, "bead_radius": BEAD_RADIUS, "swelling_ratio": 3.0, "bead_stiffness": 1.5,
                       "gel_radius": 1.0, "protocol": "equilibrium"},
        "mesh": {"vertices": mesh.nv, "tetrahedra": int(mesh.count(3)), "edge_length_mean": 0.41234567,
                 "mesh_size": 0.5},
        "V_i": 4.18879, "V_free": 12.566370614359172, "V_conf": 9.87654321, "c": 40.195671325001626,
        "c_error": 7.9771958990117495, "mesh_error": {"method": "coarser-mesh pair", "c_error": 7.9771958990117495},
        "solver_residual": 1.58533548248361e-14,
        "solver": {"free": {"method": "newton", "converged": True, "iterations": 5, "criterion": "gtol",
                            "force": 2.869129503150224e-16, "relative_force": 2.004569220998172e-15,
                            "constraint_violation": 0.0, "active_contacts": 0, "seconds": 0.3892268629933824},
                   "confined": {"method": "newton (barrier, then active set)", "converged": True, "iterations": 66,
                                "criterion": "gtol", "force": 4.565059015590421e-14,
                                "relative_force": 1.58533548248361e-14, "constraint_violation": 7.027711745877241e-14,
                                "active_contacts": 56, "seconds": 9.731133417997626}},
        "converged": True, "not_converged": {}, "protocol": {"name": "equilibrium", "note": None},
        "timings": {"beads": 2.3054485240063514, "free": 0.3892268629933824, "confined": 9.731133417997626,
                    "total": 31.56108633900294},
    }


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A run's directory as the output stage writes it: summary.json, the meshes with the
    strain and contact pressure, the beads, the history CSVs and a figure."""
    out = tmp_path_factory.mktemp("run")
    mesh = so.meshgen.ball(1.0, h=0.5, surface_h=0.5)
    centres = mesh.vertices[mesh.cells(3)].mean(axis=1)
    I1 = 3.0 - 0.5 * np.linalg.norm(centres, axis=1)
    pressure = np.maximum(mesh.vertices[:, 2], 0.0)
    write_volume(out / "confined.vtu", mesh, {"I1": I1, "I3": np.ones_like(I1)}, {"contact_force": 0 * mesh.vertices})
    write_surface(out / "confined_surface.vtu", mesh, {"I1": I1}, {"contact_pressure": pressure})
    write_beads(out / "beads.vtu", BEADS, BEAD_RADIUS)
    for name, n in (("free", 6), ("confined", 40)):
        it = np.arange(n)
        write_csv(out / f"history_{name}.csv", ["iteration", "energy", "projected_force", "constraint_violation",
                                                "active_contacts"],
                  [it, -1.0 - 0.1 * np.log1p(it), 10.0 ** (-0.3 * it), 0 * it, 0 * it])
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    FigureCanvasAgg(fig)
    fig.add_subplot().plot([0, 1], [0, 1])
    fig.savefig(out / "profiles.png")
    summary = summary_of(mesh)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return out


def test_report_is_self_contained_and_complete(run_dir):
    path = report.write_report_from_directory(run_dir)
    assert path == run_dir / "report.html"
    page = path.read_text()
    summary = json.loads((run_dir / "summary.json").read_text())
    # nothing is loaded from elsewhere: no external script, style, image or link
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)""", page)
    assert "<link" not in page and "<script src" not in page and "@import" not in page
    # the figure is embedded whole
    png = (run_dir / "profiles.png").read_bytes()
    import base64

    assert base64.b64encode(png).decode() in page
    assert "<svg" in page and "residual of each solve" in page  # the convergence history
    assert 'id="view3d"' in page and 'id="view3d-data"' in page
    # the answer, its error bar, both stages, the tethered beads
    assert "40.2" in page and "7.977" in page and "tethered, K = 1.5" in page
    keys = {k: float(v) for v, k in re.findall(r'data-value="([^"]+)" data-key="([^"]+)"', page)}
    assert keys["c"] == summary["c"] and keys["c_error"] == summary["c_error"]
    assert keys["solver.confined.relative_force"] == summary["solver"]["confined"]["relative_force"]
    assert keys["timings.total"] == summary["timings"]["total"]


def test_report_refuses_what_it_cannot_show(run_dir, tmp_path):
    summary = json.loads((run_dir / "summary.json").read_text())
    with pytest.raises(so.ParameterError, match="PNG"):
        report.write_report(tmp_path, summary, figures=[run_dir / "summary.json"])
    with pytest.raises(so.ParameterError, match="one value per gel vertex"):
        report.write_report(tmp_path, summary, gel_vertices=np.zeros((4, 3)), gel_triangles=[[0, 1, 2]],
                            gel_fields={"x": (np.zeros(3), "x")})
    with pytest.raises(so.ParameterError, match="summary.json"):
        report.write_report_from_directory(tmp_path / "nowhere")
    # a run without a surface or histories still gets its page
    page = report.write_report(tmp_path, summary, figures=[]).read_text()
    assert "no surface given" in page and "no history recorded" in page


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


#: run first in the page: records errors, then (on load) checks the page and writes the
#: results into <pre id="report-check">
CHECK_SCRIPT = r"""
<script>
window.__errors = [];
window.addEventListener("error", function (e) { window.__errors.push("error: " + e.message); });
(function () {
  var original = console.error;
  console.error = function () {
    window.__errors.push("console.error: " + Array.prototype.join.call(arguments, " "));
    original.apply(console, arguments);
  };
})();
function __pixels(canvas) {
  var d = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data, drawn = 0, hash = 0;
  for (var i = 0; i < d.length; i += 4) {
    if (d[i] < 245 || d[i + 1] < 245 || d[i + 2] < 245) drawn++;
    hash = (hash * 31 + d[i] + 7 * d[i + 1] + 13 * d[i + 2]) % 1000000007;
  }
  return [drawn, hash];
}
window.addEventListener("load", function () {
  var out = {errors: window.__errors};
  try {
    var canvas = document.getElementById("view3d");
    if (canvas) {
      out.size = [canvas.width, canvas.height];
      out.before = __pixels(canvas);
      out.triangles = +canvas.getAttribute("data-drawn-triangles");
      canvas.dispatchEvent(new PointerEvent("pointerdown", {clientX: 100, clientY: 100, pointerId: 1, bubbles: true}));
      canvas.dispatchEvent(new PointerEvent("pointermove", {clientX: 160, clientY: 120, pointerId: 1, bubbles: true}));
      canvas.dispatchEvent(new PointerEvent("pointerup", {clientX: 160, clientY: 120, pointerId: 1, bubbles: true}));
      out.turned = __pixels(canvas);
      canvas.dispatchEvent(new WheelEvent("wheel", {deltaY: -400, bubbles: true, cancelable: true}));
      out.zoomed = __pixels(canvas);
      var select = document.getElementById("view3d-field");
      out.fields = Array.from(select.options).map(function (o) { return o.textContent; });
      select.value = "1"; select.dispatchEvent(new Event("change"));
      out.recoloured = __pixels(canvas);
    }
    out.numbers = Array.from(document.querySelectorAll("[data-key]")).map(function (e) {
      return [e.getAttribute("data-key"), e.getAttribute("data-value"), e.textContent]; });
    out.images = Array.from(document.images).map(function (i) { return [i.alt, i.naturalWidth]; });
    out.svg = document.querySelectorAll("svg").length;
    out.links = Array.from(document.querySelectorAll("a")).map(function (a) { return a.getAttribute("href"); });
    out.rows = document.querySelectorAll("tr").length;
    out.resources = performance.getEntriesByType("resource").map(function (r) { return r.name; })
      .filter(function (n) { return n.slice(0, 5) !== "data:"; });
  } catch (err) { out.errors.push("check: " + err); }
  var pre = document.createElement("pre");
  pre.id = "report-check";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>
"""


def run_in_chromium(page_path):
    """Load a copy of ``page_path`` (with :data:`CHECK_SCRIPT` first in its head) in headless
    Chromium and return the checks' results."""
    browser = _chromium()
    if browser is None:
        pytest.skip("no Chromium installed (apt-get install -y chromium): the page is not checked in a browser")
    checked = page_path.with_name(f"checked_{page_path.name}")
    checked.write_text(page_path.read_text().replace("<head>", "<head>" + CHECK_SCRIPT, 1))
    with tempfile.TemporaryDirectory() as profile:
        args = [browser, "--headless", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                f"--user-data-dir={profile}", "--virtual-time-budget=5000", "--dump-dom", checked.as_uri()]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            args.insert(1, "--no-sandbox")  # Chromium refuses to run as root inside its sandbox
        done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    found = re.search(r'<pre id="report-check">(.*?)</pre>', done.stdout, re.S)
    assert found, f"the page's checks did not run; chromium said: {done.stderr[-2000:]}"
    import html

    return json.loads(html.unescape(found.group(1)))


def _resolve(summary, key):
    value = summary
    for part in key.split("."):
        value = value[int(part)] if isinstance(value, list) else value[part]
    return value


def test_report_in_a_browser(run_dir):
    path = report.write_report_from_directory(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    got = run_in_chromium(path)
    assert got["errors"] == []
    assert got["resources"] == []  # nothing fetched: the page works offline
    # the 3D view drew the gel and the beads, and redraws when turned, zoomed, recoloured
    drawn, first = got["before"]
    assert got["triangles"] > 100 and drawn > 0.05 * got["size"][0] * got["size"][1]
    assert len({first, got["turned"][1], got["zoomed"][1], got["recoloured"][1]}) == 4
    assert got["zoomed"][0] > got["turned"][0]  # zoomed in: more of the canvas covered
    assert got["fields"][0].startswith("tr CG") and got["fields"][1].startswith("contact pressure")
    # every figure is shown, and the convergence history
    assert got["images"] == [["profiles.png", 300]] and got["svg"] >= 1
    # the numbers on the page are summary.json's
    numbers = {key: (float(value), text) for key, value, text in got["numbers"]}
    for key in ("c", "c_error", "solver_residual", "V_conf", "mesh.vertices", "timings.total",
                "solver.confined.iterations", "solver.confined.relative_force", "solver.free.force"):
        assert numbers[key][0] == _resolve(summary, key), key
    for key, (value, text) in numbers.items():
        assert value == _resolve(summary, key), key
        assert abs(float(text) - value) <= 1e-3 * abs(value) + 1e-300, (key, text)


def test_sweep_index_in_a_browser(run_dir, tmp_path):
    sweep = tmp_path / "sweep"
    runs = sweep / "runs"
    rows = []
    for i, (beads, c, err) in enumerate(((6, 40.19, 7.98), (10, 55.5, None), (20, None, None))):
        run = runs / f"case{i}"
        shutil.copytree(run_dir, run)
        report.write_report_from_directory(run)
        rows.append({"beads": beads, "bead_radius": 0.7, "status": "failed" if c is None else "done", "c": c,
                     "c_error": err, "converged": c is not None, "hash": f"h{i}"})
    reports = {"h0": runs / "case0" / "report.html", "h1": runs / "case1" / "report.html"}
    path = report.write_sweep_index(sweep, rows, axes=["beads", "bead_radius"], reports=reports, title="c vs N_b",
                                    figures=[run_dir / "profiles.png"])
    page = path.read_text()

    class Table(HTMLParser):
        def __init__(self):
            super().__init__()
            self.rows, self.links = [], []

        def handle_starttag(self, tag, attrs):
            if tag == "tr":
                self.rows.append([])
            if tag == "a":
                self.links.append(dict(attrs)["href"])

        def handle_data(self, data):
            if self.rows and data.strip():
                self.rows[-1].append(data.strip())

    table = Table()
    table.feed(page)
    assert table.rows[0] == ["beads", "bead_radius", "status", "c (%)", "c_error", "report"]
    assert table.rows[1] == ["6", "0.7", "done", "40.19", "7.98", "report"]
    assert table.rows[2][:5] == ["10", "0.7", "done", "55.5", "n/a"]
    assert table.rows[3][:3] == ["20", "0.7", "failed"]
    assert table.links == ["runs/case0/report.html", "runs/case1/report.html"]
    assert all((sweep / link).is_file() for link in table.links)
    got = run_in_chromium(path)
    assert got["errors"] == [] and got["resources"] == []
    assert got["links"] == table.links and got["rows"] == 4 and got["images"] == [["profiles.png", 300]]
    numbers = {key: float(value) for key, value, _ in got["numbers"]}
    assert numbers == {"rows.0.c": 40.19, "rows.0.c_error": 7.98, "rows.1.c": 55.5}


def test_the_browser_check_sees_errors(tmp_path):
    """The harness itself: a page whose script fails is reported, not passed."""
    page = tmp_path / "broken.html"
    page.write_text('<!DOCTYPE html><html><head><meta charset="utf-8"></head><body>'
                    '<script>console.error("drawn wrong"); undefinedFunction();</script></body></html>')
    got = run_in_chromium(page)
    assert got["errors"][0] == "console.error: drawn wrong"
    assert "undefinedFunction" in got["errors"][1]
