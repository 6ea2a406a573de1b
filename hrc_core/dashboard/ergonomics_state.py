"""The Ergonomics page's own data: the file read, the risks worked out, what was applied.

One :class:`ErgonomicsState` per browser session, kept across reruns and page
changes (widget state is not): the last file read without problems, the last
refused one, the last assessment, and the message of the last apply. A
refused file leaves what was loaded before as it was; the assessment is
worked out again only when the rows or the cycle time change. Nothing here
knows Streamlit.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .. import ergonomics as E
from ..errors import Problem
from ..product import Product, with_ergonomic_risks
from .markdown import md

__all__ = ["ErgonomicsState", "ApplyPreview", "read_upload", "RISKS_FROM", "DEFAULT_CYCLE_TIME"]

RISKS_FROM = "; ergonomic risks from "
"""Joins a product's source and the file its risks came from (the last apply's name replaces any earlier)."""
DEFAULT_CYCLE_TIME = 35.0
"""The thesis's standing fan."""


def read_upload(data: bytes, kind: str, aggregate: str = "median", mirrored: bool = False) -> list:
    """Task rows from an uploaded ``angles`` or ``keypoints`` file; raises ErgonomicsError (or ValueError)."""
    if kind == "angles":
        return E.read_angles_csv(data)
    facing = {"left": 1, "right": -1} if mirrored else E.DEFAULT_FACING
    return E.angles_from_keypoints(E.read_keypoints_csv(data), facing=facing, aggregate=aggregate)


@dataclass(frozen=True)
class ApplyPreview:
    """What applying the risks to a product would do."""

    levels: dict[str, str]
    """Task id -> its level, every task of the file."""
    applicable: dict[str, str]
    """The tasks that are components of the product."""
    not_applied: list[str]
    """The tasks that are not (the file may be for another product)."""
    changes: list[tuple[str, str, str]]
    """(component id, old level, new level) of each component that would change."""


@dataclass
class ErgonomicsState:
    rows: list | None = None
    """The task rows of the last file read without problems (None: none yet)."""
    name: str = ""
    kind: str = ""
    upload_key: tuple | None = None
    """What identifies the file in the uploader and the options it was read with: read once per key."""
    problems: list[Problem] = field(default_factory=list)
    """The last refused file's problems (empty: none refused since)."""
    refused: str = ""
    cycle_time: float = DEFAULT_CYCLE_TIME
    result: object = None
    result_for: tuple | None = None
    assess_problems: list[Problem] = field(default_factory=list)
    applied: tuple[str, str] | None = None
    """(sha256 of the product it made, message) of the last apply."""

    # ---------------------------------------------------------------- the file
    def upload(self, key: tuple, data: bytes, name: str, kind: str, aggregate: str = "median",
               mirrored: bool = False) -> None:
        """Read an uploaded file, once per ``key``; a refused one keeps what was loaded before."""
        if key == self.upload_key:
            return
        self.upload_key = key
        try:
            rows = read_upload(data, kind, aggregate, mirrored)
        except E.ErgonomicsError as exc:
            self.problems, self.refused = exc.problems, name
        except ValueError as exc:   # e.g. a bad option; never a traceback
            self.problems, self.refused = [Problem("", "", str(exc))], name
        else:
            self.rows, self.name, self.kind = rows, name, kind
            self.problems, self.refused = [], ""
            self.result = self.result_for = self.applied = None

    def upload_cleared(self) -> None:
        """The uploader was emptied: forget the refused file, keep the data."""
        if self.upload_key is not None:
            self.upload_key, self.problems, self.refused = None, [], ""

    # ---------------------------------------------------------------- the risks
    def assessment(self):
        """The risks of the loaded rows at the cycle time (None when they cannot be: see ``assess_problems``)."""
        signature = (id(self.rows), self.cycle_time)
        if self.result_for != signature:
            try:
                self.result, self.assess_problems = E.assess(self.rows, self.cycle_time), []
            except E.ErgonomicsError as exc:
                self.result, self.assess_problems = None, exc.problems
            self.result_for = signature
        return self.result

    @property
    def file_stem(self) -> str:
        """The loaded file's name without its extension, for the downloads' names."""
        return self.name.rsplit(".", 1)[0] or "ergonomics"

    # ---------------------------------------------------------------- into the product
    def preview(self, product: Product) -> ApplyPreview:
        """What applying the assessed risks to ``product`` changes; raises ProductError (not expected)."""
        levels = E.task_levels(self.assessment())
        known = set(product.ids)
        applicable = {t: lv for t, lv in levels.items() if t in known}
        _, changes = with_ergonomic_risks(product, applicable)
        return ApplyPreview(levels, applicable, [t for t in levels if t not in known], changes)

    def apply(self, slot, changes: list[tuple[str, str, str]]) -> list[Problem]:
        """Set the changed components' ergonomic_risk in ``slot`` (a ProductSlot); returns the problems.

        On success the product's source names this file and :meth:`applied_message`
        says what changed until another product is opened; on any problem nothing changes.
        """
        name = slot.product.name
        origin = slot.source.rpartition(RISKS_FROM)[0] or slot.source
        problems = slot.set_cells("ergonomic_risk", {cid: new for cid, _, new in changes},
                                  f"{origin}{RISKS_FROM}{self.name}")
        if not problems:
            self.applied = (slot.product.sha256, f"Applied {len(changes)} change(s) to **{md(name)}**: "
                            + ", ".join(f"{md(cid)} {old} → {new}" for cid, old, new in changes[:10])
                            + (f" and {len(changes) - 10} more" if len(changes) > 10 else "")
                            + ". The Product and Plan pages now use these values.")
        return problems

    def applied_message(self, product: Product) -> str | None:
        """The last apply's message while ``product`` is the one it made, else None."""
        if self.applied and self.applied[0] == product.sha256:
            return self.applied[1]
        return None
