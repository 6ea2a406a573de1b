"""hrc_core: planning for human-robot collaborative disassembly.

The small API other tools rely on (SPEC §7) is re-exported here; the rest of
the package is reached through its modules.
"""
from .cell import COBOT, HUMAN, Attempt, Cell, CellStuck, Episode
from .dispatch import Dispatcher, DispatchError
from .errors import InputError, Problem
from .generate import generate_product
from .plan import Plan, PlanAttempt, PlanError, compute_kpis, episode_plan, make_plan, validate_plan
from .policies import Copilot, GreedyPolicy, RandomPolicy, make_policy
from .product import (Component, DifficultyWeights, Product, ProductError, Thresholds, load_product,
                      parse_product)
from .rewards import Alphas, PillarWeights, alphas_from_weights
from .settings import CellSettings

__all__ = [
    "load_product", "parse_product", "Product", "Component", "ProductError", "InputError", "Problem",
    "DifficultyWeights", "Thresholds", "CellSettings", "PillarWeights", "Alphas", "alphas_from_weights",
    "Cell", "Episode", "Attempt", "CellStuck", "HUMAN", "COBOT",
    "RandomPolicy", "GreedyPolicy", "Copilot", "make_policy",
    "Plan", "PlanAttempt", "PlanError", "make_plan", "episode_plan", "validate_plan", "compute_kpis",
    "generate_product", "Dispatcher", "DispatchError",
]
