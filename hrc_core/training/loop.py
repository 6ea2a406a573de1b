"""The training loop (:func:`train`) and one training episode (:class:`_EpisodeLearner`: the collaborative
intelligence module, Algorithm 6)."""
from __future__ import annotations

import random
import time
from typing import Callable

import numpy as np

from ..agents import DQNAgent, configure_blas_threads, configure_torch_threads
from ..cell import COBOT, HUMAN, Cell, Episode
from ..policies import Copilot
from .anchor import PlanAnchor
from .callbacks import EarlyStop, KeepBest, RobustKeepBest, TrainingCallback
from .encoder import StateEncoder
from .recorders import LookaheadRecorder, OneStepRecorder, Transition
from .results import EpisodeInfo, TrainingResult, convergence_episode
from .settings import TrainingSettings
from .trained import TrainedAgents


def train(cell: Cell, settings: TrainingSettings = TrainingSettings(),
          on_progress: Callable[[EpisodeInfo], bool | None] | None = None,
          make_agent: Callable[..., DQNAgent] = DQNAgent,
          should_stop: Callable[[], bool] | None = None,
          anchor: PlanAnchor | None = None) -> tuple[TrainedAgents, TrainingResult]:
    """Train both agents on ``cell``; return them and the per-episode result.

    ``on_progress`` is called after every episode with an :class:`EpisodeInfo`;
    returning ``False`` stops the run (the agents trained so far are returned, or,
    with ``keep_best``, the best of them).
    ``make_agent(state_dim, n_actions, config, seed)`` builds each agent (the
    benchmarks swap in a reference implementation); it needs ``act``,
    ``remember``, ``maybe_update`` and, when the best plan's agents are kept,
    ``snapshot`` and ``restore``.
    ``should_stop()``, when given, is asked during robust selection's scoring (which plays up to
    ``validation`` + 2 × ``validation_confirm`` episodes between two training episodes): a stop
    request ends the scoring at once, so that ``on_progress``'s stop is not held up by it; the
    snapshot being scored is not kept.
    ``anchor``: the plan to anchor the agents to (with ``settings.anchoring.enabled``), on any cell of the crisp
    model; by default an uncertain cell solves its own (:meth:`PlanAnchor.solve`) and a cell without
    uncertainty has none.
    """
    configure_torch_threads(1)
    configure_blas_threads(1)
    # ---- seeding: everything random in a run comes from here
    s = settings.seed
    encoder = StateEncoder(cell, settings.tool_state, settings.wait_action, settings.failure_prior)
    human = make_agent(encoder.dims[HUMAN], encoder.n_actions, settings.agent_config("human", cell.n), seed=2 * s)
    cobot = make_agent(encoder.dims[COBOT], encoder.n_actions, settings.agent_config("cobot", cell.n), seed=2 * s + 1)
    module_rng = random.Random(f"module-{s}")
    explorer_rng = random.Random(f"explorer-{s}")
    episode_seed = (s * 1_000_003) % (2**31)
    # ----
    agents = (human, cobot)
    trained = TrainedAgents(cell, settings, human, cobot, anchor)
    run = settings.resolve(cell.settings)
    cs = run.learns_on                                                # nominal_training: learn on the nominal
    learn = cell if cs == cell.settings else Cell(cell.product, cs)   # cell, return agents for the run's
    recorder = LookaheadRecorder(agents, run.lookahead) if run.lookahead else OneStepRecorder(agents)
    callbacks: list[TrainingCallback] = [KeepBest(s, learn)] if run.keep_best else []
    if run.robust:                                  # robust selection on the run's uncertain cell
        sel = settings.selection
        callbacks = [RobustKeepBest(cell, sel.episodes, sel.every, learn if learn is not cell else None, s,
                                    sel.margin, settings.anchoring.plan_first, sel.confirm, sel.confirm_margin,
                                    should_stop)]
    if run.early_stop is not None:
        callbacks.append(EarlyStop(run.early_stop))
    result = TrainingResult()
    t0 = time.perf_counter()
    for cb in callbacks:
        cb.on_training_start(trained, result)
    episode = _EpisodeLearner(learn, settings, encoder, agents, recorder, module_rng, explorer_rng)
    episode.trained = trained
    eps = settings.epsilon if settings.exploration != "none" else 0.0
    for k in range(settings.episodes):
        ep, decisions, explored = episode.play(eps, seed=episode_seed + k)
        rh, rc = ep.rewards_by_operator()
        result.rewards_human.append(rh)
        result.rewards_cobot.append(rc)
        result.rewards_total.append(ep.total_reward)
        result.epsilons.append(eps)
        result.copilot_share.append(explored / decisions if decisions else 0.0)
        result.decisions += decisions
        eps *= settings.epsilon_decay
        go_on = all([cb.on_episode_end(k + 1, trained, result) for cb in callbacks])
        if on_progress is not None:
            info = EpisodeInfo(k + 1, settings.episodes, rh, rc, ep.total_reward, result.epsilons[-1],
                               result.copilot_share[-1], time.perf_counter() - t0)
            if on_progress(info) is False:
                result.stopped = True
                break
        if not go_on:
            break
    for cb in callbacks:
        cb.on_training_end(trained, result)
    result.wall_seconds = time.perf_counter() - t0
    if trained.anchor is not None:
        result.wall_seconds += trained.anchor.seconds        # the anchor's solve is part of training
    result.converged_episode = convergence_episode(result.rewards_total)
    return trained, result


class _EpisodeLearner:
    """One training episode: the collaborative intelligence module picks, each decision is charged
    its reward and its share of the clock, and the recorder turns decisions into transitions."""

    def __init__(self, cell: Cell, settings: TrainingSettings, encoder: StateEncoder,
                 agents: tuple[DQNAgent, DQNAgent], recorder, module_rng: random.Random,
                 explorer_rng: random.Random):
        self.cell = cell
        self.encoder = encoder
        self.agents = agents
        self.recorder = recorder
        self.module_rng = module_rng
        self.explorer_rng = explorer_rng
        self.copilot = Copilot(cell) if settings.exploration == "fuzzy" else None
        self.use_prior = settings.reward_prior
        self.no_action = np.zeros(encoder.n_actions, bool)
        self.trained: TrainedAgents | None = None
        """Set by :func:`train`: with plan-anchored agents, its ``anchored`` biases the choices."""

    def reward_of(self, op: int, action: int, ep: Episode) -> float:
        """The reward a decision earned once its attempt has ended (0 for a wait)."""
        if action == self.encoder.wait:
            return 0.0
        return self.encoder.shaped(ep.last[op]) if self.use_prior else ep.last[op].reward

    def clock(self, op: int, now: float) -> float:
        """The cycle's cost a decision of ``op`` pays (SPEC §2.6): half of α_c · the clock time
        until ``op`` decides again (or the episode ends); each operator pays half the clock, so
        an episode's charges sum to the cycle cost. 0 under objective ``thesis``."""
        share = self.cell.cycle_cost(now - self.since[op]) / 2
        self.since[op] = now
        return share

    def play(self, eps: float, seed: int) -> tuple[Episode, int, int]:
        """Play one episode with exploration rate ``eps``; the episode, its decisions, the explorer's."""
        encoder, agents, recorder = self.encoder, self.agents, self.recorder
        recorder.start_episode()
        pending: list = [None, None]          # each operator's open decision (the recorder's handle)
        actions = [0, 0]                      # and its action
        counts = [0, 0]                       # decisions, explorer decisions
        self.since = [0.0, 0.0]               # each operator's clock share runs from 0 (its first decision
                                              # also pays for any wait before it) to its next decision

        def policy(ep: Episode, op: int, cands: list[int]) -> tuple[int, str] | None:
            state = encoder.state(ep, op)
            mask = encoder.mask(cands, encoder.can_wait(ep, op))
            prior = encoder.prior(ep, op, cands) if self.use_prior else None
            if pending[op] is not None:
                r = self.reward_of(op, actions[op], ep) - self.clock(op, ep.time)
                recorder.close(pending[op], r, state, mask, prior)
            counts[0] += 1
            if eps > self.module_rng.random():
                counts[1] += 1
                if self.copilot is not None:
                    task, who = self.copilot.choose(op, cands), "fuzzy"
                else:
                    task, who = cands[self.explorer_rng.randrange(len(cands))], "random"
            elif self.trained is not None and self.trained.anchor is not None:
                biased = self.trained.anchored(prior, ep, op, cands, encoder.wait is not None and bool(mask[encoder.wait]))
                task, who = agents[op].act(state, mask, biased), "rl"
            else:
                task, who = agents[op].act(state, mask, prior), "rl"
            p_task = float(prior[task]) if self.use_prior else 0.0
            pending[op] = recorder.decided(Transition(op, state, task, p_task))
            actions[op] = task
            return None if task == encoder.wait else (task, who)

        ep = self.cell.run(policy, seed=seed)
        end = ep.makespan
        # an operator that never decided leaves its half of the clock to the other one's last decision
        idle_share = [self.clock(op, end) if pending[op] is None else 0.0 for op in (HUMAN, COBOT)]
        for op in (HUMAN, COBOT):
            if pending[op] is not None:
                r = self.reward_of(op, actions[op], ep) - self.clock(op, end) - idle_share[1 - op]
                recorder.close_last(pending[op], r, encoder.state(ep, op), self.no_action)
        recorder.end_episode(self.no_action)
        return ep, counts[0], counts[1]
