"""The documentation site's sources agree with each other: every page is in the nav of
mkdocs.yml, and every image of the gallery and of the getting-started page is one that
docs/gallery.py makes by running an example (the build itself, ``mkdocs build --strict``,
runs in .ci/run)."""

import importlib.util
import re
from pathlib import Path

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
