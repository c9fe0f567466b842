"""The scene shield: what the planner's own filter cannot see in this scene, checked on a
kinematic copy of the physics scene.

The shipped planner's team filter knows the UR5 arms alone. Here each arm also carries a
gripper (and, while it holds one, an object), and the tote and the objects on the floor are in
the way. The shield scales a planner-driven arm's action by the first of (1, 1/2, 1/4) whose
configuration a few substeps on keeps the arm (gripper and held object included) ``clearance``
from the tote, the other arms (theirs included) and the objects it is not picking, and off the
floor and its own object (which it may touch within ``approach`` of its target, as its grasp
will); it stops the arm where none does. An arm already too near something may still move
where that gap does not shrink (so that it can back away). The copy is a second PyBullet
client without dynamics, synchronised from the physics each step, so checking never disturbs
the simulation.

Those checks look at one configuration along the straight joint path, but the arms do not move
along it: each joint lags its target by its own inertia, so a step whose end is clear can pass
through the tote on the way (run 203 of the escape row: an arm 2.7 cm from the tote, cleared
for a 1 rad step, hit it 5 substeps in). :meth:`SceneShield.look_ahead` therefore rehearses each
step on the physics itself (``Run.contacts_ahead``: the substeps simulated, every body put back)
and scales down the planned arms that would touch an arm, the floor or the tote, down to
stopping them (``PickAndPlaceOptions.lookahead``, ``--no-lookahead`` to leave it out).
"""

from __future__ import annotations

import numpy as np

from .scene import add_arm, add_object, add_tote, link_shapes, link_transform, pose_transform, transform_pose

# The share of an action's joint step an env step reaches is about 0.215 (12 substeps at Kp
# 0.02); the shield checks a little past it.
REACH = 0.3


class SceneShield:
    """A kinematic copy of a :class:`~armada.pick_and_place.run.Run`'s scene for contact checks."""

    def __init__(self, run, clearance: float = 0.01, scales=(1.0, 0.5, 0.25), approach: float = 0.1):
        import pybullet as p
        from pybullet_utils import bullet_client
        self.pb = bullet_client.BulletClient(connection_mode=p.DIRECT)
        self.clearance, self.scales, self.approach = float(clearance), tuple(scales), float(approach)
        self.plane = self.pb.createMultiBody(0, self.pb.createCollisionShape(p.GEOM_PLANE))
        self.tote = add_tote(self.pb)
        shapes = link_shapes(self.pb)
        self.arms = [add_arm(self.pb, shapes, a.base_pose) for a in run.arms]
        # Objects as static copies (mass 0): the shield only asks for distances.
        self.objects = [None if o is None else add_object(self.pb, name, run.object_pose(k), mass=0.0)
                        for k, (o, name) in enumerate(zip(run.objects, run.object_names))]
        self.stops = self.scaled = self.rehearsed = 0
        self.blocked_by: dict = {}

    def close(self) -> None:
        """Disconnects the copy's client."""
        self.pb.disconnect()

    def _set(self, i: int, q) -> None:
        a = self.arms[i]
        for k, j in enumerate(a.arm_joints):
            self.pb.resetJointState(a.body, j, float(q[k]))

    def sync(self, run, scripts, q: np.ndarray) -> None:
        """Copies every arm's joints (q, as the physics has them) and fingers and every object's
        pose from the physics."""
        for i, a in enumerate(run.arms):
            self._set(i, q[i])
            for j in a.finger_joints:
                self.pb.resetJointState(self.arms[i].body, j, run.pb.getJointState(a.body, j)[0])
        for k, o in enumerate(self.objects):
            if o is not None:
                pose = run.object_pose(k)
                self.pb.resetBasePositionAndOrientation(o, pose[:3].tolist(), pose[3:].tolist())
        self.held = {}
        for i, s in enumerate(scripts):
            if s.constraint is not None:  # the object rides on the gripper: keep their relative pose
                self.held[i] = np.linalg.inv(self._gripper(i)) @ pose_transform(run.object_pose(i))

    def _gripper(self, i: int) -> np.ndarray:
        return link_transform(self.pb, self.arms[i].body, self.arms[i].gripper_link)

    def _gap(self, a: int, b: int, distance: float) -> float:
        """The smallest distance between bodies a and b where it is at most ``distance``, else inf."""
        points = self.pb.getClosestPoints(a, b, distance)
        return min((p[8] for p in points), default=float("inf"))

    def gaps(self, i: int, q, picking: int | None) -> dict:
        """What arm i at q comes near (the others where they are), by kind: the smallest gap to
        the floor, the tote, the other arms, the objects on the floor, its own object, and of
        its held object to the tote or the floor, each where within its threshold."""
        self._set(i, q)
        body, c = self.arms[i].body, self.clearance
        held = None
        if i in self.held:
            held = self.objects[i]
            pose = transform_pose(self._gripper(i) @ self.held[i])
            self.pb.resetBasePositionAndOrientation(held, pose[:3].tolist(), pose[3:].tolist())
        out = {"floor": self._gap(body, self.plane, 0.0), "tote": self._gap(body, self.tote, c)}
        out["arm"] = min([self._gap(body, other.body, c) for j, other in enumerate(self.arms) if j != i] +
                         [self._gap(held, other.body, c) for j, other in enumerate(self.arms)
                          if j != i and held is not None], default=float("inf"))
        for k, o in enumerate(self.objects):
            if o is not None and k not in self.held:
                # The arm's own object: contact only (its pre-grasp lies close to it).
                kind = "own object" if k == picking else "object"
                out[kind] = min(out.get(kind, float("inf")), self._gap(body, o, 0.0 if k == picking else c))
        if held is not None:
            out["held object"] = min(self._gap(held, self.tote, 0.0), self._gap(held, self.plane, 0.0))
        return out

    def blocker(self, i: int, q, picking: int | None, now: dict | None = None, ignore=()) -> str | None:
        """What arm i at q would come too near (None: nothing), of the kinds not in ``ignore``.
        With ``now`` (the gaps at its current joints), a kind it is already too near blocks only
        a move that brings it nearer still, so that an arm in contact may back away."""
        for kind, gap in self.gaps(i, q, picking).items():
            if kind in ignore:
                continue
            if gap < float("inf") and (now is None or gap < now.get(kind, float("inf")) - 1e-6):
                return kind
        return None

    def clear(self, i: int, q, picking: int | None) -> bool:
        """Whether arm i at q keeps clear of the scene (the others where they are)."""
        return self.blocker(i, q, picking) is None

    def look_ahead(self, run, q: np.ndarray, actions: np.ndarray, joint_targets: np.ndarray, planned: list) -> None:
        """The physics rehearsal after :meth:`filter`: while the step toward ``joint_targets``
        would bring a planned arm into contact (:meth:`Run.contacts_ahead`), that arm's action is
        scaled to the next of ``scales`` below the one it has, and to 0 after the last, in
        place in ``actions`` and ``joint_targets``. Counted in ``rehearsed`` (arm actions
        changed) and ``blocked_by["contact ahead"]`` (arms stopped)."""
        factor = dict.fromkeys(planned, 1.0)
        steps = [s for s in self.scales if s < 1.0] + [0.0]
        for _ in steps:
            hit = [i for i in run.contacts_ahead(joint_targets) if i in factor and factor[i] > 0]
            if not hit:
                break
            for i in hit:
                factor[i] = next((s for s in steps if s < factor[i]), 0.0)
                joint_targets[i] = q[i] + factor[i] * actions[i]
                self.rehearsed += 1
                if factor[i] == 0.0:
                    self.blocked_by["contact ahead"] = self.blocked_by.get("contact ahead", 0) + 1
        for i, f in factor.items():
            actions[i] *= f

    def filter(self, run, scripts, q: np.ndarray, actions: np.ndarray, planned: list) -> np.ndarray:
        """The planned arms' actions, each scaled (or stopped) as the scene allows; the other
        arms' rows are returned as they are."""
        self.sync(run, scripts, q)
        out = np.array(actions, dtype=float)
        for i in planned:
            picking = i if scripts[i].constraint is None else None
            now = self.gaps(i, q[i], picking)
            # Near its pre-grasp an arm may touch its own object, as its grasp will.
            ee = run.model.ee_pose(q[i], run.bases[i])[:3]
            near = np.linalg.norm(ee - scripts[i].target(q[i])[:3]) < self.approach
            ignore = ("own object",) if near else ()
            for s in self.scales:
                why = self.blocker(i, q[i] + REACH * s * out[i], picking, now, ignore)
                if why is None:
                    if s < 1:
                        self.scaled += 1
                    out[i] *= s
                    break
            else:
                self.stops += 1
                self.blocked_by[why] = self.blocked_by.get(why, 0) + 1
                out[i] = 0.0
            self._set(i, q[i])
            if i in self.held:
                pose = transform_pose(self._gripper(i) @ self.held[i])
                self.pb.resetBasePositionAndOrientation(self.objects[i], pose[:3].tolist(), pose[3:].tolist())
        return out
