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

import base64
import logging
import multiprocessing
import threading
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

from ..cell import Cell
from ..plan import Plan, episode_plan, validate_plan
from ..policies import make_policy
from ..product import Product, parse_product
from ..settings import CellSettings
from ..training import EpisodeInfo, TrainingSettings

log = logging.getLogger(__name__)

EXACT_WORKERS = 1
"""Solver threads for the exact optimum beside a plan: one, so that on a 2-core server the
dashboard keeps a core and its progress line keeps moving while the solver runs."""

LEARNED, COPILOT, OPTIMUM = "learned plan", "copilot alone", "exact plan"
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
class RunResult:
    """A finished run (or, while the agents train, the best plan known so far): the plan handed over,
    the plans of the other methods beside it, the agents, where it was stored."""

    product: Product
    product_data: bytes
    cell_settings: CellSettings
    training_settings: TrainingSettings
    plan: Plan
    """The plan handed over: the best the product knows (:func:`hrc_core.planning.best_plan`)."""
    agents: bytes
    copilot_plan: Plan
    exact: ExactSummary
    plan_problems: list = field(default_factory=list)
    """validate_plan's findings on the plan handed over (empty when valid)."""
    run_id: int | None = None
    store_error: str | None = None
    agents_source: str | None = None
    """Where saved agents came from when the plan was made with them, without training (else None)."""
    learned_plan: Plan | None = None
    """The trained agents' plan (None while they train)."""
    method: str = "learned"
    """Which method's plan was handed over: ``exact``, ``learned`` or ``copilot``."""
    headline: str = ""
    """How the plan came to be, in one line (``proven optimal``, ...)."""
    preliminary: bool = False
    """True while the agents still train: the plan is the best of the exact plan and the copilot's."""

    @property
    def stopped(self) -> bool:
        return bool(self.plan.training and self.plan.training.get("stopped"))

    def kpis_by_plan(self) -> dict[str, dict]:
        out = {}
        if self.exact.plan is not None:
            out[OPTIMUM] = self.exact.plan.kpis
        if self.learned_plan is not None:
            out[LEARNED] = self.learned_plan.kpis
        out[COPILOT] = self.copilot_plan.kpis
        return out

    def comparisons(self) -> dict:
        """What is stored beside the plan: the other plans' KPIs and the exact status."""
        return {"method": self.method, "headline": self.headline,
                "learned": self.learned_plan.kpis if self.learned_plan is not None else None,
                "copilot": self.copilot_plan.kpis,
                "exact": {"status": self.exact.status, "message": self.exact.message,
                          "kpis": self.exact.plan.kpis if self.exact.plan is not None else None,
                          "bound": self.exact.bound}}


METHOD_LABELS = {"exact": OPTIMUM, "learned": LEARNED, "copilot": COPILOT}
"""The name of each method's plan on the page and in the report."""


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
    from .. import exact  # OR-Tools is imported only when an optimum is computed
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


def _exact_summary(cand, time_limit: float) -> ExactSummary:
    """The Plan page's summary of the planning path's exact candidate."""
    if cand is None:
        return ExactSummary("skipped", "not computed")
    if cand.plan is None:
        return ExactSummary(cand.status or "skipped", cand.message)
    msg = ("proven optimal" if cand.status == "OPTIMAL" else
           proof_out_of_reach(cand.status, SimpleNamespace(gap=cand.gap, bound=cand.bound), time_limit))
    if cand.se is not None:
        msg += f"; played with repair under variable times or failures (mean reward {cand.score:.2f})"
    return ExactSummary(cand.status, msg, cand.plan, cand.bound, cand.score)


def run_result(product: Product, product_data: bytes, cell: Cell, result, training_settings: TrainingSettings,
               time_limit: float, agents: bytes = b"", preliminary: bool = False) -> RunResult:
    """A :class:`RunResult` from the planning path's :class:`hrc_core.planning.PlanningResult`."""
    cands = result.candidates
    unit = " s" if product.has_nominal_times else ""
    learned = cands.get("learned")
    return RunResult(product=product, product_data=product_data, cell_settings=cell.settings,
                     training_settings=training_settings, plan=result.plan, agents=agents,
                     copilot_plan=cands["copilot"].plan, exact=_exact_summary(cands.get("exact"), time_limit),
                     plan_problems=validate_plan(result.plan, product),
                     learned_plan=learned.plan if learned is not None else None, method=result.method,
                     headline=result.headline(unit), preliminary=preliminary)


def best_so_far(cell: Cell, candidates: dict):
    """The planning result of the candidates known before training (the page shows it at once)."""
    from ..planning import PlanningResult, choose, hand_over
    method = choose(candidates)
    return PlanningResult(hand_over(method, candidates), method, dict(candidates), uncertain=cell.settings.uncertain)


def finish_run(product: Product, product_data: bytes, cell: Cell, training_settings: TrainingSettings,
               exact_seconds: float, stages=None, agents=None) -> RunResult:
    """The planning path's plan for ``cell`` and the plans beside it (:func:`hrc_core.planning.best_plan`)."""
    from ..planning import best_plan
    result = best_plan(cell, training_settings, time_limit=exact_seconds, stages=stages, agents=agents)
    trained = result.trained
    return run_result(product, product_data, cell, result, training_settings, exact_seconds,
                      trained.to_bytes() if trained is not None else b"")


def plan_with_agents(product: Product, product_data: bytes, agents_bytes: bytes, cell_settings: CellSettings,
                     exact_seconds: float = 0.0, store=None, source: str = "a saved agents file") -> RunResult:
    """The plan of saved agents on ``product`` under ``cell_settings``, without training, and its comparisons.

    The agents are the learned candidate of the planning path (the best plan is handed over). Raises
    :class:`hrc_core.training.AgentsError` when the file is not saved agents or they were trained on
    another product. Stored like a run when ``store`` is given (``store_error`` says why not, when it fails).
    """
    from ..training import TrainedAgents
    cell = Cell(product, cell_settings)
    trained = TrainedAgents.load(agents_bytes, product, cell)     # once, on the run's cell, anchor and all
    result = finish_run(product, product_data, cell, trained.settings, exact_seconds, agents=trained)
    result.agents = agents_bytes                    # the file as it came: nothing was trained
    result.agents_source = source
    if store is not None:
        try:
            result.run_id = store_run_result(store, result)
        except Exception as exc:  # noqa: BLE001 - the plan stays on screen; say why it was not kept
            log.exception("storing the run failed")
            result.store_error = f"the run could not be saved in the history: {exc}"
    return result


def store_run_result(store, result: RunResult) -> int:
    """Write a finished run to ``store`` (one transaction, committed at once)."""
    return store.add_run(
        product_name=result.product.name, product_csv=result.product_data,
        cell_settings=result.plan.settings, training_settings=result.training_settings.to_dict(),
        plan_json=result.plan.to_json(), kpis=result.plan.kpis, agents=result.agents,
        comparisons=result.comparisons(), stopped=result.stopped,
        wall_seconds=float((result.plan.training or {}).get("wall_seconds", 0.0)))


# ---------------------------------------------------------------- a run result as JSON (pipe, browser session)
def _b64(data: bytes) -> str:
    return base64.b64encode(data or b"").decode("ascii")


def _unb64(text: str | None) -> bytes:
    return base64.b64decode(text or "")


def run_result_doc(result: RunResult) -> dict:
    """A finished run as JSON-able data (the agents apart); :func:`restore_run_result` reads it."""
    ex = result.exact
    return {"product_data": _b64(result.product_data), "product_name": result.product.name,
            "cell_settings": result.cell_settings.to_dict(),
            "training_settings": result.training_settings.to_dict(),
            "plan": result.plan.to_json(), "copilot_plan": result.copilot_plan.to_json(),
            "exact": {"status": ex.status, "message": ex.message, "bound": ex.bound, "reward": ex.reward,
                      "plan": ex.plan.to_json() if ex.plan is not None else None},
            "plan_problems": [str(p) for p in result.plan_problems],
            "run_id": result.run_id, "store_error": result.store_error, "agents_source": result.agents_source,
            "learned_plan": result.learned_plan.to_json() if result.learned_plan is not None else None,
            "method": result.method, "headline": result.headline, "preliminary": result.preliminary}


def restore_run_result(doc: dict, agents: bytes | None) -> RunResult:
    """The :class:`RunResult` of :func:`run_result_doc` and its agents."""
    data = _unb64(doc["product_data"])
    ex = doc.get("exact") or {}
    exact = ExactSummary(ex.get("status", "unknown"), ex.get("message", "not recorded"),
                         Plan.from_json(ex["plan"]) if ex.get("plan") else None, ex.get("bound"), ex.get("reward"))
    return RunResult(product=parse_product(data, doc["product_name"]), product_data=data,
                     cell_settings=CellSettings.from_dict(doc["cell_settings"]),
                     training_settings=TrainingSettings.from_dict(doc["training_settings"]),
                     plan=Plan.from_json(doc["plan"]), agents=agents or b"",
                     copilot_plan=Plan.from_json(doc["copilot_plan"]), exact=exact,
                     plan_problems=list(doc.get("plan_problems") or []), run_id=doc.get("run_id"),
                     store_error=doc.get("store_error"), agents_source=doc.get("agents_source"),
                     learned_plan=Plan.from_json(doc["learned_plan"]) if doc.get("learned_plan") else None,
                     method=doc.get("method", "learned"), headline=doc.get("headline", ""),
                     preliminary=bool(doc.get("preliminary", False)))


# ---------------------------------------------------------------- the training process
PROGRESS_SEND_SECONDS = 0.1
"""The training process sends its episodes to the server in batches at most this often."""
_CONTEXT = None


def _context():
    """Processes come from a fork server that has the model imported: a clean start, forked in milliseconds."""
    global _CONTEXT
    if _CONTEXT is None:
        try:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(["hrc_core.dashboard.jobs", "hrc_core.training"])
        except ValueError:  # no fork server on this platform
            ctx = multiprocessing.get_context("spawn")
        _CONTEXT = ctx
    return _CONTEXT


def _train_in_process(conn, stop, skip_exact, product_data: bytes, product_name: str, cell: dict,
                      training: dict, exact_seconds: float) -> None:
    """The planning process: the exact plan and the copilot's first (sent at once as a preliminary
    result), then training, then the best of the three; progress in batches on ``conn``."""
    from ..planning import Stages
    try:
        product = parse_product(product_data, product_name)
        the_cell = Cell(product, CellSettings.from_dict(cell))
        settings = TrainingSettings.from_dict(training)
        batch, last = [], [time.perf_counter()]

        def on_progress(info: EpisodeInfo) -> bool:
            now = time.perf_counter()
            batch.append((info.episode, info.reward_human, info.reward_cobot, info.reward_total, now))
            if now - last[0] >= PROGRESS_SEND_SECONDS:
                conn.send(("progress", list(batch)))
                batch.clear()
                last[0] = now
            return not stop.is_set()

        known: dict = {}

        def on_stage(name: str) -> None:
            if name == "training" and known:
                first = run_result(product, product_data, the_cell, best_so_far(the_cell, known),
                                   settings, exact_seconds, preliminary=True)
                conn.send(("preliminary", run_result_doc(first)))
            conn.send(("phase", "planning" if name == "choosing" else name))

        stages = Stages(on_candidate=lambda c, cands: known.update(cands), on_progress=on_progress,
                        should_stop=stop.is_set, on_stage=on_stage)
        result = finish_run(product, product_data, the_cell, settings,
                            0.0 if skip_exact.is_set() else exact_seconds, stages)
        if batch:
            conn.send(("progress", list(batch)))
        conn.send(("outcome", run_result_doc(result), result.agents))
    except Exception as exc:  # noqa: BLE001 - the server shows it as the run's failure
        log.exception("training process failed")
        conn.send(("error", str(exc) or exc.__class__.__name__))
    finally:
        conn.close()


# ---------------------------------------------------------------- the job
@dataclass
class Progress:
    """A copy of a job's progress, safe to read while the thread runs."""

    phase: str
    """``exact`` (the exact solve), ``copilot``, ``training``, ``planning`` (choosing the best plan),
    ``saving``, ``done`` or ``failed``."""
    episode: int
    episodes: int
    elapsed: float
    seconds_left: float | None
    rewards_human: list[float]
    rewards_cobot: list[float]
    rewards_total: list[float]
    stop_requested: bool
    error: str | None = None
    exact_seconds: float = 0.0
    """The exact optimum's time limit, spent after training (said in the time left)."""

    @property
    def fraction(self) -> float:
        return min(1.0, self.episode / self.episodes) if self.episodes else 0.0

    def text(self) -> str:
        """A line for people: where the run is and about how long it has left."""
        if self.phase == "training":
            left = (f", about {_duration(self.seconds_left)} of training left" if self.seconds_left is not None
                    else "")
            stop = " (stopping after this episode)" if self.stop_requested else ""
            return (f"Episode {self.episode} of {self.episodes}{left}; "
                    f"{self.elapsed:.1f} s elapsed{stop}")
        if self.phase == "exact":
            return (f"Solving the exact model (up to {_duration(self.exact_seconds)}); "
                    f"{self.elapsed:.1f} s elapsed")
        if self.phase == "copilot":
            return f"Playing the fuzzy copilot alone; {self.elapsed:.1f} s elapsed"
        if self.phase == "planning":
            return (f"Training done ({self.episode} episodes); choosing the best plan; "
                    f"{self.elapsed:.1f} s elapsed")
        if self.phase == "saving":
            return f"Saving the run; {self.elapsed:.1f} s elapsed"
        if self.phase == "failed":
            return f"The run failed: {self.error}"
        return f"Done: {self.episode} episodes in {self.elapsed:.1f} s"


class LiveCurve:
    """The Plan page's live reward curve during training, built again only when episodes were played.

    The page redraws the curve every few seconds; :meth:`figure` returns the
    figure it built last unless the job has played more episodes since (or is
    another job), so an unchanged curve costs neither a copy of the rewards
    nor a new figure. ``None`` until the first episode ends: nothing to draw.
    """

    def __init__(self, title: str = "Reward per episode (live)"):
        self.title = title
        self.built = 0
        """How many figures this cache has built (a test counts them)."""
        self._key: tuple[int, int] | None = None
        self._figure = None

    def figure(self, job: "TrainingJob"):
        from . import plots   # plotly: only where a figure is drawn
        episode = job.snapshot(rewards=False).episode
        if episode == 0:
            return None
        key = (id(job), episode)
        if key != self._key:
            snap = job.snapshot()
            self._figure = plots.reward_curves_figure(snap.rewards_human, snap.rewards_cobot, snap.rewards_total,
                                                      snap.episodes, self.title)
            self._key = (id(job), snap.episode)
            self.built += 1
        return self._figure


RATE_WINDOW = 0.5
"""The time-left estimate uses the rate of the latest half of the episodes done: episodes slow down
as the replay memory fills and learning starts, so the first episodes' rate is too optimistic."""


def seconds_left(times: list[float], done: int, total: int, elapsed: float) -> float:
    """Seconds until ``total`` episodes, from the rate of the latest episodes (``times``: their ends)."""
    if done >= total:
        return 0.0
    times = times[-done:] if done else []
    first = int(len(times) * (1 - RATE_WINDOW))
    if len(times) - first >= 2 and times[-1] > times[first]:
        rate = (times[-1] - times[first]) / (len(times) - 1 - first)
    else:
        rate = elapsed / max(done, 1)
    return rate * (total - done)


def _duration(s: float) -> str:
    if s < 60:
        return f"{max(s, 0):.0f} s"
    m, sec = divmod(int(round(s)), 60)
    return f"{m} min {sec:02d} s"


class TrainingJob:
    """One training run in a daemon thread, with progress, a stop flag and the result."""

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
        self.result: RunResult | None = None
        self.preliminary: RunResult | None = None
        """While the agents train: the best plan known before training (the exact plan or the copilot's)."""
        self._lock = threading.Lock()
        ctx = _context()
        self._stop = ctx.Event()
        self._skip_exact = ctx.Event()
        self._process = None
        self._exact_expected = getattr(cell_settings, "outcome_model", None) == "crisp" and exact_seconds > 0
        self._phase = "exact" if self._exact_expected else "training"
        self._episode = 0
        self._rewards: tuple[list, list, list] = ([], [], [])
        self._error: str | None = None
        self._t0 = 0.0
        self._t_end: float | None = None
        self._thread: threading.Thread | None = None
        self.cancelled = False
        """True once :meth:`cancel` was called (its browser session was gone)."""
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

    def cancel(self) -> None:
        """Stop for good, nobody watching: after the episode in hand, without the exact optimum.

        The plan of the agents so far is still built and stored (marked stopped early).
        """
        self.exact_seconds = 0.0
        self.cancelled = True
        self._skip_exact.set()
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
                left = seconds_left(self.progress_times, k, n, elapsed)
            r = [list(x) for x in self._rewards] if rewards else [[], [], []]
            exact = self.exact_seconds if self._exact_expected else 0.0
            return Progress(self._phase, k, n, elapsed, left, r[0], r[1], r[2], self._stop.is_set(),
                            self._error, exact)

    # ------------------------------------------------------------ the thread
    def _on_progress(self, batch: list) -> None:
        with self._lock:
            for episode, human, cobot, total, stamp in batch:
                self._episode = episode
                self._rewards[0].append(human)
                self._rewards[1].append(cobot)
                self._rewards[2].append(total)
                self.progress_times.append(stamp)

    def _set_phase(self, phase: str) -> None:
        with self._lock:
            self._phase = phase

    def _run(self) -> None:
        """The job's thread: start the training process, follow it, store its result.

        Training runs in a process of its own, so the server's threads never
        wait for it (nor it for them, on one interpreter lock): watching the
        page costs the run little (benchmarks/app_latency.py, part 3).
        """
        try:
            ctx = _context()
            receive, send = ctx.Pipe(duplex=False)
            self._process = ctx.Process(
                target=_train_in_process, name="hrc-training", daemon=True,
                args=(send, self._stop, self._skip_exact, self.product_data, self.product.name,
                      self.cell_settings.to_dict(), self.training_settings.to_dict(), self.exact_seconds))
            self._process.start()
            send.close()
            result = None
            while result is None:
                try:
                    msg = receive.recv()
                except EOFError:
                    self._process.join(5)
                    raise RuntimeError("the training process ended unexpectedly (exit code "
                                       f"{self._process.exitcode})") from None
                if msg[0] == "progress":
                    self._on_progress(msg[1])
                elif msg[0] == "preliminary":
                    first = restore_run_result(msg[1], None)
                    first.product = self.product
                    with self._lock:
                        self.preliminary = first
                elif msg[0] == "phase":
                    self._set_phase(msg[1])
                elif msg[0] == "error":
                    raise RuntimeError(msg[1])
                elif msg[0] == "outcome":
                    result = restore_run_result(msg[1], msg[2])
                    result.product = self.product
            receive.close()
            self._process.join(10)
            if self.store is not None:
                self._set_phase("saving")
                try:
                    result.run_id = store_run_result(self.store, result)
                except Exception as exc:  # noqa: BLE001 - the run stays on screen; say why it was not kept
                    log.exception("storing the run failed")
                    result.store_error = f"the run could not be saved in the history: {exc}"
            else:
                result.store_error = self.store_error
            with self._lock:
                self.result = result
                self._phase = "done"
                self._t_end = time.perf_counter()
        except Exception as exc:  # noqa: BLE001 - shown to the user as a message, logged in full
            log.exception("training run failed")
            with self._lock:
                self._error = str(exc) or exc.__class__.__name__
                self._phase = "failed"
                self._t_end = time.perf_counter()
