"""mkdocs hooks of the documentation site (mkdocs.yml ``hooks``).

The docstrings cross-reference with Sphinx roles (``:class:`~shapeopt.Field```), which
mkdocstrings renders as the role's name followed by the target in code: the reader saw raw
``:class:`` markup.  :func:`on_page_content` turns each such role into the target's code
text, the last component for ``~`` targets (as Sphinx shows them).
"""

import re

# a role as mkdocstrings renders it: ``:class:<code>~shapeopt.Field</code>``
_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|mod|data|exc|obj|const):<code>(~?)([^<]+)</code>")


def render_roles(html: str) -> str:
    """``html`` with every rendered Sphinx role replaced by its target in code."""

    def target(match):
        short, name = match.group(1), match.group(2)
        return f"<code>{name.rsplit('.', 1)[-1] if short else name}</code>"

    return _ROLE.sub(target, html)


def on_page_content(html, page, config, files):
    return render_roles(html)
