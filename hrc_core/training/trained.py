"""The trained agents together (:class:`TrainedAgents`: their policy, saving and loading) and their plan
(:func:`trained_plan`, SPEC §5)."""
from __future__ import annotations

import io

import numpy as np

from .. import saved_agents
from ..agents import DQNAgent
from ..cell import Cell, Episode
from ..errors import Problem
from ..plan import Plan, episode_plan
from ..saved_agents import AgentsError
from .anchor import PlanAnchor
from .encoder import StateEncoder
from .results import TrainingResult
from .settings import TrainingSettings, _config_dict


class TrainedAgents:
    """The person's and the cobot's agents, with what they were trained for."""

    def __init__(self, cell: Cell, settings: TrainingSettings, human: DQNAgent, cobot: DQNAgent,
                 anchor: PlanAnchor | None = None):
        self.cell = cell
        self.settings = settings
        self.agents = (human, cobot)
        self.encoder = StateEncoder(cell, settings.tool_state, settings.wait_action, settings.failure_prior)
        if anchor is None and settings.resolve(cell.settings).anchored:
            anchor = PlanAnchor.solve(cell)      # None: no proven optimum, the agents are not anchored
        self.anchor = anchor if settings.anchoring.enabled and cell.settings.outcome_model == "crisp" else None
        """With ``anchor``: the plan the agents are anchored to. Solved here on an uncertain cell; given
        (the planning path's exact plan, :mod:`hrc_core.planning`, or a saved file's) on any cell of the
        crisp model."""
        self.anchor_bonus = settings.anchoring.bonus
        """The bonus in use (robust selection may choose ``PLAN_BONUS`` instead of the setting's)."""

    def prior(self, ep: Episode, op: int, cands: list[int], can_wait: bool) -> np.ndarray | None:
        """What the policy adds to the network's values: the reward prior (when on) and the
        anchor's bonus (when anchored)."""
        prior = self.encoder.prior(ep, op, cands) if self.settings.reward_prior else None
        return self.anchored(prior, ep, op, cands, can_wait)

    def anchored(self, prior, ep: Episode, op: int, cands: list[int], can_wait: bool):
        """``prior`` with the anchor's bonus on the action the anchored plan takes now."""
        if self.anchor is None:
            return prior
        a = self.anchor.choice(ep, op, cands)
        if a is None:
            if not can_wait:
                return prior
            a = self.encoder.wait
        out = np.zeros(self.encoder.n_actions, np.float32) if prior is None else prior.copy()
        out[a] += np.float32(self.anchor_bonus)
        return out

    def q_values(self, ep: Episode, op: int, cands: list[int] | None = None) -> np.ndarray:
        """The agent's action values now (with the reward prior, for ``cands``, when it has one, and
        the anchor's bonus for plan-anchored agents: the values :meth:`policy` chooses by)."""
        q = self.agents[op].q_values(self.encoder.state(ep, op))
        if self.settings.reward_prior and cands is not None:
            q = q + self.encoder.prior(ep, op, cands)
        if self.anchor is not None and cands is not None:
            q = q + self.anchored(None, ep, op, cands, self.encoder.can_wait(ep, op))
        return q

    def policy(self, ep: Episode, op: int, cands: list[int]) -> tuple[int, str] | None:
        """Greedy over the allowed tasks (None: wait): the policy of a trained plan and of live dispatch."""
        enc = self.encoder
        s = enc.state(ep, op)
        can_wait = enc.can_wait(ep, op)
        a = self.agents[op].act(s, enc.mask(cands, can_wait), self.prior(ep, op, cands, can_wait))
        return None if a == enc.wait else (a, "rl")

    # -------------------------------------------------------- saving (the file format: hrc_core.saved_agents)
    def save(self, path_or_buffer) -> None:
        import torch  # here, so that importing this module does not wait for torch
        torch.save(saved_agents.payload(self), path_or_buffer)

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        self.save(buf)
        return buf.getvalue()

    @classmethod
    def load(cls, source, product, cell: Cell | None = None) -> "TrainedAgents":
        """Load agents saved by :meth:`save` (bytes, a path or a binary file); refused with
        :class:`AgentsError` for another product and for any file that is not saved agents. ``cell``: the
        cell to play them in (a run's settings, on ``product``); by default one with the settings they
        were saved with. Either way they keep the anchor and its bonus they were saved with.

        The file is read within bounds and checked against ``product`` before anything is built
        (:mod:`hrc_core.saved_agents`): only tensors, numbers, strings and plain containers are read
        (``torch.load(weights_only=True)``, after the payload's description was read unrun), so a file
        that holds any other Python object is refused unread, since unpickling it could run code.
        """
        saved = saved_agents.check_payload(saved_agents.load_payload(source), product)
        try:
            cell = cell if cell is not None else Cell(product, saved.cell_settings)
            human, cobot = (DQNAgent.from_state_dict(saved.human), DQNAgent.from_state_dict(saved.cobot))
            anchor = PlanAnchor(saved.anchor) if saved.anchor is not None else None
            out = cls(cell, saved.training, human, cobot, anchor)
            if anchor is not None:
                out.anchor_bonus = saved.anchor_bonus
            return out
        except Exception as exc:  # noqa: BLE001 - checked above; anything left is a damaged file
            raise AgentsError(Problem("", "", f"the saved-agents file is damaged or incomplete: "
                                      f"{type(exc).__name__}: {str(exc)[:200]}")) from None


def trained_plan(trained: TrainedAgents, result: TrainingResult | None = None, seed: int | None = None) -> Plan:
    """The plan: one greedy episode of the trained agents (SPEC §5)."""
    st = trained.settings
    used, sel = st.resolve(trained.cell.settings), st.selection
    seed = st.seed if seed is None else seed
    ep = trained.cell.run(trained.policy, seed=seed)
    run = {"exploration": st.exploration, "episodes": st.episodes, "seed": st.seed,
           "epsilon": st.epsilon, "epsilon_decay": st.epsilon_decay, "tool_state": st.tool_state,
           "reward_prior": st.reward_prior, "wait_action": st.wait_action,
           "lookahead": used.lookahead, "keep_best": used.keep_best,
           "nominal_training": used.learns_on != trained.cell.settings, "early_stop": used.early_stop,
           **({"validation": sel.episodes, "validation_every": sel.every, "validation_margin": sel.margin,
               **({"validation_confirm": sel.confirm, "validation_confirm_margin": sel.confirm_margin}
                  if sel.confirm else {})}
              if used.robust else {}),
           **({"failure_prior": True} if st.failure_prior and trained.cell.settings.uncertain else {}),
           **({"anchor": True, "anchor_bonus": trained.anchor_bonus} if trained.anchor is not None else {}),
           "update_stride": st.update_stride(trained.cell.n),
           "dqn": {"human": _config_dict(st.human), "cobot": _config_dict(st.cobot)}}
    return episode_plan(ep, run, result.to_dict() if result is not None else None)
