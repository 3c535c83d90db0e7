"""The documentation site's sources agree with each other: every page is in the nav of
mkdocs.yml, and every image of the gallery and of the getting-started page is one that
docs/gallery.py makes by running an example (the build itself, ``mkdocs build --strict``,
runs in .ci/run)."""

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _gallery_script():
    spec = importlib.util.spec_from_file_location("docs_gallery", DOCS / "gallery.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_page_is_in_the_nav():
    config = (ROOT / "mkdocs.yml").read_text()
    nav = set(re.findall(r":\s*([\w/.-]+\.md)\s*$", config, flags=re.M))
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert pages <= nav, f"pages missing from the nav of mkdocs.yml: {sorted(pages - nav)}"


def test_gallery_images_come_from_the_examples():
    made = {target for _, images in _gallery_script().ENTRIES.values() for _, target in images}
    for page in ("gallery.md", "getting-started.md", "index.md"):
        shown = set(re.findall(r"\]\(img/((?:gallery|getting-started)/[\w.-]+\.png)\)", (DOCS / page).read_text()))
        assert shown <= made, f"{page} shows images no example makes: {sorted(shown - made)}"
        assert all((DOCS / "img" / name).exists() for name in shown)


def _documented_callables(griffe, package):
    """Every function and class of ``package`` griffe finds, with its docstring."""
    seen = set()

    def walk(obj):
        for member in list(obj.members.values()):
            if member.is_alias or member.path in seen:
                continue
            seen.add(member.path)
            if (member.is_function or member.is_class) and member.docstring is not None:
                yield member
            if member.is_module or member.is_class:
                yield from walk(member)

    return walk(griffe.load(package, docstring_parser="numpy", search_paths=[str(ROOT)]))


def test_documented_defaults_equal_the_signatures():
    """The API reference shows each parameter's default from the numpy docstring as griffe
    parses it: a combined entry (``a, b, c, d : float``) gave every name the first one's
    default, and choices in braces give their first value as the default.  Every default
    shown must be the signature's."""
    import logging

    griffe = pytest.importorskip("griffe", reason="griffe comes with the docs extra ('.[test,docs]', as .ci/run "
                                                  "installs); without it the API reference is not built either")
    logging.getLogger("griffe").setLevel(logging.ERROR)
    wrong = []
    for package in ("shapeopt", "shapeopt_hydrogel"):
        for obj in _documented_callables(griffe, package):
            function = obj if obj.is_function else obj.members.get("__init__")
            if function is None or not function.is_function:
                continue
            signature = {p.name: p.default for p in function.parameters}
            for section in obj.docstring.parse("numpy"):
                if section.kind.value != "parameters":
                    continue
                for parameter in section.value:
                    for name in (n.strip() for n in parameter.name.split(",")):
                        shown, actual = (str(v).replace('"', "'") for v in (parameter.default, signature.get(name)))
                        if name in signature and shown != actual:
                            wrong.append(f"{obj.path}({name}): the reference shows {shown}, the signature has {actual}")
    assert not wrong, "\n".join(wrong)


def test_sphinx_roles_in_docstrings_render_as_code():
    spec = importlib.util.spec_from_file_location("docs_hooks", DOCS / "hooks.py")
    hooks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hooks)
    html = ("d may be a :class:<code>~shapeopt.Field</code> on the grade; see :func:<code>shapeopt.read</code> and "
            ":py:meth:<code>~shapeopt.Mesh.copy</code>; a :not-a-role: stays")
    assert hooks.render_roles(html) == ("d may be a <code>Field</code> on the grade; see <code>shapeopt.read</code> "
                                        "and <code>copy</code>; a :not-a-role: stays")
