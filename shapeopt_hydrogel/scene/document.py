"""A scene file as a document: its parsed data, its text and path, and errors that name
the key and its line."""

import re
import sys
from dataclasses import dataclass
from pathlib import Path

from shapeopt.errors import ParameterError

__all__ = ["SceneError", "Scene", "line_of", "key_text", "toml_module"]


class SceneError(ParameterError):
    """A scene file that cannot be run; the message names the file, line and key."""


def line_of(text, path):
    """The line (1-based) of the key ``path`` (e.g. ``("gel", "region", 1, "where")``) in the
    TOML ``text``, or of its nearest enclosing key/table found; ``None`` if none is."""
    found = {}
    counts = {}
    header = ()
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        m = re.match(r"^\[\[\s*([A-Za-z0-9_.\- ]+?)\s*\]\]", line) or re.match(r"^\[\s*([A-Za-z0-9_.\- ]+?)\s*\]", line)
        if m:
            names = [n.strip() for n in m.group(1).split(".")]
            resolved = []
            for i, n in enumerate(names):
                resolved.append(n)
                key = tuple(names[:i + 1])
                if key in counts and i < len(names) - 1:
                    resolved.append(counts[key])
            if line.startswith("[["):
                key = tuple(names)
                counts[key] = counts.get(key, -1) + 1
                resolved.append(counts[key])
            header = tuple(resolved)
            found.setdefault(header, lineno)
            if line.startswith("[[") and header[:-1] not in found:
                found[header[:-1]] = lineno
            continue
        m = re.match(r"^([A-Za-z0-9_\-]+)\s*=", line)
        if m:
            key = header + (m.group(1),)
            found.setdefault(key, lineno)
            rest = line[m.end():]
            for sub in re.finditer(r"([A-Za-z0-9_\-]+)\s*=", rest):  # inline-table keys
                found.setdefault(key + (sub.group(1),), lineno)
    path = tuple(path)
    for n in range(len(path), 0, -1):
        if path[:n] in found:
            return found[path[:n]]
    return None


def key_text(path):
    """A key path as a scene file's reader writes it: ``("wall", 0, "offset")`` ->
    ``wall[0].offset``."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out or "(top level)"


@dataclass
class Scene:
    """A validated scene (from :func:`~shapeopt_hydrogel.scene.load_scene` or
    :func:`~shapeopt_hydrogel.scene.parse_scene`).

    Attributes
    ----------
    data : dict
        The parsed TOML, every key checked.
    path : Path or None
        The scene file (relative mesh paths and the default output directory follow it).
    text : str
        The file's text (for line numbers in later errors).
    """

    data: dict
    path: Path | None = None
    text: str = ""

    @property
    def name(self):
        return self.data.get("name") or (self.path.stem if self.path else "scene")

    def error(self, key_path, message):
        """A :class:`SceneError` for the key at ``key_path``, with its line."""
        line = line_of(self.text, key_path)
        where = f"{self.path or '<scene>'}" + (f":{line}" if line else "")
        return SceneError(f"{where}: {key_text(key_path)}: {message}")

    def file_error(self, message):
        """A :class:`SceneError` about the scene as a whole (no one key is at fault)."""
        return SceneError(f"{self.path or '<scene>'}: {message}")

    def get(self, *path, default=None):
        """The value at the key ``path`` (e.g. ``get("output", "write")``), or ``default``."""
        d = self.data
        for p in path:
            try:
                d = d[p]
            except (KeyError, IndexError, TypeError):
                return default
        return d


def toml_module():
    """The TOML reader: ``tomllib`` (``tomli`` before Python 3.11)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib
    return tomllib
