"""Regenerate the images of docs/gallery.md and docs/getting-started.md by running the examples.

Every image on those pages is written by an example script or by the ``hydrogel`` command,
run here in a scratch directory and copied into ``docs/img/gallery/`` and
``docs/img/getting-started/``.  The documentation build does not run this (it takes a few
minutes); run it after changing an example:

    python docs/gallery.py                 # everything
    python docs/gallery.py thomson droplet # some entries (names below)
    python docs/gallery.py --list
"""

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
IMG = ROOT / "docs" / "img"

#: The files ``hydrogel confine`` writes that docs/getting-started.md shows.
CONFINE_FIGURES = ("render.png", "image.png", "slice_trCG.png", "profiles.png", "forces.png", "contact.png")


def _python(script, *args):
    return [sys.executable, str(EXAMPLES / script), *args]


def _hydrogel(*args):
    return [sys.executable, "-m", "shapeopt_hydrogel.cli", *args]


#: name -> (command taking the output directory, ((file it writes, image in docs/img), ...))
ENTRIES = {
    "thomson": (lambda out: _python("thomson.py", "32", "--out", out), (("thomson.png", "gallery/thomson.png"),)),
    "catenoid": (lambda out: _python("catenoid.py", "--out", out), (("catenoid.png", "gallery/catenoid.png"),)),
    "cube_to_sphere": (lambda out: _python("cube_to_sphere.py", "--out", out),
                       (("cube_to_sphere.png", "gallery/cube_to_sphere.png"),)),
    "droplet": (lambda out: _python("droplet2d.py", "--out", out), (("droplet.png", "gallery/droplet.png"),)),
    "bilayer": (lambda out: _python("bilayer.py", "--out", out), (("bilayer.png", "gallery/bilayer.png"),)),
    "gel_on_wall": (lambda out: _hydrogel("run", str(EXAMPLES / "scenes" / "gel_on_wall.toml"), "--out", out,
                                          "--quiet"),
                    (("render.png", "gallery/gel_on_wall.png"),)),
    "morpho_port": (lambda out: _python("morpho_port.py", "--loops", "50", "--export-every", "50", "--out", out,
                                        "--quiet"),
                    (("final.png", "gallery/morpho_port.png"),)),
    "kinetics": (lambda out: _hydrogel("kinetics", "--quality", "draft", "--beads", "6", "--rtol", "0.2", "--out", out,
                                       "--quiet"),
                 (("kinetics.png", "gallery/kinetics.png"), ("kinetics.gif", "gallery/kinetics.gif"))),
    "confine": (lambda out: _hydrogel("confine", "--out", out, "--quiet"),
                (("render.png", "gallery/gel_in_beads.png"),
                 *((name, f"getting-started/{name}") for name in CONFINE_FIGURES))),
}


def regenerate(names):
    """Run the entries ``names`` and copy their images into docs/img; returns the paths."""
    written = []
    for name in names:
        command, images = ENTRIES[name]
        with tempfile.TemporaryDirectory(prefix=f"gallery-{name}-") as scratch:
            started = time.perf_counter()
            print(f"{name}: {' '.join(command('DIR'))}", flush=True)
            out = Path(scratch) / "out"
            subprocess.run(command(str(out)), check=True, cwd=scratch, stdout=subprocess.DEVNULL)
            for produced, target in images:
                destination = IMG / target
                destination.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(out / produced, destination)
                written.append(destination)
                print(f"  {destination.relative_to(ROOT)}")
            print(f"  {time.perf_counter() - started:.1f} s", flush=True)
    return written


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help=f"entries to run (default all: {', '.join(ENTRIES)})")
    parser.add_argument("--list", action="store_true", help="list the entries and the images they write")
    args = parser.parse_args(argv)
    if args.list:
        for name, (_, images) in ENTRIES.items():
            print(f"{name}: {', '.join(target for _, target in images)}")
        return 0
    unknown = [n for n in args.names if n not in ENTRIES]
    if unknown:
        parser.error(f"unknown entries {unknown}; choose from {', '.join(ENTRIES)}")
    regenerate(args.names or list(ENTRIES))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
