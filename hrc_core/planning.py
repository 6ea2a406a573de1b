"""The planning path (SPEC §5): the best plan the product knows for a run's settings.

One function, :func:`best_plan`, is what the command line's ``plan``, the dashboard's Plan
page, studies and the reports call. It

1. solves the exact model first (:func:`exact_candidate`): the proven optimum where it is in
   reach, the best plan found and its gap otherwise; on an uncertain cell the nominal optimum
   is played as ``repair`` plays it;
2. trains the agents anchored to that plan (:func:`learned_candidate`), on every cell of the
   crisp model, so that the untrained agents start from it and what is learned decides where to
   deviate;
3. plays the fuzzy copilot alone (:func:`copilot_candidate`);

and hands over the best of the three under the run's objective (:func:`choose`; ties: the
shorter makespan, then exact, learned, copilot in that order). On a cell without uncertainty a
candidate's score is its plan's episode reward; with variable times or failures one episode
says little, so each candidate is scored by its mean reward over :data:`SCORE_EPISODES` episodes
on seeds apart from training's, validation's and the benchmarks' (:data:`SCORE_SEED0`), and the
plan handed over is the winner's episode on the run's seed.

``method`` (``plan --method``) picks what is handed over: ``best`` (the default), or one
candidate whatever it scores: ``learned`` (the thesis's plan, for reproduction; the ``thesis``
preset implies it), ``exact`` or ``copilot``. The plan records ``settings.method`` (which one it
is) and ``candidates`` (each computed method's KPIs and score, and the exact plan's status and gap).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

from .cell import Cell
from .plan import Plan, episode_plan
from .policies import Copilot, FixedListPolicy, nominal_cell

METHODS = ("best", "learned", "exact", "copilot")
"""What ``plan --method`` hands over: the best of the candidates, or one of them whatever it scores."""
CANDIDATES = ("exact", "learned", "copilot")
"""The candidates, in the order that breaks a tie of score and makespan."""
EXACT_TIME_LIMIT = 60.0
"""Seconds the exact solve of the planning path may take (``optimal``'s default). The solve ends as soon
as it proves the optimum (the electric meter: about 2 s), so the limit costs time only where the proof is
out of reach. It was 20 s; at 20 s with one worker the three hardest cases of ``benchmarks/best_plan.py``
stayed 1.4-6.8 % from their bound (generated 100 at 100/0/0 and 0/100/0, generated 50 with times in seconds
at 100/0/0), while 60 s proves two of them and leaves the third within 0.01 %
(``benchmarks/results/best_plan.txt``, docs/exact.md)."""
EXACT_WORKERS = 1
"""Solver threads: one, as ``repair`` and :meth:`hrc_core.training.PlanAnchor.solve` solve it, so that
the plan, and the agents anchored to it, repeat run to run and wherever a study's row runs. CP-SAT's
parallel portfolio may return another of several tied optima each time (a study on Ray then differed
from the same study run serially), and its repeatable mode (``interleave_search``) aborted the process
inside OR-Tools 9.15 on a generated product ("Check failed: heuristics.fixed_search != nullptr").
Two free-running threads prove more within the limit on some products (generated 100 with times in
seconds at equal weights: proven in 3.6 s against a 1.81 % gap with one;
benchmarks/results/exact_threads.txt, docs/planning.md)."""
SCORE_EPISODES = 100
"""Episodes that score each candidate on an uncertain cell."""
SCORE_SEED0 = 2**32 + 2**25
"""Scoring episodes use seeds ``SCORE_SEED0 + k``: apart from training's (below 2**31 + 100000),
robust selection's validation (2**32 + k) and confirmation (2**32 + 2**24 + k) seeds and the
benchmarks' evaluation seeds (10000 and up)."""


@dataclass
class Candidate:
    """One method's plan for the run and what the choice compares."""

    method: str
    plan: Plan | None
    """None: not computed, ``message`` says why."""
    score: float | None = None
    """The plan's episode reward on a cell without uncertainty; the mean episode reward over
    :data:`SCORE_EPISODES` scoring episodes on an uncertain one."""
    message: str = ""
    status: str = ""
    """The exact planner's status (``OPTIMAL``, ``FEASIBLE``), ``skipped`` or ``error``; empty for the others."""
    gap: float | None = None
    bound: float | None = None
    seconds: float = 0.0
    se: float | None = None
    """On an uncertain cell: the standard error of ``score``."""
    evaluation: dict | None = None
    """On an uncertain cell: the scoring episodes' :func:`hrc_core.evaluate.evaluate` summary
    (without its rows): mean and p95 makespan, p5 reward, decision time."""

    @property
    def makespan(self) -> float:
        return float(self.plan.kpis["makespan"]) if self.plan is not None else math.inf

    def summary(self) -> dict:
        """What the plan file's ``candidates`` holds for this method."""
        d: dict = {"kpis": self.plan.kpis if self.plan is not None else None, "score": self.score,
                   "seconds": round(self.seconds, 3), "message": self.message}
        if self.se is not None:
            d["score_se"] = self.se
            d["score_episodes"] = SCORE_EPISODES
        if self.evaluation is not None:
            d["evaluation"] = self.evaluation
        if self.method == "exact":
            d.update(status=self.status, gap=self.gap if self.gap is None or math.isfinite(self.gap) else None,
                     bound=self.bound)
        return d


@dataclass
class PlanningResult:
    """What :func:`best_plan` returns: the plan handed over, every candidate, the agents."""

    plan: Plan
    method: str
    candidates: dict[str, Candidate]
    trained: object | None = None
    """The trained agents (:class:`hrc_core.training.TrainedAgents`), when they were trained."""
    training: object | None = None
    """Their :class:`hrc_core.training.TrainingResult`."""
    uncertain: bool = False

    def headline(self, unit: str = "") -> str:
        """The plan's method in one line of plain words."""
        return headline(self.method, self.candidates, self.uncertain, unit)


def headline(method: str, candidates: dict[str, Candidate], uncertain: bool = False, unit: str = "") -> str:
    """``proven optimal``, ``best found, within 2.1 % of the bound``, ``the learned agents beat the
    exact plan by 0.4 under variable times or failures`` ...: how the handed-over plan came to be."""
    ex = candidates.get("exact")
    chosen = candidates[method]
    if method == "exact":
        if uncertain:
            return ("the exact plan of the nominal model, played with repair: the best of the methods "
                    f"under variable times or failures (mean reward {chosen.score:.2f} on "
                    f"{SCORE_EPISODES} episodes)")
        if ex.status == "OPTIMAL":
            return "proven optimal: no plan of this product earns more under these settings"
        if ex.gap is not None and math.isfinite(ex.gap):
            return f"the exact planner's best plan found, within {100 * ex.gap:.1f} % of the bound"
        return "the exact planner's best plan found (no bound within its time limit)"
    ref = ex if ex is not None and ex.plan is not None else None
    who = "the learned agents" if method == "learned" else "the fuzzy copilot alone"
    if ref is None:
        others = [c for m, c in candidates.items() if m != method and c.plan is not None]
        if not others:
            return f"{who}' plan (the only method computed)" if method == "learned" else f"{who}'s plan"
        other = max(others, key=lambda c: c.score)
        return f"{who} {'earn' if method == 'learned' else 'earns'} most: {chosen.score - other.score:+.2f} " \
               f"over the {other.method} plan" + (" (the exact planner does not apply here)" if ex else "")
    diff = chosen.score - ref.score
    if round(chosen.score, SCORE_DIGITS) == round(ref.score, SCORE_DIGITS):
        return (f"{who} tie the exact plan and finish sooner ({chosen.makespan:g}{unit} against "
                f"{ref.makespan:g}{unit})")
    where = " under variable times or failures" if uncertain else ""
    verb = "beat" if method == "learned" else "beats"
    return f"{who} {verb} the exact plan by {diff:.2f}{where}"


# ---------------------------------------------------------------- scoring
def _score(cand: Candidate, cell: Cell, make_policy: Callable[[], Callable]) -> Candidate:
    """On an uncertain cell, :func:`hrc_core.evaluate.evaluate` over the scoring seeds (every
    built-in policy and the agents start each episode afresh); else the plan's episode reward."""
    if cell.settings.uncertain:
        from .evaluate import evaluate
        summary = evaluate(cell, make_policy(), cand.method, SCORE_EPISODES, SCORE_SEED0)
        cand.score, cand.se = summary["mean_reward"], summary["se_reward"]
        cand.evaluation = {k: v for k, v in summary.items() if k != "rows"}
    else:
        cand.score = float(cand.plan.kpis["episode_reward"])
    return cand


# ---------------------------------------------------------------- the candidates
def exact_applies(cell: Cell) -> bool:
    """The exact planner solves the crisp outcome model (on an uncertain cell: its nominal model)."""
    return cell.settings.outcome_model == "crisp"


def exact_candidate(cell: Cell, seed: int = 0, time_limit: float = EXACT_TIME_LIMIT,
                    workers: int | None = None) -> tuple[Candidate, dict | None]:
    """The exact plan (``method exact``) and its per-operator lists (None where it does not apply).

    On a cell without uncertainty the plan is the solver's; with variable times or failures the
    nominal optimum is played as ``repair`` plays it, on the run's seed."""
    t0 = time.perf_counter()
    if not exact_applies(cell):
        return Candidate("exact", None, status="skipped",
                         message="the exact planner solves the crisp outcome model only"), None
    if time_limit <= 0:
        return Candidate("exact", None, status="skipped", message="not computed (time limit 0)"), None
    from .exact import optimal_lists, solve   # OR-Tools only where the exact model is used
    if workers is None:
        workers = EXACT_WORKERS
    try:
        res = solve(nominal_cell(cell), time_limit=time_limit, workers=workers, seed=0)
    except ValueError as exc:          # settings the model does not take (e.g. a negative α_tool)
        return Candidate("exact", None, status="skipped", message=str(exc)), None
    lists = optimal_lists(res)
    status = res.status
    gap = res.gap if math.isfinite(res.gap) else None
    if status == "OPTIMAL":
        message = "proven optimal"
    else:
        message = (f"best plan found within {time_limit:g} s"
                   + (f", within {100 * gap:.1f} % of the bound {res.bound:.2f}" if gap is not None else ""))
    run = {"method": "exact", "policy": "optimal", "time_limit": time_limit, "workers": workers,
           "status": status, "seed": seed}
    if cell.settings.uncertain:
        plan = episode_plan(cell.run(FixedListPolicy(lists), seed=seed), {**run, "policy": "repair"})
    else:
        plan = res.plan
        plan.settings.update(run)
    cand = Candidate("exact", plan, message=message, status=status, gap=gap, bound=res.bound)
    _score(cand, cell, lambda: FixedListPolicy(lists))
    cand.seconds = time.perf_counter() - t0
    return cand, lists


def copilot_candidate(cell: Cell, seed: int = 0) -> Candidate:
    """The fuzzy copilot alone (``method copilot``)."""
    t0 = time.perf_counter()
    copilot = Copilot(cell)          # stateless: one for every episode
    plan = episode_plan(cell.run(copilot, seed=seed), {"method": "copilot", "policy": "fuzzy", "seed": seed})
    cand = _score(Candidate("copilot", plan, message="the fuzzy copilot alone"), cell, lambda: copilot)
    cand.seconds = time.perf_counter() - t0
    return cand


def learned_candidate(cell: Cell, training, anchor_lists: dict | None = None, on_progress=None,
                      should_stop=None, agents=None):
    """The trained agents' greedy plan (``method learned``), the agents and their training result.

    ``anchor_lists`` (the exact plan's, when ``training.anchoring.enabled``) anchors the agents on any cell.
    ``agents``: saved :class:`hrc_core.training.TrainedAgents` to play instead of training."""
    from .training import PlanAnchor, train, trained_plan   # torch only where agents are used
    t0 = time.perf_counter()
    if agents is not None:
        trained, result = agents, None
    else:
        anchor = PlanAnchor(anchor_lists) if (anchor_lists is not None and training.anchoring.enabled) else None
        trained, result = train(cell, training, on_progress, should_stop=should_stop, anchor=anchor)
    plan = trained_plan(trained, result, seed=None if agents is None else training.seed)
    plan.settings["method"] = "learned"
    cand = _score(Candidate("learned", plan, message="the trained agents' greedy plan"), cell,
                  lambda: trained.policy)
    cand.seconds = time.perf_counter() - t0
    return cand, trained, result


SCORE_DIGITS = 6
"""Scores equal to this many decimals tie (the same plan summed in another order differs by ~1e-12)."""


def choose(candidates: dict[str, Candidate]) -> str:
    """The method of the best candidate: highest score (to :data:`SCORE_DIGITS` decimals), then
    shortest makespan, then the order of :data:`CANDIDATES`."""
    ready = [m for m in CANDIDATES if m in candidates and candidates[m].plan is not None]
    return max(ready, key=lambda m: (round(candidates[m].score, SCORE_DIGITS), -candidates[m].makespan,
                                     -CANDIDATES.index(m)))


def hand_over(method: str, candidates: dict[str, Candidate], training_record: dict | None = None) -> Plan:
    """The plan of ``method`` with every candidate's summary (``candidates``) and the run's training record."""
    src = candidates[method].plan
    learned = candidates.get("learned")
    base = learned.plan.settings if learned is not None and learned.plan is not None else {}
    plan = Plan(product=dict(src.product), settings={**base, **src.settings, "method": method},
                attempts=list(src.attempts), kpis=dict(src.kpis),
                training=training_record if training_record is not None else src.training,
                schema=src.schema, extra={**src.extra, "candidates": {m: c.summary() for m, c in candidates.items()}})
    return plan


@dataclass
class Stages:
    """Callbacks of :func:`best_plan` (all optional): a candidate is known; training progress and stop."""

    on_candidate: Callable[[Candidate, dict], None] | None = None
    """``on_candidate(candidate, candidates_so_far)`` as soon as each candidate is known (the page shows
    the exact plan while the agents train)."""
    on_progress: Callable | None = None
    should_stop: Callable[[], bool] | None = None
    on_stage: Callable[[str], None] | None = None
    """``on_stage(name)`` when a stage starts: ``exact``, ``copilot``, ``training``, ``choosing``."""


def best_plan(cell: Cell, training=None, method: str = "best", seed: int | None = None,
              time_limit: float = EXACT_TIME_LIMIT, stages: Stages | None = None, agents=None) -> PlanningResult:
    """The plan handed over for ``cell`` under ``training`` settings (SPEC §5), by ``method``.

    ``agents``: saved trained agents to play instead of training (the learned candidate)."""
    from .training import TrainingSettings
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    training = training or TrainingSettings()
    seed = training.seed if seed is None else seed
    st = stages or Stages()

    def stage(name: str) -> None:
        if st.on_stage is not None:
            st.on_stage(name)

    candidates: dict[str, Candidate] = {}

    def known(c: Candidate) -> None:
        candidates[c.method] = c
        if st.on_candidate is not None and c.plan is not None:
            st.on_candidate(c, candidates)

    lists = None
    needs_exact = method in ("best", "exact") or (method == "learned" and training.anchoring.enabled and agents is None)
    if needs_exact:
        stage("exact")
        cand, lists = exact_candidate(cell, seed, time_limit)
        known(cand)
    if method in ("best", "copilot"):
        stage("copilot")
        known(copilot_candidate(cell, seed))
    trained = result = None
    if method in ("best", "learned"):
        stage("training")
        cand, trained, result = learned_candidate(cell, training, lists, st.on_progress, st.should_stop, agents)
        known(cand)
    stage("choosing")
    chosen = choose(candidates) if method == "best" else method
    if candidates[chosen].plan is None:
        raise ValueError(f"no {chosen} plan: {candidates[chosen].message}")
    record = result.to_dict() if result is not None else None
    return PlanningResult(hand_over(chosen, candidates, record), chosen, candidates, trained, result,
                          cell.settings.uncertain)
