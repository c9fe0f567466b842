"""One arm's schedule in a pick-and-place run: its phases (planner moves, joint moves, the
gripper) and when each is done."""

from __future__ import annotations

import math

import numpy as np

from .scene import (DUMP_POINTS, arm_layout, grasp_to_ee, link_transform, pose_transform, scene_data, transform,
                    transform_pose)


def solve_ik(model, pose_row, seed, base, tries: int = 4):
    """An IK solution for a world pose row, from ``seed`` and then from home and fixed
    perturbations of it; None when none converges."""
    home = np.asarray(model.home, dtype=float)
    offsets = np.random.default_rng(0).uniform(-1.0, 1.0, (tries, 6))
    for start in [np.asarray(seed, dtype=float), home] + [home + d for d in offsets]:
        r = model.ik(pose_row, seed=start, base_pose=base)
        if r.success:
            return np.asarray(r.q)
    return None


def dump_pose(i: int, bases: np.ndarray) -> np.ndarray:
    """Arm i's gripper pose above the tote: at its dump point, approaching straight down, its
    fingers across the line from the arm's base."""
    point = np.asarray(DUMP_POINTS[i])
    out = point[:2] - bases[i][:2]
    out /= np.linalg.norm(out)
    x = np.array([0.0, 0.0, -1.0])
    y = np.array([-out[1], out[0], 0.0])
    return transform(point, R=np.column_stack([x, y, np.cross(x, y)]))


class ArmScript:
    """One arm's schedule: a list of phases, each a planner phase (a target pose), a joint move
    (a configuration), or a gripper action."""

    def __init__(self, run, i: int, grasp=None):
        """Arm i's schedule for its grasp (pre-grasp q, grasp q, grasp world 4x4); none for an
        arm without an object (it holds where it is)."""
        self.run, self.i = run, i
        self.k, self.count, self.constraint = 0, 0, None
        self.grasped_at = None
        self.phases = []
        if grasp is None:
            return
        o = run.options
        q_pre, q_grasp, T_grasp = grasp
        lift = T_grasp.copy()
        lift[2, 3] += o.lift
        dump = dump_pose(i, run.bases)
        low = dump.copy()
        low[2, 3] -= o.lower
        dump_ee = transform_pose(grasp_to_ee(dump))
        plans = [("plan", "to pre-grasp", run.model.ee_pose(q_pre, run.bases[i])), ("plan", "to dump", dump_ee),
                 ("plan", "home", run.model.ee_pose(run.home, run.bases[i]))]
        if o.planner == "joint":  # straight joint moves to the targets' IK solutions
            q_dump = solve_ik(run.model, dump_ee, q_grasp, run.bases[i])
            if q_dump is None:
                raise RuntimeError(f"arm {i}: no IK solution for its dump pose")
            plans = [("joint", name, q) for (_, name, _), q in zip(plans, (q_pre, q_dump, run.home))]
        self.phases = [plans[0], ("joint", "pre-grasp", q_pre), ("joint", "grasp", q_grasp),
                       ("close", "close", None), ("cartesian", "lift", lift), plans[1],
                       ("cartesian", "lower", low), ("open", "release", None),
                       ("cartesian", "lift after release", dump), plans[2], ("joint", "home", run.home)]

    @property
    def done(self) -> bool:
        return self.k >= len(self.phases)

    @property
    def phase(self) -> str:
        return "done" if self.done else self.phases[self.k][1]

    def planning(self) -> bool:
        """Whether the planner drives the arm now."""
        return not self.done and self.phases[self.k][0] == "plan"

    def target(self, q_i) -> np.ndarray:
        """The arm's target pose (what its neighbours observe; the planner's goal in a plan phase)."""
        if self.done:
            return self.run.model.ee_pose(q_i, self.run.bases[self.i])
        kind, _, goal = self.phases[self.k]
        if kind == "plan":
            return np.asarray(goal)
        if kind == "joint":
            return self.run.model.ee_pose(goal, self.run.bases[self.i])
        if kind == "cartesian":
            return transform_pose(grasp_to_ee(goal))
        return self.run.model.ee_pose(q_i, self.run.bases[self.i])

    def joint_goal(self, q_i) -> np.ndarray:
        """The joint target of a controller phase."""
        kind, _, goal = self.phases[self.k] if not self.done else ("hold", "", None)
        if kind == "joint":
            return np.asarray(goal)
        if kind == "cartesian":
            q = solve_ik(self.run.model, transform_pose(grasp_to_ee(goal)), q_i, self.run.bases[self.i])
            return q if q is not None else q_i
        return q_i

    def advance(self, q_i) -> None:
        """Moves to the next phase when this one is complete."""
        if self.done:
            return
        kind, _, goal = self.phases[self.k]
        o = self.run.options
        self.count += 1
        finished = False
        if kind == "plan":
            pose = self.run.model.ee_pose(q_i, self.run.bases[self.i])
            err_p = np.linalg.norm(pose[:3] - goal[:3])
            err_o = 2 * math.acos(min(1.0, abs(float(np.dot(pose[3:], goal[3:])))))
            finished = err_p <= o.planner_tolerance[0] and err_o <= o.planner_tolerance[1]
            if not finished and self.count >= o.planner_steps:
                raise TimeoutError(f"arm {self.i}: the planner did not reach its {self.phase} target in "
                                   f"{o.planner_steps} steps ({err_p:.3f} m, {err_o:.2f} rad from it)")
        elif kind == "joint":
            finished = np.abs(np.asarray(goal) - q_i).max() < 0.01 or self.count >= 100
        elif kind == "cartesian":
            T_now = pose_transform(self.run.model.ee_pose(q_i, self.run.bases[self.i])) @ arm_layout().grasp_in_ee
            finished = np.linalg.norm(T_now[:3, 3] - goal[:3, 3]) < 0.01 or self.count >= 100
        elif kind == "close":
            self.run.set_fingers(self.i, scene_data()["gripper"]["closed"])
            if self.count == 8:
                self.attach()
            finished = self.count >= 10
        elif kind == "open":
            if self.count == 1:
                self.detach()
            self.run.set_fingers(self.i, 0.0)
            finished = self.count >= 8
        if finished:
            self.k, self.count = self.k + 1, 0
            self._reseed(q_i)

    def _reseed(self, q_i) -> None:
        """A joint move to a pose (pre-grasp, grasp) starts from where the arm is: its goal is
        solved again from the arm's joints, so that the move is short and does not swing the arm
        to another IK branch of the same pose (kept as planned where that fails)."""
        if self.done or self.phases[self.k][0] != "joint" or self.phases[self.k][1] == "home":
            return
        kind, name, goal = self.phases[self.k]
        base = self.run.bases[self.i]
        q = self.run.model.ik(self.run.model.ee_pose(goal, base), seed=q_i, base_pose=base)
        if q.success and np.abs(np.asarray(q.q) - q_i).max() < np.abs(np.asarray(goal) - q_i).max():
            self.phases[self.k] = (kind, name, np.asarray(q.q))

    def attach(self) -> None:
        """Holds the arm's object: a fixed constraint from the gripper to it at their relative pose."""
        run, a = self.run, self.run.arms[self.i]
        obj = run.objects[self.i]
        T_link = link_transform(run.pb, a.body, a.gripper_link)
        T_obj = pose_transform(run.object_pose(self.i))
        rel = np.linalg.inv(T_link) @ T_obj
        self.constraint = run.pb.createConstraint(a.body, a.gripper_link, obj, -1, run.p.JOINT_FIXED, [0, 0, 0],
                                                  rel[:3, 3].tolist(), [0, 0, 0],
                                                  parentFrameOrientation=transform_pose(rel)[3:].tolist())
        run.pb.changeConstraint(self.constraint, maxForce=200)
        self.grasped_at = run.time()

    def detach(self) -> None:
        """Releases the held object."""
        if self.constraint is not None:
            self.run.pb.removeConstraint(self.constraint)
            self.constraint = None
