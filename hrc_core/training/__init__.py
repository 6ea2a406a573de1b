"""Training the fuzzy-guided dual DQN on the cell (thesis ch. 7, SPEC §4), and its plan (§5).

Two agents, one for the person and one for the cobot, learn on the one
simulator (:mod:`hrc_core.cell`). At each decision the *collaborative
intelligence module* (Algorithm 6) draws ``N ~ U(0, 1)``: when ``ε > N`` the
explorer picks (the fuzzy copilot, or a random eligible task), otherwise the
agent's DQN does; ``ε`` is multiplied by its decay at the end of each
episode. A transition is stored when its operator next decides (or at the
end of the episode): ``(s, a, r, s', mask(s'), done)``, where ``r`` is the
reward of the attempt ``a`` and ``s'`` the state the operator then sees,
changed by the other operator's work meanwhile. With a look-ahead (the
project's default in a cell without uncertainty) ``r`` is instead the sum of
the shaped rewards of the team's next ``lookahead`` decisions, and the
transitions are stored when the episode ends; with ``keep_best`` the agents
whose greedy plan earned most during training are the ones returned, and with
``early_stop`` training ends once that plan has not improved for that many
episodes and the reward is flat (both as callbacks, :class:`KeepBest` and
:class:`EarlyStop`).

With variable times or failures (issue 13, docs/training.md) the agents are by default
*plan-anchored* (:class:`PlanAnchor`: the nominal optimum played as ``repair`` plays it adds a bonus
to the action it would take, so the untrained agents start from it), learn on the uncertain cell
with the look-ahead target, and the snapshot returned is chosen on validation episodes of the
uncertain cell and confirmed on fresh ones (:class:`RobustKeepBest`); ``failure_prior`` makes the
prior the attempt's expected reward under the failure model. None of it applies to a cell without uncertainty.

States (Fig. 7.4): the person sees ``[D_i, TF^h_i, H_i, E_i]`` and the cobot
``[D_i, TF^c_i]`` for every component, 0 once removed; D and TF are divided
by their largest value in the product. With ``tool_state`` on (the project's
default, off in the ``thesis`` preset) the person's state also holds a
one-hot of the tool in hand, without which its tool-change term cannot be
predicted.

Where things are: ``settings`` (:class:`TrainingSettings`, ``PRESETS``, the defaults, the one resolver
:meth:`TrainingSettings.resolve`), ``uncertain_settings`` (its groups :class:`RobustSelection` and
:class:`Anchoring`), ``encoder``
(:class:`StateEncoder`), ``anchor`` (:class:`PlanAnchor`), ``recorders`` (the learning targets),
``callbacks`` (:class:`KeepBest`, :class:`RobustKeepBest`, :class:`EarlyStop`), ``loop``
(:func:`train`), ``trained`` (:class:`TrainedAgents`, :func:`trained_plan`), ``results``
(:class:`TrainingResult`, convergence); the saved-agents file is :mod:`hrc_core.saved_agents`.
This module re-exports every name used elsewhere.
"""
from __future__ import annotations

from ..saved_agents import AGENTS_FORMAT, AgentsError
from .anchor import ANCHOR_TIME_LIMIT, PlanAnchor
from .callbacks import STOP_CHECK_EPISODES, EarlyStop, KeepBest, RobustKeepBest, TrainingCallback
from .encoder import StateEncoder
from .loop import train
from .recorders import LookaheadRecorder, OneStepRecorder, Transition
from .results import (CONVERGENCE_TOLERANCE, CONVERGENCE_WINDOW, EpisodeInfo, TrainingResult, convergence_episode,
                      flat_rewards, window_sums)
from .settings import (CONFIRM_SEED0, DETERMINISTIC_LOOKAHEAD, EARLY_STOP_PATIENCE, EXPLORATIONS, PLAN_BONUS, PRESETS,
                       UPDATE_SCALE, VALIDATION_SEED0, ResolvedTraining, TrainingSettings)
from .uncertain_settings import Anchoring, RobustSelection
from .trained import TrainedAgents, trained_plan

__all__ = ["AGENTS_FORMAT", "ANCHOR_TIME_LIMIT", "CONFIRM_SEED0", "CONVERGENCE_TOLERANCE", "CONVERGENCE_WINDOW",
           "DETERMINISTIC_LOOKAHEAD", "EARLY_STOP_PATIENCE", "EXPLORATIONS", "PLAN_BONUS", "PRESETS",
           "STOP_CHECK_EPISODES", "UPDATE_SCALE", "VALIDATION_SEED0", "AgentsError", "Anchoring", "EarlyStop", "EpisodeInfo",
           "KeepBest", "LookaheadRecorder", "OneStepRecorder", "PlanAnchor", "ResolvedTraining", "RobustKeepBest", "RobustSelection", "StateEncoder",
           "TrainedAgents", "TrainingCallback", "TrainingResult", "TrainingSettings", "Transition",
           "convergence_episode", "flat_rewards", "train", "trained_plan", "window_sums"]
