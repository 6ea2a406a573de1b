"""A study's output folder: its table of rows, appended as rows finish, and each row's plan.

``DIR/rows.csv`` is the table as it grows: one line per finished row, flushed
and synced to disk before the next, so it is what a resumed study trusts.
A line cut short by a kill (no newline at its end) is dropped on reopening.
``DIR/rows.parquet`` holds the same table, typed; it is rewritten from the
CSV (to a temporary file, then renamed, so it is always a whole file) at most
every ``PARQUET_EVERY`` seconds while the study runs and when it ends.
``DIR/plans/<row_key>.json`` is each row's plan (``hrc-plan`` JSON), written
before its line. ``DIR/study.json`` names the study and its row keys.

One study at a time writes a folder: the writer (``StudyTable(out, lock=True)``, as
:func:`hrc_core.study.run_study` opens it) holds an exclusive lock on ``DIR/.lock`` until it closes,
and a second one is refused with :class:`StudyBusy` (before the lock two studies on one folder lost
and doubled rows: 376 lines for 198 rows). A reader (the page's list) takes no lock and changes
nothing: a last line still being written is left out of what it reads.

pyarrow is imported here only, when the Parquet file is written.
"""
from __future__ import annotations

import csv
import io
import json
import os
import time
from pathlib import Path

from .plan import safe_cell

CSV_NAME, PARQUET_NAME, PLANS_DIR, MANIFEST = "rows.csv", "rows.parquet", "plans", "study.json"
LOCK_NAME = ".lock"
PRODUCTS_DIR = "products"
"""``DIR/products/<sha256>.csv``: each product of the study, so that a row's plan can be reopened."""
PARQUET_EVERY = 5.0
"""Seconds between rewrites of the Parquet file while a study runs."""
TEXT_COLUMNS = ("row_key", "study", "label", "product", "product_sha256", "planner", "preset", "status",
                "worker", "finished_at", "settings.skill", "settings.outcome_model", "settings.objective")
"""Columns read back as text even when empty or numeric-looking."""


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def complete_lines(csv_path: Path) -> bytes:
    """The CSV's bytes up to its last whole line (a line still being written, or cut by a kill, left out);
    b"" when there is no file. What the writer keeps and every reader reads."""
    try:
        data = csv_path.read_bytes()
    except FileNotFoundError:
        return b""
    return data[:data.rfind(b"\n") + 1]


class StudyBusy(OSError):
    """Another study is writing this folder now."""


class StudyTable:
    """The output folder of one study (created if missing); ``lock=True`` for the one study that writes it."""

    def __init__(self, out: str | os.PathLike, lock: bool = False):
        self.dir = Path(out)
        try:
            (self.dir / PLANS_DIR).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OSError(f"cannot create {self.dir}: {exc.strerror or exc}") from None
        self.csv_path = self.dir / CSV_NAME
        self.parquet_path = self.dir / PARQUET_NAME
        self.header: list[str] | None = None
        self._last_parquet = 0.0
        self._dirty = False
        self._lock = self._take_lock() if lock else None
        self._repair(truncate=lock)
        # imported now, not in the middle of a row: an interrupt should not land in an import
        import pandas  # noqa: F401
        import pyarrow.parquet  # noqa: F401

    def _take_lock(self):
        import fcntl
        f = open(self.dir / LOCK_NAME, "a+", encoding="utf-8")
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            raise StudyBusy(f"{self.dir} is being written by another study now: wait for it to finish, or give "
                            "another output folder") from None
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        return f

    def _complete(self) -> bytes:
        return complete_lines(self.csv_path)

    def _repair(self, truncate: bool = True) -> None:
        """Read the header; the writer also drops a last line cut short by a kill."""
        if not self.csv_path.exists():
            return
        data = self._complete()
        if truncate and self.csv_path.stat().st_size != len(data):
            with open(self.csv_path, "r+b") as f:
                f.truncate(len(data))
        if data:
            self.header = next(csv.reader(io.StringIO(data.decode("utf-8"))))
            self._dirty = True  # the Parquet file may lag the CSV after a kill

    def rows(self) -> list[dict]:
        """The finished rows as text, in the order they finished."""
        data = self._complete()
        if not data:
            return []
        return list(csv.DictReader(io.StringIO(data.decode("utf-8"), newline="")))

    def keys(self) -> set[str]:
        return {r["row_key"] for r in self.rows()}

    def write_manifest(self, study, keys: list[str]) -> None:
        doc = {"study": study.name, "planner": study.planner, "products": [n for n, _ in study.products],
               "rows": len(keys), "row_keys": keys}
        _atomic_write(self.dir / MANIFEST, json.dumps(doc, indent=1).encode("utf-8"))

    def save_products(self, products) -> None:
        """Keep a copy of each product's CSV bytes under its sha256."""
        import hashlib
        (self.dir / PRODUCTS_DIR).mkdir(exist_ok=True)
        for _, data in products:
            path = self.dir / PRODUCTS_DIR / f"{hashlib.sha256(data).hexdigest()}.csv"
            if not path.exists():
                _atomic_write(path, data)

    def plan_path(self, key: str) -> Path:
        return self.dir / PLANS_DIR / f"{key}.json"

    def append(self, result) -> None:
        """The row's plan, then its line (synced): a row is in the table once its line is."""
        _atomic_write(self.plan_path(result.key), result.plan_json.encode("utf-8"))
        row = {k: (safe_cell(v.replace("\n", " ")) if isinstance(v, str) else v) for k, v in result.row.items()}
        if self.header is None:
            self.header = list(row)
            self._write_lines([self.header], mode="w")
        missing = [k for k in row if k not in self.header]
        if missing:  # a column this table had not seen: rewrite it whole with the wider header
            old = self.rows()
            self.header = self.header + missing
            buf = io.StringIO()
            w = csv.DictWriter(buf, self.header, lineterminator="\n", restval="")
            w.writeheader()
            w.writerows(old)
            _atomic_write(self.csv_path, buf.getvalue().encode("utf-8"))
        self._write_lines([[row.get(k, "") for k in self.header]], mode="a")
        self._dirty = True
        if time.monotonic() - self._last_parquet >= PARQUET_EVERY:
            self.write_parquet()

    def _write_lines(self, lines, mode: str) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(lines)
        with open(self.csv_path, mode + "b") as f:
            f.write(buf.getvalue().encode("utf-8"))
            f.flush()
            os.fsync(f.fileno())

    def write_parquet(self) -> None:
        """Rewrite the Parquet file from the CSV (whole file, renamed into place)."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        df = read_table(self.dir, prefer_parquet=False)
        sink = io.BytesIO()
        pq.write_table(pa.Table.from_pandas(df, preserve_index=False), sink)
        _atomic_write(self.parquet_path, sink.getvalue())
        self._last_parquet = time.monotonic()
        self._dirty = False

    def close(self) -> None:
        try:
            if self._dirty and self.csv_path.exists() and self._lock is not None:
                self.write_parquet()
        finally:
            if self._lock is not None:
                self._lock.close()              # releases the lock
                self._lock = None


def read_table(out: str | os.PathLike, prefer_parquet: bool = True):
    """The study's rows as a pandas DataFrame (empty when none): the Parquet file when it is
    up to date with the CSV, else the CSV."""
    import pandas as pd
    d = Path(out)
    csv_path, pq_path = d / CSV_NAME, d / PARQUET_NAME
    if not csv_path.exists():
        return pd.DataFrame()
    if prefer_parquet and pq_path.exists() and pq_path.stat().st_mtime >= csv_path.stat().st_mtime:
        return pd.read_parquet(pq_path)
    data = complete_lines(csv_path)                  # a line still being written is left out, as by rows()
    header = next(csv.reader(io.StringIO(data.decode("utf-8"), newline="")), [])
    if not header:
        return pd.DataFrame()
    df = pd.read_csv(io.BytesIO(data), encoding="utf-8", dtype={c: str for c in TEXT_COLUMNS if c in header})
    for c in TEXT_COLUMNS:
        if c in df.columns:
            df[c] = df[c].fillna("")
    return df


def read_plan(out: str | os.PathLike, key: str) -> str:
    """The plan JSON of one row."""
    return (Path(out) / PLANS_DIR / f"{key}.json").read_text(encoding="utf-8")


def read_product_csv(out: str | os.PathLike, sha256: str) -> bytes | None:
    """The CSV bytes of a study's product by its sha256 (None when the folder has no copy)."""
    path = Path(out) / PRODUCTS_DIR / f"{sha256}.csv"
    return path.read_bytes() if path.exists() else None
