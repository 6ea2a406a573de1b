"""What :func:`hrc_core.training.train` calls around the episodes: the kept snapshot (:class:`KeepBest`,
robust selection :class:`RobustKeepBest`) and early stopping (:class:`EarlyStop`)."""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np

from ..cell import Cell
from .results import TrainingResult, flat_rewards
from .settings import CONFIRM_SEED0, PLAN_BONUS, VALIDATION_SEED0

if TYPE_CHECKING:
    from .trained import TrainedAgents


class TrainingCallback:
    """Called by :func:`train` around the episodes, in the manner of Stable-Baselines3's callbacks."""

    def on_training_start(self, trained: "TrainedAgents", result: TrainingResult) -> None:
        pass

    def on_episode_end(self, episode: int, trained: "TrainedAgents", result: TrainingResult) -> bool:
        """After training episode ``episode`` (1-based); False stops the run."""
        return True

    def on_training_end(self, trained: "TrainedAgents", result: TrainingResult) -> None:
        pass


class KeepBest(TrainingCallback):
    """Stable-Baselines3's ``EvalCallback`` with its best model: play the plan's greedy episode
    before training and after every episode, and give back at the end the agents whose plan
    earned most (``result.plan_rewards``, ``result.kept_episode``)."""

    def __init__(self, seed: int, cell: Cell | None = None):
        self.seed = seed
        self.cell = cell
        """The cell the plan is played on (the cell learned on; None: the agents' own)."""
        self.best = -float("inf")
        self.kept: list | None = None

    def _evaluate(self, trained: "TrainedAgents", result: TrainingResult, episode: int) -> None:
        r = (self.cell or trained.cell).run(trained.policy, seed=self.seed).total_reward
        result.plan_rewards.append(r)
        if r > self.best:
            self.best, self.kept, result.kept_episode = r, [a.snapshot() for a in trained.agents], episode

    def on_training_start(self, trained, result) -> None:
        self._evaluate(trained, result, 0)

    def on_episode_end(self, episode, trained, result) -> bool:
        self._evaluate(trained, result, episode)
        return True

    def on_training_end(self, trained, result) -> None:
        for agent, snap in zip(trained.agents, self.kept):
            agent.restore(snap)


STOP_CHECK_EPISODES = 20
"""Robust selection's scoring asks ``train``'s ``should_stop`` every this many episodes."""


class _ScoringStopped(Exception):
    """A stop request came while robust selection was scoring a snapshot."""


class RobustKeepBest(TrainingCallback):
    """Robust selection (``TrainingSettings.selection``, a cell with uncertainty): score candidate
    snapshots by their mean reward over ``episodes`` greedy episodes on the uncertain ``cell``, on
    the validation seeds, and give back the best at the end (the untrained agents, episode 0, are
    scored first and kept on ties, so the agents returned never score below them there).

    A snapshot is scored every ``every`` episodes and, with ``nominal`` (the cell learned on when
    the agents learn on the nominal cell), whenever the greedy plan on ``nominal`` is one not seen
    before; that plan's reward is recorded in ``result.plan_rewards`` as :class:`KeepBest` does.
    With ``confirm`` episodes a candidate that beats the kept snapshot on the validation seeds by
    ``margin`` must beat it on the ``confirm`` confirmation seeds too, by ``confirm_margin``."""

    def __init__(self, cell: Cell, episodes: int, every: int, nominal: Cell | None = None, seed: int = 0,
                 margin: float = 0.0, plan_first: bool = False, confirm: int = 0, confirm_margin: float = 0.0,
                 should_stop: Callable[[], bool] | None = None):
        self.cell = cell
        self.should_stop = should_stop
        self.confirm_seeds = range(CONFIRM_SEED0, CONFIRM_SEED0 + confirm)
        self.confirm_margin = confirm_margin
        self.kept_confirm: np.ndarray | None = None
        """The kept snapshot's rewards on the confirmation episodes (None: not scored there yet)."""
        self.candidate_confirm: np.ndarray | None = None
        """The last candidate's rewards on the confirmation episodes (what :meth:`confirmed` judged)."""
        self.plan_first = plan_first
        self.margin = margin
        self.kept_rewards: np.ndarray | None = None
        self.seeds = range(VALIDATION_SEED0, VALIDATION_SEED0 + episodes)
        self.every = every
        self.nominal = nominal
        self.seed = seed
        self.best = -float("inf")
        self.kept: list | None = None
        self.plans: set = set()

    def rewards(self, trained: "TrainedAgents", seeds: range | None = None) -> np.ndarray:
        """The episode rewards of the agents' greedy policy on the validation episodes (or ``seeds``).
        Once a snapshot is kept, ``should_stop`` is asked every ``STOP_CHECK_EPISODES`` episodes, and a
        stop request ends the scoring (:class:`_ScoringStopped`): the snapshot in hand is not kept."""
        out = []
        for n, k in enumerate(self.seeds if seeds is None else seeds):
            if (n % STOP_CHECK_EPISODES == 0 and self.should_stop is not None and self.kept is not None
                    and self.should_stop()):
                raise _ScoringStopped
            out.append(self.cell.run(trained.policy, seed=k).total_reward)
        return np.array(out)

    def score(self, trained: "TrainedAgents") -> float:
        """The mean episode reward of the agents' greedy policy over the validation episodes."""
        return float(np.mean(self.rewards(trained)))

    def better(self, rewards: np.ndarray, kept: np.ndarray | None = None, margin: float | None = None) -> bool:
        """Whether ``rewards`` beat the kept snapshot's (or ``kept``) by more than ``margin`` paired
        standard errors."""
        kept = self.kept_rewards if kept is None else kept
        if kept is None:
            return True
        diff = rewards - kept
        gain = float(diff.mean())
        se = float(diff.std(ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else 0.0
        return gain > 0 and gain > (self.margin if margin is None else margin) * se

    def confirmed(self, trained: "TrainedAgents") -> bool:
        """Whether the candidate in ``trained`` beats the kept snapshot on the confirmation episodes
        (``validation_confirm``): always with no confirmation, or for the first snapshot scored
        (nothing kept yet). Its rewards there become the kept ones when it is kept; the kept
        snapshot's are scored the first time a candidate needs them (most runs keep episode 0 and
        never do)."""
        if not self.confirm_seeds or self.kept is None:
            self.candidate_confirm = None
            return True
        if self.kept_confirm is None:
            now = [a.snapshot() for a in trained.agents]
            for agent, snap in zip(trained.agents, self.kept):
                agent.restore(snap)
            try:
                self.kept_confirm = self.rewards(trained, self.confirm_seeds)
            finally:                         # the candidate's weights back, also when a stop cut it short
                for agent, snap in zip(trained.agents, now):
                    agent.restore(snap)
        self.candidate_confirm = self.rewards(trained, self.confirm_seeds)
        return self.better(self.candidate_confirm, self.kept_confirm, self.confirm_margin)

    def _evaluate(self, trained: "TrainedAgents", result: TrainingResult, episode: int) -> None:
        due = episode % self.every == 0
        if self.nominal is not None:
            ep = self.nominal.run(trained.policy, seed=self.seed)
            result.plan_rewards.append(ep.total_reward)
            plan = tuple((a.operator, a.task, a.start) for a in ep.attempts)
            if plan not in self.plans:
                self.plans.add(plan)
                due = True
        if not due:
            return
        try:
            self._score(trained, result, episode)
        except _ScoringStopped:              # a stop request: the run ends after this episode
            pass

    def _score(self, trained: "TrainedAgents", result: TrainingResult, episode: int) -> None:
        rewards = self.rewards(trained)
        r = float(rewards.mean())
        result.validation_rewards.append((episode, r))
        if self.better(rewards) and self.confirmed(trained):
            self.best, self.kept, result.kept_episode = r, [a.snapshot() for a in trained.agents], episode
            self.kept_rewards, self.kept_confirm = rewards, self.candidate_confirm

    def on_training_start(self, trained, result) -> None:
        self.plan_only = False
        if self.plan_first and trained.anchor is not None and trained.anchor_bonus < PLAN_BONUS:
            # the plan played exactly (repair) is the reference; the setting's bonus must beat it
            bonus, trained.anchor_bonus = trained.anchor_bonus, PLAN_BONUS
            plan = self.rewards(trained)
            self.kept_rewards = plan
            trained.anchor_bonus = bonus
            if not self.better(self.rewards(trained)):
                trained.anchor_bonus = PLAN_BONUS
                self.plan_only = True    # no value can overrule the plan now: learning would change nothing
            result.anchor_scores = {PLAN_BONUS: float(plan.mean())}
            self.kept_rewards = None
        self._evaluate(trained, result, 0)

    def on_episode_end(self, episode, trained, result) -> bool:
        if self.plan_only:
            return False
        self._evaluate(trained, result, episode)
        return True

    def on_training_end(self, trained, result) -> None:
        for agent, snap in zip(trained.agents, self.kept):
            agent.restore(snap)


class EarlyStop(TrainingCallback):
    """Stop once the kept plan has not improved for ``patience`` episodes and the training
    reward is flat over them (in the manner of Stable-Baselines3's
    ``StopTrainingOnNoModelImprovement``); it reads what :class:`KeepBest` records, after it."""

    def __init__(self, patience: int):
        self.patience = patience

    def on_episode_end(self, episode, trained, result) -> bool:
        if episode - result.kept_episode < self.patience or not flat_rewards(result.rewards_total, self.patience):
            return True
        result.early_stop_episode = episode
        return False
