"""hrc_core.dashboard.markdown.md: data inside Markdown shows as its characters, never as syntax."""
from __future__ import annotations

import re

import pytest

from hrc_core.dashboard.markdown import md


@pytest.mark.parametrize("text, expected", [
    ("![x](http://example.invalid/a.png)", r"\!\[x\](http:\/\/example.invalid/a.png)"),
    ("[click](javascript:alert(1))", r"\[click\](javascript:alert(1))"),
    ("<img src=x onerror=alert(1)>", r"\<img src=x onerror=alert(1)\>"),
    ("**bold** _it_ ~~gone~~ `code` $x^2$", r"\*\*bold\*\* \_it\_ \~\~gone\~\~ \`code\` \$x^2\$"),
    ("# heading", r"\# heading"), ("- item", r"\- item"), ("+ item", r"\+ item"), ("12. item", r"12\. item"),
    ("see www.example.invalid or me@example.invalid", r"see www\.example.invalid or me\@example.invalid"),
    ("a | b", r"a \| b"), ("&amp;", r"\&amp;"), ("back\\slash", r"back\\slash"),
    ("line\n# two", r"line \# two"),
    # ordinary names read the same
    ("electric_meter", "electric_meter"), ("fan.csv", "fan.csv"), ("run 3 (E50/S30)", "run 3 (E50/S30)"),
    ("case study: Electric meter (35 components, thesis Table 7.7)",
     "case study: Electric meter (35 components, thesis Table 7.7)"),
    (7, "7"),
])
def test_md(text, expected):
    assert md(text) == expected


def test_no_link_or_image_syntax_survives():
    hostile = "![a](http://x.invalid/i.png) [b](https://x.invalid) <https://x.invalid> http://x.invalid"
    out = md(hostile)
    assert not re.search(r"(?<!\\)[\[\]<>!]", out) and "://" not in out
