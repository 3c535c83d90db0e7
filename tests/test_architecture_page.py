"""The tree of docs/architecture.md's "What lives where" lists every module of both packages.

How the tree names files (the first ``text`` block after the section's heading):

* a line that names a file starts, after its indentation, with a path: ``name.py`` for a
  module, ``name/`` for a package (the line stands for its ``__init__.py``), or a path with
  folders in it (``mesh/mesh.py``);
* that path is relative to the folder of the nearest line above it that is indented less and
  names a folder; the lines at indentation 0 name the packages themselves (``shapeopt/``,
  ``shapeopt_hydrogel/``), relative to the repository;
* every other line continues the description above it: its first word must not look like such
  a path (end in ``.py`` or ``/``).

The test fails naming every module that the tree leaves out and every listed one that does
not exist.
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "architecture.md"
PACKAGES = ("shapeopt", "shapeopt_hydrogel")
PATH = re.compile(r"^[A-Za-z_][\w.]*(/[A-Za-z_][\w.]*)*(\.py|/)$")


def tree_lines():
    """The lines of the "What lives where" block."""
    text = PAGE.read_text(encoding="utf-8")
    section = text.split("\n## What lives where\n", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"^```text\n(.*?)^```", section, flags=re.M | re.S)
    assert block, 'docs/architecture.md: no ```text block under "## What lives where"'
    return block.group(1).splitlines()


def listed_modules():
    """The module files the tree lists, as paths relative to the repository."""
    listed = set()
    folders = []  # (indentation, folder) of the enclosing folder lines
    for line in tree_lines():
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip(" "))
        first = line.split()[0]
        if not PATH.match(first):
            continue  # a description continued
        while folders and folders[-1][0] >= indent:
            folders.pop()
        parent = folders[-1][1] if folders else ""
        path = parent + first
        if path.endswith("/"):
            folders.append((indent, path))
            listed.add(path + "__init__.py")
        else:
            listed.add(path)
    return listed


def package_modules():
    """Every ``.py`` file of both packages, relative to the repository."""
    return {p.relative_to(ROOT).as_posix() for package in PACKAGES
            for p in (ROOT / package).rglob("*.py") if "__pycache__" not in p.parts}


def test_the_tree_lists_both_packages():
    listed = listed_modules()
    assert {f"{package}/__init__.py" for package in PACKAGES} <= listed
    assert len(listed) > 100


def test_every_module_is_listed():
    missing = sorted(package_modules() - listed_modules())
    assert not missing, ('modules missing from the "What lives where" tree of docs/architecture.md '
                         f"(one line each, see {Path(__file__).name}): {missing}")


def test_every_listed_module_exists():
    gone = sorted(listed_modules() - package_modules())
    assert not gone, f'the "What lives where" tree of docs/architecture.md lists modules that do not exist: {gone}'
