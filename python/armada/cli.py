"""The ``armada`` command line.

``armada demo`` samples a multi-arm task, runs the shipped decentralized policy and the
no-learning Jacobian baseline on it through the env, reports every arm's outcome, writes the
policy's episode as an animated GIF (or MP4), and evaluates both on a batch of tasks per arm
count.

``armada generate-tasks`` writes a task data set (see :mod:`armada.tasks`).
``armada plan-experts`` writes BiRRT demonstrations for a task set (see :mod:`armada.expert`).
``armada evaluate`` runs a planner on a test set (resumable) and ``armada report`` writes the
paper's tables and figures from result directories (see :mod:`armada.evaluate`).
``armada train`` trains the policy from a YAML preset into a run directory, resumable (see
:mod:`armada.train`).
"""

from __future__ import annotations

import argparse
import sys
import time



def _demo_policy(args, n: int):
    """(label, planner, spec label) of the demo's policy for an n-arm team: --policy, else the
    shipped policy for that size, each run as its spec says; None without one."""
    import armada
    from armada.planner import PlannerSpec
    from armada.pretrained import load_planner, policy_for_arms, pretrained_planner, pretrained_spec
    if args.policy:
        spec = PlannerSpec.from_arguments(args)
        return args.policy, load_planner(args.policy, spec, seed=args.seed), spec.label() if spec else ""
    if not armada.available_policies():
        return None
    name = policy_for_arms(n)
    spec = PlannerSpec.from_arguments(args, pretrained_spec(name)) or pretrained_spec(name)
    return f"shipped {name}", pretrained_planner(name, seed=args.seed, spec=spec), spec.label()


def _demo_episode(args, tasks, label: str, act, record: str) -> None:
    """Runs the demo task with ``act`` (observation -> flat actions) and prints how each arm
    ended; with ``record`` a path, writes the episode there as an animation."""
    import armada
    from armada.render import record_episode
    env = armada.MultiArmEnv(tasks=tasks, render_mode="rgb_array" if record else None)
    t0 = time.perf_counter()
    if record:
        result = record_episode(env, act, record, seed=args.seed)
    else:
        obs, info = env.reset(seed=args.seed)
        done, steps = False, 0
        while not done:
            obs, _, term, trunc, info = env.step(act(obs))
            done, steps = term or trunc, steps + 1
        n = int(info["num_arms"])
        result = {"steps": steps, "success": bool(info["success"]), "collided": info["collided"][:n],
                  "reached": info["reached"][:n], "position_error": info["position_error"][:n],
                  "orientation_error": info["orientation_error"][:n]}
    dt = time.perf_counter() - t0
    print(f"\n{label}: {'SUCCESS' if result['success'] else 'failure'} after {result['steps']} steps "
          f"({result['steps'] * 0.05:.2f} s simulated, {dt:.2f} s wall{' incl. drawing' if record else ''})")
    for i in range(args.arms):
        state = "COLLIDED" if result["collided"][i] else ("reached" if result["reached"][i] else "not reached")
        print(f"  arm {i}: {state:11s} position error {100 * result['position_error'][i]:6.2f} cm, "
              f"orientation error {result['orientation_error'][i]:.3f} rad")
    if record:
        print(f"wrote {record} ({len(result['frames'])} frames)")


def _demo_success(args, planners: list, shipped: bool) -> None:
    """Success of each planner over --episodes generated tasks per team size up to --arms (with
    ``shipped``, the shipped policy trained nearest each size)."""
    import armada
    print(f"\nSuccess over {args.episodes} tasks per arm count (2 cm / 0.1 rad, no collision, 500 steps):")
    for n in range(1, args.arms + 1):
        ts = armada.generate_tasks(args.episodes, arms=n, seed=args.seed + 1000)
        per_count = list(planners)
        if shipped:
            label, policy_n, _ = _demo_policy(args, n)
            per_count[0] = (f"decentralized policy ({label})", policy_n, None)
        for label, planner, _ in per_count:
            t0 = time.perf_counter()
            r = armada.run_episodes(planner, ts, num_envs=16, threads=2)
            dt = time.perf_counter() - t0
            print(f"  {n} arms, {label:46s}: success {100 * r['success_rate']:5.1f}%  "
                  f"collision {100 * r['collided'].mean():5.1f}%  truncated {100 * r['truncated'].mean():5.1f}%  "
                  f"({dt:.2f} s)")


def _demo(args) -> int:
    import armada

    # A task from the paper's sampler: random-walk bases, start and goal from IK toward random
    # points of each arm's workspace.
    tasks = armada.generate_tasks(1, arms=args.arms, seed=args.seed)
    task = tasks[0]
    print(f"armada demo: {args.arms} UR5 arms, seed {args.seed}, task difficulty {task.difficulty:.3f} "
          f"({armada.difficulty_bin(task.difficulty)}); collision backends {armada.available_collision_backends()}")
    team = armada.Team(task.base_poses)
    verdicts = []
    for backend in armada.available_collision_backends():
        c = armada.CollisionChecker(team, backend)
        verdicts.append(f"{backend} {'collides' if c.motion_in_collision(task.start, task.goal, 0.05) else 'free'}")
    print("straight joint-space edge start -> goal at 0.05 rad: " + ", ".join(verdicts))

    # The shipped decentralized policy (every arm runs the same network on its own observation),
    # run as its spec says (sampled, homing, behind its safety filter), beside the no-learning
    # baseline, which steps each arm along its Jacobian ignoring the others.
    planners = []
    chosen = _demo_policy(args, args.arms)
    if chosen is not None:
        policy = chosen[1]
        planners.append((f"decentralized policy ({chosen[0]}{chosen[2]})", policy,
                         lambda obs: policy.act(obs).reshape(-1)))
    else:
        print("no shipped policy in this installation: showing the no-learning baseline only")
    baseline = armada.JacobianBaseline()
    planners.append(("Jacobian baseline (no learning)", baseline, baseline))
    for k, (label, _, act) in enumerate(planners):
        _demo_episode(args, tasks, label, act, args.out if k == 0 else "")
    if args.episodes > 0:
        _demo_success(args, planners, chosen is not None and not args.policy)
    return 0


def _claimed(out: str, params: dict, holds: str, command: str) -> bool:
    """Claims ``out`` for a resumable job (:func:`armada.distributed.claim`); False, with the
    reason on stderr, where it holds another."""
    from .distributed import claim
    try:
        claim(out, params, holds)
    except ValueError as e:
        print(f"armada {command}: error: {e}", file=sys.stderr)
        return False
    return True


def _parse_arms(text: str) -> tuple[int, int]:
    lo, _, hi = text.partition("-")
    try:
        return int(lo), int(hi or lo)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected arms as N or MIN-MAX, got {text!r}") from None


def _add_ray_argument(parser, what: str = "the chunks as Ray tasks") -> None:
    """--ray [ADDRESS] of the chunked batch jobs and of training."""
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help=f"run {what}: on the cluster at ADDRESS, or without it on the one "
                             "`ray start` began on this machine, else a local one (pip install \"armada[ray]\")")


def _chunk_bar(args, total: int, desc: str):
    """The progress bar of a chunked job, in tasks (kept chunks counted as the scan finds them)."""
    from tqdm import tqdm
    return tqdm(total=total, unit="task", desc=desc + (" (ray)" if args.ray is not None else ""))


def _generate_chunk(count: int, arms: tuple, mode: str, seed: int, threads, first: int, layout: dict | None = None):
    """One chunk of ``armada generate-tasks`` (a Ray task with --ray); ``layout``: generate_tasks'
    layout keywords."""
    import armada
    return armada.generate_tasks(count, arms=arms, mode=mode, seed=seed, threads=threads, first=first,
                                 **(layout or {}))


def _layout_of(args) -> dict:
    """generate-tasks' layout flags as generate_tasks keywords (none for the random layout's defaults)."""
    out = {"layout": args.layout} if args.layout != "random" else {}
    out.update({k: getattr(args, k) for k in ("spacing", "rows", "columns") if getattr(args, k) is not None})
    return out


def _generate_tasks(args) -> int:
    """Chunked, resumable generation: chunk k holds tasks [k*chunk, (k+1)*chunk) and depends only
    on (seed, task index), so an interrupted run resumes by skipping the chunks already written."""
    import json
    import os

    import armada
    layout = _layout_of(args)
    try:  # a layout that cannot hold the arms is refused before anything is written
        options = armada.tasks.sampler_options(None, **layout)
        for n in range(args.arms[0], args.arms[1] + 1):
            armada.check_layout(n, options)
    except ValueError as e:
        print(f"armada generate-tasks: error: {e}", file=sys.stderr)
        return 2
    params = {"num": args.num, "arms": list(args.arms), "mode": args.mode, "seed": args.seed, "chunk": args.chunk,
              "format_version": armada.tasks.VERSION, **layout}
    if not _claimed(args.out, params, "a different data set", "generate-tasks"):
        return 2
    counts = [min(args.chunk, args.num - k * args.chunk) for k in range((args.num + args.chunk - 1) // args.chunk)]
    bar = _chunk_bar(args, args.num, "generate-tasks")
    t0 = time.perf_counter()

    def done(k, ts, kept):
        bar.update(len(ts))

    from .distributed import run_resumable
    jobs = [(count, tuple(args.arms), args.mode, args.seed, args.threads, k * args.chunk, layout)
            for k, count in enumerate(counts)]
    run_resumable(args.out, ".tasks", counts, _generate_chunk, jobs, armada.TaskSet.load,
                  lambda ts, path: ts.save(path), done, ray_address=args.ray, num_cpus=args.threads or 1)
    bar.close()
    full = armada.TaskSet.load(args.out)
    summary = full.summary()
    summary["parameters"] = params
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(f"{len(full)} tasks in {args.out} ({time.perf_counter() - t0:.1f} s this run); summary.json written")
    for n, s in summary["by_arm_count"].items():
        print(f"  {n} arms: {s['tasks']} tasks, bins {s['bins']}")
    if args.jsonl:
        full.to_jsonl(os.path.join(args.out, "tasks.jsonl"))
    return 0


def _plan_experts(args) -> int:
    """Chunked, resumable expert planning: chunk k holds the demonstrations of tasks
    [k*chunk, (k+1)*chunk) and depends only on the parameters, so an interrupted run resumes by
    skipping the chunks already written (each written atomically)."""
    import json
    import os
    import armada

    tasks = armada.TaskSet.load(args.tasks)
    params = {"tasks": os.path.abspath(args.tasks), "num_tasks": len(tasks), "backend": args.backend,
              "max_iterations": args.max_iterations, "resolution": args.resolution, "range": args.range,
              "seed": args.seed, "shortcut": args.shortcut, "chunk": args.chunk,
              "format_version": armada.expert.FORMAT_VERSION}
    if not _claimed(args.out, params, "demonstrations made with", "plan-experts"):
        return 2
    ranges = [(lo, min(len(tasks), lo + args.chunk)) for lo in range(0, len(tasks), args.chunk)]
    bar = _chunk_bar(args, len(tasks), "plan-experts")
    t0 = time.perf_counter()
    options = dict(threads=args.threads, backend=args.backend, max_iterations=args.max_iterations,
                   resolution=args.resolution, range=args.range, seed=args.seed, shortcut=args.shortcut)
    local = args.ray is None

    def done(k, chunk, kept):
        if kept or not local:  # a chunk planned here has counted its tasks as it went
            bar.update(len(chunk))

    from .distributed import run_resumable
    from .expert import plan_range
    run_resumable(args.out, ".experts", [hi - lo for lo, hi in ranges], plan_range,
                  [(lo, hi, options) + ((bar.update,) if local else ()) for lo, hi in ranges], armada.ExpertSet.load,
                  lambda chunk, path: chunk.save(path), done, ray_address=args.ray, num_cpus=args.threads or 1,
                  shared=[(0, tasks)])
    bar.close()
    experts = armada.ExpertSet.load(args.out)
    summary = {"by_arm_count": experts.summary(), "parameters": params,
               "failures": {s: int((experts.status == i).sum()) for i, s in enumerate(armada.expert.STATUSES) if i}}
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(f"{len(experts)} demonstrations in {args.out} ({time.perf_counter() - t0:.1f} s this run); summary.json written")
    for n, s in summary["by_arm_count"].items():
        print(f"  {n} arms: planned {100 * s['plan_rate']:5.1f}%, "
              f"executed to the targets {100 * s['execution_rate']:6.2f}%, "
              f"planning median {s['ms_median']:.2f} ms, p95 {s['ms_p95']:.1f} ms")
    return 0


def _parse_override(text: str):
    """KEY=VALUE with VALUE read as YAML (numbers, booleans, lists)."""
    import yaml
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    return key.strip(), yaml.safe_load(value)


def _train(args) -> int:
    from armada.train import TrainConfig, export_state, train
    overrides = dict(args.set or [])
    if args.resume and args.config:
        print("armada train: --resume continues the run with its saved config; drop --config", file=sys.stderr)
        return 2
    try:  # bad options, a missing run or an occupied directory: a message, not a traceback
        if args.export_state:
            files = export_state(args.out, args.export_state)
            print(f"armada train: the small state of {args.out} ({sum(f.stat().st_size for f in files) / 1e6:.1f} MB, "
                  f"{len(files)} files) is in {args.export_state}; continue it anywhere with "
                  f"armada train --out {args.export_state} --resume")
            return 0
        if args.workers < 1:
            raise ValueError(f"expected --workers >= 1, got {args.workers}")
        if args.workers > 1 and args.ray is None:
            raise ValueError("--workers N needs --ray [ADDRESS] (rollout workers are Ray actors)")
        where = {"ray_address": args.ray, "workers": args.workers}
        if args.resume:
            summary = train(None, out=args.out, resume=True, progress=not args.quiet, **where, **overrides)
        else:
            cfg = TrainConfig.from_yaml(args.config or "fast")
            if overrides:
                cfg = cfg.replace(**overrides)
            summary = train(cfg, out=args.out, progress=not args.quiet, **where)
    except (FileNotFoundError, FileExistsError, ValueError, TypeError) as e:
        print(f"armada train: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # a cluster that cannot hold the rollout workers, a worker that keeps dying
        print(f"armada train: {e}; the run can be resumed (--resume)", file=sys.stderr)
        return 1
    if summary.get("stopped"):
        print(f"armada train: stopped on a signal after {summary['updates']} updates ({summary['bc_steps']} warm-start "
              f"steps), {summary['wall_time'] / 60:.1f} min; checkpointed: armada train --out {args.out} --resume "
              "continues it")
        return 130
    workers = ""
    if args.ray is not None:
        workers = (f"; {args.workers} rollout worker(s) on {len(set(summary['worker_nodes']))} Ray node(s), "
                   f"{summary['worker_restarts']} replaced")
    print(f"armada train: {summary['updates']} updates, {summary['env_steps']} env steps, "
          f"{summary['wall_time'] / 60:.1f} min; held-out success {summary.get('eval_success', float('nan')):.1%}; "
          f"policy in {args.out}/policy.armadapl{workers}")
    return 0


def _evaluate(args) -> int:
    from armada.evaluate import EvaluationResult, evaluate
    from armada.planner import PlannerSpec
    from armada.pretrained import pretrained_spec
    try:
        # Flags change the shipped spec when the shipped policies run, else the empty one.
        base = pretrained_spec() if args.planner == "policy" and args.policy is None else None
        spec = PlannerSpec.from_arguments(args, base)
        result = evaluate(args.planner, args.tasks, policy=args.policy, out=args.out, threads=args.threads,
                          num_envs=args.envs, chunk=args.chunk, seed=args.seed, label=args.label,
                          progress=not args.quiet, ray_address=args.ray, spec=spec)
    except (ValueError, FileNotFoundError) as e:
        print(f"armada evaluate: {e}", file=sys.stderr)
        return 2
    assert isinstance(result, EvaluationResult)
    print(f"{result.label}: {len(result)} {'dynamic' if result.dynamic else 'static'} tasks, "
          f"success {100 * result.success_rate():.1f}%; results in {args.out}")
    print(result.table())
    stats = result.by_arms()
    if stats and "deadlocked" in next(iter(stats.values())):
        print("deadlocks (episodes in which two or more arms stood held by each other for 20 steps / that ended "
              "in one / that ended with an arm held): "
              + ", ".join(f"{n} arms {100 * v['deadlocked']:.1f}% / {100 * v['deadlock_at_end']:.1f}% / "
                          f"{100 * v['held_at_end']:.1f}%" for n, v in stats.items()))
    return 0


def _report(args) -> int:
    from armada.report import report
    try:
        path = report(args.results, args.out, title=args.title)
    except (ValueError, FileNotFoundError) as e:
        print(f"armada report: {e}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


def _demo_arguments(sub) -> None:
    """``armada demo``'s arguments."""
    from armada.planner import PlannerSpec
    demo = sub.add_parser("demo", help="plan a random multi-arm task through the env and animate it")
    demo.add_argument("--arms", type=int, default=4, help="number of arms (default 4)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--out", default="armada_demo.gif", help="animation to write, .gif or .mp4 ('' for none)")
    demo.add_argument("--episodes", type=int, default=50,
                      help="also evaluate the planners on this many tasks per arm count (0: skip)")
    demo.add_argument("--policy", default=None, help="policy file to run (default: the shipped policy)")
    PlannerSpec.add_arguments(demo)


def _generate_arguments(sub) -> None:
    """``armada generate-tasks``' arguments."""
    gen = sub.add_parser("generate-tasks", help="generate a task data set (resumable)")
    gen.add_argument("--out", required=True, help="output directory (chunk files, manifest, summary)")
    gen.add_argument("--num", type=int, required=True, help="number of tasks")
    gen.add_argument("--arms", type=_parse_arms, default=(1, 4), help="arm count N or range MIN-MAX (default 1-4)")
    gen.add_argument("--mode", choices=["static", "dynamic"], default="static")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--threads", type=int, default=None, help="threads (default: all cores)")
    gen.add_argument("--layout", choices=["random", "line", "rows", "grid", "ring"], default="random",
                     help="how the bases are placed: the paper's random walk (default) or a workcell")
    gen.add_argument("--spacing", type=float, default=None, help="workcells: distance between neighbouring bases "
                     "(m, default 0.8, at least 0.3)")
    gen.add_argument("--rows", type=int, default=None, help="workcells: rows of bases (default: the layout's)")
    gen.add_argument("--columns", type=int, default=None, help="workcells: bases per row (default: as the arms need)")
    _add_ray_argument(gen)
    gen.add_argument("--chunk", type=int, default=10000, help="tasks per chunk file")
    gen.add_argument("--jsonl", action="store_true", help="also export tasks.jsonl")


def _experts_arguments(sub) -> None:
    """``armada plan-experts``' arguments."""
    exp = sub.add_parser("plan-experts", help="plan BiRRT demonstrations for a task set (resumable)")
    exp.add_argument("--tasks", required=True, help="task file or directory (armada generate-tasks output)")
    exp.add_argument("--out", required=True, help="output directory (chunk files, manifest, summary)")
    exp.add_argument("--threads", type=int, default=None, help="threads (default: all cores)")
    _add_ray_argument(exp)
    exp.add_argument("--backend", choices=["native", "ompl"], default="native")
    exp.add_argument("--max-iterations", type=int, default=4000)
    exp.add_argument("--resolution", type=float, default=0.05, help="edge-check resolution (rad)")
    exp.add_argument("--range", type=float, default=1.0, help="longest tree extension (rad)")
    exp.add_argument("--seed", type=int, default=0)
    exp.add_argument("--shortcut", action="store_true", help="shortcut the paths")
    exp.add_argument("--chunk", type=int, default=10000, help="tasks per chunk file")


def _train_arguments(sub) -> None:
    """``armada train``'s arguments."""
    tr = sub.add_parser("train", help="train the decentralized policy (SAC + expert demonstrations; resumable)")
    tr.add_argument("--config", default=None, help="preset name in configs/train/ (paper, fast) or a YAML path "
                                                  "(default: fast)")
    tr.add_argument("--out", required=True, help="run directory (config, log.csv, checkpoints, policy.armadapl)")
    tr.add_argument("--set", type=_parse_override, action="append", metavar="KEY=VALUE",
                    help="override one option of the config (repeatable), e.g. --set arms=[1,1]")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint "
                                                         "(--set may then change only the budget and threads)")
    tr.add_argument("--export-state", default=None, metavar="DIR",
                    help="copy the small state of the run in --out (learner, counters, random streams, log; "
                         "no buffers) to DIR and exit; --resume on DIR continues it on any machine, rebuilding "
                         "the buffers")
    _add_ray_argument(tr, "the rollouts on Ray actors (the learner stays in this process)")
    tr.add_argument("--workers", type=int, default=1,
                    help="rollout workers (Ray actors, each with its own envs: num_envs of the config; needs --ray)")
    tr.add_argument("--quiet", action="store_true", help="no progress bars")


def _evaluate_arguments(sub) -> None:
    """``armada evaluate``'s arguments."""
    from armada.planner import PlannerSpec
    ev = sub.add_parser("evaluate", help="run a planner on a test set (resumable; results.csv, summary.json)")
    ev.add_argument("--planner", choices=["policy", "birrt", "baseline"], default="policy")
    ev.add_argument("--tasks", required=True, help="task file or directory (armada generate-tasks output)")
    ev.add_argument("--out", required=True, help="result directory")
    ev.add_argument("--policy", default=None, help="policy file for --planner policy (default: the shipped one)")
    ev.add_argument("--threads", type=int, default=2, help="C++ threads (default 2)")
    _add_ray_argument(ev)
    ev.add_argument("--envs", type=int, default=16, help="envs stepped together (policy, baseline)")
    ev.add_argument("--chunk", type=int, default=250, help="tasks per resumable chunk")
    ev.add_argument("--seed", type=int, default=0, help="planner seed (BiRRT)")
    ev.add_argument("--label", default=None, help="name in tables and legends")
    PlannerSpec.add_arguments(ev)
    ev.add_argument("--quiet", action="store_true", help="no progress bar")


def _report_arguments(sub) -> None:
    """``armada report``'s arguments."""
    rep = sub.add_parser("report", help="write Table 1/2 and Fig. 5/6 (markdown + PNG) from result directories")
    rep.add_argument("--results", nargs="+", required=True, help="result directories of armada evaluate")
    rep.add_argument("--out", required=True, help="report directory")
    rep.add_argument("--title", default="armada evaluation")


def _check(args, parser) -> None:
    """Refuses out-of-range arguments of the parsed command (parser.error: usage, exit 2)."""
    if args.command == "plan-experts":
        if args.chunk < 1 or args.max_iterations < 1 or not args.resolution > 0:
            parser.error("--chunk and --max-iterations must be positive, --resolution > 0")
        if args.backend not in __import__("armada").available_planner_backends():
            parser.error(f"planner backend {args.backend} is not built in")
    elif args.command == "generate-tasks" and (args.num < 1 or args.chunk < 1):
        parser.error("--num and --chunk must be positive")
    elif args.command == "demo" and args.arms < 1:
        parser.error("--arms must be at least 1")


def _demo_or_message(args) -> int:
    """``armada demo``: a bad spec or policy file gives a message, not a traceback."""
    try:
        return _demo(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"armada demo: {e}", file=sys.stderr)
        return 2


from armada.pick_and_place import batch as _pick_and_place  # noqa: E402 (imports no physics)
from armada import onnx_export as _onnx, viewer as _viewer  # noqa: E402 (onnx, viser load only when run)

#: What each command runs, and the function that adds its arguments.
COMMANDS = {"demo": (_demo_or_message, _demo_arguments), "generate-tasks": (_generate_tasks, _generate_arguments),
            "plan-experts": (_plan_experts, _experts_arguments), "train": (_train, _train_arguments),
            "evaluate": (_evaluate, _evaluate_arguments), "report": (_report, _report_arguments),
            "pick-and-place": (_pick_and_place.command, _pick_and_place.add_arguments),
            "export-onnx": (_onnx.command, _onnx.add_arguments), "view": (_viewer.command, _viewer.add_arguments)}


def main(argv=None) -> int:
    """The ``armada`` command: parses ``argv`` (default: the process's) and runs the command named."""
    import armada
    parser = argparse.ArgumentParser(prog="armada", description="Decentralized multi-arm motion planning")
    parser.add_argument("--version", action="version", version=f"armada {armada.__version__} (core build: {armada.isa})")
    sub = parser.add_subparsers(dest="command", required=True)
    for _, add_arguments in COMMANDS.values():
        add_arguments(sub)
    args = parser.parse_args(argv)
    _check(args, parser)
    return COMMANDS[args.command][0](args)


if __name__ == "__main__":
    sys.exit(main())
