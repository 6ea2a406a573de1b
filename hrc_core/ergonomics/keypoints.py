"""Keypoints seen by three cameras to joint angles (eq. 6.1): the keypoint CSV, frames, tasks.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Mapping, Sequence

import numpy as np

from hrc_core.errors import Problem

from .names import PARTS, SIDES, ErgonomicsError
from .reading import (KEYPOINTS_MAX_BYTES, KEYPOINTS_MAX_ROWS, MAX_TASK_NAME, _missing_columns,
                      _read_numbers, _table, _task_name)
from .records import PartInput, TaskRow


VIEWS: tuple[str, ...] = ("front", "left", "right")
JOINTS: tuple[str, ...] = ("shoulder", "elbow", "wrist", "hip")
#: (view, side, joint) points needed: both sides from the front, each side
#: from its own side camera.
KEYPOINTS: tuple[tuple[str, str, str], ...] = tuple(
    ("front", s, j) for s in SIDES for j in JOINTS) + tuple((s, s, j) for s in SIDES for j in JOINTS)
#: Columns of the keypoint CSV besides the coordinates (``frame`` optional).
KEYPOINT_FIELDS: tuple[str, ...] = ("task", "duration") + tuple(f"{p}_load" for p in PARTS)
#: The image-x direction the operator faces in each side camera (+1 right,
#: -1 left): cameras on the operator's left and right, looking at them, not
#: mirrored, see the operator face the image's left and right edges.
DEFAULT_FACING: dict[str, int] = {"left": -1, "right": 1}


def keypoint_column(view: str, side: str, joint: str, axis: str) -> str:
    """``<view>_<side>_<joint>_<axis>``, e.g. ``front_left_elbow_x``."""
    return f"{view}_{side}_{joint}_{axis}"


@dataclass(frozen=True)
class KeypointFrame:
    """One row of a keypoint CSV: a frame (or a task's one posture)."""

    row: int
    task: str
    frame: str
    duration: float
    loads: Mapping[str, float]
    points: Mapping[tuple[str, str, str], tuple[float, ...]]


def angle_between(v1: Sequence[float], v2: Sequence[float]) -> float:
    """Eq. 6.1: arccos(v1 . v2 / (|v1| |v2|)) in degrees, in [0, 180]."""
    a, b = np.asarray(v1, dtype=float), np.asarray(v2, dtype=float)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0 or nb == 0:
        raise ValueError("the angle of a zero-length vector is undefined")
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / (na * nb), -1.0, 1.0))))


def _angles(v1: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """Eq. 6.1 row by row on (n, d) arrays; NaN where a vector has length 0."""
    n1, n2 = np.linalg.norm(v1, axis=1), np.linalg.norm(v2, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.einsum("ij,ij->i", v1, v2) / (n1 * n2)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _signed(theta: np.ndarray, ref: np.ndarray, seg: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """theta, negative where ``seg`` turns away from ``ref`` against ``direction``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        along = np.einsum("ij,ij->i", seg, ref) / np.einsum("ij,ij->i", ref, ref)
    perp = seg - along[:, None] * ref
    sign = np.where(np.einsum("ij,ij->i", perp, direction) < 0, -1.0, 1.0)
    return theta * sign


def frame_angles(points: Mapping[tuple[str, str, str], Sequence[float]],
                 facing: Mapping[str, int] = DEFAULT_FACING) -> dict[str, float]:
    """The eight angle columns (``<part>_x``, ``<part>_y``) of one frame.

    ``points`` maps each (view, side, joint) of :data:`KEYPOINTS` to its 2-D
    or 3-D coordinates. Raises ValueError where two keypoints coincide.
    """
    arrays = {key: np.asarray([points[key]], dtype=float) for key in KEYPOINTS}
    angles, undefined = _frame_angle_arrays(arrays, facing)
    bad = [column for column, mask in undefined.items() if mask[0]]
    if bad:
        raise ValueError(f"undefined angles (two keypoints coincide): {', '.join(bad)}")
    return {column: float(values[0]) for column, values in angles.items()}


def _frame_angle_arrays(p: Mapping[tuple[str, str, str], np.ndarray], facing: Mapping[str, int]
                        ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Angles per frame, and per angle column a mask of undefined frames.

    shoulder x: eq. 6.1 on (shoulder->elbow, shoulder->hip) in the side's
    own camera, negative when the elbow is behind the trunk line;
    shoulder y: the same in the front camera, negative towards the body's
    centre; elbow x: (shoulder->elbow, elbow->wrist) in the side camera;
    elbow y: the same in the front camera, negative when the forearm turns
    towards the body's centre.
    """
    angles: dict[str, np.ndarray] = {}
    undefined: dict[str, np.ndarray] = {}
    for side in SIDES:
        other = "right" if side == "left" else "left"
        for view, axis in ((side, "x"), ("front", "y")):
            sh, el, wr, hip = (p[(view, side, j)] for j in JOINTS)
            upper, trunk, fore = el - sh, hip - sh, wr - el
            if view == "front":
                direction = sh - p[("front", other, "shoulder")]
            else:
                direction = np.zeros_like(sh)
                direction[:, 0] = facing[side]
            zero = np.linalg.norm(direction, axis=1) == 0
            theta = _signed(_angles(upper, trunk), trunk, upper, direction)
            angles[f"{side}_shoulder_{axis}"] = theta
            undefined[f"{side}_shoulder_{axis}"] = np.isnan(theta) | zero
            theta = _angles(upper, fore)
            if view == "front":
                theta = _signed(theta, upper, fore, direction)
            angles[f"{side}_elbow_{axis}"] = theta
            undefined[f"{side}_elbow_{axis}"] = np.isnan(theta) | (zero if view == "front" else False)
    return angles, undefined


def read_keypoints_csv(data: bytes) -> list[KeypointFrame]:
    """Read and validate a keypoint CSV (see ``docs/ergonomics.md``).

    Columns: ``task``, optional ``frame``, ``duration`` (s) and the four
    ``<part>_load`` (%MVC) — equal on all rows of a task — and the
    coordinates ``<view>_<side>_<joint>_x``/``_y`` and optionally ``_z``
    (all or none) of :data:`KEYPOINTS`. One row per task or per frame.
    At most :data:`KEYPOINTS_MAX_BYTES` bytes and :data:`KEYPOINTS_MAX_ROWS`
    rows. Problems name "row N" (counted after the header) and the column.
    """
    title = "bad keypoints file"
    header, records, problems = _table(data, KEYPOINTS_MAX_BYTES, KEYPOINTS_MAX_ROWS, title)
    has_z = any(h.endswith("_z") and h[:-2] + "_x" in header for h in header)
    axes = ("x", "y", "z") if has_z else ("x", "y")
    coords = tuple(keypoint_column(*key, a) for key in KEYPOINTS for a in axes)
    problems += _missing_columns(header, KEYPOINT_FIELDS + coords)
    present = set(header)
    frames: list[KeypointFrame] = []
    firsts: dict[str, KeypointFrame] = {}
    seen: dict[tuple[str, str], int] = {}
    for n, rec in records:
        if not rec:
            continue  # a row of the wrong shape, already reported
        ident = f"row {n}"
        task = _task_name(rec.get("task"))
        frame = _task_name(rec.get("frame")) if "frame" in present else ""
        row_problems = []
        if "task" in present and not task:
            row_problems.append(Problem(ident, "task", "empty: every row needs its task's name"))
        elif len(task) > MAX_TASK_NAME:
            row_problems.append(Problem(ident, "task", f"longer than {MAX_TASK_NAME} characters"))
        if frame and task and (task, frame) in seen:
            row_problems.append(Problem(ident, "frame", f"task {task!r} has frame {frame!r} twice "
                                        f"(first at row {seen[(task, frame)]})"))
        seen.setdefault((task, frame), n)
        columns = KEYPOINT_FIELDS[1:] + coords
        values, number_problems = _read_numbers(rec, columns, present, ident, ranged=KEYPOINT_FIELDS)
        row_problems += number_problems
        if len(values) == len(columns) and not row_problems:
            kf = KeypointFrame(
                n, task, frame, values["duration"], {p: values[f"{p}_load"] for p in PARTS},
                {key: tuple(values[keypoint_column(*key, a)] for a in axes) for key in KEYPOINTS})
            row_problems += _same_as_first(kf, firsts.setdefault(task, kf))
            if not row_problems:
                frames.append(kf)
        problems += row_problems
    if problems:
        raise ErgonomicsError(problems, title)
    return frames


def _same_as_first(kf: KeypointFrame, first: KeypointFrame) -> list[Problem]:
    """Problems where a frame's duration or loads differ from its task's first row."""
    mine = {"duration": kf.duration} | {f"{p}_load": v for p, v in kf.loads.items()}
    theirs = {"duration": first.duration} | {f"{p}_load": v for p, v in first.loads.items()}
    return [Problem(f"row {kf.row}", column, f"{mine[column]:g} differs from {theirs[column]:g} "
                    f"on the first row of task {kf.task!r} (row {first.row})")
            for column in KEYPOINT_FIELDS[1:] if mine[column] != theirs[column]]


def angles_from_keypoints(frames: Sequence[KeypointFrame],
                          facing: Mapping[str, int] = DEFAULT_FACING,
                          aggregate: Literal["median", "mean"] = "median") -> list[TaskRow]:
    """Task rows (angles by eq. 6.1) from keypoint frames.

    Each frame gives eight angles; a task's angle is the median (or mean) of
    its frames'. Tasks keep the order of their first frame; duration and
    loads are the task's. Raises :class:`ErgonomicsError` naming the rows
    where an angle is undefined (two keypoints at the same place).
    """
    if aggregate not in ("median", "mean"):
        raise ValueError("aggregate must be 'median' or 'mean'")
    if set(facing) != set(SIDES) or any(facing[s] not in (-1, 1) for s in SIDES):
        raise ValueError("facing maps 'left' and 'right' to -1 or +1")
    if not frames:
        raise ErgonomicsError([Problem("", "", "there are no keypoint rows")], "bad keypoints")
    dims = {len(v) for f in frames for v in f.points.values()}
    if len(dims) != 1:
        raise ErgonomicsError([Problem("", "", "mixed 2-D and 3-D keypoints")], "bad keypoints")
    arrays = {key: np.asarray([f.points[key] for f in frames], dtype=float) for key in KEYPOINTS}
    angles, undefined = _frame_angle_arrays(arrays, facing)
    problems = [Problem(f"row {frames[i].row}", column,
                        f"undefined angle in task {frames[i].task!r}: two keypoints coincide")
                for column, mask in undefined.items() for i in np.flatnonzero(mask)]
    if problems:
        problems.sort(key=lambda p: int(p.id.split()[1]))
        raise ErgonomicsError(problems, "bad keypoints")
    by_task: dict[str, list[int]] = {}
    for i, f in enumerate(frames):
        by_task.setdefault(f.task, []).append(i)
    reduce = np.median if aggregate == "median" else np.mean
    rows = []
    for task, idx in by_task.items():
        first = frames[idx[0]]
        value = {column: float(reduce(a[idx])) for column, a in angles.items()}
        parts = {p: PartInput(value[f"{p}_x"], value[f"{p}_y"], first.loads[p]) for p in PARTS}
        rows.append(TaskRow(task, first.duration, parts))
    return rows
