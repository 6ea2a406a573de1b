"""A training run in a background thread, and what a finished run yields.

The dashboard starts one :class:`TrainingJob` per browser session. The thread
runs :func:`hrc_core.training.train`; its ``on_progress`` writes each episode
into the job's own :class:`Progress` (under a lock) and returns ``False`` once
:meth:`TrainingJob.stop` was called, so the run ends after the episode in
hand. The page only reads :meth:`TrainingJob.snapshot`. Once training ends
the thread builds the plan, the copilot's plan and, where the exact planner
applies, the optimum (:func:`finish_run`), then stores the run at once
(``store.add_run``, one commit), so a server killed later loses nothing
finished. Nothing here knows Streamlit.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

from .cell import Cell
from .plan import Plan, episode_plan, validate_plan
from .policies import make_policy
from .product import Product
from .settings import CellSettings
from .training import EpisodeInfo, TrainingSettings, train, trained_plan

log = logging.getLogger(__name__)

EXACT_WORKERS = 1
"""Solver threads for the exact optimum beside a plan: one, so that on a 2-core server the
dashboard keeps a core and its progress line keeps moving while the solver runs."""

LEARNED, COPILOT, OPTIMUM = "learned plan", "copilot alone", "exact optimum"
"""Names of the plans compared on the Plan page and in the report."""


@dataclass
class ExactSummary:
    """What the exact planner said, or why it was not run."""

    status: str
    """The solver's status (e.g. ``optimal``), or ``skipped`` / ``error``."""
    message: str
    plan: Plan | None = None
    bound: float | None = None
    reward: float | None = None


@dataclass
class RunOutcome:
    """A finished run: the plan, the plans beside it, the agents, where it was stored."""

    product: Product
    product_data: bytes
    cell_settings: CellSettings
    training_settings: TrainingSettings
    plan: Plan
    agents: bytes
    copilot_plan: Plan
    exact: ExactSummary
    plan_problems: list = field(default_factory=list)
    """validate_plan's findings on the learned plan (empty when valid)."""
    run_id: int | None = None
    store_error: str | None = None

    @property
    def stopped(self) -> bool:
        return bool(self.plan.training and self.plan.training.get("stopped"))

    def kpis_by_plan(self) -> dict[str, dict]:
        out = {LEARNED: self.plan.kpis, COPILOT: self.copilot_plan.kpis}
        if self.exact.plan is not None:
            out[OPTIMUM] = self.exact.plan.kpis
        return out

    def comparisons(self) -> dict:
        """What is stored beside the plan: the other plans' KPIs and the exact status."""
        return {"copilot": self.copilot_plan.kpis,
                "exact": {"status": self.exact.status, "message": self.exact.message,
                          "kpis": self.exact.plan.kpis if self.exact.plan is not None else None,
                          "bound": self.exact.bound}}


# ---------------------------------------------------------------- the plans beside the learned one
def copilot_plan(cell: Cell, seed: int = 0) -> Plan:
    """One episode of the fuzzy copilot alone (``make_policy("fuzzy")``)."""
    ep = cell.run(make_policy("fuzzy", cell), seed=seed)
    return episode_plan(ep, {"policy": "fuzzy", "seed": seed})


def exact_applies(settings: CellSettings) -> bool:
    """The exact planner handles crisp outcomes without variable times or failures."""
    return settings.outcome_model == "crisp" and not settings.variable_times and not settings.failures


def proof_out_of_reach(status: str, res, time_limit: float) -> str:
    """What the Plan page says of an exact plan that is not proven optimal (issue 16)."""
    gap, bound = getattr(res, "gap", None), getattr(res, "bound", None)
    head = status + (f", gap {100 * gap:.2f} %" if isinstance(gap, (int, float)) and gap < float("inf") else "")
    return (f"{head}: the proof of the optimum is out of reach within {time_limit:g} s; the best plan found is shown"
            + (f" (bound {bound:.2f})" if isinstance(bound, (int, float)) else ""))


def exact_optimum(cell: Cell, time_limit: float, warm_start=()) -> ExactSummary:
    """The exact planner's plan when it applies, else why not; ``warm_start`` as :func:`exact.solve`'s."""
    if time_limit <= 0:
        return ExactSummary("skipped", "not computed (time limit 0)")
    if not exact_applies(cell.settings):
        return ExactSummary("skipped", "the exact optimum is computed only for the crisp outcome model "
                            "without variable times or failures")
    from . import exact  # OR-Tools is imported only when an optimum is computed
    try:
        res = exact.solve(cell, time_limit=time_limit, workers=EXACT_WORKERS, warm_start=warm_start)
    except ValueError as exc:
        return ExactSummary("skipped", str(exc))
    except Exception as exc:  # noqa: BLE001 - the comparison is optional; the plan stands without it
        log.exception("exact planner failed")
        return ExactSummary("error", f"the exact planner failed: {exc}")
    status = str(getattr(res, "status", "unknown"))
    plan = getattr(res, "plan", None)
    bound = getattr(res, "bound", None)
    if plan is None:
        return ExactSummary(status, f"no plan found within {time_limit:g} s", None, bound)
    msg = "proven optimal" if status.lower() == "optimal" else proof_out_of_reach(status, res, time_limit)
    return ExactSummary(status, msg, plan, bound, getattr(res, "reward", None))


def finish_run(product: Product, product_data: bytes, cell: Cell, trained, result,
               training_settings: TrainingSettings, exact_seconds: float) -> RunOutcome:
    """The plan of the trained agents and the plans to compare it with."""
    plan = trained_plan(trained, result)
    learned = cell.run(trained.policy, seed=training_settings.seed).attempts   # the plan's episode, replayed
    return RunOutcome(product=product, product_data=product_data, cell_settings=cell.settings,
                      training_settings=training_settings, plan=plan, agents=trained.to_bytes(),
                      copilot_plan=copilot_plan(cell, training_settings.seed),
                      exact=exact_optimum(cell, exact_seconds, warm_start=[learned]),
                      plan_problems=validate_plan(plan, product))


def store_outcome(store, outcome: RunOutcome) -> int:
    """Write a finished run to ``store`` (one transaction, committed at once)."""
    return store.add_run(
        product_name=outcome.product.name, product_csv=outcome.product_data,
        cell_settings=outcome.plan.settings, training_settings=outcome.training_settings.to_dict(),
        plan_json=outcome.plan.to_json(), kpis=outcome.plan.kpis, agents=outcome.agents,
        comparisons=outcome.comparisons(), stopped=outcome.stopped,
        wall_seconds=float((outcome.plan.training or {}).get("wall_seconds", 0.0)))


# ---------------------------------------------------------------- the job
@dataclass
class Progress:
    """A copy of a job's progress, safe to read while the thread runs."""

    phase: str
    """``training``, ``planning`` (plan, copilot, exact optimum), ``saving``, ``done`` or ``failed``."""
    episode: int
    episodes: int
    elapsed: float
    seconds_left: float | None
    rewards_human: list[float]
    rewards_cobot: list[float]
    rewards_total: list[float]
    stop_requested: bool
    error: str | None = None

    @property
    def fraction(self) -> float:
        return min(1.0, self.episode / self.episodes) if self.episodes else 0.0

    def text(self) -> str:
        """A line for people: where the run is and about how long it has left."""
        if self.phase == "training":
            left = (f", about {_duration(self.seconds_left)} left" if self.seconds_left is not None
                    else "")
            stop = " (stopping after this episode)" if self.stop_requested else ""
            return (f"Episode {self.episode} of {self.episodes}{left}; "
                    f"{self.elapsed:.1f} s elapsed{stop}")
        if self.phase == "planning":
            return (f"Training done ({self.episode} episodes); building the plan and the plans "
                    f"to compare it with; {self.elapsed:.1f} s elapsed")
        if self.phase == "saving":
            return f"Saving the run; {self.elapsed:.1f} s elapsed"
        if self.phase == "failed":
            return f"The run failed: {self.error}"
        return f"Done: {self.episode} episodes in {self.elapsed:.1f} s"


def _duration(s: float) -> str:
    if s < 60:
        return f"{max(s, 0):.0f} s"
    m, sec = divmod(int(round(s)), 60)
    return f"{m} min {sec:02d} s"


class TrainingJob:
    """One training run in a daemon thread, with progress, a stop flag and the outcome."""

    def __init__(self, product: Product, product_data: bytes, cell_settings: CellSettings,
                 training_settings: TrainingSettings, store=None, exact_seconds: float = 10.0,
                 store_error: str | None = None):
        self.product = product
        self.product_data = product_data
        self.cell_settings = cell_settings
        self.training_settings = training_settings
        self.store = store
        self.exact_seconds = exact_seconds
        self.store_error = store_error
        """Why there is no store (shown with the result), when ``store`` is None."""
        self.outcome: RunOutcome | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._phase = "training"
        self._episode = 0
        self._rewards: tuple[list, list, list] = ([], [], [])
        self._error: str | None = None
        self._t0 = 0.0
        self._t_end: float | None = None
        self._thread: threading.Thread | None = None
        self.progress_times: list[float] = []
        """perf_counter() of every on_progress call (for the latency benchmark)."""

    # ------------------------------------------------------------ control
    def start(self) -> "TrainingJob":
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name="hrc-training", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Ask the run to stop after the episode in hand (its plan is still built)."""
        self._stop.set()

    def join(self, timeout: float | None = None) -> bool:
        if self._thread is not None:
            self._thread.join(timeout)
        return self.finished

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def finished(self) -> bool:
        with self._lock:
            return self._phase in ("done", "failed")

    @property
    def error(self) -> str | None:
        with self._lock:
            return self._error

    def snapshot(self, rewards: bool = True) -> Progress:
        """The progress so far; ``rewards=False`` leaves the reward lists empty (cheaper)."""
        with self._lock:
            n = self.training_settings.episodes
            now = self._t_end if self._t_end is not None else time.perf_counter()
            elapsed = now - self._t0 if self._t0 else 0.0
            k = self._episode
            left = None
            if self._phase == "training" and k > 0:
                left = (elapsed / k) * (n - k)
            r = [list(x) for x in self._rewards] if rewards else [[], [], []]
            return Progress(self._phase, k, n, elapsed, left, r[0], r[1], r[2], self._stop.is_set(),
                            self._error)

    # ------------------------------------------------------------ the thread
    def _on_progress(self, info: EpisodeInfo) -> bool:
        with self._lock:
            self._episode = info.episode
            self._rewards[0].append(info.reward_human)
            self._rewards[1].append(info.reward_cobot)
            self._rewards[2].append(info.reward_total)
            self.progress_times.append(time.perf_counter())
        return not self._stop.is_set()

    def _set_phase(self, phase: str) -> None:
        with self._lock:
            self._phase = phase

    def _run(self) -> None:
        try:
            cell = Cell(self.product, self.cell_settings)
            trained, result = train(cell, self.training_settings, self._on_progress)
            self._set_phase("planning")
            outcome = finish_run(self.product, self.product_data, cell, trained, result,
                                 self.training_settings, self.exact_seconds)
            if self.store is not None:
                self._set_phase("saving")
                try:
                    outcome.run_id = store_outcome(self.store, outcome)
                except Exception as exc:  # noqa: BLE001 - the run stays on screen; say why it was not kept
                    log.exception("storing the run failed")
                    outcome.store_error = f"the run could not be saved in the history: {exc}"
            else:
                outcome.store_error = self.store_error
            with self._lock:
                self.outcome = outcome
                self._phase = "done"
                self._t_end = time.perf_counter()
        except Exception as exc:  # noqa: BLE001 - shown to the user as a message, logged in full
            log.exception("training run failed")
            with self._lock:
                self._error = str(exc) or exc.__class__.__name__
                self._phase = "failed"
                self._t_end = time.perf_counter()
