"""Errors for bad input: every problem found, each naming its row and column."""
from __future__ import annotations

import copyreg
from typing import NamedTuple


class Problem(NamedTuple):
    """One thing wrong with an input file.

    ``id`` is the row's identifier (a component id, a task name) or, where the
    row has none, ``"row N"`` with N counted from 1 after the header; ``""``
    when the problem concerns the whole file. ``column`` is the column's name,
    ``""`` when the problem concerns the whole row or file.
    """

    id: str
    column: str
    message: str

    def __str__(self) -> str:
        where = []
        if self.id:
            plain = self.id.startswith(("row ", "attempt "))
            where.append(self.id if plain else f"row id {self.id!r}")
        if self.column:
            where.append(f"column {self.column!r}")
        return (", ".join(where) + ": " if where else "") + self.message


class InputError(ValueError):
    """Bad input. ``problems`` lists every problem found, not only the first."""

    def __init__(self, problems: list[Problem] | Problem, title: str = "bad input"):
        if isinstance(problems, Problem):
            problems = [problems]
        self.problems: list[Problem] = list(problems)
        self.title = title
        super().__init__(self.report())

    def __reduce__(self):
        """Pickled as its state, not as ``cls(*args)``: ``args`` is the report text, not the problems.

        Rebuilt without calling ``__init__`` (so any subclass, whatever its signature), with ``problems``,
        ``title``, any other attribute and the message (``args``) as they were.
        """
        return copyreg.__newobj__, (type(self),), {**self.__dict__, "args": self.args}

    def report(self, limit: int = 50) -> str:
        """A text for people: the title, then one problem a line."""
        lines = [f"{self.title}: {len(self.problems)} problem(s)"]
        lines += [f"  - {p}" for p in self.problems[:limit]]
        if len(self.problems) > limit:
            lines.append(f"  ... and {len(self.problems) - limit} more")
        return "\n".join(lines)
