"""A griffe extension for the documentation site: the docstrings' Sphinx roles as inline code.

The docstrings cross-reference with Sphinx roles (``:class:`~teachable.gp.CandidateSet```,
``:meth:`predict```), which Markdown would show verbatim. This extension rewrites each role to
inline code naming its target (the last component where the target starts with ``~``, as Sphinx
shows it), before mkdocstrings renders the docstring.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:attr|meth|class|func|mod|data|obj|exc|const):`(~?)\.?([^`]+)`")


def inline_code(match: re.Match) -> str:
    """``:role:`target``` -> ```target``` (``~a.b.c`` -> ```c```)."""
    short, target = match.groups()
    return f"`{target.rsplit('.', 1)[-1] if short else target}`"


class SphinxRoles(griffe.Extension):
    """Rewrite the Sphinx roles of every docstring griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(inline_code, obj.docstring.value)
