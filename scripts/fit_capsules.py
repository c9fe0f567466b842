"""Fit a capsule collision model to a URDF's collision geometry and write a robot config.

The tool reads a serial-chain URDF (revolute joints plus fixed frames) and loads each link's
collision geometry (binary or ASCII STL meshes, boxes, cylinders and spheres). It computes the
geometry PyBullet collides for the link: the convex hull of a mesh, inflated by PyBullet's URDF
collision margin (``--mesh-margin``, 1 mm), or the box itself. That convex polytope (vertices
and triangles, in the link frame) is the exact collision model. It then fits one or more
capsules per link that contain the whole polytope and its margin (conservative, exactly: each
capsule contains the convex slab of the polytope between two cutting planes, which it does
exactly when it contains the slab's vertices), while keeping the capsules' volume close to the
hull's (tight). Self-collision pairs are the original's: every pair of links with geometry that
are not parent and child. Everything (kinematic chain, limits, home, reference points, convex
polytopes, capsules, excluded pairs) is written as one YAML file that ``armada.ArmModel.from_yaml``
and the C++ ``armada::ArmModel::from_yaml`` read.

Usage::

    python scripts/fit_capsules.py --urdf ../shared/assets/ur5/ur5.urdf \
        --out configs/robot/ur5.yaml --home=-3.14159,-1.5708,1.5708,-1.5708,-1.5708,0
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

__all__ = ["load_stl", "load_stl_triangles", "surface_points", "convex_polytope", "slab_vertices", "fit_link",
           "fit_urdf", "parse_floats", "main"]


# ----------------------------------------------------------------------------------------------
# Geometry helpers
# ----------------------------------------------------------------------------------------------

def load_stl(path: str) -> np.ndarray:
    """Return the unique vertices (k, 3) of an STL file, binary or ASCII."""
    return np.unique(load_stl_triangles(path).reshape(-1, 3), axis=0)


def load_stl_triangles(path: str) -> np.ndarray:
    """Return the triangles (m, 3, 3) of an STL file, binary or ASCII."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 84:
        raise ValueError(f"{path}: expected an STL file of at least 84 bytes, got {len(data)}")
    count = int.from_bytes(data[80:84], "little")
    if 84 + 50 * count == len(data):
        rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                   ("attr", "<u2")]), count=count, offset=84)
        verts = rec["v"].reshape(-1, 3).astype(np.float64)
    elif data.lstrip().startswith(b"solid"):
        verts = np.array([[float(x) for x in line.split()[1:4]]
                          for line in data.decode("ascii", "replace").splitlines()
                          if line.strip().startswith("vertex")], dtype=np.float64)
    else:
        raise ValueError(f"{path}: not a binary STL (size mismatch) nor an ASCII STL")
    if verts.size == 0 or len(verts) % 3:
        raise ValueError(f"{path}: the mesh has no complete triangles")
    return verts.reshape(-1, 3, 3)


def surface_points(triangles: np.ndarray, spacing: float = 0.003) -> np.ndarray:
    """Vertices plus points on every triangle no farther than ``spacing`` apart.

    Capsule unions are not convex, so containing a mesh's vertices is not enough: a cylinder
    mesh has vertices only on its end rings. Sampling the faces closes that gap.
    """
    pts = [triangles.reshape(-1, 3)]
    for tri in triangles:
        edge = max(np.linalg.norm(tri[1] - tri[0]), np.linalg.norm(tri[2] - tri[1]),
                   np.linalg.norm(tri[0] - tri[2]))
        n = int(math.ceil(edge / spacing))
        if n < 2:
            continue
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = (i + j) <= n
        u, v = i[keep] / n, j[keep] / n
        pts.append(tri[0] + u[:, None] * (tri[1] - tri[0]) + v[:, None] * (tri[2] - tri[0]))
    return np.unique(np.concatenate(pts), axis=0)


def rpy_matrix(rpy) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw angles (fixed axes x, y, z)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each point (k, 3) to the segment a-b."""
    d = b - a
    dd = float(d @ d)
    if dd < 1e-18:
        return np.linalg.norm(points - a, axis=1)
    t = np.clip((points - a) @ d / dd, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


def capsule_volume(a, b, r) -> float:
    return math.pi * r * r * float(np.linalg.norm(np.asarray(b) - np.asarray(a))) + 4.0 / 3.0 * math.pi * r ** 3


def box_corners(size, xyz, rpy) -> np.ndarray:
    s = np.asarray(size, dtype=np.float64) / 2.0
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * s
    return corners @ rpy_matrix(rpy).T + np.asarray(xyz)


def cylinder_points(radius, length, xyz, rpy, n=48) -> np.ndarray:
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(n)], axis=1)
    pts = np.concatenate([ring + [0, 0, -length / 2], ring + [0, 0, length / 2]])
    # Polygon vertices lie inside the circle: push them out so the polygon contains the circle.
    pts[:, :2] /= math.cos(math.pi / n)
    return pts @ rpy_matrix(rpy).T + np.asarray(xyz)


# ----------------------------------------------------------------------------------------------
# Capsule fitting
# ----------------------------------------------------------------------------------------------

def _fit_one(points: np.ndarray, seeds: int = 6) -> tuple[np.ndarray, np.ndarray, float]:
    """Smallest-volume capsule (a, b, r) containing every point, by Nelder-Mead from PCA seeds."""
    from scipy.optimize import minimize
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    scale = float(np.max(np.linalg.norm(points - c, axis=1))) + 1e-9

    def objective(x):
        a, b = x[:3], x[3:]
        r = float(np.max(segment_distance(points, a, b)))
        return capsule_volume(a, b, r)

    best = None
    for k in range(min(seeds, 3 * len(vt))):
        axis = vt[k % len(vt)]
        proj = (points - c) @ axis
        frac = (0.5, 0.3, 0.0)[k // len(vt)] if k // len(vt) < 3 else 0.5
        half = 0.5 * (proj.max() - proj.min()) * (1 - frac)
        mid = c + axis * 0.5 * (proj.max() + proj.min())
        x0 = np.concatenate([mid - half * axis, mid + half * axis])
        res = minimize(objective, x0, method="Nelder-Mead",
                       options={"xatol": 1e-6 * scale, "fatol": 1e-12, "maxiter": 4000})
        if best is None or res.fun < best.fun:
            best = res
    a, b = best.x[:3], best.x[3:]
    r = float(np.max(segment_distance(points, a, b)))
    return a, b, r


def _union_volume(caps, points_box, n=100_000, seed=0) -> float:
    """Monte Carlo volume of a union of capsules inside the box [lo, hi]."""
    lo, hi = points_box
    rng = np.random.default_rng(seed)
    samples = rng.uniform(lo, hi, size=(n, 3))
    inside = np.zeros(n, dtype=bool)
    for a, b, r in caps:
        inside |= segment_distance(samples, a, b) <= r
    return float(inside.mean() * np.prod(hi - lo))


def convex_polytope(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of ``points`` as (vertices (k, 3), triangles (m, 3) indexing them).

    Triangles are oriented with outward normals (counter-clockwise seen from outside).
    """
    from scipy.spatial import ConvexHull
    hull = ConvexHull(points)
    index = {v: i for i, v in enumerate(hull.vertices)}
    verts = points[hull.vertices]
    tris = np.array([[index[v] for v in simplex] for simplex in hull.simplices], dtype=np.int64)
    centre = verts.mean(axis=0)
    for t in tris:
        a, b, c = verts[t]
        if np.dot(np.cross(b - a, c - a), a - centre) < 0:
            t[1], t[2] = t[2], t[1]
    return verts, tris


def polytope_edges(triangles: np.ndarray) -> np.ndarray:
    """The unique edges (e, 2) of a triangulated polytope."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def slab_vertices(verts: np.ndarray, edges: np.ndarray, axis: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Vertices of the convex polytope's slab {x : lo <= x . axis <= hi}.

    The slab of a convex polytope is a convex polytope whose vertices are the polytope's
    vertices inside the slab and the points where its edges cross the two planes, so a convex
    body (a capsule) contains the slab exactly when it contains these points.
    """
    proj = verts @ axis
    pts = [verts[(proj >= lo) & (proj <= hi)]]
    for plane in (lo, hi):
        if not (proj.min() < plane < proj.max()):
            continue
        a, b = proj[edges[:, 0]], proj[edges[:, 1]]
        cross = (a - plane) * (b - plane) < 0
        i, j = edges[cross, 0], edges[cross, 1]
        t = (plane - proj[i]) / (proj[j] - proj[i])
        pts.append(verts[i] + t[:, None] * (verts[j] - verts[i]))
    return np.concatenate(pts)


def _capsule_surface(a, b, r, n_axis: int = 7, n_around: int = 12) -> np.ndarray:
    """Points on the surface of capsule (a, b, r): rings along the axis and the two end caps."""
    d = b - a
    length = float(np.linalg.norm(d))
    u = d / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    ang = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    ring = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2
    pts = [a + t * d + r * ring for t in np.linspace(0, 1, n_axis)]
    for end, sign in ((a, -1.0), (b, 1.0)):
        for el in (np.pi / 6, np.pi / 3, np.pi / 2):
            pts.append(end + r * (np.cos(el) * ring + sign * np.sin(el) * u))
    return np.concatenate([p.reshape(-1, 3) for p in pts])


def _overshoot(cap, planes: np.ndarray) -> float:
    """How far capsule ``cap`` reaches out of the polytope {x : planes[:, :3] x + planes[:, 3] <= 0}:
    the largest plane violation over points of its surface (the distance to the polytope in its
    face regions, a lower bound of it near edges and corners)."""
    pts = _capsule_surface(*cap)
    return float(np.max(pts @ planes[:, :3].T + planes[:, 3]))


def _best_split(verts: np.ndarray):
    """The best cut of a convex piece into two slabs: (capsule volume saved, [(slab vertices,
    capsule), (slab vertices, capsule)]), or (0, None) when no cut saves any.

    Cuts across each of the piece's principal axes at 20-80% of its extent are tried, each slab
    getting its smallest-volume capsule.
    """
    hverts, tris = convex_polytope(verts)
    edges = polytope_edges(tris)
    whole = capsule_volume(*_fit_one(hverts, seeds=2))
    c = hverts.mean(axis=0)
    _, _, vt = np.linalg.svd(hverts - c, full_matrices=False)
    best = (0.0, None)
    for axis in vt:
        proj = hverts @ axis
        lo, hi = proj.min(), proj.max()
        for f in np.linspace(0.2, 0.8, 7):
            cut = lo + f * (hi - lo)
            parts = [slab_vertices(hverts, edges, axis, lo, cut), slab_vertices(hverts, edges, axis, cut, hi)]
            if any(len(p) < 4 for p in parts):
                continue
            caps = [_fit_one(p, seeds=2) for p in parts]
            gain = whole - sum(capsule_volume(*cap) for cap in caps)
            if gain > best[0]:
                best = (gain, list(zip(parts, caps)))
    return best


def _bisect_fit(verts: np.ndarray, max_capsules: int, min_gain: float) -> list:
    """Capsules by greedy bisection: while it pays, the piece whose cut saves the most capsule
    volume is cut in two (a cut must save ``min_gain`` of the total); each piece is a convex
    slab of the polytope with its own capsule."""
    pieces = [(verts, _fit_one(verts), None)]  # (piece vertices, capsule, its best split once known)
    while len(pieces) < max_capsules:
        total = sum(capsule_volume(*cap) for _, cap, _ in pieces)
        for i, (pv, cap, split) in enumerate(pieces):
            if split is None:
                pieces[i] = (pv, cap, _best_split(pv))
        i = max(range(len(pieces)), key=lambda k: pieces[k][2][0])
        gain, parts = pieces[i][2]
        if parts is None or gain < min_gain * total:
            break
        pieces[i:i + 1] = [(pv, cap, None) for pv, cap in parts]
    # Each piece's capsule refitted more thoroughly.
    return [_fit_one(convex_polytope(pv)[0], seeds=6) for pv, _, _ in pieces]


@dataclass
class LinkFit:
    """The convex polytope of one link, the capsules fitted to it and how tight they are."""
    link: str
    capsules: list                   # [(a, b, r)] in the link frame, the margin included
    hull_volume: float
    capsule_volume: float            # volume of the union of the capsules
    max_excess: float                # max over the polytope's vertices of (distance to capsules - radius)
    vertices: np.ndarray = field(repr=False, default=None)   # polytope vertices (link frame)
    triangles: np.ndarray = field(repr=False, default=None)  # polytope triangles (vertex indices)
    margin: float = 0.0              # the polytope is inflated by this much (PyBullet's margin)
    reach_out: float = 0.0           # how far the capsules reach out of the inflated polytope (m)

    @property
    def ratio(self) -> float:
        return self.capsule_volume / self.hull_volume


def fit_link(name: str, points: np.ndarray, max_capsules: int = 3, min_gain: float = 0.03,
             margin: float = 0.0) -> LinkFit:
    """Fit 1..max_capsules capsules that contain the convex hull of a link's points.

    The capsules contain the hull inflated by ``margin`` exactly (see slab_vertices). Pieces
    are cut in two while a cut saves at least ``min_gain`` of the capsules' total volume
    (fewer capsules make every collision check cheaper, tighter ones make the exact
    confirmations rarer). The fit reports how far the capsules reach out of the polytope.
    """
    verts, tris = convex_polytope(points)
    from scipy.spatial import ConvexHull
    hull_vol = float(ConvexHull(verts).volume)
    lo, hi = verts.min(axis=0) - 0.1, verts.max(axis=0) + 0.1
    # A numerical guard on top of the margin: the optimizer's radius is the largest vertex
    # distance, and the C++ distance differs from numpy's in the last bits.
    chosen = [(a, b, r + margin + 1e-7) for a, b, r in _bisect_fit(verts, max_capsules, min_gain)]
    chosen_vol = _union_volume(chosen, (lo, hi))
    planes = ConvexHull(verts).equations.copy()
    planes[:, 3] -= margin
    reach_out = max(_overshoot(cap, planes) for cap in chosen)
    dist = np.min([segment_distance(verts, a, b) - r for a, b, r in chosen], axis=0)
    return LinkFit(name, chosen, hull_vol, chosen_vol, float(dist.max()) + margin, verts, tris, margin, reach_out)


# ----------------------------------------------------------------------------------------------
# URDF reading
# ----------------------------------------------------------------------------------------------

def parse_floats(text, n=3, default=0.0):
    """The n numbers of a URDF attribute such as xyz="0 0 1" (n defaults where it is absent)."""
    if text is None:
        return [default] * n
    vals = [float(v) for v in text.split()]
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return vals


def read_urdf(path: str, mesh_margin: float = 0.001) -> dict:
    """Parse a serial-chain URDF into joints, fixed frames and per-link collision points.

    ``geometry`` maps each link with collision geometry to its points in the link frame (mesh
    vertices, box corners, ...), whose convex hull is what PyBullet collides, and ``margins``
    to the margin PyBullet inflates it by: ``mesh_margin`` for a mesh (PyBullet's URDF collision
    margin), 0 for a box, a cylinder or a sphere (their margin lies inside the shape).
    """
    root = ET.parse(path).getroot()
    base_dir = os.path.dirname(os.path.abspath(path))
    links = {element.get("name"): element for element in root.findall("link")}
    joints = root.findall("joint")
    parent_of = {j.find("child").get("link"): j for j in joints}
    revolute = [j for j in joints if j.get("type") in ("revolute", "continuous")]
    # Order revolute joints along the chain from the root.
    children = {j.find("parent").get("link"): j for j in revolute}
    roots = [name for name in links if name not in parent_of or parent_of[name].get("type") == "fixed"]
    chain, link = [], None
    for cand in roots:
        if cand in children:
            link = cand
            break
    if link is None:
        raise ValueError(f"{path}: no revolute chain found")
    root_link = link
    while link in children:
        j = children[link]
        chain.append(j)
        link = j.find("child").get("link")
    chain_links = [root_link] + [j.find("child").get("link") for j in chain]

    out_joints = []
    for j in chain:
        o = j.find("origin")
        lim = j.find("limit")
        out_joints.append({
            "name": j.get("name"), "parent": j.find("parent").get("link"), "child": j.find("child").get("link"),
            "xyz": parse_floats(o.get("xyz") if o is not None else None),
            "rpy": parse_floats(o.get("rpy") if o is not None else None),
            "axis": parse_floats(j.find("axis").get("xyz") if j.find("axis") is not None else None, default=0.0),
            "lower": float(lim.get("lower")), "upper": float(lim.get("upper")),
            "velocity": float(lim.get("velocity")),
        })
    fixed = []
    for j in joints:
        if j.get("type") != "fixed":
            continue
        parent, child = j.find("parent").get("link"), j.find("child").get("link")
        if parent not in chain_links and parent not in [f["name"] for f in fixed]:
            continue
        o = j.find("origin")
        fixed.append({"name": child, "parent": parent,
                      "xyz": parse_floats(o.get("xyz") if o is not None else None),
                      "rpy": parse_floats(o.get("rpy") if o is not None else None)})

    geometry, margins, inertial = {}, {}, {}
    for name, element in links.items():
        pts, margin = [], 0.0
        for col in element.findall("collision"):
            o = col.find("origin")
            xyz = parse_floats(o.get("xyz") if o is not None else None)
            rpy = parse_floats(o.get("rpy") if o is not None else None)
            g = col.find("geometry")
            if g.find("mesh") is not None:
                m = g.find("mesh")
                fn = m.get("filename")
                fn = fn.split("://", 1)[-1] if "://" in fn else fn
                v = load_stl(os.path.join(base_dir, fn))
                margin = max(margin, mesh_margin)
                v = v * np.asarray(parse_floats(m.get("scale"), default=1.0) if m.get("scale") else [1.0] * 3)
                pts.append(v @ rpy_matrix(rpy).T + xyz)
            elif g.find("box") is not None:
                pts.append(box_corners(parse_floats(g.find("box").get("size")), xyz, rpy))
            elif g.find("cylinder") is not None:
                c = g.find("cylinder")
                pts.append(cylinder_points(float(c.get("radius")), float(c.get("length")), xyz, rpy))
            elif g.find("sphere") is not None:
                r = float(g.find("sphere").get("radius"))
                pts.append(box_corners([2 * r] * 3, xyz, rpy))  # conservative: the sphere's cube
        if pts:
            geometry[name] = np.concatenate(pts)
            margins[name] = margin
        ine = element.find("inertial")
        if ine is not None and ine.find("origin") is not None:
            inertial[name] = parse_floats(ine.find("origin").get("xyz"))
    return {"name": root.get("name"), "root": root_link, "joints": out_joints, "fixed": fixed,
            "geometry": geometry, "margins": margins, "inertial": inertial}


# ----------------------------------------------------------------------------------------------
# Self-collision pairs by sampling
# ----------------------------------------------------------------------------------------------

def _frame_transforms(robot, q):
    """World transforms (4x4) of every frame for joint vector q (base at identity)."""
    T = {robot["root"]: np.eye(4)}
    for j, qi in zip(robot["joints"], q):
        o = np.eye(4)
        o[:3, :3] = rpy_matrix(j["rpy"])
        o[:3, 3] = j["xyz"]
        axis = np.asarray(j["axis"]) / np.linalg.norm(j["axis"])
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(4)
        R[:3, :3] = np.eye(3) + math.sin(qi) * K + (1 - math.cos(qi)) * K @ K
        T[j["child"]] = T[j["parent"]] @ o @ R
    for f in robot["fixed"]:
        o = np.eye(4)
        o[:3, :3] = rpy_matrix(f["rpy"])
        o[:3, 3] = f["xyz"]
        T[f["name"]] = T[f["parent"]] @ o
    return T


def self_collision_pairs(robot, links):
    """The link pairs checked for self collision and those excluded, as PyBullet chooses them.

    PyBullet (URDF_USE_SELF_COLLISION) checks every pair of links with collision geometry that
    are not parent and child in the URDF's tree (a fixed joint makes a child like any other).
    Returns (checked, excluded), each a list of [link, link] in the order of ``links``.
    """
    parent = {j["child"]: j["parent"] for j in robot["joints"]}
    parent.update({f["name"]: f["parent"] for f in robot["fixed"]})
    checked, excluded = [], []
    for i, x in enumerate(links):
        for y in links[i + 1:]:
            (excluded if parent.get(x) == y or parent.get(y) == x else checked).append([x, y])
    return checked, excluded


def capsule_home_contacts(robot, fits, pairs, home):
    """The pairs of ``pairs`` whose capsules touch at ``home``: the capsule model alone (the
    "capsules" backend) cannot check them, as MoveIt's setup assistant excludes pairs in
    contact by default; the exact geometry checks them."""
    T = _frame_transforms(robot, home)
    out = []
    for x, y in pairs:
        touch = False
        for a1, b1, r1 in fits[x].capsules:
            A1, B1 = T[x][:3, :3] @ a1 + T[x][:3, 3], T[x][:3, :3] @ b1 + T[x][:3, 3]
            for a2, b2, r2 in fits[y].capsules:
                A2, B2 = T[y][:3, :3] @ a2 + T[y][:3, 3], T[y][:3, :3] @ b2 + T[y][:3, 3]
                touch |= _segment_segment(A1, B1, A2, B2) < r1 + r2
        if touch:
            out.append([x, y])
    return out


def _segment_segment(p1, q1, p2, q2) -> float:
    """Distance between segments p1-q1 and p2-q2 (closest points of Ericson, 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = float(np.clip((b * f - c * e) / denom, 0, 1)) if denom > 1e-12 else 0.0
    t = float(np.clip((b * s + f) / e, 0, 1)) if e > 1e-12 else 0.0
    s = float(np.clip((b * t - c) / a, 0, 1)) if a > 1e-12 else 0.0
    return float(np.linalg.norm(p1 + d1 * s - p2 - d2 * t))


def never_in_contact(robot, fits, pairs):
    """The pairs of ``pairs`` that cannot touch in any configuration, with the proof's gap (m).

    Where every revolute joint between two links of the chain turns about one axis direction
    u, each link's projection on u is the same in every configuration (a rotation about an axis
    parallel to u leaves it unchanged), so links whose inflated polytopes have disjoint
    projections on u never touch: for the UR5, wrist_2_link and ee_link, 3 cm apart along the
    wrist_3 axis. Returns [[link, link, gap]].
    """
    parent = {j["child"]: j["parent"] for j in robot["joints"]}
    parent.update({f["name"]: f["parent"] for f in robot["fixed"]})
    joint_of = {j["child"]: j for j in robot["joints"]}
    T = _frame_transforms(robot, [0.0] * len(robot["joints"]))
    out = []
    for x, y in pairs:
        for lo_link, hi_link in ((x, y), (y, x)):
            path, node = [], hi_link
            while node in parent and node != lo_link:
                if node in joint_of:
                    path.append(node)
                node = parent[node]
            if node != lo_link or not path:
                continue
            frame = np.linalg.inv(T[lo_link])
            axes = [frame[:3, :3] @ T[c][:3, :3] @ (np.asarray(joint_of[c]["axis"]) / np.linalg.norm(joint_of[c]["axis"]))
                    for c in path]
            u = axes[0]
            if any(np.linalg.norm(np.cross(u, a)) > 1e-9 for a in axes[1:]):
                continue
            rel = frame @ T[hi_link]
            pa = fits[lo_link].vertices @ u
            pb = (fits[hi_link].vertices @ rel[:3, :3].T + rel[:3, 3]) @ u
            gap = max(pb.min() - pa.max(), pa.min() - pb.max()) - fits[lo_link].margin - fits[hi_link].margin
            if gap > 0:
                out.append([x, y, round(float(gap), 6)])
    return out


# ----------------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------------

def fit_urdf(urdf: str, home, end_effector: str, reference_frames, ground_excluded,
             max_capsules: int = 3, mesh_margin: float = 0.001, log=print):
    """Fit the convex polytopes and capsules of every link of ``urdf``; returns (config, {link: LinkFit})."""
    robot = read_urdf(urdf, mesh_margin=mesh_margin)
    fits = {}
    for name, pts in robot["geometry"].items():
        fits[name] = fit_link(name, pts, max_capsules=max_capsules, margin=robot["margins"][name])
        f = fits[name]
        log(f"  {name:16s} hull {len(f.vertices):3d} vertices, margin {f.margin * 1000:.1f} mm;  "
            f"{len(f.capsules)} capsule(s)  hull {f.hull_volume * 1e6:8.1f} cm^3  "
            f"capsules {f.capsule_volume * 1e6:8.1f} cm^3  ratio {f.ratio:5.2f}  reach out {f.reach_out * 1000:4.1f} mm")
    checked, excluded = self_collision_pairs(robot, list(fits))
    apart = never_in_contact(robot, fits, checked)
    log(f"  self pairs: {len(checked)} checked, {len(excluded)} excluded (parent and child); never in contact: {apart}")
    apart_pairs = [[x, y] for x, y, _ in apart]
    home_contacts = capsule_home_contacts(robot, fits, [p for p in checked if p not in apart_pairs], home)
    log(f"  capsules in contact at home (skipped by the capsule model alone): {home_contacts}")
    frames = [robot["root"]] + [j["child"] for j in robot["joints"]] + [f["name"] for f in robot["fixed"]]
    refs = []
    for fr in reference_frames:
        if fr not in frames:
            raise ValueError(f"reference frame {fr!r} is not a frame of {urdf}; frames are {frames}")
        refs.append({"frame": fr, "offset": [float(v) for v in robot["inertial"].get(fr, [0.0, 0.0, 0.0])]})

    def vec(v):
        return [round(float(x), 12) for x in v]

    cfg = {
        "name": robot["name"],
        "root": robot["root"],
        "joints": [{k: (vec(v) if isinstance(v, list) else v) for k, v in j.items()} for j in robot["joints"]],
        "fixed_frames": [{k: (vec(v) if isinstance(v, list) else v) for k, v in f.items()} for f in robot["fixed"]],
        "home": vec(home),
        "end_effector": end_effector,
        "reference_points": refs,
        "collision": {
            "capsules": [{"link": name, "a": vec(a), "b": vec(b), "radius": round(float(r), 9)}
                         for name, f in fits.items() for a, b, r in f.capsules],
            "convex": [{"link": name, "margin": round(float(f.margin), 9),
                        "vertices": [vec(v) for v in f.vertices],
                        "triangles": [[int(i) for i in t] for t in f.triangles]} for name, f in fits.items()],
            "excluded_pairs": excluded,
            "never_in_contact": apart_pairs,
            "never_in_contact_gap_m": [g for _, _, g in apart],
            "capsule_excluded_pairs": home_contacts,
            "ground_height": -0.01,
            "ground_excluded": list(ground_excluded),
        },
        "fit_report": {name: {"capsules": len(f.capsules), "hull_volume": round(f.hull_volume, 9),
                              "capsule_volume": round(f.capsule_volume, 9), "ratio": round(f.ratio, 3),
                              "hull_vertices": len(f.vertices), "max_excess_m": round(f.max_excess, 9),
                              "reach_out_m": round(f.reach_out, 6)} for name, f in fits.items()},
    }
    return cfg, fits


def write_yaml(cfg: dict, path: str, source: str) -> None:
    import yaml

    class Flow(list):
        pass

    def flow_repr(dumper, data):
        return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)

    yaml.add_representer(Flow, flow_repr)

    def mark(o):
        if isinstance(o, dict):
            return {k: mark(v) for k, v in o.items()}
        if isinstance(o, list):
            if all(isinstance(x, (int, float, str)) for x in o):
                return Flow(o)
            return [mark(x) for x in o]
        return o

    header = (f"# Robot model generated by `python scripts/fit_capsules.py` from {source}.\n"
              "# Kinematics are copied from the URDF; convex polytopes (the exact collision model) and\n"
              "# capsules [a, b, radius] (its conservative broad phase) are in link frames.\n")
    with open(path + ".tmp", "w") as f:
        f.write(header)
        yaml.dump(mark(cfg), f, sort_keys=False, width=120)
    os.replace(path + ".tmp", path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python scripts/fit_capsules.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--urdf", required=True, help="URDF file; mesh paths are relative to it")
    p.add_argument("--out", required=True, help="YAML file to write")
    p.add_argument("--home", default="-3.141592653589793,-1.5707963267948966,1.5707963267948966,"
                   "-1.5707963267948966,-1.5707963267948966,0", help="home configuration, comma separated")
    p.add_argument("--end-effector", default="ee_link")
    p.add_argument("--reference-frames", default="base_link,shoulder_link,upper_arm_link,forearm_link,"
                   "wrist_1_link,wrist_2_link,wrist_3_link,ee_link,tool0,base",
                   help="frames whose inertial origins are the observation's link positions")
    p.add_argument("--ground-excluded", default="base_link,shoulder_link")
    p.add_argument("--max-capsules", type=int, default=3)
    p.add_argument("--mesh-margin", type=float, default=0.001,
                   help="PyBullet's URDF collision margin around a mesh's convex hull (m)")
    a = p.parse_args(argv)
    if not os.path.exists(a.urdf):
        p.error(f"URDF not found: {a.urdf}")
    home = [float(v) for v in a.home.split(",")]
    print(f"fitting capsules to {a.urdf}")
    cfg, _ = fit_urdf(a.urdf, home, a.end_effector, a.reference_frames.split(","),
                      a.ground_excluded.split(","), a.max_capsules, a.mesh_margin)
    write_yaml(cfg, a.out, os.path.basename(a.urdf))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
