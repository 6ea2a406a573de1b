"""Studies (SPEC §8): a grid of seeded runs, one row of settings and KPIs per run.

A study file (TOML, read with the standard library's ``tomllib``) names the
products, the planner, the seeds, the settings every row shares and the axes
of the grid; :func:`load_study` reads and checks it (in :mod:`hrc_core.study_spec`,
whose names are re-exported here), :func:`expand` turns it into :class:`RowSpec` s
(the cartesian product of the axes, crossed with the listed configurations, the
products and the seeds), each with a key, the sha256 of everything that decides
its result (:func:`row_key`).

One row is one run of the functions the command line calls (:func:`run_row`):
``best`` is ``plan`` (:func:`hrc_core.planning.best_plan`), ``trained`` is ``plan --method learned``
(the same path, the learned plan handed over), ``optimal`` is
:func:`hrc_core.exact.solve`, a baseline is :func:`hrc_core.policies.make_policy`
played by :meth:`hrc_core.cell.Cell.run`. Everything is seeded, so a row gives
the same KPIs wherever it runs.

:func:`run_study` runs the rows that the output folder does not have yet
(:mod:`hrc_core.study_table` keeps the table, appended as rows finish) on an
*executor*: :class:`SerialExecutor` in this process, or
:class:`hrc_core.study_ray.RayExecutor` (the only place that imports Ray).
The file format is documented in ``docs/studies.md``.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, fields, is_dataclass
from typing import Callable, Iterable, Iterator

from .study_spec import (BEST, DEFAULT_TIME_LIMIT, DQN_KEYS, EXACT, MAX_PRODUCTS, MAX_ROWS, MAX_STUDY_BYTES,
                         NESTED, PLANNER_KEYS, STUDY_KEYS, TRAINED, Study, StudyError, _build, _combinations,
                         _product_of, check_study, load_study, parse_study, row_count, simplex)

__all__ = [
    # the study file, from hrc_core.study_spec
    "BEST", "DEFAULT_TIME_LIMIT", "DQN_KEYS", "EXACT", "MAX_PRODUCTS", "MAX_ROWS", "MAX_STUDY_BYTES", "NESTED",
    "PLANNER_KEYS", "STUDY_KEYS", "TRAINED", "Study", "StudyError", "check_study", "load_study", "parse_study",
    "row_count", "simplex",
    # rows and running them
    "RowResult", "RowSpec", "SerialExecutor", "StudyProgress", "expand", "flat", "plan_of_row", "row_identity",
    "row_key", "run_row", "run_study",
]


# ---------------------------------------------------------------- rows
@dataclass(frozen=True)
class RowSpec:
    """Everything one row needs, shippable to another machine (the product travels as bytes)."""

    key: str
    study: str
    product_name: str
    product_csv: bytes
    planner: str
    seed: int
    values: dict
    """The merged study values (settings by field name, planner, preset, time limit, label)."""


def _jsonable(v):
    if is_dataclass(v):
        return {f.name: _jsonable(getattr(v, f.name)) for f in fields(v)}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    return v


def row_identity(product_csv: bytes, planner: str, seed: int, values: dict) -> dict:
    """What decides a row's result: the product's bytes, the planner, the seed and the resolved
    settings (a label does not; the training settings only for a trained row, the time limit only
    for an exact one)."""
    cs, ts = _build(values, seed)
    ident = {"product_sha256": hashlib.sha256(product_csv).hexdigest(), "planner": planner, "seed": seed,
             "cell": cs.to_dict()}
    if planner in (TRAINED, BEST):
        ident["training"] = _jsonable(ts.to_dict())
    if planner in (EXACT, BEST, TRAINED):
        ident["time_limit"] = float(values.get("time_limit", DEFAULT_TIME_LIMIT))
    return ident


def row_key(product_csv: bytes, planner: str, seed: int, values: dict) -> str:
    """The sha256 of :func:`row_identity` as canonical JSON (sorted keys): a row's name in its table."""
    text = json.dumps(row_identity(product_csv, planner, seed, values), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def expand(study: Study) -> list[RowSpec]:
    """Every row of the study, in a fixed order; a row that the grid names twice appears once."""
    out, seen = [], set()
    for name, data in study.products:
        for _, values in _combinations(study):
            planner = values["planner"]
            for seed in study.seeds:
                key = row_key(data, planner, seed, values)
                if key in seen:
                    continue
                seen.add(key)
                out.append(RowSpec(key=key, study=study.name, product_name=name, product_csv=data,
                                   planner=planner, seed=seed, values=values))
    return out


@dataclass
class RowResult:
    """One finished row: the table's columns (``row``) and the plan behind them."""

    key: str
    row: dict
    plan_json: str
    cell_settings: dict
    training_settings: dict



def _product(spec: RowSpec):
    return _product_of(spec.product_name, spec.product_csv)


def plan_of_row(spec: RowSpec):
    """The row's plan, by the same calls as the CLI's ``plan``, ``optimal`` and ``simulate``."""
    from .cell import Cell
    from .plan import episode_plan
    product = _product(spec)
    cs, ts = _build(spec.values, spec.seed)
    cell = Cell(product, cs)
    if spec.planner in (BEST, TRAINED):          # plan and plan --method learned
        from .planning import best_plan
        res = best_plan(cell, ts, "best" if spec.planner == BEST else "learned",
                        time_limit=float(spec.values.get("time_limit", DEFAULT_TIME_LIMIT)))
        exact = res.candidates.get("exact")
        return res.plan, ts.to_dict(), exact.status if exact is not None and spec.planner == BEST else None
    if spec.planner == EXACT:
        from .exact import solve
        res = solve(cell, time_limit=float(spec.values.get("time_limit", DEFAULT_TIME_LIMIT)), workers=1,
                    seed=spec.seed)
        if res.plan is None:
            raise RuntimeError(f"the exact planner found no plan ({res.status})")
        return res.plan, {"time_limit": spec.values.get("time_limit", DEFAULT_TIME_LIMIT)}, res.status
    from .policies import make_policy
    policy = make_policy(spec.planner, cell, spec.seed)
    ep = cell.run(policy, seed=spec.seed)
    plan = episode_plan(ep, {"policy": spec.planner, "exploration": "none", "episodes": 0, "seed": spec.seed})
    return plan, {"policy": spec.planner}, None


def flat(d: dict, prefix: str = "") -> dict:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``; lists become JSON text."""
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flat(v, name + "."))
        elif isinstance(v, (list, tuple)):
            out[name] = json.dumps(list(v))
        else:
            out[name] = v
    return out


def run_row(spec: RowSpec) -> RowResult:
    """Run one row here and now (one thread: rows run side by side, not their insides)."""
    t0, c0 = time.perf_counter(), time.process_time()
    plan, training, status = plan_of_row(spec)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    row = {"row_key": spec.key, "study": spec.study, "label": spec.values.get("label", ""),
           "product": spec.product_name, "product_sha256": plan.product.get("sha256", ""),
           "planner": spec.planner, "seed": spec.seed, "preset": spec.values.get("preset", "default")
           if spec.planner in (TRAINED, BEST) else "", "status": status or ""}
    row.update(flat(plan.settings, "settings."))
    if spec.planner in (TRAINED, BEST):
        row.update(flat({k: v for k, v in training.items() if k not in ("human", "cobot", "seed")}, "training."))
        row["training.hidden"] = json.dumps(list(training["human"]["hidden"]))
    row.update(flat(plan.kpis, "kpi."))
    row["kpi.human_exposure"] = float(plan.kpis.get("human_hazardous", 0)) + float(plan.kpis.get("human_ergonomic", 0))
    row["wall_seconds"] = round(wall, 4)
    row["cpu_seconds"] = round(cpu, 4)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    return RowResult(key=spec.key, row=row, plan_json=plan.to_json(),
                     cell_settings=plan.settings, training_settings={"study": spec.study, "row_key": spec.key,
                                                                     "planner": spec.planner, **training})


# ---------------------------------------------------------------- running a study
class SerialExecutor:
    """Run rows one after the other in this process (tests, ``--workers 1`` without Ray)."""

    workers = 1

    def run(self, specs: Iterable[RowSpec]) -> Iterator[RowResult]:
        from .agents import configure_torch_threads
        configure_torch_threads(1)
        for spec in specs:
            yield run_row(spec)

    def close(self) -> None:
        pass


@dataclass
class StudyProgress:
    """What the progress line says."""

    total: int
    skipped: int
    done: int = 0
    started: float = 0.0

    @property
    def remaining(self) -> int:
        return self.total - self.skipped - self.done

    def line(self, now: float | None = None) -> str:
        now = time.perf_counter() if now is None else now
        elapsed = max(now - self.started, 1e-9)
        rate = self.done / elapsed
        left = self.remaining / rate if rate > 0 else float("nan")
        left_s = f"{_duration(left)} left" if math.isfinite(left) else "time left unknown"
        return (f"rows {self.skipped + self.done}/{self.total} done ({self.skipped} already there), "
                f"{rate:.2f} rows/s, {left_s}")


def _duration(s: float) -> str:
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


def run_study(study: Study, out: str | os.PathLike, executor=None, *, store=None,
              progress: Callable[[StudyProgress], None] | None = None,
              should_stop: Callable[[], bool] | None = None) -> StudyProgress:
    """Run the rows of ``study`` that ``out`` lacks; each is appended to the table as it finishes.

    ``store``: a :class:`hrc_core.store.RunStore` that gets each row's plan (None: not stored).
    ``progress`` is called after each row (default: a line on stderr). ``should_stop`` is asked
    after each row; when it says True the study stops there, every finished row kept.
    """
    from .study_table import StudyTable
    specs = expand(study)
    table = StudyTable(out, lock=True)      # StudyBusy (an OSError) while another study writes ``out``
    have = table.keys()
    todo = [s for s in specs if s.key not in have]
    csv_of = {s.key: s.product_csv for s in todo}
    prog = StudyProgress(total=len(specs), skipped=len(specs) - len(todo), started=time.perf_counter())
    report = progress or (lambda p: print(p.line(), file=sys.stderr, flush=True))
    executor = executor or SerialExecutor()
    table.write_manifest(study, [s.key for s in specs])
    table.save_products(study.products)
    report(prog)
    try:
        for res in executor.run(todo):
            run_id = None
            if store is not None:
                run_id = store.add_run(product_name=res.row["product"], product_csv=csv_of[res.key],
                                       cell_settings=res.cell_settings, training_settings=res.training_settings,
                                       plan_json=res.plan_json, kpis=json.loads(res.plan_json)["kpis"],
                                       wall_seconds=float(res.row["wall_seconds"]))
            res.row["run_id"] = run_id if run_id is not None else ""
            table.append(res)
            prog.done += 1
            report(prog)
            if should_stop is not None and should_stop():
                break
    finally:
        executor.close()
        table.close()
    return prog
