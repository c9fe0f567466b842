"""Fit the bin pick-and-place scene (the paper's section 5.2) and write it as the project's data.

The scene's sources are the original's released assets (``../shared/assets/pick_and_place``,
NOTICE.md there). They are read here, once; what the product ships is what this tool computes
from them, so that the scene runs from a wheel without them:

- the Robotiq 2F-85 gripper: its links' convex hulls (the hull of each collision mesh, in the
  link frame, as PyBullet collides it, reduced to its 48 most extreme vertices for the physics),
  the finger pads' boxes, joint frames, axes, limits and
  mimic multipliers, masses and inertias, and where it sits on the UR5's flange (``tool0``);
- the objects: each one's convex hull, mass and friction;
- the tote: its collision proxy split into its convex parts (the floor and walls), as hulls;
- the grasps: each object's stored grasps and pre-grasps as numbers (the gripper's
  ``ee_link`` pose in the object frame, x along the approach).

The arms themselves are the project's UR5 model (``configs/robot/ur5.yaml``), so the physics
arm and the planner's arm are one model.

Usage::

    python scripts/fit_pick_and_place.py --assets ../shared/assets/pick_and_place \\
        --out python/armada/pick_and_place/scene.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fit_capsules import convex_polytope, load_stl, parse_floats, rpy_matrix  # noqa: E402

from armada.pick_and_place.scene import reduce_hull  # noqa: E402

__all__ = ["load_dae", "load_obj", "tote_parts", "fit_gripper", "fit_objects", "fit_tote", "fit_grasps", "main"]

OBJECTS = ("bleach_cleanser", "cube", "mustard_bottle", "potted_meat_can", "power_drill", "sugar_box",
           "tomato_soup_can")
# The gripper's links, from its base (the original drove the six finger joints together).
GRIPPER_ROOT = "robotiq_arg2f_base_link"
DECIMALS = 6


def load_dae(path: str) -> np.ndarray:
    """The vertex positions (k, 3) of every mesh of a COLLADA file (no scene transforms: the
    gripper's files have none)."""
    root = ET.parse(path).getroot()
    out = []
    for fa in root.iter():
        if fa.tag.endswith("float_array") and fa.get("id", "").endswith("positions-array"):
            out.append(np.array(fa.text.split(), dtype=np.float64).reshape(-1, 3))
    if not out:
        raise ValueError(f"{path}: no vertex positions found")
    return np.unique(np.concatenate(out), axis=0)


def load_obj(path: str) -> tuple[np.ndarray, list]:
    """Vertices (k, 3) and faces (lists of vertex indices) of a Wavefront OBJ file."""
    verts, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                faces.append([int(tok.split("/")[0]) - 1 for tok in line.split()[1:]])
    if not verts:
        raise ValueError(f"{path}: no vertices")
    return np.asarray(verts), faces


def _hull(points: np.ndarray, reduce: bool = True) -> list:
    """The hull's vertices; with ``reduce``, at most HULL_VERTICES of them (reduce_hull)."""
    verts, _ = convex_polytope(points)
    if reduce:
        verts = reduce_hull(verts)
    return np.round(verts, DECIMALS).tolist()


def _origin(element) -> tuple[list, list]:
    o = element.find("origin") if element is not None else None
    return (parse_floats(o.get("xyz") if o is not None else None), parse_floats(o.get("rpy") if o is not None else None))


def _inertial(link) -> dict:
    ine = link.find("inertial")
    if ine is None:
        # No inertial in the URDF (the gripper's finger links have theirs commented out): a light
        # link, marked as assumed.
        return {"mass": 0.05, "com": [0.0, 0.0, 0.0], "inertia": [1e-5, 1e-5, 1e-5], "assumed_inertial": True}
    xyz, _ = _origin(ine)
    i = ine.find("inertia")
    diag = [float(i.get(k)) for k in ("ixx", "iyy", "izz")] if i is not None else [1e-6] * 3
    return {"mass": float(ine.find("mass").get("value")), "com": xyz, "inertia": [max(d, 1e-7) for d in diag]}


def fit_gripper(urdf: str) -> dict:
    """The gripper subtree of the UR5 + Robotiq URDF: links (hull or box, inertial), joints (frame,
    axis, limits, mimic multiplier of finger_joint) and its mount relative to the flange."""
    root = ET.parse(urdf).getroot()
    base_dir = os.path.dirname(os.path.abspath(urdf))
    links = {e.get("name"): e for e in root.findall("link")}
    joints = root.findall("joint")
    by_parent: dict = {}
    for j in joints:
        by_parent.setdefault(j.find("parent").get("link"), []).append(j)
    # The mount: GRIPPER_ROOT in the flange frame (tool0 = wrist_3_link in this URDF, ee_link a
    # fixed rotation of it).
    mount = next(j for j in joints if j.find("child").get("link") == GRIPPER_ROOT)
    ee = next(j for j in joints if j.find("child").get("link") == mount.find("parent").get("link"))
    out_links, out_joints = [], []

    def link_entry(name):
        e = links[name]
        entry = {"name": name, **_inertial(e)}
        col = e.find("collision")
        if col is not None:
            xyz, rpy = _origin(col)
            g = col.find("geometry")
            if g.find("box") is not None:
                entry["box"] = {"size": parse_floats(g.find("box").get("size")), "xyz": xyz, "rpy": rpy}
            else:
                m = g.find("mesh")
                path = os.path.join(base_dir, m.get("filename"))
                pts = load_dae(path) if path.endswith(".dae") else load_stl(path)
                pts = pts * np.asarray(parse_floats(m.get("scale"), default=1.0) if m.get("scale") else [1.0] * 3)
                entry["hull"] = _hull(pts @ rpy_matrix(rpy).T + xyz)
        return entry

    out_links.append(link_entry(GRIPPER_ROOT))
    stack = [GRIPPER_ROOT]
    while stack:
        parent = stack.pop(0)
        for j in by_parent.get(parent, []):
            child = j.find("child").get("link")
            xyz, rpy = _origin(j)
            lim, mimic = j.find("limit"), j.find("mimic")
            axis = parse_floats(j.find("axis").get("xyz")) if j.find("axis") is not None else [0, 0, 1]
            entry = {"name": j.get("name"), "type": j.get("type"), "parent": parent, "child": child, "xyz": xyz,
                     "rpy": rpy, "axis": axis}
            if j.get("type") == "revolute":
                entry.update(lower=float(lim.get("lower")), upper=float(lim.get("upper")),
                             effort=float(lim.get("effort")), velocity=float(lim.get("velocity")),
                             multiplier=float(mimic.get("multiplier")) if mimic is not None else 1.0)
            out_joints.append(entry)
            out_links.append(link_entry(child))
            stack.append(child)
    ee_xyz, ee_rpy = _origin(ee)
    mount_xyz, mount_rpy = _origin(mount)
    return {"links": out_links, "joints": out_joints,
            # Flange (tool0) -> ee_link -> gripper root: the grasps are ee_link poses.
            "ee_in_flange": {"xyz": ee_xyz, "rpy": ee_rpy}, "root_in_ee": {"xyz": mount_xyz, "rpy": mount_rpy},
            # The original's closed command for the six finger joints (NOTICE.md).
            "closed": 0.72}


def fit_objects(folder: str) -> dict:
    """Each object's hull (its frame), mass and friction, from its URDF and mesh."""
    out = {}
    for name in OBJECTS:
        d = os.path.join(folder, name)
        root = ET.parse(os.path.join(d, f"{name}.urdf")).getroot()
        link = root.find("link")
        mesh = link.find("collision").find("geometry").find("mesh")
        verts, _ = load_obj(os.path.join(d, mesh.get("filename")))
        scale = np.asarray(parse_floats(mesh.get("scale"), default=1.0) if mesh.get("scale") else [1.0] * 3)
        hull = _hull(verts * scale)
        friction = link.find("contact/lateral_friction")
        out[name] = {"hull": hull, **_inertial(link),
                     "friction": float(friction.get("value")) if friction is not None else 1.0}
    return out


def tote_parts(verts: np.ndarray) -> list[np.ndarray]:
    """The tote's open box as five convex parts (floor and four walls): each part is the hull of
    the proxy's vertices in its region, so the parts cover the proxy's every vertex."""
    ax, ay = np.abs(verts[:, 0]), np.abs(verts[:, 1])
    x_in = ax[ax > 1e-9].min()   # the walls' inner faces (the proxy's floor vertices lie inside)
    y_in = ay[ay > 1e-9].min()
    z_floor = np.sort(np.unique(np.round(verts[:, 2], 6)))
    floor_top = z_floor[z_floor < 0.5 * verts[:, 2].max()].max()
    regions = [verts[:, 2] <= floor_top, verts[:, 0] >= x_in, verts[:, 0] <= -x_in, verts[:, 1] >= y_in,
               verts[:, 1] <= -y_in]
    parts = [verts[r] for r in regions]
    for part in parts:
        if len(part) < 4:
            raise ValueError("the tote proxy does not split into a floor and four walls")
    return parts


def fit_tote(folder: str) -> dict:
    """The tote's collision proxy as convex parts (hulls in the tote frame) and its footprint."""
    root = ET.parse(os.path.join(folder, "tote.urdf")).getroot()
    mesh = root.find("link/collision/geometry/mesh")
    scale = np.asarray(parse_floats(mesh.get("scale")))
    verts, faces = load_obj(os.path.join(folder, mesh.get("filename")))
    verts = verts[sorted({v for face in faces for v in face})] * scale
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    return {"parts": [_hull(p) for p in tote_parts(verts)], **_inertial(root.find("link")),
            "footprint": {"lo": np.round(lo[:2], DECIMALS).tolist(), "hi": np.round(hi[:2], DECIMALS).tolist()},
            "height": round(float(hi[2]), DECIMALS)}


def fit_grasps(folder: str) -> dict:
    """Each object's grasps and pre-grasps (rows x, y, z, qx, qy, qz, qw). The folders' CSV files
    rate a larger set of GraspIt grasps (by an index the stored rows do not carry), so the rates
    are not kept."""
    out = {}
    for name in OBJECTS:
        d = os.path.join(folder, name)
        grasps = np.load(os.path.join(d, "actual_grasps.npy"))
        pre = np.load(os.path.join(d, "actual_pre_grasps_-0.05.npy"))
        if grasps.shape != pre.shape or grasps.shape[1] != 7:
            raise ValueError(f"{d}: grasps {grasps.shape} and pre-grasps {pre.shape} disagree")
        out[name] = {"grasp": np.round(grasps, DECIMALS).tolist(), "pre_grasp": np.round(pre, DECIMALS).tolist()}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--assets", default=os.path.join(os.path.dirname(__file__), "..", "..", "shared", "assets",
                                                    "pick_and_place"))
    p.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "python", "armada",
                                                 "pick_and_place", "scene.json"))
    a = p.parse_args(argv)
    if not os.path.isdir(a.assets):
        p.error(f"assets folder not found: {a.assets}")
    scene = {
        "source": "fitted by scripts/fit_pick_and_place.py from the original's released pick-and-place assets "
                  "(real-stanford/decentralized-multiarm, demo/assets; see their NOTICE.md)",
        "gripper": fit_gripper(os.path.join(a.assets, "ur5_robotiq", "ur5_robotiq.urdf")),
        "objects": fit_objects(os.path.join(a.assets, "objects")),
        "tote": fit_tote(os.path.join(a.assets, "tote")),
        "grasps": fit_grasps(os.path.join(a.assets, "grasps")),
    }
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(scene, f, separators=(",", ":"))
        f.write("\n")
    size = os.path.getsize(a.out)
    print(f"wrote {a.out}: {len(scene['gripper']['links'])} gripper links, {len(scene['objects'])} objects, "
          f"{len(scene['tote']['parts'])} tote parts, {sum(len(g['grasp']) for g in scene['grasps'].values())} grasps, "
          f"{size / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
