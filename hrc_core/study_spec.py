"""The study file (SPEC §8): reading and checking it, and turning a row's merged values into settings.

:func:`load_study` reads a study file (TOML, read with the standard library's ``tomllib``, at most
:data:`MAX_STUDY_BYTES`) and :func:`parse_study` checks its parsed document: the tables and keys, the
products (read and parsed, at most :data:`MAX_PRODUCTS`), the seeds, and the size of the grid, worked out
by arithmetic (:func:`row_count`) before any axis is expanded. :func:`check_study` then builds every
distinct setting once (:func:`_build`: a row's merged values to ``CellSettings`` and
``TrainingSettings``), so that a bad value is refused, naming its key, before any row runs. Every refusal
is a :class:`StudyError`.

:mod:`hrc_core.study` turns a checked :class:`Study` into rows and runs them; it re-exports the names
here, its usual import path. The file format is documented in ``docs/studies.md``.
"""
from __future__ import annotations

import hashlib
import itertools
import math
import os
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Iterator

from .csvio import CsvError, read_file
from .errors import InputError, Problem
from .product import MAX_BYTES as PRODUCT_MAX_BYTES
from .product import DifficultyWeights, Thresholds, completion_problems, load_product, parse_product
from .rewards import Alphas, PillarWeights
from .settings import CellSettings

__all__ = [
    "BEST", "DEFAULT_TIME_LIMIT", "DQN_KEYS", "EXACT", "MAX_PRODUCTS", "MAX_ROWS", "MAX_STUDY_BYTES", "NESTED",
    "PLANNER_KEYS", "STUDY_KEYS", "TRAINED", "Study", "StudyError", "check_study", "load_study", "parse_study",
    "row_count", "simplex",
]

TRAINED, EXACT, BEST = "trained", "exact", "best"
"""Planners besides the baselines: ``trained`` the learned plan (the thesis's), ``exact`` the exact
planner's, ``best`` the planning path's (:func:`hrc_core.planning.best_plan`: the best of the exact
plan, the learned plan and the copilot's, as ``plan`` hands it over)."""
MAX_ROWS = 1_000_000
"""A grid larger than this is refused before anything runs (a typo in an axis, most likely). The number of
rows is worked out from the lengths of the axes, the seeds, the configurations and the products, before
any of them is expanded (:func:`row_count`)."""
MAX_STUDY_BYTES = 1_000_000
"""The largest study file read (a study file is a few hundred bytes)."""
MAX_PRODUCTS = 100
"""Products one study may name."""
DEFAULT_TIME_LIMIT = 20.0
"""Time limit of an ``exact`` row, as ``optimal``'s default."""

STUDY_KEYS = ("name", "products", "planner", "seeds", "preset", "time_limit", "history")
"""Keys of the ``[study]`` table."""
PLANNER_KEYS = ("planner", "preset", "time_limit")
"""Row keys that are not settings: who plans, with which training preset, within what solver limit."""
NESTED = {"weights": PillarWeights, "thresholds": Thresholds, "difficulty_weights": DifficultyWeights,
          "alphas_override": Alphas}
"""Settings fields whose value is itself a dataclass, given in a study file as a table (or, for
``weights``, as ``[economic, social, environmental]``)."""
DQN_KEYS = ("hidden", "gamma", "lr", "batch_size", "memory_size", "target_sync")
"""DQN settings a study may set for both agents at once (``[training]`` or a grid axis)."""


class StudyError(InputError):
    """A study file that cannot run; each problem names the key (``id`` is the table)."""

    def __init__(self, problems, title: str = "the study was refused"):
        super().__init__(problems, title)

    def report(self, limit: int = 50) -> str:
        def where(p: Problem) -> str:
            parts = ([f"[{p.id}]"] if p.id else []) + ([f"key {p.column!r}"] if p.column else [])
            return (" ".join(parts) + ": ") if parts else ""
        lines = [f"{self.title}: {len(self.problems)} problem(s)"]
        lines += [f"  - {where(p)}{p.message}" for p in self.problems[:limit]]
        if len(self.problems) > limit:
            lines.append(f"  ... and {len(self.problems) - limit} more")
        return "\n".join(lines)


def _cell_fields() -> set[str]:
    return {f.name for f in fields(CellSettings)}


def _training_fields() -> set[str]:
    from .training.settings import FILE_ORDER
    return set(FILE_ORDER) - {"seed"}          # flat file keys: the groups' fields by their file names


def _planners() -> tuple[str, ...]:
    from .policies import POLICIES
    return (BEST, TRAINED, EXACT) + tuple(POLICIES)


# ---------------------------------------------------------------- the study file
@dataclass(frozen=True)
class Study:
    """A study as read from its file, checked."""

    name: str
    products: tuple[tuple[str, bytes], ...]
    """(name, CSV bytes) of each product."""
    planner: str
    seeds: tuple[int, ...]
    settings: dict
    """Cell settings every row shares, by field name."""
    training: dict
    """Training settings every row shares, by field name (``DQN_KEYS`` for both agents)."""
    grid: dict
    """Axis name -> list of values; the rows are their cartesian product."""
    configurations: tuple[dict, ...]
    """Listed rows of settings (e.g. Table 7.6's), crossed with the grid; ``({},)`` when none."""
    preset: str = "default"
    time_limit: float = DEFAULT_TIME_LIMIT
    history: bool = True
    """Also store each row's plan in the run history (SPEC §8)."""


def load_study(path: str | os.PathLike) -> Study:
    """Read and check a study file; raises :class:`StudyError` naming each bad key."""
    path = Path(path)
    try:
        raw = read_file(path, MAX_STUDY_BYTES)       # a regular file, read up to the limit
    except CsvError as exc:
        raise StudyError(exc.problems) from None
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise StudyError(Problem("", "", f"{path.name} is not valid TOML: {str(exc)[:200]}")) from None
    except RecursionError:
        raise StudyError(Problem("", "", f"{path.name} nests tables or arrays too deeply to read")) from None
    return parse_study(doc, base=path.parent)


def _axis_length(key: str, values) -> int:
    """How many values an axis gives, without expanding it (1 for a bad axis: :func:`_axis` names it)."""
    if key == "weights" and isinstance(values, dict):
        step = values.get("simplex")
        if isinstance(step, int) and not isinstance(step, bool) and 1 <= step <= 100 and 100 % step == 0:
            n = 100 // step
            return (n + 1) * (n + 2) // 2
        return 1
    return len(values) if isinstance(values, list) and values else 1


def row_count(n_products: int, n_seeds: int, n_configurations: int, grid: dict) -> int:
    """The rows of a study (before rows that the grid names twice are merged): products × seeds ×
    configurations × the length of every axis, by arithmetic."""
    return n_products * n_seeds * n_configurations * math.prod(_axis_length(k, v) for k, v in grid.items())


def parse_study(doc: dict, base: Path = Path(".")) -> Study:
    """A study from its parsed TOML; product paths are relative to ``base``."""
    problems: list[Problem] = []
    known = {"study", "settings", "training", "grid", "configurations"}
    for k in doc:
        if k not in known:
            problems.append(Problem("", k, f"unknown table; expected one of {', '.join(sorted(known))}"))
    head = doc.get("study", {})
    if not isinstance(head, dict):
        raise StudyError(Problem("", "study", "must be a table"))
    for k in head:
        if k not in STUDY_KEYS:
            problems.append(Problem("study", k, f"unknown key; expected one of {', '.join(STUDY_KEYS)}"))
    name = str(head.get("name", "study"))
    paths = head.get("products")
    if not isinstance(paths, list) or not paths or not all(isinstance(p, str) for p in paths):
        problems.append(Problem("study", "products", "give a non-empty list of product CSV paths"))
        paths = []
    elif len(paths) > MAX_PRODUCTS:
        problems.append(Problem("study", "products", f"{len(paths):,} products; a study may name at most "
                                                     f"{MAX_PRODUCTS}"))
        paths = []
    planner = head.get("planner", TRAINED)
    seeds = head.get("seeds", [0])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        # a count: checked before it is expanded (seeds = 10**9 must not build a list first)
        if 1 <= seeds <= MAX_ROWS:
            seeds = range(seeds)
        else:
            problems.append(Problem("study", "seeds", f"give a count from 1 to {MAX_ROWS:,} or a list of "
                                                      "integers >= 0"))
            seeds = [0]
    elif not (isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                                                         for s in seeds)):
        problems.append(Problem("study", "seeds", "give a count >= 1 or a list of integers >= 0"))
        seeds = [0]
    elif len(set(seeds)) != len(seeds):
        problems.append(Problem("study", "seeds", "a seed is listed twice"))
    time_limit = head.get("time_limit", DEFAULT_TIME_LIMIT)
    history = head.get("history", True)
    if not isinstance(history, bool):
        problems.append(Problem("study", "history", "must be true or false"))
    preset = head.get("preset", "default")
    settings = doc.get("settings", {})
    training = doc.get("training", {})
    grid = doc.get("grid", {})
    configurations = doc.get("configurations", [{}])
    for tname, t in (("settings", settings), ("training", training), ("grid", grid)):
        if not isinstance(t, dict):
            problems.append(Problem("", tname, "must be a table"))
    if not (isinstance(configurations, list) and configurations and all(isinstance(c, dict) for c in configurations)):
        problems.append(Problem("", "configurations", "must be an array of tables ([[configurations]])"))
        configurations = [{}]
    if problems:
        raise StudyError(problems)
    n = row_count(len(paths), len(seeds), len(configurations), grid)
    if n > MAX_ROWS:           # by arithmetic, before a product is read or an axis expanded
        raise StudyError(Problem("grid", "", f"{n:,} rows; the limit is {MAX_ROWS:,}"))
    products = []
    for p in paths:
        f = (base / p) if not Path(p).is_absolute() else Path(p)
        try:
            data = read_file(f, PRODUCT_MAX_BYTES)    # a regular file, read up to the product limit
            products.append((load_product(data, name=f.stem).name, data))
        except CsvError as exc:
            problems.append(Problem("study", "products", f"cannot read {p}: {exc.problems[0].message}"))
        except InputError as exc:
            problems.append(Problem("study", "products", f"{p} was refused: {exc.problems[0]}"))
    if problems:
        raise StudyError(problems)
    grid = {k: _axis(k, v, problems) for k, v in grid.items()}
    study = Study(name=name, products=tuple(products), planner=planner, seeds=tuple(seeds), settings=dict(settings),
                  training=dict(training), grid=grid, configurations=tuple(dict(c) for c in configurations),
                  preset=preset, time_limit=time_limit, history=history)
    if problems:
        raise StudyError(problems)
    check_study(study)
    return study


def simplex(step: int) -> list[list[int]]:
    """Every (economic, social, environmental) on the grid ``0, step, ..., 100`` that sums to 100."""
    n = 100 // step
    return [[e * step, s * step, (n - e - s) * step] for e in range(n + 1) for s in range(n + 1 - e)]


def _axis(key: str, values, problems: list[Problem]) -> list:
    """One grid axis as a list of values (``weights = {simplex = 10}`` expands to the simplex)."""
    if key == "weights" and isinstance(values, dict):
        step = values.get("simplex")
        if set(values) != {"simplex"} or not (isinstance(step, int) and not isinstance(step, bool)
                                                and 1 <= step <= 100 and 100 % step == 0):
            problems.append(Problem("grid", key, "give a list of [economic, social, environmental] or "
                                                 "{simplex = STEP} with STEP dividing 100"))
            return [None]
        return simplex(step)
    if not isinstance(values, list) or not values:
        problems.append(Problem("grid", key, "an axis must be a non-empty list of values"))
        return [None]
    return list(values)


def check_study(study: Study) -> None:
    """Build every distinct setting once so that a bad value is found before any run (names the key)."""
    n = len(study.products) * len(study.seeds) * len(study.configurations) * math.prod(
        len(v) for v in study.grid.values())
    if n > MAX_ROWS:           # before walking the grid: the walk is as long as the grid
        raise StudyError(Problem("grid", "", f"{n:,} rows; the limit is {MAX_ROWS:,}"))
    problems: list[Problem] = []
    checked: set = set()
    for r in _combinations(study):
        where, values = r
        for key, value in values.items():
            msg = None if key == "label" else _check_value(key, value)
            if msg:
                problems.append(Problem(where.get(key, "settings"), key, msg))
        if problems:
            break
        try:
            cs, _ = _build(values)
        except (ValueError, TypeError) as exc:
            tables = {t for k, t in where.items() if k not in PLANNER_KEYS}
            problems.append(Problem(", ".join(sorted(tables)) or "settings", "", str(exc)))
            break
        tag = (cs.thresholds, cs.difficulty_weights)
        if tag not in checked:
            checked.add(tag)
            for name, data in study.products:
                found = completion_problems(_product_of(name, data), cs.difficulty_weights, cs.thresholds)
                if found:
                    problems.append(Problem(where.get("thresholds", where.get("difficulty_weights", "settings")),
                                            "thresholds", f"{name} cannot run with thresholds {cs.thresholds} "
                                            f"and {cs.difficulty_weights}: component {found[0].id}: "
                                            f"{found[0].message}"))
                    break
    if problems:
        raise StudyError(problems)


def _check_value(key: str, value) -> str | None:
    cell, training = _cell_fields(), _training_fields()
    if key == "planner":
        return (None if isinstance(value, str) and value in _planners()
                else f"unknown planner {_short(value)}; expected one of {', '.join(_planners())}")
    if key == "preset":
        from .training import PRESETS
        return (None if isinstance(value, str) and value in PRESETS
                else f"unknown preset {_short(value)}; expected one of {', '.join(sorted(PRESETS))}")
    if key == "time_limit":
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < math.inf
        return None if ok else f"must be a finite number of seconds > 0, got {_short(value)}"
    if key in cell or key in training or key in DQN_KEYS:
        return None
    return (f"unknown setting; expected a field of CellSettings ({', '.join(sorted(cell))}), of TrainingSettings "
            f"({', '.join(sorted(training))}), a DQN setting ({', '.join(DQN_KEYS)}), or planner/preset/time_limit")


def _short(value) -> str:
    """A value from the study file as a message quotes it: short, and only a scalar."""
    if isinstance(value, (dict, list)):
        return "a table" if isinstance(value, dict) else "a list"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _combinations(study: Study) -> Iterator[tuple[dict, dict]]:
    """(where each key came from, the merged values) for every configuration × grid point."""
    axes = list(study.grid)
    for conf in study.configurations:
        for point in itertools.product(*(study.grid[a] for a in axes)):
            values = {"planner": study.planner, "preset": study.preset, "time_limit": study.time_limit}
            where = {k: "study" for k in values}
            for src, d in (("settings", study.settings), ("training", study.training),
                           ("grid", dict(zip(axes, point))),
                           ("configurations", {k: v for k, v in conf.items() if k != "label"})):
                values.update(d)
                where.update({k: src for k in d})
            if "label" in conf:
                values["label"] = str(conf["label"])
            yield where, values


def _nested(key: str, value):
    cls = NESTED[key]
    if key == "weights" and isinstance(value, list):
        if len(value) != 3:
            raise ValueError(f"weights: give [economic, social, environmental], got {value!r}")
        return PillarWeights(*(float(v) for v in value))
    if not isinstance(value, dict):
        raise ValueError(f"{key}: give a table of {', '.join(f.name for f in fields(cls))}, got {value!r}")
    unknown = set(value) - {f.name for f in fields(cls)}
    if unknown:
        raise ValueError(f"{key}: unknown key(s) {', '.join(sorted(unknown))}; "
                         f"expected {', '.join(f.name for f in fields(cls))}")
    return cls(**{k: float(v) for k, v in value.items()})


def _build(values: dict, seed: int = 0):
    """(CellSettings, TrainingSettings) from a row's merged values; ValueError names the key."""
    from .agents import DQNConfig
    from .training import PRESETS
    cell_kw, train_kw, dqn_kw = {}, {}, {}
    cell, training = _cell_fields(), _training_fields()
    for k, v in values.items():
        if k in ("planner", "preset", "time_limit", "label"):
            continue
        v = _as_float_field(k, v)
        if k in NESTED:
            cell_kw[k] = _nested(k, v)
        elif k in cell:
            if k == "time_variations":
                v = tuple(v) if isinstance(v, list) else v
            cell_kw[k] = v
        elif k in training:
            train_kw[k] = v
        elif k in DQN_KEYS:
            dqn_kw[k] = tuple(v) if k == "hidden" and isinstance(v, list) else v
    try:
        cs = CellSettings(**cell_kw)
    except TypeError as exc:
        raise ValueError(f"settings: {exc}") from None
    base = PRESETS[values.get("preset", "default")]
    if dqn_kw:
        try:
            train_kw["human"] = DQNConfig(**{**_dqn_dict(base.human), **dqn_kw})
            train_kw["cobot"] = DQNConfig(**{**_dqn_dict(base.cobot), **dqn_kw})
        except TypeError as exc:
            raise ValueError(f"DQN settings: {exc}") from None
    ts = base.replace(**train_kw, seed=seed)
    return cs, ts


def _float_fields() -> set[str]:
    from .agents import DQNConfig
    from .training import TrainingSettings
    out = set()
    for cls in (CellSettings, DQNConfig):
        out |= {f.name for f in fields(cls) if isinstance(f.default, float)}
    defaults = TrainingSettings()
    return out | {k for k in _training_fields() if isinstance(defaults.file_value(k), float)}


def _as_float_field(key: str, value):
    """``epsilon = 0`` in TOML is an integer; a float setting gets a float (one row key for 0 and 0.0)."""
    if isinstance(value, int) and not isinstance(value, bool) and key in _float_fields():
        return float(value)
    return value


def _dqn_dict(c) -> dict:
    return {f.name: getattr(c, f.name) for f in fields(c)}


# ---------------------------------------------------------------- the products, parsed once
_PRODUCTS: dict[str, object] = {}


def _product_of(name: str, data: bytes):
    """The parsed product of these bytes (parsed once per process)."""
    sha = hashlib.sha256(data).hexdigest()
    p = _PRODUCTS.get(sha)
    if p is None:
        p = _PRODUCTS[sha] = parse_product(data, name=name)
    return p
