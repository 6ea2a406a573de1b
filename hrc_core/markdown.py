"""Data shown inside Markdown as plain text.

Streamlit renders ``st.markdown``, ``st.caption``, ``st.info``/``success``/
``warning``/``error``, ``st.toast`` and widget labels as Markdown. A component
name, a file name, a product name or a cell value quoted in a message is
data: ``![x](http://example.invalid/a.png)`` must show as those characters,
not make every viewer's browser load an image. :func:`md` escapes every ASCII
punctuation character with a backslash (CommonMark allows it for all of
them), which also stops bare URLs from becoming links; line breaks become
spaces so data cannot start a heading or a list. Pages wrap every value that
comes from a file, the database or an exception in :func:`md`; text of the
pages' own stays Markdown.
"""
from __future__ import annotations

import re

__all__ = ["md"]

_PUNCTUATION = re.compile(r"([!-/:-@\[-`{-~])")


def md(value) -> str:
    """``value`` as text that Markdown shows literally."""
    return _PUNCTUATION.sub(r"\\\1", " ".join(str(value).splitlines()))
