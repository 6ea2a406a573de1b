"""The words a person reads beside a setting: a label and a help text, held in the field's own metadata.

A settings class marks the fields a person sets (on the Plan page) with ``field(..., metadata=for_people(label,
help))``; :func:`people_words` reads them back, so the page's labels and help texts live beside the fields they
describe and a field a person does not set has none. Nothing here reads source code.
"""
from __future__ import annotations

from dataclasses import fields

LABEL = "label"
HELP = "help"


def for_people(label: str, help: str) -> dict:
    """The metadata of a field a person sets: its label on the page and its help text, in plain words."""
    if not label or not help:
        raise ValueError("a setting a person sets needs a label and a help text")
    return {LABEL: label, HELP: help}


def people_words(*classes) -> tuple[dict[str, str], dict[str, str]]:
    """``(labels, help texts)`` by field name of the fields marked :func:`for_people` in ``classes``
    (dataclasses or their instances), in the classes' field order."""
    labels, helps = {}, {}
    for cls in classes:
        for f in fields(cls):
            if LABEL in f.metadata:
                if f.name in labels:
                    raise ValueError(f"two settings are called {f.name!r}")
                labels[f.name] = f.metadata[LABEL]
                helps[f.name] = f.metadata[HELP]
    return labels, helps
