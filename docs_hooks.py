"""MkDocs hook: show the docstrings' Sphinx roles (:class:`~hrlkit.X`) as plain code."""

import re

# after Markdown: :class:<code>~hrlkit.core.model.TabularModel</code> → <code>TabularModel</code>
_ROLE = re.compile(r":(?:class|func|meth|data|attr|mod|exc|obj|math):<code>(~?)([^<]*)</code>")


def _code(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    return f"<code>{target.rsplit('.', 1)[-1] if tilde else target}</code>"


def on_page_content(html: str, **kwargs: object) -> str:
    return _ROLE.sub(_code, html)
