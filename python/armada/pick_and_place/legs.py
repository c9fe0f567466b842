"""The planner's legs of pick-and-place runs as ordinary tasks, for evaluating (and training) a
planner on the targets this application gives it, in the env's own kinematics. Their
difficulty field is 0 (not computed).

A scene (one seed) gives three static 4-arm tasks, every arm going at once:

- "pre-grasp": from the start (home + U(-0.4, 0.4) rad) to the pre-grasp configurations;
- "dump": from the lifted grasps to the dump poses above the tote;
- "home": from the dump poses back home.

The grasps are chosen as a run chooses them without a planner (the reachable candidate nearest
in orientation). A task whose start or goal configuration collides under the UR5 model (the
planner's) is left out. The env knows neither the grippers nor the tote: these tasks measure
whether a planner reaches the application's targets, not the whole run.
"""

from __future__ import annotations

import numpy as np

from .. import ArmModel, CollisionChecker, Team, TaskSet
from .run import PickAndPlaceOptions, Run
from .script import dump_pose, solve_ik
from .scene import grasp_to_ee, transform_pose

LEGS = ("pre-grasp", "dump", "home")


def scene_legs(seed: int, options: PickAndPlaceOptions | None = None) -> tuple[dict, np.ndarray]:
    """The legs of scene ``seed`` and its base poses: leg name -> (start (4, 6), goal (4, 6)),
    for the legs whose configurations could all be solved."""
    options = options or PickAndPlaceOptions(planner="joint")
    run = Run(seed, PickAndPlaceOptions(**{**options.__dict__, "planner": "joint"}))
    try:
        q0 = run.draw_start()
        run.place_objects()
        n = len(run.arms)
        q_pre = np.array([run.grasps[i][0] for i in range(n)])
        lifted, dumped = [], []
        for i in range(n):
            q_grasp, T_grasp = run.grasps[i][1], run.grasps[i][2].copy()
            T_grasp[2, 3] += options.lift
            q_lift = solve_ik(run.model, transform_pose(grasp_to_ee(T_grasp)), q_grasp, run.bases[i])
            q_dump = solve_ik(run.model, transform_pose(grasp_to_ee(dump_pose(i, run.bases))),
                              q_lift if q_lift is not None else q_grasp, run.bases[i])
            lifted.append(q_lift)
            dumped.append(q_dump)
        legs = {"pre-grasp": (q0, q_pre)}
        if all(q is not None for q in lifted + dumped):
            legs["dump"] = (np.array(lifted), np.array(dumped))
            legs["home"] = (np.array(dumped), np.repeat(run.home[None], n, 0))
        return legs, run.bases.copy()
    finally:
        run.close()


def planner_legs(count: int, seed: int = 0, legs=LEGS, progress: bool = False) -> TaskSet:
    """Static 4-arm tasks of the protocol's planner legs from ``count`` scenes (seeds seed ..
    seed + count - 1), in scene order and, within a scene, in the order of ``legs``; those
    whose start or goal collides under the UR5 model are left out (the result's
    ``legs`` attribute names each task's leg and ``seeds`` its scene)."""
    if int(count) < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    unknown = [leg for leg in legs if leg not in LEGS]
    if unknown:
        raise ValueError(f"unknown legs {unknown}: expected some of {list(LEGS)}")
    model = ArmModel.ur5()
    rows = {"base": [], "start": [], "goal": [], "target": []}
    names, seeds = [], []
    it = range(int(seed), int(seed) + int(count))
    if progress:
        from tqdm import tqdm
        it = tqdm(it, unit="scene", desc="pick-and-place legs")
    for s in it:
        found, bases = scene_legs(s)
        checker = CollisionChecker(Team(bases))
        for leg in legs:
            if leg not in found:
                continue
            start, goal = found[leg]
            if checker.in_collision(start) or checker.in_collision(goal):
                continue
            rows["base"].append(bases)
            rows["start"].append(start)
            rows["goal"].append(goal)
            rows["target"].append(np.array([model.ee_pose(goal[i], bases[i]) for i in range(len(goal))]))
            names.append(leg)
            seeds.append(s)
    if not names:
        raise RuntimeError("no valid leg in these scenes")
    n = len(names)
    tasks = TaskSet(np.full(n, 4), np.zeros(n), np.zeros(n), np.concatenate(rows["base"]),
                    np.concatenate(rows["start"]), np.concatenate(rows["goal"]), np.concatenate(rows["goal"]),
                    np.concatenate(rows["target"]), False)
    tasks.legs, tasks.seeds = names, seeds
    return tasks
