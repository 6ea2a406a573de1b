"""The settings of one cell run: who works, what matters, what can go wrong.

:class:`CellSettings` is what the simulator needs; training and the command
line add their own fields next to it in the plan file (SPEC §5 ``settings``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from .product import DifficultyWeights, Thresholds
from .setting_words import for_people
from .rewards import Alphas, PillarWeights, alphas_from_weights

SKILLS = ("acceptable", "medium", "high")
OUTCOME_MODELS = ("crisp", "fuzzy")
MAX_CYCLE_WEIGHT = 1e6
"""The largest cycle weight (the Plan page offers up to 10,000): beyond it a plan's reward overflows (issue 26:
``--cycle-weight 1e308`` ended in an internal error)."""
OBJECTIVES = ("cycle", "thesis")
"""``cycle``: the episode also pays α_c per unit of the cell's makespan (SPEC §2.6, the
default); ``thesis``: the thesis's model, attempt rewards only (α_c = 0)."""
DEFAULT_TIME_VARIATIONS = (0,) * 46 + (1, 2, 3, 4)
"""Chapter 5's vector (eq. 5.20): 46 zeros and 1, 2, 3, 4, in table time units."""

MAX_STOP_TIME = 1e9
"""The largest mean time between cobot stops or stop length a setting takes (time units)."""

FAILURE_THETA = 0.2
"""Default θ of the cobot failure rule ``u · d_i / f_i > θ``, ``u ~ Beta(0.2, 4)``.

Chosen so that on the electric meter, under the default settings, about one
cobot attempt in ten fails: ``benchmarks/failure_rate.py`` prints the rate
for the attempts the greedy policy gives the cobot.
"""


@dataclass(frozen=True)
class CellSettings:
    """Everything that decides how an attempt turns out and what it earns."""

    weights: PillarWeights = PillarWeights()
    """Economic, social and environmental importance, 0–100 each."""
    skill: str = field(default="medium", metadata=for_people(
        "Skill level of the person", "How practised the person is: acceptable, medium or high. With a task's "
        "difficulty it sets how long the person takes and the quality they reach (see how a task's time is worked "
        "out, below the settings)."))
    """The person's skill level: acceptable, medium or high (§4.4.2)."""
    thresholds: Thresholds = Thresholds()
    """TD1, TD2, TF1, TF2 (§2.1)."""
    difficulty_weights: DifficultyWeights = DifficultyWeights()
    """w1..w7 of eq. 4.5."""
    outcome_model: str = field(default="crisp", metadata=for_people(
        "How times and quality are worked out", "crisp: a task's time and quality come from fixed tables by "
        "difficulty and skill (the default). fuzzy: the same worked out by fuzzy rules, which give values between "
        "the tables' steps."))
    """``crisp`` (tables of §2.2) or ``fuzzy`` (a FIS gives time and quality, §5.5.2)."""
    variable_times: bool = field(default=False, metadata=for_people(
        "Variable times", "Now and then a task takes longer than planned, at random, as on a real line: about one "
        "attempt in twelve takes 1 to 4 time units more (with task times, 1 to 4 times its nominal time more)."))
    """Add a ``T_var`` drawn from ``time_variations`` to every attempt (§3.1)."""
    time_variations: tuple[float, ...] = DEFAULT_TIME_VARIATIONS
    """The vector ``T_var`` is drawn from, uniformly, in table time units."""
    failures: bool = field(default=False, metadata=for_people(
        "Cobot failures", "The cobot sometimes fails a task (about one cobot task in ten on the electric meter); "
        "the task then goes back to the person."))
    """Cobot attempts may fail (§7.5.5)."""
    failure_a: float = 0.2
    """Beta distribution ``a`` of the failure draw."""
    failure_b: float = 4.0
    """Beta distribution ``b`` of the failure draw."""
    failure_theta: float = FAILURE_THETA
    """The attempt fails when ``u · d / f > θ``."""
    alphas_override: Alphas | None = field(default=None)
    """Use these α instead of the ones the importances give (research use)."""
    objective: str = "cycle"
    """``cycle`` (the default: the cell's makespan is charged, SPEC §2.6) or ``thesis``."""
    cycle_weight: float | None = None
    """α_c, the cost of one unit of cycle time against one unit of quality (table units,
    or the product's mean nominal time). None: from the economic pillar with α_t's
    mapping (equal importances give 1). Ignored under objective ``thesis`` (α_c = 0)."""
    deviation: float = 0.0
    """SPEC §3.3: at each of the person's decisions, the probability (0–1) that the person starts
    another open task than the one assigned (``decided_by: person``)."""
    cobot_mtbf: float = 0.0
    """SPEC §3.3: mean cobot up-time between stops, in the product's time unit (0: no stops)."""
    cobot_mttr: float = 0.0
    """SPEC §3.3: mean length of a cobot stop, in the product's time unit (0: no stops)."""
    condition: float = 0.0
    """SPEC §3.3: the probability (0–1) that a component turns out one difficulty class harder
    than the table says, revealed when it is first attempted."""

    def __post_init__(self):
        if self.skill not in SKILLS:
            raise ValueError(f"skill must be one of {', '.join(SKILLS)}, got {self.skill!r}")
        if self.outcome_model not in OUTCOME_MODELS:
            raise ValueError(f"outcome model must be crisp or fuzzy, got {self.outcome_model!r}")
        tv = tuple(self.time_variations)
        if not tv or any(not (isinstance(x, (int, float)) and math.isfinite(x) and x >= 0) for x in tv):
            raise ValueError("time variations must be a non-empty list of numbers >= 0")
        object.__setattr__(self, "time_variations", tv)
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be cycle or thesis, got {self.objective!r}")
        cw = self.cycle_weight
        if cw is not None:
            if isinstance(cw, bool) or not (isinstance(cw, (int, float)) and math.isfinite(cw)
                                            and 0 <= cw <= MAX_CYCLE_WEIGHT):
                raise ValueError(f"cycle weight must be a number from 0 to {MAX_CYCLE_WEIGHT:g}, got {cw!r}")
            object.__setattr__(self, "cycle_weight", float(cw))
        for name in ("deviation", "condition"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= 1):
                raise ValueError(f"{name} must be a probability from 0 to 1, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("cobot_mtbf", "cobot_mttr"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= MAX_STOP_TIME):
                raise ValueError(f"{name.replace('_', ' ')} must be a number of time units from 0 to "
                                 f"{MAX_STOP_TIME:g} (0: no stops), got {v!r}")
            object.__setattr__(self, name, float(v))
        if (self.cobot_mtbf > 0) != (self.cobot_mttr > 0):
            raise ValueError("cobot stops need both a mean time between stops (cobot_mtbf) and a mean "
                             f"stop length (cobot_mttr) above 0, got {self.cobot_mtbf:g} and {self.cobot_mttr:g}")
        for name in ("failure_a", "failure_b", "failure_theta"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a number > 0, got {v!r}")

    @property
    def alphas(self) -> Alphas:
        """The α of the run; ``c`` is 0 under objective ``thesis``, ``cycle_weight`` when set."""
        base = self.alphas_override or alphas_from_weights(self.weights)
        if self.objective == "thesis":
            c = 0.0
        elif self.cycle_weight is not None:
            c = self.cycle_weight
        else:
            return base
        return base if base.c == c else replace(base, c=c)

    def replace(self, **changes) -> "CellSettings":
        return replace(self, **changes)

    @property
    def stops(self) -> bool:
        """True when the cobot stops now and then (SPEC §3.3)."""
        return self.cobot_mtbf > 0

    @property
    def disturbed(self) -> bool:
        """True when any disturbance of SPEC §3.3 is on."""
        return self.deviation > 0 or self.stops or self.condition > 0

    @property
    def uncertain(self) -> bool:
        """True when episodes vary from seed to seed (variable times, failures or a disturbance)."""
        return self.variable_times or self.failures or self.disturbed

    def nominal(self) -> "CellSettings":
        """These settings as a plan made beforehand knows them: no variable times, failures or
        disturbances (what the exact model solves)."""
        if not self.uncertain:
            return self
        return replace(self, variable_times=False, failures=False, deviation=0.0, cobot_mtbf=0.0,
                       cobot_mttr=0.0, condition=0.0)

    def disturbances_dict(self) -> dict:
        return {"deviation": self.deviation, "cobot_mtbf": self.cobot_mtbf, "cobot_mttr": self.cobot_mttr,
                "condition": self.condition}

    def to_dict(self) -> dict:
        """The SPEC §5 keys, then this project's extensions."""
        th = self.thresholds
        return {
            "weights": self.weights.to_dict(),
            "alphas": {k: round(v, 12) for k, v in self.alphas.to_dict().items()},
            "skill": self.skill,
            "thresholds": {"TD1": th.TD1, "TD2": th.TD2, "TF1": th.TF1, "TF2": th.TF2},
            "outcome_model": self.outcome_model,
            "variable_times": self.variable_times,
            "failures": self.failures,
            "difficulty_weights": {f.name: getattr(self.difficulty_weights, f.name)
                                   for f in fields(DifficultyWeights)},
            "time_variations": list(self.time_variations),
            "failure": {"a": self.failure_a, "b": self.failure_b, "theta": self.failure_theta},
            "alphas_override": self.alphas_override is not None,
            "objective": self.objective,
            "cycle_weight": self.cycle_weight,
            "disturbances": self.disturbances_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "CellSettings":
        """Read the ``settings`` of a plan file (unknown keys ignored).

        Settings written before the objective existed (``hrc-plan/1`` plans, saved agents)
        have no ``objective``: they were the thesis's model, and are read as ``thesis``."""
        w = d.get("weights", {})
        th = d.get("thresholds", {})
        fail = d.get("failure", {})
        kwargs = dict(
            weights=PillarWeights(**{k: float(w[k]) for k in ("economic", "social", "environmental") if k in w}),
            skill=d.get("skill", "medium"),
            thresholds=Thresholds(**{k: float(th[k]) for k in ("TD1", "TD2", "TF1", "TF2") if k in th}),
            difficulty_weights=DifficultyWeights(**{k: float(v) for k, v in d.get("difficulty_weights", {}).items()}),
            outcome_model=d.get("outcome_model", "crisp"),
            variable_times=bool(d.get("variable_times", False)),
            failures=bool(d.get("failures", False)),
            objective=d.get("objective", "thesis"),
        )
        if d.get("cycle_weight") is not None:
            kwargs["cycle_weight"] = d["cycle_weight"]
        if "time_variations" in d:
            kwargs["time_variations"] = tuple(d["time_variations"])
        for key, name in (("a", "failure_a"), ("b", "failure_b"), ("theta", "failure_theta")):
            if key in fail:
                kwargs[name] = float(fail[key])
        dist = d.get("disturbances") or {}
        if not isinstance(dist, dict):
            raise ValueError("disturbances must be an object")
        for key in ("deviation", "cobot_mtbf", "cobot_mttr", "condition"):
            if key in dist:
                kwargs[key] = dist[key]
        if d.get("alphas_override") and "alphas" in d:
            kwargs["alphas_override"] = Alphas(**{k: float(v) for k, v in d["alphas"].items()})
        return cls(**kwargs)
