"""Bin pick-and-place runs (the paper's section 5.2): four arms pick an object each off the
floor and drop it into the shared tote, each arm on its own schedule, the planner moving every
arm between phases.

One run, as the paper and the original's demo describe it:

- The scene of :mod:`armada.pick_and_place.scene`; each arm's object (drawn from the seven) lies
  upright on the floor at its spot, turned at random about z; its grasp is one of the object's
  stored grasps that the arm reaches (IK for the grasp and the pre-grasp, neither touching the
  floor or the other objects).
- Initial joints: home + U(-0.4, 0.4) rad per joint, redrawn until the team is free of contacts
  with every end effector above 0.2 m.
- Each arm in turn of its own: the planner to the pre-grasp pose (5 cm / 0.2 rad), a joint move
  to the pre-grasp and then the grasp configuration, close (the object is then held by a fixed
  constraint, as the original did), lift 0.3 m, the planner to its dump pose above the tote,
  lower 5 cm, release, open, lift, and the planner back home. An arm that a controller moves is
  still its neighbours' neighbour, with its controller's goal as its target.
- Success: every object inside the tote's footprint at the end, and no arm touched another arm,
  the floor or the tote. A run also records whether an object was knocked (touched before its
  arm grasped it by another arm or a held object, or by its own arm on the planner's way to the
  pre-grasp), which the original's rule discards.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._core import EnvConfig
from .observe import TeamObserver
from .script import ArmScript, solve_ik
from .shield import SceneShield
from .scene import (BASE_HEIGHT, BASES, OBJECT_SPOTS, ARM_FORCES, add_arm, add_object, add_tote,
                    check_object, grasp_to_ee, link_shapes, object_names, object_rest_height,
                    pose_transform, scene_data, transform, transform_pose, yaw_pose)

# The env's control (EnvConfig's defaults): 12 substeps of 1/240 s per action, q <- q + kp
# (target - q) per substep within the joint velocity limits, each joint step of an action within
# the action limit.
_CONTROL = EnvConfig()
SUBSTEPS, DT, KP, ACTION_LIMIT = _CONTROL.substeps, _CONTROL.substep_dt, _CONTROL.kp, _CONTROL.action_limit


@dataclass
class PickAndPlaceOptions:
    """What a run may vary. Tolerances are (m, rad)."""
    objects: tuple = ()                  # the objects to draw from (default: all seven)
    planner: str = "shipped"             # "shipped": pretrained_planner(); "joint": a straight joint
                                         # move to the target's IK solution, avoiding nothing (tests)
    arms: tuple = (0, 1, 2, 3)           # the arms that pick (the others hold their start, objectless)
    homing: float | None = None          # the shipped planner's homing radius (m); None: the shipped spec's
    shield: bool = True                  # the scene shield (shield.py) behind the planner
    lookahead: bool = True               # the shield's physics rehearsal of each step (Run.contacts_ahead)
    planner_tolerance: tuple = (0.05, 0.2)
    planner_steps: int = 400             # steps (0.05 s each) a planner phase may take
    max_seconds: float = 120.0           # simulated time a run may take
    lift: float = 0.3
    lower: float = 0.05
    video_every: int = 0                 # keep a frame every this many steps (0: none)
    video_size: tuple = (480, 360)

    def __post_init__(self):
        self.objects = tuple(check_object(o) for o in self.objects) or tuple(object_names())
        if self.planner not in ("shipped", "joint"):
            raise ValueError(f"unknown planner {self.planner!r}: expected 'shipped' or 'joint'")
        self.arms = tuple(sorted({int(a) for a in self.arms}))
        if not self.arms or not all(0 <= a < len(BASES) for a in self.arms):
            raise ValueError(f"arms must be a non-empty subset of 0..{len(BASES) - 1}, got {self.arms}")
        if self.planner_steps < 1 or self.max_seconds <= 0:
            raise ValueError("planner_steps and max_seconds must be positive")
        if self.homing is not None and not self.homing >= 0:
            raise ValueError(f"homing must be a radius >= 0 (m), got {self.homing}")


class Run:
    """One seeded run in its own PyBullet client."""

    def __init__(self, seed: int, options: PickAndPlaceOptions, planner=None):
        import pybullet as p
        from pybullet_utils import bullet_client
        from .. import ArmModel, pretrained_planner
        self.p = p
        self.pb = bullet_client.BulletClient(connection_mode=p.DIRECT)
        self.options, self.seed = options, seed
        self.rng = np.random.default_rng(seed)
        self.model = ArmModel.ur5()
        if planner is None and options.planner == "shipped":
            from ..pretrained import pretrained_spec
            spec = pretrained_spec() if options.homing is None else pretrained_spec().replace(homing=options.homing)
            planner = pretrained_planner(spec=spec)
        self.planner = planner
        pb = self.pb
        pb.setGravity(0, 0, -9.81)
        pb.setTimeStep(DT)
        self.plane = pb.createMultiBody(0, pb.createCollisionShape(p.GEOM_PLANE))
        self.tote = add_tote(pb)
        shapes = link_shapes(pb)
        self.bases = np.array([yaw_pose(x, y, BASE_HEIGHT, math.pi if x < 0 else 0.0) for x, y in BASES])
        self.arms = [add_arm(pb, shapes, b) for b in self.bases]
        self.home = np.asarray(self.model.home, dtype=float)
        self.observer = TeamObserver(self.bases)
        self.events: list = []
        self.frames: list = []
        self.steps = 0

    # --- the scene -------------------------------------------------------------------------
    def q(self) -> np.ndarray:
        """Every arm's joint positions (n, 6), as the physics has them."""
        return np.array([[s[0] for s in self.pb.getJointStates(a.body, a.arm_joints)] for a in self.arms])

    def set_q(self, i: int, q) -> None:
        """Puts arm i's joints at q (a reset: no dynamics)."""
        for k, j in enumerate(self.arms[i].arm_joints):
            self.pb.resetJointState(self.arms[i].body, j, float(q[k]))

    def set_fingers(self, i: int, closure: float, reset: bool = False) -> None:
        """Drives arm i's six finger joints together to ``closure`` (rad of finger_joint, each
        joint by its mimic multiplier); with reset, puts them there first."""
        a = self.arms[i]
        targets = [closure * m for m in a.finger_multipliers]
        if reset:
            for j, t in zip(a.finger_joints, targets):
                self.pb.resetJointState(a.body, j, t)
        self.pb.setJointMotorControlArray(a.body, a.finger_joints, self.p.POSITION_CONTROL, targetPositions=targets,
                                          forces=[20.0] * len(targets))

    def touching(self, a: int, b: int) -> bool:
        """Whether bodies a and b are in contact (a contact point at no positive distance; the
        points Bullet keeps within its contact margin but apart do not count)."""
        return any(c[8] <= 0.0 for c in self.pb.getContactPoints(a, b))

    def arm_contacts(self) -> list:
        """Contacts of arms with another arm, the floor or the tote, as (cause, arm, other) triples
        (other: the second arm of an arm-arm contact, else None)."""
        out = []
        for i, a in enumerate(self.arms):
            for j in range(i + 1, len(self.arms)):
                if self.touching(a.body, self.arms[j].body):
                    out.append(("arm-arm", i, j))
            if self.touching(a.body, self.plane):
                out.append(("arm-floor", i, None))
            if self.touching(a.body, self.tote):
                out.append(("arm-tote", i, None))
        return out

    def free(self) -> bool:
        """Whether no arm touches another arm, the floor or the tote."""
        self.pb.performCollisionDetection()
        return not self.arm_contacts()

    # --- setting up -----------------------------------------------------------------------
    def place_objects(self) -> None:
        """Each arm's object at its spot, drawn with its yaw; redrawn (another yaw, after three
        tries another object) until the arm reaches one of its grasps. Sets self.grasps."""
        names = self.options.objects
        self.object_names, self.objects = [None] * len(self.arms), [None] * len(self.arms)
        self.grasps = [None] * len(self.arms)
        for i, (x, y) in enumerate(OBJECT_SPOTS):
            if i not in self.options.arms:
                continue
            for attempt in range(30):
                if attempt % 3 == 0:
                    self.object_names[i] = str(names[self.rng.integers(len(names))])
                name = self.object_names[i]
                if self.objects[i] is not None:
                    self.pb.removeBody(self.objects[i])
                pose = yaw_pose(x, y, object_rest_height(name) + 0.002, self.rng.uniform(0, 2 * math.pi))
                self.objects[i] = add_object(self.pb, name, pose)
                self.grasps[i] = self.choose_grasp(i)
                if self.grasps[i] is not None:
                    break
            else:
                raise RuntimeError(f"arm {i} reaches no grasp of any object drawn for it")
        for _ in range(120):  # settle
            self.pb.stepSimulation()
        self.object_start = [self.object_pose(k) if o is not None else None for k, o in enumerate(self.objects)]

    def object_pose(self, k: int) -> np.ndarray:
        """World pose row of arm k's object."""
        pos, orn = self.pb.getBasePositionAndOrientation(self.objects[k])
        return np.concatenate([pos, orn])

    def choose_grasp(self, i: int, candidates: int = 24):
        """A grasp of arm i's object that the arm reaches: (pre-grasp q, grasp q, grasp world 4x4).

        Each stored grasp and its turn by pi about the approach (the same grasp for the
        two-finger gripper) is a candidate. Of up to ``candidates`` that the arm reaches (IK for
        both poses, neither touching the floor, the tote or another object), the one the planner
        reaches fastest in its rehearsal (:meth:`rehearse`) is chosen; without a planner, or
        where it reaches none, the one whose pre-grasp end-effector pose is nearest the arm's
        current one in orientation (then in position)."""
        name = self.object_names[i]
        g = scene_data()["grasps"][name]
        T_o = pose_transform(self.object_pose(i))
        base = self.bases[i]
        q_now = self.q()[i]
        now = self.model.ee_pose(q_now, base)
        flip = transform(R=np.diag([1.0, -1.0, -1.0]))
        found = []
        for k in self.rng.permutation(len(g["grasp"])):
            for turn in (np.eye(4), flip):
                T_g = T_o @ pose_transform(g["grasp"][k]) @ turn
                T_p = T_o @ pose_transform(g["pre_grasp"][k]) @ turn
                if T_g[2, 3] < 0.03:
                    continue
                pre_ee = transform_pose(grasp_to_ee(T_p))
                q_pre = solve_ik(self.model, pre_ee, q_now, base, tries=1)
                if q_pre is None:
                    continue
                q_grasp = solve_ik(self.model, transform_pose(grasp_to_ee(T_g)), q_pre, base, tries=0)
                if q_grasp is None or np.abs(q_grasp - q_pre).max() > 0.6:
                    continue
                if not (self.clear_at(i, q_pre) and self.clear_at(i, q_grasp, own_object=True)):
                    continue
                turn_angle = 2 * math.acos(min(1.0, abs(float(np.dot(pre_ee[3:], now[3:])))))
                found.append(((turn_angle, float(np.linalg.norm(pre_ee[:3] - now[:3]))), (q_pre, q_grasp, T_g)))
            if len(found) >= candidates:
                break
        if not found:
            return None
        found.sort(key=lambda c: c[0])
        if self.planner is not None:
            # The planner's own judgement: the candidate it brings the arm to fastest, alone.
            steps = self.rehearse(i, q_now, [c[1][0] for c in found])
            return found[int(np.argmin(steps))][1]
        return found[0][1]

    def rehearse(self, i: int, q_now, goals, horizon: int = 150) -> np.ndarray:
        """Steps the planner takes to bring arm i alone (the env's kinematics, no scene) from
        q_now to within the planner tolerance of each goal configuration's end-effector pose, in
        one batched rollout over the goals; ``horizon`` + 1 where it does not within ``horizon``
        (ties keep the goals' order)."""
        from .. import EnvConfig, TaskSet, VecEnv
        n = len(goals)
        goals = np.asarray(goals, dtype=float)
        targets = np.array([self.model.ee_pose(g, self.bases[i]) for g in goals])
        tasks = TaskSet(np.ones(n), np.zeros(n), np.zeros(n), np.repeat(self.bases[i][None], n, 0),
                        np.repeat(np.asarray(q_now, dtype=float)[None], n, 0), goals, goals, targets, False)
        tol_p, tol_o = self.options.planner_tolerance
        config = EnvConfig()
        config.position_tolerance, config.orientation_tolerance, config.max_steps = tol_p, tol_o, horizon
        env = VecEnv(num_envs=n, tasks=tasks, config=config, task_order="sequential")
        obs, _ = env.reset(seed=0)
        steps = np.full(n, horizon + 1)
        running = np.ones(n, bool)  # an env that ended starts another task: its later steps do not count
        for t in range(horizon):
            obs, _, terminated, truncated, info = env.step(self.planner.act(obs))
            steps[running & info["success"]] = t + 1
            running &= ~(terminated | truncated)
            if not running.any():
                break
        return steps

    def clear_at(self, i: int, q, own_object: bool = False) -> bool:
        """Whether arm i at q (fingers open, the others where they are) touches nothing but,
        with own_object, its own object."""
        saved = [s[0] for s in self.pb.getJointStates(self.arms[i].body, self.arms[i].arm_joints)]
        self.set_q(i, q)
        self.pb.performCollisionDetection()
        body = self.arms[i].body
        hit = self.touching(body, self.plane) or self.touching(body, self.tote)
        for k, o in enumerate(self.objects):
            if o is not None and (k != i or not own_object) and self.touching(body, o):
                hit = True
        self.set_q(i, saved)
        return not hit

    def draw_start(self) -> np.ndarray:
        """Draws and sets the team's start: home + U(-0.4, 0.4) rad per joint until free, every
        end effector above 0.2 m."""
        for _ in range(1000):
            q = self.home + self.rng.uniform(-0.4, 0.4, (len(self.arms), 6))
            for i in range(len(self.arms)):
                self.set_q(i, q[i])
            ee_high = all(self.model.ee_pose(q[i], self.bases[i])[2] > 0.2 for i in range(len(self.arms)))
            if ee_high and self.free():
                return q
        raise RuntimeError("no collision-free start configuration found")

    # --- stepping -------------------------------------------------------------------------
    def _substeps(self, joint_targets: np.ndarray):
        """The env's position control toward joint_targets, one physics substep per item."""
        q_ref = self.q()
        lim = np.asarray(self.model.velocity_limits) * DT
        for _ in range(SUBSTEPS):
            q_ref = q_ref + np.clip(KP * (joint_targets - q_ref), -lim, lim)
            for i, a in enumerate(self.arms):
                self.pb.setJointMotorControlArray(a.body, a.arm_joints, self.p.POSITION_CONTROL,
                                                  targetPositions=q_ref[i].tolist(), forces=list(ARM_FORCES),
                                                  positionGains=[0.3] * 6)
            self.pb.stepSimulation()
            yield

    def step(self, joint_targets: np.ndarray, on_substep=None) -> None:
        """One action of 12 substeps: each arm's joints follow the env's position control
        toward joint_targets; contacts are checked at every substep."""
        for _ in self._substeps(joint_targets):
            for cause, arm, _ in self.arm_contacts():
                self.events.append({"cause": cause, "arm": arm, "time": round(self.time(), 3)})
            if on_substep is not None:
                on_substep()
        self.steps += 1

    def contacts_ahead(self, joint_targets: np.ndarray) -> set:
        """The arms that one step toward joint_targets would bring into contact with another
        arm, the floor or the tote, found by simulating the step on the physics itself and
        putting every body back as it was (``saveState`` / ``restoreState``): the dynamics (each
        joint lagging its target by its own inertia) included, which a kinematic check of the
        straight joint path misses."""
        state = self.pb.saveState()
        hit: set = set()
        try:
            for _ in self._substeps(joint_targets):
                for _, arm, other in self.arm_contacts():
                    hit.update((arm,) if other is None else (arm, other))
        finally:
            self.pb.restoreState(state)
            self.pb.removeState(state)
        return hit
        if self.options.video_every and self.steps % self.options.video_every == 0:
            self.frames.append(self.render())

    def time(self) -> float:
        """Simulated seconds since the run began."""
        return self.steps * SUBSTEPS * DT

    def render(self) -> np.ndarray:
        """An RGB frame (h, w, 3) of the scene (PyBullet's software renderer)."""
        w, h = self.options.video_size
        view = self.pb.computeViewMatrix([2.2, -2.2, 2.0], [0, 0, 0.2], [0, 0, 1])
        proj = self.pb.computeProjectionMatrixFOV(45, w / h, 0.1, 10)
        img = self.pb.getCameraImage(w, h, view, proj, renderer=self.p.ER_TINY_RENDERER)[2]
        return np.asarray(img, np.uint8).reshape(h, w, 4)[:, :, :3]

    def close(self) -> None:
        """Disconnects the physics client."""
        self.pb.disconnect()


def _knocked(run: Run, scripts) -> set:
    """Objects knocked before their arm grasped them: touched by another arm or by a held
    object, or by their own arm while the planner brought it to the pre-grasp (its joint moves
    to the grasp and the closing fingers may touch it: that is the grasp)."""
    out = set()
    for k, s in enumerate(scripts):
        obj = run.objects[k]
        if obj is None or s.grasped_at is not None:
            continue
        for j, a in enumerate(run.arms):
            if (j != k or s.k < 1) and run.touching(a.body, obj):
                out.add(k)
        for m, held in enumerate(scripts):
            if held.constraint is not None and m != k and run.touching(run.objects[m], obj):
                out.add(k)
    return out


def in_tote(run: Run, k: int) -> bool:
    """Whether arm k's object lies inside the tote's footprint, at most 10 cm above its rim."""
    t = scene_data()["tote"]
    pos = run.object_pose(k)[:3]
    lo, hi = t["footprint"]["lo"], t["footprint"]["hi"]
    return bool(lo[0] < pos[0] < hi[0] and lo[1] < pos[1] < hi[1] and pos[2] < t["height"] + 0.1)


def run_one(seed: int, options: PickAndPlaceOptions | dict | None = None, planner=None) -> dict:
    """One seeded run: its row (objects, outcome and its cause, steps, simulated and wall
    seconds, and the frames with ``options.video_every``)."""
    if isinstance(options, dict):
        options = PickAndPlaceOptions(**options)
    options = options or PickAndPlaceOptions()
    wall = time.perf_counter()
    run = Run(seed, options, planner)
    shield = None
    try:
        q0 = run.draw_start()
        run.place_objects()
        grasps = run.grasps
        for i in range(len(run.arms)):
            run.set_fingers(i, 0.0, reset=True)
        scripts = [ArmScript(run, i, grasps[i]) for i in range(len(run.arms))]
        shield = SceneShield(run) if options.shield and options.planner == "shipped" else None
        run.observer.reset(q0, np.array([s.target(q0[i]) for i, s in enumerate(scripts)]))
        cause, knocked = None, set()
        max_steps = int(options.max_seconds / (SUBSTEPS * DT))
        while not all(s.done for s in scripts):
            q = run.q()
            targets = np.array([s.target(q[i]) for i, s in enumerate(scripts)])
            obs = run.observer.observe(q, targets)
            planned = [i for i, s in enumerate(scripts) if s.planning()]
            joint_targets = np.array([s.joint_goal(q[i]) for i, s in enumerate(scripts)])
            if planned:
                actions = np.clip(np.asarray(run.planner.act(obs), dtype=float).reshape(len(run.arms), 6),
                                  -ACTION_LIMIT, ACTION_LIMIT)
                if shield is not None:  # it only scales actions: they stay within the limit
                    actions = shield.filter(run, scripts, q, actions, planned)
                for i in planned:
                    joint_targets[i] = q[i] + actions[i]
                if shield is not None and options.lookahead:
                    shield.look_ahead(run, q, actions, joint_targets, planned)
            run.step(joint_targets, lambda: knocked.update(_knocked(run, scripts)))
            if run.events:
                cause = run.events[0]["cause"]
                break
            q = run.q()
            try:
                for i, s in enumerate(scripts):
                    s.advance(q[i])
            except TimeoutError as e:
                cause = f"timeout: {e}"
                break
            if run.steps >= max_steps:
                cause = f"timeout: the run took more than {options.max_seconds:g} s"
                break
        for _ in range(120):  # let released objects settle
            run.pb.stepSimulation()
        placed = [in_tote(run, k) for k in options.arms]
        if cause is None and not all(placed):
            cause = "object outside the tote"
        row = {"seed": seed, "objects": run.object_names, "success": cause is None, "cause": cause or "",
               "in_tote": placed, "knocked": sorted(knocked),
               "hit_tote": any(e["cause"] == "arm-tote" for e in run.events),
               "phases": [s.phase for s in scripts], "steps": run.steps,
               "shield": None if shield is None else {"scaled": shield.scaled, "stopped": shield.stops,
                                                      "rehearsed": shield.rehearsed,
                                                      "blocked_by": shield.blocked_by},
               "sim_seconds": round(run.time(), 3),
               "wall_seconds": round(time.perf_counter() - wall, 3)}
        if options.video_every:
            row["frames"] = run.frames
        return row
    finally:
        run.close()
        if shield is not None:
            shield.close()
