"""The lines the Plan page writes about a finished run's result.

How the plan's agents were trained (:func:`training_caption`), how the plan does under disturbances
(:func:`disturbance_line`), what its KPIs alone would not explain (:func:`result_notes`) and whether the result
still matches the page (:func:`result_staleness`).
"""
from __future__ import annotations

from ..plan import Plan
from ..product import Product
from .plan_inputs import settings_from_inputs


def disturbance_line(plan, unit: str = "") -> str | None:
    """For a plan made under variable times, failures or disturbances: how its method does over the
    scoring runs (:func:`hrc_core.evaluate.evaluate` in the planning path), in one line; None on a
    cell without uncertainty."""
    cand = (plan.extra.get("candidates") or {}).get(plan.settings.get("method"), {})
    ev = cand.get("evaluation") if isinstance(cand, dict) else None
    if not ev:
        return None
    u = f" {unit}" if unit else ""
    return (f"Under these conditions, over {ev['episodes']} simulated runs: mean cycle {ev['mean_makespan']:,.0f}{u}, "
            f"95 % of cycles under {ev['p95_makespan']:,.0f}{u}; mean reward {ev['mean_reward']:,.2f}, "
            f"the worst run in twenty below {ev['p5_reward']:,.2f}.")


def training_caption(product_name: str, training: dict | None, stopped: bool = False,
                     run_id: int | None = None, equals_optimum: bool = False) -> str:
    """The one line under the Plan page's *Result*: how the plan's agents were trained.

    ``equals_optimum``: the plan scores as much as the proven optimum.
    """
    tr = training or {}
    line = (f"{product_name}: trained for {len(tr.get('episode_rewards', []))} episodes in "
            f"{float(tr.get('wall_seconds', 0)):.1f} s")
    kept = tr.get("kept_episode")
    if kept == 0 and equals_optimum:
        line += ("; the plan the agents played before training already equals the proven optimum, "
                 "so training had nothing to improve and that plan is kept")
    elif kept == 0:
        line += ("; no episode of training found a better plan than the one the agents played before "
                 "training, so that plan is kept")
    elif kept is not None:
        line += f"; the plan comes from the agents after episode {kept}, the best plan seen in training"
    if tr.get("early_stop_episode") is not None and kept is not None:
        line += (f"; training stopped by itself after episode {tr['early_stop_episode']}, as no better plan had "
                 + ("turned up" if kept == 0 else f"turned up since episode {kept}"))
    if stopped:
        line += (" (stopped early: the plan uses the best agents so far)" if kept is not None
                 else " (stopped early: the plan uses the agents trained so far)")
    if run_id is not None:
        line += f"; kept in the history as run #{run_id}"
    return line + "."


def result_notes(plan: Plan) -> list[str]:
    """Plain statements about a plan that its KPIs alone would not explain."""
    k, w = plan.kpis, (plan.settings or {}).get("weights", {})
    notes = []
    hazardous = float(k.get("human_hazardous", 0) or 0)
    if k.get("cobot_tasks") == 0 and hazardous > 0:
        why = ""
        env = float(w.get("environmental", 0) or 0)
        if env and env >= max(float(w.get("economic", 0) or 0), float(w.get("social", 0) or 0)):
            why = (f" The environmental importance ({env:g}) makes every cobot task cost energy, so the "
                   f"plan leaves all tasks to the person; raise the social importance to move hazardous "
                   f"tasks to the cobot.")
        notes.append(f"The cobot does no task in this plan: the person does all of them, "
                     f"{hazardous:g} of them hazardous.{why}")
    return notes


def result_staleness(result, product: Product | None, inputs: dict) -> str | None:
    """Why a finished run's result no longer matches the page (another product or other settings), or None."""
    reasons = []
    if product is not None and product.sha256 != result.plan.product.get("sha256"):
        if product.name != result.product.name:
            reasons.append(f"it is for {result.product.name}, not for the current product {product.name}")
        else:
            reasons.append(f"it is for an earlier version of {product.name} (the table changed since)")
    try:
        cell, training = settings_from_inputs(inputs, product)
    except (ValueError, TypeError, KeyError):
        cell = training = None
    if cell is not None:
        was_c, now_c = result.cell_settings.to_dict(), cell.to_dict()
        was_t, now_t = result.training_settings.to_dict(), training.to_dict()
        changed = [k for k in now_c if now_c.get(k) != was_c.get(k) and k != "alphas"]
        changed += [k for k in ("episodes", "exploration", "epsilon", "epsilon_decay", "seed")
                    if now_t.get(k) != was_t.get(k)]
        if changed:
            reasons.append("the settings changed since (" + ", ".join(c.replace("_", " ") for c in changed) + ")")
    if not reasons:
        return None
    return "Out of date: " + "; ".join(reasons) + ". Press Train and plan for a result that matches."
