"""MkDocs hook: render the Sphinx roles of the package's docstrings as cross-references.

The docstrings are Google style but write references the Sphinx way (:class:`~a.b.C`,
:func:`f`, :meth:`C.m`, :mod:`a.b`). Markdown renders them as ``:class:<code>~a.b.C</code>``;
this hook turns each into an optional autorefs link (autorefs resolves it after every page is
rendered; a target that is not documented, e.g. ``os.replace``, stays plain code, without a
warning). A name without a dot path is looked up in the module of the API page it appears on.
"""

from __future__ import annotations

import html
import re

ROLE = re.compile(
    r":(?:class|func|meth|mod|attr|data|exc|obj|const):<code>(?P<tilde>~?)(?P<target>[\w.]+)"
    r"(?P<call>\(\))?</code>"
)
PACKAGE = "hybrid_grasp"


def _page_module(src_uri: str) -> str | None:
    """``api/grasp.md`` -> ``hybrid_grasp.grasp``; ``api/index.md`` -> ``hybrid_grasp``."""
    if not src_uri.startswith("api/") or not src_uri.endswith(".md"):
        return None
    stem = src_uri[len("api/"):-len(".md")]
    return PACKAGE if stem == "index" else f"{PACKAGE}.{stem}"


def on_page_content(html_text: str, page, **kwargs) -> str:
    module = _page_module(page.file.src_uri)

    def replace(match: re.Match) -> str:
        target = match["target"]
        shown = target.rsplit(".", 1)[-1] if match["tilde"] else target
        if target.split(".", 1)[0] == PACKAGE or module is None:
            identifier = target
        else:
            identifier = f"{module}.{target}"
        title = f"<code>{html.escape(shown)}{match['call'] or ''}</code>"
        return f'<autoref identifier="{html.escape(identifier)}" optional>{title}</autoref>'

    return ROLE.sub(replace, html_text)
