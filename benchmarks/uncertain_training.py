"""Training for the uncertain cell (issue 13, item 2): variants of the agents' training settings,
each trained once (seed 0) on the run's cell with variable times and cobot failures (objective
``cycle``, default weights, skill medium), then played greedily on the evaluation seeds
10000.. (the robustness benchmark's; no training or validation episode uses them).

Per variant and product: the trained agents' mean episode reward and makespan, the training
seconds, the validation score of the kept snapshot, which episode was kept, and the same
settings' *untrained* agents (episode 0, as :func:`hrc_core.training.train` builds them) and
``repair`` (the nominal optimum as per-operator lists with repair) on the same seeds.

Variants (``VARIANTS``): ``main`` is the training of before issue 13 (nominal training, keep-best
on the nominal cell); ``robust`` adds robust selection on 100 validation episodes (margin 2 standard
errors unless the name ends in ``-m0``/``-m1``, ``robust300``: 300 episodes); ``uncertain-la8``
learns on the uncertain cell with the look-ahead-8 target; ``prior`` is the failure-aware prior;
``anchorB`` the plan anchor with bonus B; ``default`` is ``TrainingSettings()`` (``default-mN``: with
margin N and no confirmation episodes, the defaults of before run 12; ``default+plan-first``: with
``anchor_plan_first``, margin 2 and no confirmation; ``default-mN-cK``: margin N on the validation
episodes, then K confirmation episodes with margin 0, ``-cKmM`` with margin M; the default since run 12
is ``default-m1-c1000``).

Run: python benchmarks/uncertain_training.py [--products hdd meter ...] [--episodes 200]
     [--variants ...] [--seeds 0 ...] [--repair-cache FILE]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings, generate_product, load_product  # noqa: E402
from hrc_core.agents import DQNAgent  # noqa: E402
from hrc_core.cell import COBOT, HUMAN, CellStuck  # noqa: E402
from hrc_core.policies import repair_policy  # noqa: E402
from hrc_core.training import StateEncoder, TrainedAgents, TrainingSettings, train  # noqa: E402

from robustness import EVAL_SEED0, PRODUCTS  # noqa: E402  (the same products and evaluation seeds)

MAIN = TrainingSettings.of(validation=0, failure_prior=False, anchor=False, nominal_training=True, lookahead=None,
                        validation_confirm=0)
"""The settings of main before issue 13 (nominal training, nominal keep-best, nominal prior)."""
VARIANTS = {
    "main": MAIN,
    "robust": MAIN.replace(validation=100, validation_margin=2.0),
    "uncertain-la8-robust": MAIN.replace(nominal_training=False, lookahead=8, validation=100, validation_margin=2.0),
    "prior": MAIN.replace(failure_prior=True),
    "prior+robust": MAIN.replace(failure_prior=True, validation=100, validation_margin=2.0),
    "prior+uncertain-la8-robust": MAIN.replace(failure_prior=True, nominal_training=False, lookahead=8,
                                               validation=100, validation_margin=2.0),
    "anchor1000": MAIN.replace(anchor=True, anchor_bonus=1000.0),
    "anchor20+robust": MAIN.replace(anchor=True, anchor_bonus=20.0, validation=100, validation_margin=2.0),
    "anchor20+uncertain-la8-robust": MAIN.replace(anchor=True, anchor_bonus=20.0, nominal_training=False,
                                                  lookahead=8, validation=100, validation_margin=2.0),
    "anchor20+uncertain-la8-robust-m0": MAIN.replace(anchor=True, anchor_bonus=20.0, nominal_training=False,
                                                     lookahead=8, validation=100, validation_margin=0.0),
    "anchor20+uncertain-la8-robust-m1": MAIN.replace(anchor=True, anchor_bonus=20.0, nominal_training=False,
                                                     lookahead=8, validation=100, validation_margin=1.0),
    "anchor20+uncertain-la8-robust300-m1": MAIN.replace(anchor=True, anchor_bonus=20.0, nominal_training=False,
                                                        lookahead=8, validation=300, validation_margin=1.0),
    "anchor20+robust-m1": MAIN.replace(anchor=True, anchor_bonus=20.0, validation=100, validation_margin=1.0),
    "anchor30+robust-m1": MAIN.replace(anchor=True, anchor_bonus=30.0, validation=100, validation_margin=1.0),
    "anchor50+robust-m1": MAIN.replace(anchor=True, anchor_bonus=50.0, validation=100, validation_margin=1.0),
    "anchor10+uncertain-la8-robust": MAIN.replace(anchor=True, anchor_bonus=10.0, nominal_training=False,
                                                  lookahead=8, validation=100, validation_margin=2.0),
    "default": TrainingSettings(),
    "default+plan-first": TrainingSettings.of(anchor_plan_first=True, validation_margin=2.0, validation_confirm=0),
    "default-m1": TrainingSettings.of(validation_margin=1.0, validation_confirm=0),
    "default-m2": TrainingSettings.of(validation_margin=2.0, validation_confirm=0),
    "default-m3": TrainingSettings.of(validation_margin=3.0, validation_confirm=0),
    "default-m1-c200": TrainingSettings.of(validation_margin=1.0, validation_confirm=200),
    "default-m1-c200m1": TrainingSettings.of(validation_margin=1.0, validation_confirm=200, validation_confirm_margin=1.0),
    "default-m0-c200m1": TrainingSettings.of(validation_margin=0.0, validation_confirm=200, validation_confirm_margin=1.0),
    "default-m0-c1000": TrainingSettings.of(validation_margin=0.0, validation_confirm=1000),
    "default-m1-c1000": TrainingSettings.of(validation_margin=1.0, validation_confirm=1000),
}


def untrained(cell, settings):
    enc = StateEncoder(cell, settings.tool_state, settings.wait_action, settings.failure_prior)
    s = settings.seed
    return TrainedAgents(cell, settings, DQNAgent(enc.dims[HUMAN], enc.n_actions, settings.human, seed=2 * s),
                         DQNAgent(enc.dims[COBOT], enc.n_actions, settings.cobot, seed=2 * s + 1))


STALLS: list[str] = []


def evaluate(cell, policy, episodes, reset=None, name=""):
    """Mean reward and makespan over the evaluation seeds; an episode the policy stalls in (only
    ``repair``'s fixed lists can: the agents wait only when an event is coming) is left out and
    reported."""
    rows = []
    for k in range(episodes):
        if reset is not None:
            reset()
        try:
            ep = cell.run(policy, seed=EVAL_SEED0 + k)
        except CellStuck as exc:
            STALLS.append(f"{name} stalled on seed {EVAL_SEED0 + k}: {str(exc)[:80]}")
            continue
        rows.append((ep.total_reward, ep.makespan))
    return statistics.mean(r for r, _ in rows), statistics.mean(m for _, m in rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--products", nargs="+", default=["hdd", "meter"], choices=list(PRODUCTS))
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0], help="training seeds")
    ap.add_argument("--repair-cache", type=Path, help="a JSON file to keep repair's figures between runs")
    args = ap.parse_args()
    cache = json.loads(args.repair_cache.read_text()) if args.repair_cache and args.repair_cache.exists() else {}
    print(f"uncertain training: variable times and failures, objective cycle, default weights, skill medium; "
          f"{args.episodes} evaluation episodes on seeds {EVAL_SEED0}..{EVAL_SEED0 + args.episodes - 1}; "
          f"training seeds {args.seeds}; validation seeds 2**32 + k")
    head = (f"{'variant':28} {'product':7} {'seed':>4} {'mean R':>8} {'mean MS':>8} {'train s':>8} {'kept':>5} "
            f"{'val R':>8} {'untr R':>8} {'untr MS':>8} {'repair R':>8} {'rep MS':>8} {'vs repair':>9} {'vs untr':>8}")
    print(head)
    print("-" * len(head))
    for key in args.products:
        product = PRODUCTS[key]()
        cell = Cell(product, CellSettings(variable_times=True, failures=True, objective="cycle"))
        ck = f"{key}:{args.episodes}"
        if ck not in cache:
            rp = repair_policy(cell)
            cache[ck] = evaluate(cell, rp, args.episodes, rp.reset, f"repair on {key}")
            for line in STALLS:
                print("note:", line)
            if STALLS:
                print(f"note: repair's figures on {key} are over the {args.episodes - len(STALLS)} episodes it "
                      f"finished")
            STALLS.clear()
            if args.repair_cache:
                args.repair_cache.write_text(json.dumps(cache))
        rep_r, rep_m = cache[ck]
        for name in args.variants:
            for seed in args.seeds:
                st = VARIANTS[name].replace(seed=seed)
                t = time.perf_counter()
                agents, res = train(cell, st)
                secs = time.perf_counter() - t
                r, m = evaluate(cell, agents.policy, args.episodes)
                ur, um = evaluate(cell, untrained(cell, st).policy, args.episodes)
                val = dict(res.validation_rewards).get(res.kept_episode, float("nan"))
                kept = "-" if res.kept_episode is None else res.kept_episode
                print(f"{name:28} {key:7} {seed:4d} {r:8.3f} {m:8.3f} {secs:8.1f} {kept!s:>5} {val:8.2f} "
                      f"{ur:8.3f} {um:8.3f} {rep_r:8.3f} {rep_m:8.3f} {r - rep_r:+9.3f} {r - ur:+8.3f}", flush=True)


if __name__ == "__main__":
    main()
