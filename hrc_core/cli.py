"""The command line (SPEC §6): ``python -m hrc_core COMMAND ...``.

Exit 0 on success; 2 on bad input, with a message on stderr naming the row
and column; 1 on an internal error. Progress goes to stderr, results to
the files named and a short summary to stdout.
"""
from __future__ import annotations

import argparse
import os
import sys
import traceback
from pathlib import Path

from .cell import Cell
from .disturbances import PRESETS as DISTURBANCE_PRESETS, apply_preset
from .csvio import CsvError, read_file
from .errors import InputError
from .plan import episode_plan
from .policies import POLICIES, make_policy
from .product import CLASS_NAMES, Thresholds, load_product
from .rewards import PillarWeights
from .settings import OBJECTIVES, OUTCOME_MODELS, SKILLS, CellSettings
from .planning import EXACT_TIME_LIMIT, METHODS, Stages, best_plan
from .training import EXPLORATIONS, PRESETS, trained_plan

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """A problem with what the user gave that is not a product/plan file problem."""


def _cell_options(p: argparse.ArgumentParser, uncertainty: bool = True) -> None:
    g = p.add_argument_group("what matters and who works")
    g.add_argument("--economic", type=float, default=50, metavar="W", help="economic importance 0-100 (default 50)")
    g.add_argument("--social", type=float, default=50, metavar="W", help="social importance 0-100 (default 50)")
    g.add_argument("--environmental", type=float, default=50, metavar="W",
                   help="environmental importance 0-100 (default 50)")
    g.add_argument("--skill", choices=SKILLS, default="medium", help="the person's skill level (default medium)")
    g.add_argument("--td1", type=float, default=14.9, help="difficulty threshold Low/Medium (default 14.9)")
    g.add_argument("--td2", type=float, default=19.0, help="difficulty threshold Medium/High (default 19)")
    g.add_argument("--tf1", type=float, default=1.0, help="feasibility threshold Low/Medium (default 1)")
    g.add_argument("--tf2", type=float, default=5.0, help="feasibility threshold Medium/High (default 5)")
    g.add_argument("--objective", choices=OBJECTIVES, default="cycle",
                   help="cycle: the cell's makespan is charged too (SPEC 2.6); thesis: the thesis's "
                        "attempt rewards only (default cycle)")
    g.add_argument("--cycle-weight", type=float, default=None, metavar="X",
                   help="alpha_c: how much one unit of cycle time costs against one unit of quality "
                        "(default: from the economic importance, 1 at equal importances)")
    if uncertainty:
        u = p.add_argument_group("uncertainty")
        u.add_argument("--outcome-model", choices=OUTCOME_MODELS, default="crisp",
                       help="crisp tables or the fuzzy environment (default crisp)")
        u.add_argument("--variable-times", action="store_true", help="add random extra time to attempts")
        u.add_argument("--failures", action="store_true", help="cobot attempts may fail")
        d = p.add_argument_group("disturbances of a real cell (SPEC 3.3; each off by default)")
        d.add_argument("--deviation", type=float, default=None, metavar="P",
                       help="at each of the person's decisions, the probability of starting another open task")
        d.add_argument("--cobot-mtbf", type=float, default=None, metavar="M",
                       help="mean cobot up-time between stops, in the product's time unit (0: no stops)")
        d.add_argument("--cobot-mttr", type=float, default=None, metavar="R",
                       help="mean length of a cobot stop, in the product's time unit")
        d.add_argument("--condition", type=float, default=None, metavar="P",
                       help="the probability that a component turns out one difficulty class harder, "
                            "revealed at its first attempt")
        d.add_argument("--disturbances", choices=DISTURBANCE_PRESETS, default="none",
                       help="a named mix: realistic = variable times, failures, deviation 0.1, condition 0.2, "
                            "a cobot stop every 10 mean task times lasting 1 (docs/model.md); "
                            "the flags above override its values")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m hrc_core",
                                     description="Plan human-robot collaborative disassembly.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    v = sub.add_parser("validate", help="check a product CSV and summarise it")
    v.add_argument("product", metavar="PRODUCT.csv")

    s = sub.add_parser("simulate", help="play one episode with a built-in policy, no learning")
    s.add_argument("product", metavar="PRODUCT.csv")
    s.add_argument("--out", required=True, metavar="PLAN.json", help="where to write the plan (JSON)")
    s.add_argument("--csv", metavar="PLAN.csv", help="also write the attempts as CSV")
    s.add_argument("--policy", choices=POLICIES, default=None,
                   help="random, greedy, fuzzy, repair (the nominal optimum with repair) or rolling "
                        "(re-solved where the cell deviates from its plan, SPEC 3.2) (default greedy)")
    s.add_argument("--agents", metavar="AGENTS.pt",
                   help="play these saved trained agents instead of a built-in policy (decided_by rl); "
                        "refused when they were trained on another product")
    _cell_options(s)

    t = sub.add_parser("plan", help="the best plan the product knows: the exact plan, the trained agents' "
                                    "and the copilot's, the best handed over (SPEC 5)")
    t.add_argument("product", metavar="PRODUCT.csv")
    t.add_argument("--out", required=True, metavar="PLAN.json", help="where to write the plan (JSON)")
    t.add_argument("--csv", metavar="PLAN.csv", help="also write the attempts as CSV")
    t.add_argument("--preset", choices=sorted(PRESETS), default="default",
                   help="training settings: the project's defaults or the thesis's (default: default)")
    t.add_argument("--episodes", type=int, help="training episodes (default 300)")
    t.add_argument("--exploration", choices=EXPLORATIONS, help="fuzzy, random or none (default fuzzy)")
    t.add_argument("--method", choices=METHODS, default=None,
                   help="best: the best of the exact plan, the learned plan and the copilot's under the run's "
                        "objective; learned, exact or copilot: that one whatever it scores (default best; "
                        "learned with --preset thesis, the thesis's plan for reproduction)")
    t.add_argument("--time-limit", type=float, default=EXACT_TIME_LIMIT, metavar="S",
                   help=f"the exact solve's time limit (default {EXACT_TIME_LIMIT:g} s)")
    t.add_argument("--save-agents", metavar="AGENTS.pt", help="also save the trained agents")
    t.add_argument("--agents", metavar="AGENTS.pt",
                   help="plan with these saved trained agents, without training; refused when they were "
                        "trained on another product")
    _cell_options(t)

    o = sub.add_parser("optimal", help="the proven-optimal plan of the deterministic crisp model (CP-SAT)")
    o.add_argument("product", metavar="PRODUCT.csv")
    o.add_argument("--out", required=True, metavar="PLAN.json", help="where to write the plan (JSON)")
    o.add_argument("--csv", metavar="PLAN.csv", help="also write the attempts as CSV")
    o.add_argument("--time-limit", type=float, default=20.0, metavar="S", help="solver time limit (default 20 s)")
    o.add_argument("--workers", type=int, default=2, help="solver threads (default 2)")
    _cell_options(o, uncertainty=False)

    ev = sub.add_parser("evaluate", help="play N seeded episodes of a policy or saved agents and summarise them "
                                         "(SPEC 6), paired against a baseline")
    ev.add_argument("product", metavar="PRODUCT.csv")
    ev.add_argument("--out", required=True, metavar="SUMMARY.json", help="where to write the summary (JSON)")
    ev.add_argument("--policy", choices=POLICIES, default=None, help="a built-in policy (as simulate's)")
    ev.add_argument("--agents", metavar="AGENTS.pt", help="saved trained agents instead of a policy")
    ev.add_argument("--episodes", type=int, default=200, metavar="N", help="episodes, seeds K ... K+N-1 (default 200)")
    ev.add_argument("--baseline", choices=POLICIES, default=None,
                    help="also play this policy on the same seeds and add the paired reward difference")
    _cell_options(ev)

    e = sub.add_parser("ergonomics", help="ergonomic risk per task from joint angles (thesis ch. 6)")
    e.add_argument("angles", metavar="ANGLES.csv")
    e.add_argument("--cycle-time", type=float, required=True, metavar="S", help="the cycle time in seconds")
    e.add_argument("--out", required=True, metavar="RISKS.csv", help="where to write the risks per task")
    _study_parser(sub)
    _serve_parser(sub)
    return parser


def settings_from_args(args, product=None) -> CellSettings:
    """The cell settings the flags give; ``product`` resolves ``--disturbances realistic`` (its
    cobot stops are measured in the product's mean task time)."""
    try:
        settings = CellSettings(
            weights=PillarWeights(args.economic, args.social, args.environmental),
            skill=args.skill,
            thresholds=Thresholds(args.td1, args.td2, args.tf1, args.tf2),
            outcome_model=getattr(args, "outcome_model", "crisp"),
            variable_times=getattr(args, "variable_times", False),
            failures=getattr(args, "failures", False),
            objective=args.objective,
            cycle_weight=args.cycle_weight,
        )
        preset = getattr(args, "disturbances", "none")
        if preset != "none":
            if product is None:
                raise BadInput(f"--disturbances {preset} needs the product")
            settings = apply_preset(settings, product, preset)
        explicit = {name: getattr(args, name, None) for name in ("deviation", "cobot_mtbf", "cobot_mttr", "condition")}
        explicit = {k: v for k, v in explicit.items() if v is not None}
        return settings.replace(**explicit) if explicit else settings
    except ValueError as exc:
        raise BadInput(str(exc).replace("cobot mtbf", "--cobot-mtbf").replace("cobot mttr", "--cobot-mttr")) from None


def write_bytes(path: str, data: bytes) -> None:
    """Write ``path`` whole or not at all: a temporary file beside it, synced, then renamed over it (a full
    disk leaves the previous file as it was, never a truncated one)."""
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise BadInput(f"cannot write {path}: {exc.strerror or exc}; the previous file, if any, is unchanged") from None


def write_text(path: str, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def check_writable(*paths: str | None) -> None:
    """Refuse an output whose folder does not exist, or two outputs that are one file, before any long
    work starts."""
    given = [p for p in paths if p]
    for path in given:
        if not Path(path).resolve().parent.is_dir():
            raise BadInput(f"cannot write {path}: its folder does not exist")
    seen: dict[Path, str] = {}
    for path in given:
        real = Path(path).resolve()
        if real in seen:
            raise BadInput(f"{seen[real]} and {path} are the same file: give each output a file of its own")
        seen[real] = path


def check_seconds(value: float, flag: str = "--time-limit") -> None:
    if not (0 < value < float("inf")):
        raise BadInput(f"{flag} must be a finite number of seconds > 0")


def write_plan(args, plan, product) -> None:
    """The plan to ``--out`` (JSON) and, when asked, to ``--csv``."""
    write_text(args.out, plan.to_json())
    if args.csv:
        write_text(args.csv, plan.to_csv(product))


def cmd_validate(args) -> int:
    product = load_product(args.product)
    cell = Cell(product)
    counts = [sum(1 for c in cell.difficulty_class if c == k) for k in range(3)]
    cobot = sum(cell.completes[1])
    print(f"{product.name}: valid, {product.n} components, "
          f"{'explicit precedence' if product.uses_precedence else f'{max(product.levels)} levels'}; "
          f"difficulty " + ", ".join(f"{CLASS_NAMES[k]} {counts[k]}" for k in range(3))
          + f"; the cobot can complete {cobot}")
    return EXIT_OK


def load_agents(path: str, cell: Cell):
    """Saved agents for ``cell``'s product, played in ``cell`` (the command's settings); exit 2 if refused."""
    from .training import TrainedAgents   # torch: only when agents are used
    p = Path(path)
    if not p.exists():
        raise BadInput(f"cannot read {path}: no such file")
    return TrainedAgents.load(p, cell.product, cell)   # within bounds; AgentsError (exit 2) for any bad file


def cmd_simulate(args) -> int:
    if args.agents and args.policy:
        raise BadInput("give --policy or --agents, not both")
    check_writable(args.out, args.csv)
    product = load_product(args.product)
    settings = settings_from_args(args, product)
    cell = Cell(product, settings)
    if args.agents:
        trained = load_agents(args.agents, cell)
        print(f"simulating {product.name} with the saved agents of {args.agents}...", file=sys.stderr)
        plan = trained_plan(trained, seed=args.seed)
        plan.settings["policy"] = "agents"
    else:
        args.policy = args.policy or "greedy"
        policy = make_policy(args.policy, cell, args.seed)
        print(f"simulating {product.name} with the {args.policy} policy...", file=sys.stderr)
        ep = cell.run(policy, seed=args.seed)
        plan = episode_plan(ep, {"policy": args.policy, "exploration": "none", "episodes": 0, "seed": args.seed})
    write_plan(args, plan, product)
    k = plan.kpis
    print(f"episode reward {k['episode_reward']:.2f}, makespan {k['makespan']:g}, "
          f"{len(plan.attempts)} attempts, {k['cobot_tasks']} by the cobot -> {args.out}")
    return EXIT_OK


def cmd_plan(args) -> int:
    check_writable(args.out, args.csv, args.save_agents)
    product = load_product(args.product)
    settings = settings_from_args(args, product)
    cell = Cell(product, settings)
    changes = {"seed": args.seed}
    if args.episodes is not None:
        changes["episodes"] = args.episodes
    if args.exploration is not None:
        changes["exploration"] = args.exploration
    try:
        training = PRESETS[args.preset].replace(**changes)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    check_seconds(args.time_limit)
    method = args.method or ("learned" if args.preset == "thesis" else "best")
    agents = None
    if args.agents:
        if args.save_agents:
            raise BadInput("--save-agents saves trained agents; with --agents nothing is trained")
        if method in ("exact", "copilot"):
            raise BadInput(f"--agents plays saved agents; --method {method} uses none")
        agents = load_agents(args.agents, cell)
        print(f"planning {product.name} with the saved agents of {args.agents} (no training)...", file=sys.stderr)
    every = max(1, training.episodes // 10)

    def progress(info) -> None:
        if info.episode % every == 0 or info.episode == info.episodes:
            print(f"episode {info.episode}/{info.episodes}: reward {info.reward_total:.2f}, "
                  f"epsilon {info.epsilon:.3f}, {info.wall_seconds:.1f} s", file=sys.stderr)

    def stage(name: str) -> None:
        words = {"exact": f"solving the exact model (limit {args.time_limit:g} s)",
                 "copilot": "playing the fuzzy copilot alone",
                 "training": (f"training on {product.name} ({product.n} components, {training.episodes} episodes)"
                              if agents is None else "playing the saved agents")}
        if name in words:
            print(f"{words[name]}...", file=sys.stderr)

    def candidate(c, _all) -> None:
        print(f"  {c.method}: reward {c.score:.2f}, makespan {c.makespan:g}, {c.seconds:.1f} s"
              + (f" ({c.message})" if c.method == "exact" else ""), file=sys.stderr)

    res = best_plan(cell, training, method, time_limit=args.time_limit, agents=agents,
                    stages=Stages(on_candidate=candidate, on_progress=progress, on_stage=stage))
    plan = res.plan
    write_plan(args, plan, product)
    if args.save_agents and res.trained is not None:
        try:
            write_bytes(args.save_agents, res.trained.to_bytes())
        except OSError as exc:
            raise BadInput(f"cannot write {args.save_agents}: {exc.strerror or exc}") from None
    k = plan.kpis
    unit = " s" if product.has_nominal_times else ""
    print(f"{res.method} plan: episode reward {k['episode_reward']:.2f}, makespan {k['makespan']:g}{unit}; "
          f"{res.headline(unit)}{'; saved agents, no training' if agents is not None else ''} -> {args.out}")
    return EXIT_OK


def cmd_optimal(args) -> int:
    from .exact import solve
    check_writable(args.out, args.csv)
    product = load_product(args.product)
    cell = Cell(product, settings_from_args(args, product))
    check_seconds(args.time_limit)
    if args.workers < 1:
        raise BadInput("--workers must be >= 1")
    print(f"solving {product.name} ({product.n} components, limit {args.time_limit:g} s)...", file=sys.stderr)
    res = solve(cell, time_limit=args.time_limit, workers=args.workers, seed=args.seed)
    if res.plan is None:
        print(f"no plan found ({res.status}) within {args.time_limit:g} s", file=sys.stderr)
        return EXIT_INTERNAL
    write_plan(args, res.plan, product)
    print(f"{res.status}: episode reward {res.reward:.2f} (bound {res.bound:.2f}, gap {100 * res.gap:.2f} %), "
          f"makespan {res.makespan:g}, {res.wall_seconds:.1f} s -> {args.out}")
    if res.note:
        print(res.note, file=sys.stderr)
    return EXIT_OK


def cmd_ergonomics(args) -> int:
    from . import ergonomics  # scikit-fuzzy only for this command
    try:
        data = read_file(args.angles, ergonomics.ANGLES_MAX_BYTES)
    except CsvError as exc:
        raise ergonomics.ErgonomicsError(exc.problems, "bad angles file") from None
    rows = ergonomics.read_angles_csv(data)
    result = ergonomics.assess(rows, args.cycle_time)
    write_text(args.out, ergonomics.risks_csv(result))
    levels = ergonomics.task_levels(result)
    counts = {lv: sum(1 for v in levels.values() if v == lv) for lv in ("Low", "Medium", "High")}
    print(f"{len(levels)} tasks: " + ", ".join(f"{k} {v}" for k, v in counts.items()) + f" -> {args.out}")
    for line in ergonomics.cumulative_csv(result).splitlines()[1:]:
        print("  " + line, file=sys.stderr)
    return EXIT_OK


def cmd_evaluate(args) -> int:
    import json
    from .evaluate import MAX_EPISODES, evaluate, paired
    if bool(args.agents) == bool(args.policy):
        raise BadInput("give --policy or --agents (one of them)")
    if not 1 <= args.episodes <= MAX_EPISODES:
        raise BadInput(f"--episodes must be from 1 to {MAX_EPISODES}")
    check_writable(args.out)
    product = load_product(args.product)
    cell = Cell(product, settings_from_args(args, product))
    if args.agents:
        policy, name = load_agents(args.agents, cell).policy, "agents"
    else:
        policy, name = make_policy(args.policy, cell, args.seed), args.policy
    every = max(1, args.episodes // 10)

    def progress(k: int, n: int, who: str = name) -> None:
        if k % every == 0 or k == n:
            print(f"{who}: episode {k}/{n}", file=sys.stderr)

    summary = evaluate(cell, policy, name, args.episodes, args.seed, progress)
    if args.baseline:
        base = evaluate(cell, make_policy(args.baseline, cell, args.seed), args.baseline, args.episodes, args.seed,
                        lambda k, n: progress(k, n, args.baseline))
        summary = paired(summary, base)
    write_text(args.out, json.dumps(summary, indent=2, allow_nan=False))
    line = (f"{name}: mean reward {summary['mean_reward']:.2f} (SE {summary['se_reward']:.2f}, p5 "
            f"{summary['p5_reward']:.2f}), mean makespan {summary['mean_makespan']:.2f} (p95 "
            f"{summary['p95_makespan']:.2f}), decision p95 {summary['decision_p95_s'] * 1000:.3g} ms over "
            f"{summary['episodes']} episodes")
    if args.baseline:
        pr = summary["paired"]
        line += f"; minus {args.baseline}: {pr['mean_diff']:+.2f} (paired SE {pr['se_diff']:.2f})"
    print(line + f" -> {args.out}")
    return EXIT_OK


COMMANDS = {"validate": cmd_validate, "simulate": cmd_simulate, "plan": cmd_plan, "optimal": cmd_optimal,
            "evaluate": cmd_evaluate, "ergonomics": cmd_ergonomics}


# ---------------------------------------------------------------- study (SPEC §8)
def _study_parser(sub) -> None:
    st = sub.add_parser("study", help="run a study: a grid of seeded runs, one table row each (on Ray)")
    st.add_argument("study", metavar="STUDY.toml")
    st.add_argument("--out", required=True, metavar="DIR", help="the folder of the table (created; resumed if there)")
    st.add_argument("--address", metavar="RAY_ADDRESS", help="an existing Ray cluster (default: a local Ray)")
    st.add_argument("--workers", type=int, metavar="N",
                    help="rows at once (default: every CPU; 1 runs in this process without Ray)")


def cmd_study(args) -> int:
    from .study import SerialExecutor, load_study, run_study
    if args.workers is not None and args.workers < 1:
        raise BadInput("--workers must be >= 1")
    study = load_study(args.study)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise BadInput(f"cannot write {args.out}: it is a file, not a folder")
    check_writable(str(out))
    store = None
    if study.history:
        from .store import open_store
        store = open_store()
    if args.workers == 1 and not args.address:
        executor = SerialExecutor()
    else:
        from .study_ray import RayExecutor
        print("starting Ray..." if not args.address else f"joining the Ray cluster at {args.address}...",
              file=sys.stderr)
        executor = RayExecutor(args.address, args.workers)
        print(f"Ray ready in {executor.startup_seconds:.1f} s, {executor.workers} worker(s)", file=sys.stderr)
    try:
        prog = run_study(study, out, executor, store=store)
    except OSError as exc:
        raise BadInput(str(exc)) from None
    print(f"{study.name}: {prog.done} row(s) run, {prog.skipped} already there, "
          f"{prog.total} in the study -> {out}")
    return EXIT_OK


COMMANDS["study"] = cmd_study


# ---------------------------------------------------------------- serve (SPEC §9)
def _serve_parser(sub) -> None:
    from .service.serve import add_parser      # no FastAPI or asyncua until the service runs
    add_parser(sub)


def cmd_serve(args) -> int:
    from .service.serve import run
    return run(args)


COMMANDS["serve"] = cmd_serve


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except InputError as exc:
        print(exc.report(), file=sys.stderr)
        return EXIT_BAD_INPUT
    except BadInput as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERNAL
    except Exception as exc:  # an internal error: say so briefly, details on request
        print(f"internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.environ.get("HRC_DEBUG"):
            traceback.print_exc()
        else:
            print("(set HRC_DEBUG=1 to see the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
