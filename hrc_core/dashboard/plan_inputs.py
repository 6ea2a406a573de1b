"""The Plan page's inputs: their defaults, their labels and help texts, and the run's settings made from them.

The inputs are kept in the session (widget state does not survive a page change) as the plain dict of
:func:`default_inputs`; :func:`settings_from_inputs` turns them into the cell's and the training's settings.
"""
from __future__ import annotations

from ..planning import EXACT_TIME_LIMIT
from ..rewards import PillarWeights
from ..setting_words import people_words
from ..settings import CellSettings
from ..training import TrainingSettings


DEFAULT_EXACT_SECONDS = EXACT_TIME_LIMIT
"""The Plan page's exact time limit: the planning path's (``plan``'s and ``optimal``'s)."""
"""Time limit of the exact optimum computed beside each plan (0 to skip)."""


def default_inputs() -> dict:
    """The Plan page's inputs at their documented defaults."""
    cs, ts = CellSettings(), TrainingSettings()
    return {
        "economic": int(cs.weights.economic), "social": int(cs.weights.social),
        "environmental": int(cs.weights.environmental),
        "skill": cs.skill, "episodes": ts.episodes, "exploration": ts.exploration,
        "epsilon": ts.epsilon, "epsilon_decay": ts.epsilon_decay,
        "outcome_model": cs.outcome_model, "variable_times": cs.variable_times,
        "failures": cs.failures, "seed": ts.seed, "exact_seconds": DEFAULT_EXACT_SECONDS,
        "objective": cs.objective, "own_cycle_weight": cs.cycle_weight is not None,
        "cycle_weight": 1.0 if cs.cycle_weight is None else cs.cycle_weight,
        "disturbances": "none", "deviation_pct": 0.0, "condition_pct": 0.0, "cobot_mtbf": 0.0, "cobot_mttr": 0.0,
    }


DISTURBANCE_CHOICES = {"none": "None (the table's times and outcomes)",
                       "realistic": "Realistic (the project's preset)",
                       "custom": "My own values"}
"""The Plan page's choice of the disturbances of a real cell (SPEC §3.3), in words."""
DISTURBANCES_HELP = (
    "What a real cell adds to the plan's times and outcomes. Realistic: times vary and the cobot fails now "
    "and then (as the two boxes above), the person takes another task than the screen says one time in ten, "
    "the cobot stops about every ten tasks for about one task's time (its task then starts over), and one "
    "component in five turns out harder than the table says (a corroded screw, a cracked clip), which shows "
    "only when someone starts on it. These values are the project's assumptions, not measurements: set your "
    "cell's own under 'My own values'. The plan is scored over 100 such runs.")


CYCLE_WEIGHT_HELP = ("How much one unit of cycle time costs against one unit of quality: the plan's reward "
                     "loses this much for every time unit the cell takes (a table unit, or the product's mean "
                     "task time when it gives times), while one quality point earns 1 at equal importances. "
                     "Unset, it follows the economic importance like the weight of working time (1 when the "
                     "three importances are equal). Only with the objective 'cycle'.")
"""The cycle weight in plain words (SPEC §2.6), shown beside its field."""
OBJECTIVE_HELP = ("cycle (the default): the plan also pays for the cell's cycle time, so keeping an operator "
                  "waiting costs. thesis: the thesis's reward, each operator's own work time only (kept to "
                  "reproduce the thesis's figures).")


SETTING_LABELS, SETTING_HELP = people_words(CellSettings, TrainingSettings)
"""The Plan page's settings in the words on the page, and their help texts: the fields' own metadata
(:func:`hrc_core.setting_words.for_people`; no symbols: the model's names stay in docs/model.md)."""


def weights_from_inputs(inputs: dict) -> PillarWeights:
    """The importances; raises ValueError with a message for people (e.g. all three 0)."""
    return PillarWeights(float(inputs["economic"]), float(inputs["social"]), float(inputs["environmental"]))


def settings_from_inputs(inputs: dict, product=None) -> tuple[CellSettings, TrainingSettings]:
    """The run's settings from the Plan page's inputs; ValueError names what is wrong. ``product``
    resolves the realistic disturbances (the cobot's stops scale with its mean task time)."""
    cell = CellSettings(weights=weights_from_inputs(inputs), skill=inputs["skill"],
                        outcome_model=inputs["outcome_model"], variable_times=bool(inputs["variable_times"]),
                        failures=bool(inputs["failures"]), objective=inputs.get("objective", "cycle"),
                        cycle_weight=float(inputs["cycle_weight"]) if inputs.get("own_cycle_weight") else None)
    choice = inputs.get("disturbances", "none")
    if choice == "realistic":
        if product is None:
            raise ValueError("the realistic disturbances need the product")
        from ..disturbances import apply_preset
        cell = apply_preset(cell, product, "realistic")
    elif choice == "custom":
        cell = cell.replace(deviation=float(inputs.get("deviation_pct", 0)) / 100,
                            condition=float(inputs.get("condition_pct", 0)) / 100,
                            cobot_mtbf=float(inputs.get("cobot_mtbf", 0)), cobot_mttr=float(inputs.get("cobot_mttr", 0)))
    elif choice != "none":
        raise ValueError(f"disturbances must be one of {', '.join(DISTURBANCE_CHOICES)}")
    training = TrainingSettings(episodes=int(inputs["episodes"]), exploration=inputs["exploration"],
                                epsilon=float(inputs["epsilon"]), epsilon_decay=float(inputs["epsilon_decay"]),
                                seed=int(inputs["seed"]))
    return cell, training
