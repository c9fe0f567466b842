"""The committed UR5 capsule model is conservative against the meshes, and the tool works."""
import os

import numpy as np
import yaml

from loader import load

fc = load("scripts/fit_capsules.py")  # a development tool, not part of the package

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")


def committed():
    with open(os.path.join(ROOT, "configs", "robot", "ur5.yaml")) as f:
        return yaml.safe_load(f)


def test_committed_capsules_contain_every_mesh_point_within_2mm(ur5_urdf):
    robot = fc.read_urdf(ur5_urdf)
    caps = committed()["collision"]["capsules"]
    for link, pts in robot["geometry"].items():
        mine = [(np.array(c["a"]), np.array(c["b"]), c["radius"]) for c in caps if c["link"] == link]
        assert mine, f"no capsule for {link}"
        excess = np.min([fc.segment_distance(pts, a, b) - r for a, b, r in mine], axis=0)
        assert excess.max() <= 0.002, f"{link}: a surface point lies {excess.max() * 1000:.2f} mm outside"


def test_committed_capsules_contain_the_inflated_polytopes():
    # Dense points on every polytope's surface, pushed out by its margin, lie inside the
    # capsules: they are a conservative broad phase of the exact geometry.
    col = committed()["collision"]
    for poly in col["convex"]:
        v, t = np.array(poly["vertices"]), np.array(poly["triangles"])
        pts = fc.surface_points(v[t], spacing=0.002)
        mine = [(np.array(c["a"]), np.array(c["b"]), c["radius"]) for c in col["capsules"] if c["link"] == poly["link"]]
        excess = np.min([fc.segment_distance(pts, a, b) - r for a, b, r in mine], axis=0) + poly["margin"]
        assert excess.max() <= 0.0, f"{poly['link']}: {excess.max() * 1000:.3f} mm outside"


def test_slab_vertices_span_the_cut_polytope():
    # A unit cube cut at x = 0.25: the points are its 4 corners at x = 0 and the crossings of
    # the plane by its (triangulated) edges, and their hull is the slab [0, 0.25] x [0, 1]^2.
    from scipy.spatial import ConvexHull
    corners = fc.box_corners([1, 1, 1], [0.5, 0.5, 0.5], [0, 0, 0])
    verts, tris = fc.convex_polytope(corners)
    slab = fc.slab_vertices(verts, fc.polytope_edges(tris), np.array([1.0, 0, 0]), 0.0, 0.25)
    np.testing.assert_allclose(np.sort(np.unique(np.round(slab[:, 0], 12))), [0.0, 0.25])
    assert abs(ConvexHull(slab).volume - 0.25) < 1e-12


def test_ur5_pairs_follow_the_original():
    robot_cfg = committed()["collision"]
    assert len(robot_cfg["excluded_pairs"]) == 7  # parent and child only
    assert robot_cfg["never_in_contact"] == [["wrist_2_link", "ee_link"]]
    assert robot_cfg["capsule_excluded_pairs"] == [["base_link", "upper_arm_link"]]


def test_ee_box_corners_are_inside():
    caps = [c for c in committed()["collision"]["capsules"] if c["link"] == "ee_link"]
    corners = fc.box_corners([0.14, 0.12, 0.08], [0.02, 0, 0], [0, 0, 0])
    excess = np.min([fc.segment_distance(corners, np.array(c["a"]), np.array(c["b"])) - c["radius"]
                     for c in caps], axis=0)
    assert excess.max() <= 0.002


def test_report_lists_volume_ratio_per_link():
    report = committed()["fit_report"]
    for link, r in report.items():
        assert r["ratio"] == round(r["capsule_volume"] / r["hull_volume"], 3)
        # The flat base is covered by 3 capsules only (every base capsule adds self pairs).
        assert r["ratio"] < (4.5 if link == "base_link" else 3.0), link


def test_fit_one_box_is_tight_and_conservative():
    pts = fc.box_corners([0.4, 0.1, 0.1], [0, 0, 0], [0, 0, 0])
    fit = fc.fit_link("box", pts, max_capsules=1)
    assert fit.max_excess <= 1e-9
    assert fit.ratio < 2.5


def test_stl_reader_rejects_garbage(tmp_path):
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"not an stl at all" * 10)
    import pytest
    with pytest.raises(ValueError):
        fc.load_stl(str(bad))
