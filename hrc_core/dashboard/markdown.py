"""Data shown inside Markdown as plain text.

Streamlit renders ``st.markdown``, ``st.caption``, ``st.info``/``success``/
``warning``/``error``, ``st.toast`` and widget labels as Markdown. A component
name, a file name, a product name or a cell value quoted in a message is
data: ``![x](http://example.invalid/a.png)`` must show as those characters,
not make every viewer's browser load an image. :func:`md` backslash-escapes
what Markdown (CommonMark with GitHub's extensions, as Streamlit renders it)
would read as syntax, and nothing else, so ordinary names read the same in
the page's source:

* always: ``\\ ` * [ ] < > ! ~ $ | # { } &`` (links, images, emphasis, code,
  HTML, strikethrough, LaTeX, tables, headings, entities);
* ``_`` unless it stands between two letters or digits (``electric_meter``
  cannot start emphasis);
* what would become a link by itself: ``://``, ``www.`` and ``@``;
* at the start of the value, what would start a list (``-``, ``+``, ``1.``).

Line breaks become spaces, so data cannot start a block of its own. Pages
wrap every value that comes from a file, the database or an exception in
:func:`md`; the pages' own text stays Markdown.
"""
from __future__ import annotations

import re

__all__ = ["md"]

_ALWAYS = re.compile(r"([\\`*\[\]<>!~$|#{}&])")
_UNDERSCORE = re.compile(r"(?<![0-9A-Za-z])_|_(?![0-9A-Za-z])")
_LINKS = ((re.compile(r"://"), r":\\/\\/"), (re.compile(r"(?i)\b(www)\."), r"\1\\."), (re.compile("@"), r"\\@"))
_LIST_START = re.compile(r"^(\s*)([-+]|\d+(?=[.)]))")


def md(value) -> str:
    """``value`` as text that Markdown shows literally."""
    s = " ".join(str(value).splitlines())
    s = _ALWAYS.sub(r"\\\1", s)
    s = _UNDERSCORE.sub(r"\\_", s)
    for pattern, repl in _LINKS:
        s = pattern.sub(repl, s)
    m = _LIST_START.match(s)
    if m:
        lead, mark = m.groups()
        s = lead + (("\\" + mark) if mark in "-+" else mark + "\\") + s[m.end():]
    return s
