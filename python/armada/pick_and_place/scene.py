"""The pick-and-place scene on Bullet physics (PyBullet): four UR5 arms with Robotiq 2F-85
grippers around a tote, one object each on the floor.

Everything is built from data the project ships (``scene.json``, fitted from the original's
assets by ``scripts/fit_pick_and_place.py``) and from the project's own UR5 model, so the
physics arm is the planner's arm: its link frames, joint axes and convex polytopes are those of
:meth:`armada.ArmModel.ur5`.
"""

from __future__ import annotations

import functools
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from .._core import ArmModel

SCENE_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scene.json")

# The protocol's layout (paper section 5.2 and the original's demo): bases at (+-0.6, +-0.6,
# 0.01) m, the two at x = -0.6 turned pi about z; each arm's object 1.0 m out along one axis.
BASES = ((0.6, 0.6), (0.6, -0.6), (-0.6, 0.6), (-0.6, -0.6))
BASE_HEIGHT = 0.01
OBJECT_SPOTS = ((1.0, 0.0), (0.0, -1.0), (0.0, 1.0), (-1.0, 0.0))
# Dump points above the bin, one per arm (the nearest to its base).
DUMP_POINTS = ((0.2, 0.2, 0.5), (0.2, -0.2, 0.5), (-0.2, 0.2, 0.5), (-0.2, -0.2, 0.5))
# Motor forces (N m) of the UR5's joints (its URDF's efforts) and of the gripper's.
ARM_FORCES = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
# UR5 link masses (kg, the UR5 description's), base to wrist 3.
ARM_MASSES = (4.0, 3.7, 8.393, 2.275, 1.219, 1.219, 0.1879)


# Physics hulls keep at most this many vertices (PyBullet's convex-hull contact cost grows with
# them); the planner's collision model keeps the full hulls.
HULL_VERTICES = 48


def reduce_hull(points, k: int = HULL_VERTICES) -> np.ndarray:
    """At most k of the points, by farthest-point sampling from the one farthest from their
    centroid: the extremes of a hull's vertices are kept first, so the reduced hull stays
    within a few millimetres of the full one for the scene's links and objects."""
    pts = np.asarray(points, dtype=float)
    if len(pts) <= k:
        return pts
    chosen = [int(np.argmax(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(pts - pts[chosen[0]], axis=1)
    for _ in range(k - 1):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(pts - pts[nxt], axis=1))
    return pts[chosen]


@functools.lru_cache(maxsize=1)
def scene_data() -> dict:
    """The shipped scene data (``scene.json``): gripper, objects, tote and grasps."""
    with open(SCENE_FILE) as f:
        return json.load(f)


def object_names() -> list:
    """The objects of the scene, by name."""
    return sorted(scene_data()["objects"])


def check_object(name: str) -> str:
    """``name`` if it is one of the scene's objects, else ValueError naming them."""
    if name not in scene_data()["objects"]:
        raise ValueError(f"unknown object {name!r}: the scene has {', '.join(object_names())}")
    return name


# ---------------------------------------------------------------------------------------------
# Poses: 4x4 transforms and [x, y, z, qx, qy, qz, qw] rows
# ---------------------------------------------------------------------------------------------

def rpy_matrix(rpy) -> np.ndarray:
    """Rotation matrix of URDF roll, pitch, yaw (fixed axes x, y, z)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def quat_matrix(q) -> np.ndarray:
    """Rotation matrix of an xyzw quaternion."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_quat(R) -> np.ndarray:
    """xyzw quaternion of a rotation matrix, w >= 0."""
    t = np.trace(R)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k]) * 2
        q = np.zeros(4)
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def transform(xyz=(0, 0, 0), R=None, quat=None, rpy=None) -> np.ndarray:
    """4x4 transform of a translation and a rotation (a matrix, an xyzw quaternion or roll, pitch, yaw)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    elif quat is not None:
        T[:3, :3] = quat_matrix(quat)
    elif rpy is not None:
        T[:3, :3] = rpy_matrix(rpy)
    T[:3, 3] = xyz
    return T


def pose_transform(pose) -> np.ndarray:
    """4x4 transform of a pose row [x, y, z, qx, qy, qz, qw]."""
    pose = np.asarray(pose, dtype=float)
    return transform(pose[:3], quat=pose[3:7])


def link_transform(pb, body: int, link: int) -> np.ndarray:
    """World 4x4 transform of a multibody link's frame (its URDF frame, not its centre of mass)."""
    state = pb.getLinkState(body, link, computeForwardKinematics=True)
    return transform(state[4], quat=state[5])


def transform_pose(T) -> np.ndarray:
    """Pose row [x, y, z, qx, qy, qz, qw] of a 4x4 transform."""
    return np.concatenate([T[:3, 3], matrix_quat(T[:3, :3])])


def yaw_pose(x, y, z, yaw) -> np.ndarray:
    """Pose row of a position turned by yaw about z."""
    return np.array([x, y, z, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


# ---------------------------------------------------------------------------------------------
# The arm with its gripper, from the project's UR5 model and the gripper's fitted data
# ---------------------------------------------------------------------------------------------

@dataclass
class ArmLayout:
    """Where the UR5 model's frames and the gripper sit, derived once from ArmModel.ur5()."""
    # Per UR5 joint: the child link's frame in its parent's at q = 0, and the axis in the child.
    joint_origins: list
    joint_axes: list
    # The gripper root (robotiq_arg2f_base_link) in wrist_3_link's frame.
    gripper_in_wrist3: np.ndarray
    # The grasps' frame (the gripper's ee_link) in the planner's end-effector frame (ee_link).
    grasp_in_ee: np.ndarray
    polytopes: dict = field(default_factory=dict)


@functools.lru_cache(maxsize=1)
def arm_layout() -> ArmLayout:
    model = ArmModel.ur5()
    names = model.frame_names
    chain = names[:7]  # base_link .. wrist_3_link, joint k moving chain[k + 1]
    zero = np.zeros(6)

    def frame(name, q):
        return pose_transform(model.frame_pose(name, q))
    origins, axes = [], []
    for k in range(6):
        parent, child = frame(chain[k], zero), frame(chain[k + 1], zero)
        origins.append(np.linalg.inv(parent) @ child)
        q = zero.copy()
        q[k] = 1.0
        rel = frame(chain[k + 1], zero)[:3, :3].T @ frame(chain[k + 1], q)[:3, :3]
        angle = math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1) / 2)))
        axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]]) / (2 * math.sin(angle))
        axes.append(axis / np.linalg.norm(axis))
    g = scene_data()["gripper"]
    wrist3, tool0, ee = frame("wrist_3_link", zero), frame("tool0", zero), frame("ee_link", zero)
    # The flange (tool0) is one frame in both descriptions; the gripper's ee_link and root follow it.
    grasp_frame = tool0 @ transform(g["ee_in_flange"]["xyz"], rpy=g["ee_in_flange"]["rpy"])
    root = grasp_frame @ transform(g["root_in_ee"]["xyz"], rpy=g["root_in_ee"]["rpy"])
    polytopes = {p["link"]: reduce_hull(p["vertices"]) for p in model.convex_polytopes()}
    return ArmLayout(origins, axes, np.linalg.inv(wrist3) @ root, np.linalg.inv(ee) @ grasp_frame, polytopes)


def grasp_to_ee(grasp_world: np.ndarray) -> np.ndarray:
    """The planner's end-effector pose (ee_link) that puts the gripper at a grasp pose (world
    4x4 of the gripper's ee_link, as the stored grasps give it)."""
    return grasp_world @ np.linalg.inv(arm_layout().grasp_in_ee)


@dataclass
class ArmBody:
    """One arm in the physics world: its body id and joint indices."""
    body: int
    arm_joints: list
    finger_joints: list
    finger_multipliers: list
    gripper_link: int
    links: dict
    base_pose: np.ndarray


def _mesh_shape(pb, vertices, color):
    col = pb.createCollisionShape(pb.GEOM_MESH, vertices=np.asarray(vertices).tolist())
    vis = pb.createVisualShape(pb.GEOM_MESH, vertices=np.asarray(vertices).tolist(),
                               indices=_hull_indices(np.asarray(vertices)), rgbaColor=color)
    return col, vis


def _hull_indices(vertices: np.ndarray) -> list:
    from scipy.spatial import ConvexHull  # noqa: PLC0415 (scipy: only for the visual meshes)
    return ConvexHull(vertices).simplices.reshape(-1).tolist()


def _box_shape(pb, box, color):
    half = [s / 2 for s in box["size"]]
    orn = matrix_quat(rpy_matrix(box["rpy"])).tolist()
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, collisionFramePosition=box["xyz"],
                                  collisionFrameOrientation=orn)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, visualFramePosition=box["xyz"],
                               visualFrameOrientation=orn, rgbaColor=color)
    return col, vis


def link_shapes(pb) -> dict:
    """Collision and visual shapes of the arm's and gripper's links in client ``pb`` (made once
    per client and shared by its arms)."""
    layout, g = arm_layout(), scene_data()["gripper"]
    grey, dark = [0.75, 0.75, 0.78, 1], [0.2, 0.2, 0.22, 1]
    out = {}
    for name, verts in layout.polytopes.items():
        out[name] = _mesh_shape(pb, verts, grey)
    for link in g["links"]:
        if "hull" in link:
            out[link["name"]] = _mesh_shape(pb, link["hull"], dark)
        elif "box" in link:
            out[link["name"]] = _box_shape(pb, link["box"], dark)
        else:
            out[link["name"]] = (-1, -1)
    return out


def add_arm(pb, shapes: dict, base_pose: np.ndarray) -> ArmBody:
    """Adds one UR5 + Robotiq arm at base_pose (a pose row) to client ``pb``, with the shapes of
    :func:`link_shapes`."""
    layout, g = arm_layout(), scene_data()["gripper"]
    chain = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"]
    masses, cols, viss, poss, orns, parents, types, axes, inertias = [], [], [], [], [], [], [], [], []
    for k, name in enumerate(chain):
        T = layout.joint_origins[k]
        col, vis = shapes.get(name, (-1, -1))
        masses.append(ARM_MASSES[k + 1])
        cols.append(col)
        viss.append(vis)
        poss.append(T[:3, 3].tolist())
        orns.append(matrix_quat(T[:3, :3]).tolist())
        parents.append(k)  # 0: the base
        types.append(pb.JOINT_REVOLUTE)
        axes.append(layout.joint_axes[k].tolist())
        inertias.append([0.01, 0.01, 0.01])
    index = {"wrist_3_link": len(chain)}
    # The gripper: its root fixed to wrist 3, then its links by their joints.
    links = {link["name"]: link for link in g["links"]}

    def add_link(name, parent_index, T, joint_type, axis):
        link = links[name]
        col, vis = shapes[name]
        masses.append(link["mass"])
        cols.append(col)
        viss.append(vis)
        poss.append(T[:3, 3].tolist())
        orns.append(matrix_quat(T[:3, :3]).tolist())
        parents.append(parent_index)
        types.append(joint_type)
        axes.append(list(axis))
        inertias.append(link["inertia"])
        index[name] = len(masses)
    root = g["links"][0]["name"]
    add_link(root, index["wrist_3_link"], layout.gripper_in_wrist3, pb.JOINT_FIXED, [0, 0, 1])
    finger_joints, multipliers = [], []
    # Depth first, the order in which PyBullet numbers a multibody's links (it renumbers any
    # other order), so that the indices kept here are PyBullet's.
    children: dict = {}
    for j in g["joints"]:
        children.setdefault(j["parent"], []).append(j)
    ordered, stack = [], list(reversed(children.get(root, [])))
    while stack:
        j = stack.pop()
        ordered.append(j)
        stack.extend(reversed(children.get(j["child"], [])))
    for j in ordered:
        kind = pb.JOINT_REVOLUTE if j["type"] == "revolute" else pb.JOINT_FIXED
        add_link(j["child"], index[j["parent"]], transform(j["xyz"], rpy=j["rpy"]), kind, j["axis"])
        if kind == pb.JOINT_REVOLUTE:
            finger_joints.append(index[j["child"]] - 1)
            multipliers.append(j["multiplier"])
    base_col, base_vis = shapes.get("base_link", (-1, -1))
    pose = np.asarray(base_pose, dtype=float)
    body = pb.createMultiBody(
        baseMass=0, baseCollisionShapeIndex=base_col, baseVisualShapeIndex=base_vis,
        basePosition=pose[:3].tolist(), baseOrientation=pose[3:7].tolist(),
        linkMasses=masses, linkCollisionShapeIndices=cols, linkVisualShapeIndices=viss, linkPositions=poss,
        linkOrientations=orns, linkInertialFramePositions=[[0, 0, 0]] * len(masses),
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * len(masses), linkParentIndices=parents,
        linkJointTypes=types, linkJointAxis=axes)
    for j in range(pb.getNumJoints(body)):
        pb.changeDynamics(body, j, localInertiaDiagonal=inertias[j], lateralFriction=1.0, jointDamping=0.0)
    for j in finger_joints:
        pb.changeDynamics(body, j, lateralFriction=1.5)
    link_index = {name: i - 1 for name, i in index.items()}
    return ArmBody(body, list(range(6)), finger_joints, multipliers, link_index[root], link_index, pose)


def add_tote(pb) -> int:
    """The tote at the origin: a static body of its convex parts."""
    t = scene_data()["tote"]
    cols = [pb.createCollisionShape(pb.GEOM_MESH, vertices=p) for p in t["parts"]]
    viss = [pb.createVisualShape(pb.GEOM_MESH, vertices=p, indices=_hull_indices(np.asarray(p)),
                                 rgbaColor=[0.3, 0.45, 0.8, 1]) for p in t["parts"]]
    n = len(cols) - 1
    return pb.createMultiBody(baseMass=0, baseCollisionShapeIndex=cols[0], baseVisualShapeIndex=viss[0],
                              linkMasses=[0] * n, linkCollisionShapeIndices=cols[1:], linkVisualShapeIndices=viss[1:],
                              linkPositions=[[0, 0, 0]] * n, linkOrientations=[[0, 0, 0, 1]] * n,
                              linkInertialFramePositions=[[0, 0, 0]] * n,
                              linkInertialFrameOrientations=[[0, 0, 0, 1]] * n, linkParentIndices=[0] * n,
                              linkJointTypes=[pb.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n)


OBJECT_COLORS = {"bleach_cleanser": [0.9, 0.9, 0.95, 1], "cube": [0.8, 0.2, 0.2, 1], "mustard_bottle": [0.95, 0.8, 0.1, 1],
                 "potted_meat_can": [0.2, 0.3, 0.7, 1], "power_drill": [0.2, 0.6, 0.3, 1],
                 "sugar_box": [0.9, 0.85, 0.5, 1], "tomato_soup_can": [0.8, 0.3, 0.2, 1]}


def object_rest_height(name: str) -> float:
    """The height of the object's frame when it rests upright on the floor."""
    return -float(np.min(np.asarray(scene_data()["objects"][name]["hull"])[:, 2]))


def add_object(pb, name: str, pose: np.ndarray, mass: float | None = None) -> int:
    """A dynamic object (its hull, mass and friction) at pose (a pose row); ``mass`` 0 makes it
    static."""
    o = scene_data()["objects"][check_object(name)]
    col = pb.createCollisionShape(pb.GEOM_MESH, vertices=o["hull"])
    vis = pb.createVisualShape(pb.GEOM_MESH, vertices=o["hull"], indices=_hull_indices(np.asarray(o["hull"])),
                               rgbaColor=OBJECT_COLORS.get(name, [0.6, 0.6, 0.6, 1]))
    body = pb.createMultiBody(baseMass=o["mass"] if mass is None else mass, baseCollisionShapeIndex=col,
                              baseVisualShapeIndex=vis, basePosition=list(pose[:3]), baseOrientation=list(pose[3:7]))
    pb.changeDynamics(body, -1, lateralFriction=o["friction"], localInertiaDiagonal=o["inertia"])
    return body
