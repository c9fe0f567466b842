"""Fit a capsule collision model to a URDF's collision geometry and write a robot config.

The tool reads a serial-chain URDF (revolute joints plus fixed frames), loads each link's
collision geometry (binary or ASCII STL meshes, boxes, cylinders and spheres), and fits one or
more capsules per link that contain every vertex of the geometry (conservative) while keeping
the capsules' volume close to the convex hull's (tight). It then samples random configurations
to find the non-adjacent link pairs that the fitted model puts in contact in (nearly) every
configuration, as MoveIt's setup assistant does, and writes everything (kinematic chain,
limits, home, reference points, capsules, excluded pairs) as one YAML file that
``armada.ArmModel.from_yaml`` and the C++ ``armada::ArmModel::from_yaml`` read.

Usage::

    python -m armada.fit_capsules --urdf ../shared/assets/ur5/ur5.urdf \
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

__all__ = ["load_stl", "load_stl_triangles", "surface_points", "fit_link", "fit_urdf", "main"]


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


def hull_points(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Vertices of the convex hull and its volume."""
    from scipy.spatial import ConvexHull
    hull = ConvexHull(points)
    return points[hull.vertices], float(hull.volume)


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


def _split_fit(points: np.ndarray, k: int) -> list:
    """Fit k capsules by splitting the points along their principal axis into k runs."""
    if k == 1:
        return [_fit_one(points)]
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    best, best_vol = None, math.inf
    for axis in vt[:2]:
        proj = (points - c) @ axis
        lo, hi = proj.min(), proj.max()
        for cuts in _cut_candidates(lo, hi, k):
            edges = [-np.inf, *cuts, np.inf]
            groups = [points[(proj >= edges[i]) & (proj <= edges[i + 1])] for i in range(k)]
            if any(len(g) < 4 for g in groups):
                continue
            caps = [_fit_one(_hull_or_all(g), seeds=3) for g in groups]
            vol = sum(capsule_volume(*cap) for cap in caps)
            if vol < best_vol:
                best, best_vol = caps, vol
    return best


def _hull_or_all(points: np.ndarray) -> np.ndarray:
    try:
        return hull_points(points)[0]
    except Exception:  # degenerate (flat) groups: fit every point
        return points


def _cut_candidates(lo, hi, k):
    fr = np.linspace(0.2, 0.8, 7)
    if k == 2:
        return [[lo + f * (hi - lo)] for f in fr]
    # k == 3: two cuts
    return [[lo + f1 * (hi - lo), lo + f2 * (hi - lo)] for f1 in fr for f2 in fr if f2 > f1 + 0.1]


@dataclass
class LinkFit:
    """The capsules fitted to one link and how tight they are."""
    link: str
    capsules: list                   # [(a, b, r)] in the link frame
    hull_volume: float
    capsule_volume: float            # volume of the union of the capsules
    max_excess: float                # max over vertices of (distance to capsules - radius); <= 0 inside
    vertices: np.ndarray = field(repr=False, default=None)

    @property
    def ratio(self) -> float:
        return self.capsule_volume / self.hull_volume


def fit_link(name: str, points: np.ndarray, max_capsules: int = 3, target_ratio: float = 2.0,
             min_gain: float = 0.15) -> LinkFit:
    """Fit 1..max_capsules capsules to a link's points.

    More capsules are used only while they cut the union volume by at least ``min_gain``
    (fewer capsules make every collision check cheaper); the search stops once the ratio to the
    convex hull is at most ``target_ratio`` and the next capsule would gain less than that.
    """
    hull, hull_vol = hull_points(points)
    lo, hi = hull.min(axis=0) - 0.1, hull.max(axis=0) + 0.1
    chosen, chosen_vol = None, math.inf
    for k in range(1, max_capsules + 1):
        caps = _split_fit(hull if k == 1 else points, k)
        if caps is None:
            break
        vol = _union_volume(caps, (lo, hi))
        if chosen is None or vol < chosen_vol * (1 - min_gain):
            chosen, chosen_vol = caps, vol
        elif chosen_vol / hull_vol <= target_ratio:
            break
    dist = np.min([segment_distance(points, a, b) - r for a, b, r in chosen], axis=0)
    return LinkFit(name, chosen, hull_vol, chosen_vol, float(dist.max()), points)


# ----------------------------------------------------------------------------------------------
# URDF reading
# ----------------------------------------------------------------------------------------------

def _floats(text, n=3, default=0.0):
    if text is None:
        return [default] * n
    vals = [float(v) for v in text.split()]
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return vals


def read_urdf(path: str) -> dict:
    """Parse a serial-chain URDF into joints, fixed frames and per-link collision points."""
    root = ET.parse(path).getroot()
    base_dir = os.path.dirname(os.path.abspath(path))
    links = {l.get("name"): l for l in root.findall("link")}
    joints = root.findall("joint")
    parent_of = {j.find("child").get("link"): j for j in joints}
    revolute = [j for j in joints if j.get("type") in ("revolute", "continuous")]
    # Order revolute joints along the chain from the root.
    children = {j.find("parent").get("link"): j for j in revolute}
    roots = [l for l in links if l not in parent_of or parent_of[l].get("type") == "fixed"]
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
            "xyz": _floats(o.get("xyz") if o is not None else None),
            "rpy": _floats(o.get("rpy") if o is not None else None),
            "axis": _floats(j.find("axis").get("xyz") if j.find("axis") is not None else None, default=0.0),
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
                      "xyz": _floats(o.get("xyz") if o is not None else None),
                      "rpy": _floats(o.get("rpy") if o is not None else None)})

    geometry, inertial = {}, {}
    for name, l in links.items():
        pts = []
        for col in l.findall("collision"):
            o = col.find("origin")
            xyz = _floats(o.get("xyz") if o is not None else None)
            rpy = _floats(o.get("rpy") if o is not None else None)
            g = col.find("geometry")
            if g.find("mesh") is not None:
                m = g.find("mesh")
                fn = m.get("filename")
                fn = fn.split("://", 1)[-1] if "://" in fn else fn
                v = surface_points(load_stl_triangles(os.path.join(base_dir, fn)))
                v = v * np.asarray(_floats(m.get("scale"), default=1.0) if m.get("scale") else [1.0] * 3)
                pts.append(v @ rpy_matrix(rpy).T + xyz)
            elif g.find("box") is not None:
                pts.append(box_corners(_floats(g.find("box").get("size")), xyz, rpy))
            elif g.find("cylinder") is not None:
                c = g.find("cylinder")
                pts.append(cylinder_points(float(c.get("radius")), float(c.get("length")), xyz, rpy))
            elif g.find("sphere") is not None:
                r = float(g.find("sphere").get("radius"))
                pts.append(box_corners([2 * r] * 3, xyz, rpy))  # conservative: the sphere's cube
        if pts:
            geometry[name] = np.concatenate(pts)
        ine = l.find("inertial")
        if ine is not None and ine.find("origin") is not None:
            inertial[name] = _floats(ine.find("origin").get("xyz"))
    return {"name": root.get("name"), "root": root_link, "joints": out_joints, "fixed": fixed,
            "geometry": geometry, "inertial": inertial}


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


def _seg_seg_distance(p1, q1, p2, q2):
    """Distance between two segments (closest-point iteration of Ericson, robust clamps)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0, 1) if denom > 1e-12 else 0.0
    t = np.clip((b * s + f) / e, 0, 1) if e > 1e-12 else 0.0
    s = np.clip((b * t - c) / a, 0, 1) if a > 1e-12 else 0.0
    return float(np.linalg.norm(p1 + d1 * s - p2 - d2 * t))


def _pair_touches(T, fits, x, y) -> bool:
    for a1, b1, r1 in fits[x].capsules:
        A1, B1 = T[x][:3, :3] @ a1 + T[x][:3, 3], T[x][:3, :3] @ b1 + T[x][:3, 3]
        for a2, b2, r2 in fits[y].capsules:
            A2, B2 = T[y][:3, :3] @ a2 + T[y][:3, 3], T[y][:3, :3] @ b2 + T[y][:3, 3]
            if _seg_seg_distance(A1, B1, A2, B2) < r1 + r2:
                return True
    return False


def find_excluded_pairs(robot, fits, home=None, samples=2000, threshold=0.95, seed=0):
    """Pairs never checked for self collision, as MoveIt's setup assistant chooses them.

    Returns (adjacent, always, default, rates): adjacent links (fixed joints merge links),
    pairs in contact in more than ``threshold`` of random samples, and pairs in contact at the
    default (home) configuration; ``rates`` maps each other pair to its contact rate.
    """
    bodies = list(fits)
    parent = {j["child"]: j["parent"] for j in robot["joints"]}
    parent.update({f["name"]: f["parent"] for f in robot["fixed"]})
    # Links rigidly attached (fixed joints) are merged for adjacency purposes.
    def rigid_root(l):
        while l in parent and any(f["name"] == l for f in robot["fixed"]):
            l = parent[l]
        return l

    def adjacent(x, y):
        rx, ry = rigid_root(x), rigid_root(y)
        return rx == ry or parent.get(rx) == ry or parent.get(ry) == rx

    pairs = [(x, y) for i, x in enumerate(bodies) for y in bodies[i + 1:]]
    excluded = [[x, y] for x, y in pairs if adjacent(x, y)]
    candidates = [(x, y) for x, y in pairs if not adjacent(x, y)]
    rng = np.random.default_rng(seed)
    lower = np.array([j["lower"] for j in robot["joints"]])
    upper = np.array([j["upper"] for j in robot["joints"]])
    default = []
    if home is not None:
        T = _frame_transforms(robot, home)
        default = [[x, y] for x, y in candidates if _pair_touches(T, fits, x, y)]
        candidates = [(x, y) for x, y in candidates if [x, y] not in default]
    hits = {p: 0 for p in candidates}
    for _ in range(samples):
        T = _frame_transforms(robot, rng.uniform(lower, upper))
        for x, y in candidates:
            hits[(x, y)] += _pair_touches(T, fits, x, y)
    always = [[x, y] for (x, y), h in hits.items() if h > threshold * samples]
    return excluded, always, default, {f"{x}/{y}": h / samples for (x, y), h in hits.items()}


# ----------------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------------

def fit_urdf(urdf: str, home, end_effector: str, reference_frames, ground_excluded,
             max_capsules: int = 3, samples: int = 2000, log=print):
    """Fit capsules to every link of ``urdf`` and return (config dict, {link: LinkFit})."""
    robot = read_urdf(urdf)
    fits = {}
    for name, pts in robot["geometry"].items():
        fits[name] = fit_link(name, pts, max_capsules=max_capsules)
        f = fits[name]
        log(f"  {name:16s} {len(f.capsules)} capsule(s)  hull {f.hull_volume * 1e6:9.1f} cm^3  "
            f"capsules {f.capsule_volume * 1e6:9.1f} cm^3  ratio {f.ratio:5.2f}  "
            f"max excess {f.max_excess * 1000:+.3f} mm")
    adjacent, always, default, _ = find_excluded_pairs(robot, fits, home=home, samples=samples)
    log(f"  excluded pairs: {len(adjacent)} adjacent, {len(always)} always in contact {always}, "
        f"{len(default)} in contact at home {default}")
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
            "excluded_pairs": adjacent + always + default,
            "excluded_reasons": {"adjacent": len(adjacent), "always": len(always), "default": len(default)},
            "ground_height": -0.01,
            "ground_excluded": list(ground_excluded),
        },
        "fit_report": {name: {"capsules": len(f.capsules), "hull_volume": round(f.hull_volume, 9),
                              "capsule_volume": round(f.capsule_volume, 9), "ratio": round(f.ratio, 3),
                              "max_excess_m": round(f.max_excess, 6)} for name, f in fits.items()},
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

    header = (f"# Robot model generated by `python -m armada.fit_capsules` from {source}.\n"
              "# Kinematics are copied from the URDF; capsules [a, b, radius] are in link frames.\n")
    with open(path + ".tmp", "w") as f:
        f.write(header)
        yaml.dump(mark(cfg), f, sort_keys=False, width=120)
    os.replace(path + ".tmp", path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m armada.fit_capsules", description=__doc__.split("\n\n")[0])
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
    p.add_argument("--samples", type=int, default=2000, help="random configurations for the pair search")
    a = p.parse_args(argv)
    if not os.path.exists(a.urdf):
        p.error(f"URDF not found: {a.urdf}")
    home = [float(v) for v in a.home.split(",")]
    print(f"fitting capsules to {a.urdf}")
    cfg, _ = fit_urdf(a.urdf, home, a.end_effector, a.reference_frames.split(","),
                      a.ground_excluded.split(","), a.max_capsules, a.samples)
    write_yaml(cfg, a.out, os.path.basename(a.urdf))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
