"""The session's product: :class:`ProductSlot` (the last valid product, the editor's draft, uploads, undo).

A refused upload or an invalid edit never replaces the valid product; each change can be undone
(:class:`Snapshot`, at most :data:`UNDO_DEPTH`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ..csv_dialect import sniff
from ..errors import Problem
from ..product import Product, ProductError, parse_product
from .editor_grid import editor_frame, grid_after_edits, grid_styler, row_problem_notes
from .product_guide import CASE_STUDIES, DATA_DIR
from .product_table import csv_from_table, table_from_csv


@dataclass(frozen=True)
class Snapshot:
    """What :meth:`ProductSlot.undo` puts back: the slot's product, opened file and draft before a change."""

    label: str
    """What the change was, for the button: ``your edit``, ``opening hard_disk_drive``, ..."""
    product: Product | None
    data: bytes
    source: str
    base_table: pd.DataFrame | None
    base_data: bytes
    base_name: str
    base_source: str
    draft_data: bytes
    draft_problems: tuple


UNDO_DEPTH = 30
"""How many changes the Product page can undo, one by one (kept in the session's memory, not over a reload)."""


@dataclass
class ProductSlot:
    """The session's product: the last valid one, the editor's base table, the problems."""

    product: Product | None = None
    data: bytes = b""
    """The valid product's CSV bytes (what is downloaded and stored, sha256 of the plan)."""
    source: str = ""
    base_table: pd.DataFrame | None = None
    """The table of the opened file; replaced only when a product is opened."""
    editor_table: pd.DataFrame | None = None
    """The table the editor widget starts from: the opened file's, or the draft with the user's edits
    when the editor is drawn afresh (after a page change or a reload), so that no edit is lost."""
    editor_version: int = 0
    """Bumped when a product is opened, so the editor's pending edits start afresh."""
    base_data: bytes = b""
    base_name: str = "product"
    base_source: str = ""
    draft_problems: list[Problem] = field(default_factory=list)
    """Problems of the editor's current table (empty when it is the valid product)."""
    draft_data: bytes = b""
    upload_problems: list[Problem] = field(default_factory=list)
    upload_name: str = ""
    upload_data: bytes = b""
    upload_key: object = None
    upload_note: str = ""
    """How the last accepted upload was read, when not plain UTF-8 with commas (e.g. European Excel)."""
    pending_upload: tuple[bytes, str] | None = None
    """A valid upload held back because it would replace an edited draft: (bytes, file name), until the
    person says :meth:`confirm_upload` or :meth:`keep_draft`."""
    history: list[Snapshot] = field(default_factory=list)
    """The changes :meth:`undo` can take back, the last one last (at most :data:`UNDO_DEPTH`)."""

    # ---------------------------------------------------------------- undo
    def _checkpoint(self, label: str) -> None:
        if self.product is None and self.base_table is None:      # nothing yet to go back to
            return
        self.history.append(Snapshot(label, self.product, self.data, self.source, self.base_table, self.base_data,
                                     self.base_name, self.base_source, self.draft_data, tuple(self.draft_problems)))
        del self.history[:-UNDO_DEPTH]

    @property
    def undo_label(self) -> str | None:
        """What :meth:`undo` would take back (None: nothing)."""
        return self.history[-1].label if self.history else None

    def undo(self) -> str | None:
        """Put back the product, the opened file and the draft as they were before the last change (an
        edit, an opened or uploaded file, discarded edits, ergonomic risks applied); the editor starts
        afresh from that draft. Returns what was undone, or None when there is nothing to undo."""
        if not self.history:
            return None
        snap = self.history.pop()
        self.product, self.data, self.source = snap.product, snap.data, snap.source
        self.base_table, self.base_data, self.base_name, self.base_source = (snap.base_table, snap.base_data,
                                                                             snap.base_name, snap.base_source)
        self.draft_data, self.draft_problems = snap.draft_data, list(snap.draft_problems)
        try:
            self.editor_table = table_from_csv(self.draft_data) if self.draft_data else self.base_table
        except ProductError:
            self.editor_table = self.base_table
        self.editor_version += 1
        self.pending_upload = None
        return snap.label

    def open(self, data: bytes, name: str, source: str, label: str | None = None) -> list[Problem]:
        """Validate ``data``; if valid it becomes the product and the editor's base.

        Returns the problems (empty on success). On failure nothing changes. ``label``: what :meth:`undo`
        calls this change (``opening <name>`` by default).
        """
        try:
            product = parse_product(data, name)
            table = table_from_csv(data)
        except ProductError as exc:
            return exc.problems
        self._checkpoint(label or f"opening {name}")
        self.product, self.data, self.source = product, data, source
        self._set_base(table, data, name, source)
        self.draft_problems = []
        return []

    def _set_base(self, table: pd.DataFrame, data: bytes, name: str, source: str) -> None:
        self.base_table, self.base_data, self.base_name, self.base_source = table, data, name, source
        self.editor_table = table
        self.editor_version += 1
        self.draft_data = csv_from_table(table)

    def restart_editor(self) -> None:
        """The editor widget is drawn afresh (its own state is gone): start it from the draft.

        Streamlit forgets a widget's edits when its page is left; the draft
        (``draft_data``) holds them, valid or not, until another product is
        opened.
        """
        try:
            self.editor_table = table_from_csv(self.draft_data) if self.draft_data else self.base_table
        except ProductError:
            self.editor_table = self.base_table

    def editor_grid(self, edits: dict | None):
        """What the editor widget is given, and the name of its problems column.

        The editor's table (:attr:`editor_table`) with a read-only problems column first; when the table as
        edited (``edits``: the widget's recorded edits) has problems, a Styler that writes each row's problems
        in that column, marked. The data is the same whatever the problems (only the Styler changes), so the
        widget keeps its identity and the user's edits. The edited table is checked (:meth:`apply_edits`).
        """
        frame, column = editor_frame(self.editor_table)
        table, kept = grid_after_edits(frame, column, edits)
        notes = row_problem_notes(table, self.apply_edits(table), kept)
        styled = grid_styler(frame, column, notes) if notes else None
        return (frame if styled is None else styled), column

    @property
    def has_edits(self) -> bool:
        """The draft differs from the opened file."""
        return self.base_table is not None and self.draft_data != csv_from_table(self.base_table)

    def reset_edits(self) -> None:
        """Throw the edits away: the editor starts again from the opened file."""
        if self.base_table is None:
            return
        problems = self.open(self.base_data, self.base_name, self.base_source, label="discarding your edits")
        if problems:  # the opened file is a refused upload being fixed: back to its own problems
            self._set_base(self.base_table, self.base_data, self.base_name, self.base_source)
            self.draft_problems = problems

    def set_cells(self, column: str, values: dict[str, str], source: str, label: str | None = None) -> list[Problem]:
        """Set ``column`` of some components ({component id: text}) in the valid product and open it.

        Starts from the valid product's own CSV (``data``), so every other cell
        keeps its text; the result is validated and opened like any file (the
        editor starts from it). Returns the problems; on any, nothing changes.
        """
        if self.product is None:
            return [Problem("", "", "there is no product to change")]
        table = table_from_csv(self.data)
        ids = table["id"].str.strip()
        problems = [Problem(str(cid), "id", "not a component id of this product")
                    for cid in values if str(cid) not in set(ids)]
        if column not in table.columns:
            problems.append(Problem("", column, "the product has no such column"))
        if problems:
            return problems
        for cid, text in values.items():
            table.loc[ids == str(cid), column] = str(text)
        return self.open(csv_from_table(table), self.product.name, source, label=label or f"setting {column}")

    def open_case_study(self, label: str) -> list[Problem]:
        path = DATA_DIR / CASE_STUDIES[label]
        return self.open(path.read_bytes(), path.stem, f"case study: {label}")

    def upload(self, data: bytes, filename: str, key: object = None) -> list[Problem]:
        """A file from the uploader. A refused file leaves the product as it was.

        ``key`` identifies the upload (the uploader's file id): the same file
        seen again on a rerun is not processed twice. A valid file that would
        replace an edited draft is held back (:attr:`pending_upload`) until the
        person confirms (:meth:`confirm_upload`) or keeps the draft
        (:meth:`keep_draft`); nothing changes meanwhile.
        """
        if key is not None and key == self.upload_key:
            return self.upload_problems
        self.upload_key = key
        self.pending_upload = None
        name = Path(filename or "uploaded").stem or "uploaded"
        if not (filename or "").lower().endswith(".csv"):
            problems = [Problem("", "", f"{filename!r} is not a .csv file: save the table as CSV (UTF-8)")]
        else:
            try:
                parse_product(data, name)
                problems = []
            except ProductError as exc:
                problems = exc.problems
            if not problems and self.has_edits:
                self.pending_upload = (data, filename)
                self.upload_problems, self.upload_name, self.upload_data, self.upload_note = [], filename, b"", ""
                return []
            if not problems:
                problems = self.open(data, name, f"upload: {filename}", label=f"uploading {filename}")
        self._uploaded(data, filename, problems)
        return problems

    def _uploaded(self, data: bytes, filename: str, problems: list[Problem]) -> None:
        self.upload_problems, self.upload_name = problems, filename
        self.upload_data = data if problems else b""
        try:
            self.upload_note = "" if problems else sniff(data).note
        except UnicodeDecodeError:
            self.upload_note = ""

    def confirm_upload(self) -> list[Problem]:
        """Open the held-back upload, replacing the edited draft (which :meth:`undo` can bring back)."""
        if self.pending_upload is None:
            return []
        data, filename = self.pending_upload
        self.pending_upload = None
        name = Path(filename or "uploaded").stem or "uploaded"
        problems = self.open(data, name, f"upload: {filename}", label=f"uploading {filename}")
        self._uploaded(data, filename, problems)
        return problems

    def keep_draft(self) -> None:
        """Drop the held-back upload: the edited draft stays."""
        self.pending_upload = None

    def clear_upload(self) -> None:
        """The uploader was emptied: forget the refused file, its message and a held-back upload."""
        self.upload_key, self.upload_problems, self.upload_name, self.upload_data = None, [], "", b""
        self.upload_note = ""
        self.pending_upload = None

    def edit_refused_upload(self) -> bool:
        """Open the refused upload in the editor to fix it there (the valid product stays).

        Returns False when the file is not a readable table at all.
        """
        try:
            table = table_from_csv(self.upload_data)
        except ProductError:
            return False
        name = Path(self.upload_name).stem or "uploaded"
        self._checkpoint(f"opening the refused {self.upload_name}")
        self._set_base(table, self.upload_data, name, f"upload: {self.upload_name}")
        try:
            parse_product(self.upload_data, name)
            self.draft_problems = []
        except ProductError as exc:
            self.draft_problems = exc.problems
        self.upload_problems, self.upload_data = [], b""
        return True

    def apply_edits(self, table: pd.DataFrame) -> list[Problem]:
        """Validate the editor's table; when valid it becomes the product.

        An unchanged table keeps the opened file's bytes (and so its sha256);
        an invalid one keeps the last valid product and lists the problems.
        """
        data = csv_from_table(table)
        if data == self.draft_data:
            return self.draft_problems
        self._checkpoint("your edit")
        self.draft_data = data
        unchanged = self.base_table is not None and data == csv_from_table(self.base_table)
        source_bytes = self.base_data if unchanged else data
        try:
            product = parse_product(source_bytes, self.base_name)
        except ProductError as exc:
            self.draft_problems = exc.problems
            return exc.problems
        self.product, self.data = product, source_bytes
        self.source = self.base_source if unchanged else f"edited ({self.base_source})"
        self.draft_problems = []
        return []
