"""The training settings (:class:`TrainingSettings`), its presets and the defaults it reads."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

from ..agents import DQNConfig
from ..setting_words import for_people
from ..settings import CellSettings
from .uncertain_settings import FILE_KEYS, Anchoring, RobustSelection

EXPLORATIONS = ("fuzzy", "random", "none")
DETERMINISTIC_LOOKAHEAD = 8
"""The look-ahead of ``TrainingSettings(lookahead=None)`` in a cell without uncertainty."""
EARLY_STOP_PATIENCE = 30
"""The default of ``TrainingSettings.early_stop`` (measured: ``benchmarks/early_stop.py``)."""
UPDATE_SCALE = 100
"""The default of ``TrainingSettings.update_scale`` (measured: ``benchmarks/scale.py``, docs/training.md)."""
PLAN_BONUS = 1e4
"""An anchor bonus no value of the agents comes near: the anchored agents then play the plan exactly."""
VALIDATION_SEED0 = 2**32
"""Robust selection's validation episodes use seeds ``VALIDATION_SEED0 + k``: apart from every training
episode's seed (below 2**31 + 100000) and the benchmarks' evaluation seeds (10000 and up)."""
CONFIRM_SEED0 = VALIDATION_SEED0 + 2**24
"""Robust selection's confirmation episodes (``TrainingSettings.selection.confirm``) use seeds
``CONFIRM_SEED0 + k``: apart from the validation seeds (fewer than 2**24 of them: at most 100,000)."""


@dataclass(frozen=True)
class TrainingSettings:
    """How the two agents learn. Defaults are the project's; ``PRESETS["thesis"]`` the thesis's."""

    episodes: int = field(default=300, metadata=for_people(
        "Training episodes", "How many practice runs of the whole disassembly the agents play to learn (the "
        "thesis plays 300). Training ends sooner when no better plan has turned up for a while."))
    """Training episodes (the thesis plots 300)."""
    exploration: str = field(default="fuzzy", metadata=for_people(
        "Who explores", "Who suggests the moves the agents try while they learn: fuzzy (the fuzzy copilot, the "
        "default), random, or none (the agents only ever try their own best guess)."))
    """Who picks when ``ε > N``: ``fuzzy`` (the copilot), ``random`` or ``none`` (never explore)."""
    epsilon: float = field(default=0.1, metadata=for_people(
        "Exploration at the start", "The share of moves the explorer suggests at the start of training: 1 all "
        "of them, 0 none."))
    """Initial ε of the collaborative intelligence module (configuration 18 of Table 7.6)."""
    epsilon_decay: float = field(default=0.975, metadata=for_people(
        "Exploration kept after each episode", "How quickly the explorer hands over to the agents: its share is "
        "multiplied by this after every episode (0.975: half of it is left after about 27 episodes; 1: it never "
        "hands over)."))
    """ε is multiplied by this at the end of each episode (configuration 18)."""
    seed: int = field(default=0, metadata=for_people(
        "Seed", "The starting number of every random draw: the same seed and settings give the same plan again."))
    """Seeds the agents' weights and minibatches, the module's draws and the cell's episodes."""
    tool_state: bool = True
    """Add a one-hot of the person's current tool to the person's state."""
    reward_prior: bool = True
    """Learn Q as the attempt's expected immediate reward (known from the outcome
    model) plus a learned rest, instead of learning it whole (off in ``thesis``)."""
    wait_action: bool = True
    """Give each agent one more action, *wait*: leave the open tasks for now and
    decide again at the next event (only while the other operator is working, so
    the cell never stalls). Off in ``thesis``, whose actions are components only."""
    lookahead: int | None = None
    """Decisions of look-ahead in each learning target. With ``lookahead = h > 0`` the
    target of a decision is the sum of the (shaped) rewards that the next ``h`` decisions of
    both operators earn, this one first, less the prior: each agent learns what a choice costs
    the team a few moves later (a tool change it forces on the person, a task it takes from
    the operator who does it better). 0 gives the thesis's one-step target
    ``r + γ max Q(s')``, with each agent's γ. ``None`` (the default) is 8 when the agents learn
    on a cell without uncertainty, and also with variable times or failures when robust selection
    (``validation``) or the plan anchor (``anchor``) is in force (the defaults: measured in
    ``benchmarks/uncertain_training.py``); without either of them, 0 on an uncertain cell, which
    planned better than 8 there (``benchmarks/train.py``, docs/training.md)."""
    nominal_training: bool = False
    """With variable times or failures, learn on the nominal cell (the same product and settings
    without them: the look-ahead target and the kept best plan of a deterministic cell) and play
    the plan, and dispatch, on the uncertain one. It was the default before issue 13 (measured
    better than learning on the uncertain cell with the one-step target, ``benchmarks/compare.py``);
    with the plan anchor and robust selection, learning on the uncertain cell with the look-ahead
    target measured as well or better on validation and evaluation seeds
    (``benchmarks/uncertain_training.py``, docs/training.md), so it is off by default. Saved
    agents keep the value they were trained with. Off in ``thesis``."""
    keep_best: bool = True
    """In a cell without uncertainty, play the plan's greedy episode after every training
    episode and keep the agents whose plan earned most, the untrained ones included, so that
    training never leaves a worse plan than it started from. When the agents learn with variable
    times or failures (``nominal_training`` off) one episode says little: the last agents are
    kept, unless robust selection (``validation``) chooses among them."""
    failure_prior: bool = False
    """With failures or variable times in the run's cell: the reward prior is the attempt's expected
    shaped reward under them (expected durations; for the cobot, the failure probability of the Beta
    model, a failure costing -10, the wasted time's clock share and the person's completion after
    it), instead of the nominal one. No effect on a cell without uncertainty."""
    selection: RobustSelection = RobustSelection()
    """Robust selection on an uncertain cell (:class:`RobustSelection`; in files the flat keys ``validation``,
    ``validation_every``, ``validation_margin``, ``validation_confirm``, ``validation_confirm_margin``)."""
    anchoring: Anchoring = Anchoring()
    """The plan anchor (:class:`Anchoring`; in files the flat keys ``anchor``, ``anchor_bonus``,
    ``anchor_plan_first``)."""
    early_stop: int | None = EARLY_STOP_PATIENCE
    """With ``keep_best``: stop training once the kept plan has not improved for this many
    episodes and the training reward is flat over them (:func:`flat_rewards`); the agents of
    the best plan are returned as ever. ``None`` plays every episode. The default is measured
    in ``benchmarks/early_stop.py`` (docs/training.md)."""
    update_scale: int | None = UPDATE_SCALE
    """On a product of more than this many components, each agent makes one gradient update every
    ``ceil(n / update_scale)`` times its ``train_every`` decisions (:meth:`update_stride`). An
    update costs O(n) (the first layer has 4n inputs) and there are about 1.2 n decisions an
    episode, so with one update a decision training costs n² an episode, 80 % of it in updates at
    1,000 components (``benchmarks/results/scale_profile.txt``); with the stride it stays about n.
    Products of up to ``update_scale`` components (both case studies and every product the
    quality benchmarks measure) train exactly as with one update a decision. ``None``: always
    the configs' ``train_every``."""
    human: DQNConfig = field(default_factory=lambda: DQNConfig(gamma=0.0, zero_output=True, memory_size=500))
    """The person's agent: a zero-initialised output, so the agent starts as the reward
    prior's greedy policy, and a memory of 500 transitions, about 17 episodes of the electric
    meter (each agent stores only its own decisions, about 30 an episode). Both planned best
    in ``benchmarks/train.py`` (docs/training.md). γ is used only with ``lookahead = 0``."""
    cobot: DQNConfig = field(default_factory=lambda: DQNConfig(gamma=0.0, zero_output=True, memory_size=500))
    """The cobot's agent (as the person's)."""

    def __post_init__(self):
        if self.update_scale is not None and not (isinstance(self.update_scale, int)
                                                  and not isinstance(self.update_scale, bool)
                                                  and 1 <= self.update_scale <= 1_000_000):
            raise ValueError(f"update_scale must be None or an integer from 1 to 1000000, got {self.update_scale!r}")
        if not (isinstance(self.episodes, int) and 1 <= self.episodes <= 100_000):
            raise ValueError(f"episodes must be an integer from 1 to 100000, got {self.episodes!r}")
        if self.exploration not in EXPLORATIONS:
            raise ValueError(f"exploration must be fuzzy, random or none, got {self.exploration!r}")
        if not (0.0 <= self.epsilon <= 1.0):
            raise ValueError(f"epsilon must be between 0 and 1, got {self.epsilon!r}")
        if not (0.0 < self.epsilon_decay <= 1.0):
            raise ValueError(f"epsilon_decay must be in (0, 1], got {self.epsilon_decay!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if self.lookahead is not None and not (isinstance(self.lookahead, int) and not isinstance(self.lookahead, bool)
                                               and 0 <= self.lookahead <= 10_000):
            raise ValueError(f"lookahead must be None or an integer from 0 to 10000, got {self.lookahead!r}")
        if not isinstance(self.selection, RobustSelection):
            raise ValueError(f"selection must be a RobustSelection, got {self.selection!r}")
        if not isinstance(self.anchoring, Anchoring):
            raise ValueError(f"anchoring must be an Anchoring, got {self.anchoring!r}")
        if self.early_stop is not None and not (isinstance(self.early_stop, int) and not isinstance(self.early_stop, bool)
                                                and 1 <= self.early_stop <= 100_000):
            raise ValueError(f"early_stop must be None or an integer from 1 to 100000, got {self.early_stop!r}")

    def resolve(self, cell_settings: CellSettings) -> "ResolvedTraining":
        """What these settings mean on a run's cell (the one resolver): the cell learned on, the look-ahead
        (``None`` decided), whether the best plan's agents are kept and with what patience, whether robust
        selection and the plan anchor are in force."""
        learn = cell_settings.nominal() if self.nominal_training and cell_settings.uncertain else cell_settings

        def robust(cs): return self.selection.episodes > 0 and cs.uncertain

        def anchored(cs): return self.anchoring.enabled and cs.uncertain and cs.outcome_model == "crisp"

        if self.lookahead is not None:
            lookahead = self.lookahead
        elif not learn.uncertain or robust(learn) or anchored(learn):
            lookahead = DETERMINISTIC_LOOKAHEAD
        else:
            lookahead = 0
        keep_best = self.keep_best and not learn.uncertain
        return ResolvedTraining(learns_on=learn, lookahead=lookahead, keep_best=keep_best,
                                early_stop=self.early_stop if keep_best else None,
                                robust=robust(cell_settings), anchored=anchored(cell_settings))

    def update_stride(self, n: int) -> int:
        """How many times its ``train_every`` an agent waits between updates on ``n`` components."""
        return 1 if self.update_scale is None else max(1, -(-n // self.update_scale))

    def agent_config(self, who: str, n: int) -> DQNConfig:
        """``human`` or ``cobot``'s DQN config for a product of ``n`` components (the stride applied)."""
        c = getattr(self, who)
        k = self.update_stride(n)
        return c if k == 1 else replace(c, train_every=c.train_every * k)

    def lookahead_for(self, cell_settings) -> int:
        """The look-ahead used on a cell with these settings (resolves ``None``)."""
        if self.lookahead is not None:
            return self.lookahead
        if not cell_settings.uncertain or self.robust_for(cell_settings) or self.anchor_for(cell_settings):
            return DETERMINISTIC_LOOKAHEAD
        return 0

    def replace(self, **changes) -> "TrainingSettings":
        """A copy with ``changes``; a grouped field may be given by its flat file key (``validation=0``,
        ``anchor=False``), as studies and saved agents name it."""
        return replace(self, **_grouped(self, changes))

    @classmethod
    def of(cls, **changes) -> "TrainingSettings":
        """The default settings with ``changes`` (flat file keys allowed, as in :meth:`replace`)."""
        return cls().replace(**changes)

    def file_value(self, key: str):
        """The value of a flat file key (:data:`FILE_ORDER`), grouped or not."""
        if key in FILE_KEYS:
            group, name = FILE_KEYS[key]
            return getattr(getattr(self, group), name)
        return getattr(self, key)

    def to_dict(self) -> dict:
        """The settings as files hold them: flat keys in :data:`FILE_ORDER`, then the two DQN configs."""
        d = {k: self.file_value(k) for k in FILE_ORDER}
        d["human"] = _config_dict(self.human)
        d["cobot"] = _config_dict(self.cobot)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TrainingSettings":
        """Settings from :meth:`to_dict` (saved agents). A dict saved before ``lookahead`` and
        ``keep_best`` existed gets 0 and False, what those agents were trained with; this is
        not ``TrainingSettings()``'s None and True."""
        kw = {k: d[k] for k in FILE_ORDER if k in d}
        # saved before these settings existed: the one-step target, the last agents kept, the cell learned on,
        # every episode played
        kw.setdefault("lookahead", 0)
        kw.setdefault("keep_best", False)
        kw.setdefault("nominal_training", False)
        kw.setdefault("early_stop", None)
        kw.setdefault("validation", 0)          # saved before robust selection and the failure-aware prior
        kw.setdefault("validation_confirm", 0)  # saved before the confirmation episodes
        kw.setdefault("failure_prior", False)
        kw.setdefault("anchor", False)
        kw.setdefault("update_scale", None)     # saved before the update stride: one update a decision
        for who in ("human", "cobot"):
            if who in d:
                c = dict(d[who])
                c["hidden"] = tuple(c.get("hidden", ()))
                kw[who] = DQNConfig(**c)
        return cls(**_grouped(cls(), kw))


@dataclass(frozen=True)
class ResolvedTraining:
    """What one run's :class:`TrainingSettings` mean on its cell (:meth:`TrainingSettings.resolve`)."""

    learns_on: CellSettings
    """The cell settings the agents learn on: the run's, or with ``nominal_training`` on an uncertain cell
    its nominal ones."""
    lookahead: int
    """The look-ahead of each learning target (``lookahead``, its ``None`` decided on the cell learned on)."""
    keep_best: bool
    """Whether the best plan's agents are kept (``keep_best``, on a cell learned on without uncertainty)."""
    early_stop: int | None
    """The early stopping patience (None: every episode is played)."""
    robust: bool
    """Whether robust selection (``selection``) chooses the agents returned: an uncertain run's cell."""
    anchored: bool
    """Whether :func:`train` anchors the agents by itself: an uncertain run's cell of the crisp model."""


FILE_ORDER = ("episodes", "exploration", "epsilon", "epsilon_decay", "seed", "tool_state", "reward_prior",
              "wait_action", "lookahead", "nominal_training", "keep_best", "validation", "validation_every",
              "validation_margin", "validation_confirm", "validation_confirm_margin", "failure_prior", "anchor",
              "anchor_bonus", "anchor_plan_first", "early_stop", "update_scale")
"""The flat keys of :meth:`TrainingSettings.to_dict` in their order (then ``human`` and ``cobot``): the form of
saved agents, the run store and a study's ``[training]`` table, unchanged since before the groups."""


def _grouped(base: TrainingSettings, changes: dict) -> dict:
    """``changes`` with flat file keys of grouped fields folded into their groups (as ``base`` has them)."""
    out = {k: v for k, v in changes.items() if k not in FILE_KEYS}
    for group in ("selection", "anchoring"):
        sub = {name: changes[k] for k, (g, name) in FILE_KEYS.items() if g == group and k in changes}
        if sub:
            out[group] = replace(out.get(group, getattr(base, group)), **sub)
    return out


def _config_dict(c: DQNConfig) -> dict:
    d = asdict(c)
    d["hidden"] = list(c.hidden)
    return d


PRESETS: dict[str, TrainingSettings] = {
    "default": TrainingSettings(),
    "thesis": TrainingSettings.of(tool_state=False, reward_prior=False, wait_action=False, lookahead=0, keep_best=False,
                               nominal_training=False, validation=0, anchor=False, update_scale=None,
                               human=DQNConfig.thesis(), cobot=DQNConfig.thesis()),
}
