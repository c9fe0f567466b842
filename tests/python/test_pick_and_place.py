"""Bin pick-and-place on Bullet physics (issue 33): the shipped scene data, the physics arm
against the original's URDF, the planner's observations of it, a scripted grasp into the
tote, a seeded run end to end, and the command's errors."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pybullet")

import armada  # noqa: E402
from armada.pick_and_place import PickAndPlaceOptions, pick_and_place, run_one, summarize  # noqa: E402
from armada.pick_and_place import scene as S  # noqa: E402
from armada.pick_and_place.observe import TeamObserver  # noqa: E402

from conftest import SHARED  # noqa: E402

ASSETS = os.path.abspath(os.path.join(SHARED, "assets", "pick_and_place"))
ROOT = os.path.join(os.path.dirname(__file__), "..", "..")


@pytest.fixture
def assets():
    if not os.path.isdir(ASSETS):
        pytest.skip(f"pick-and-place assets not found at {ASSETS} (../shared/assets/pick_and_place beside the repository)")
    return ASSETS


def test_scene_data_holds_the_gripper_objects_tote_and_grasps():
    d = S.scene_data()
    revolute = {j["name"]: j["multiplier"] for j in d["gripper"]["joints"] if j["type"] == "revolute"}
    # The original's command for the six finger joints (the NOTICE's order and signs).
    assert revolute == {"finger_joint": 1.0, "left_inner_knuckle_joint": 1.0, "left_inner_finger_joint": -1.0,
                        "right_outer_knuckle_joint": 1.0, "right_inner_knuckle_joint": 1.0,
                        "right_inner_finger_joint": -1.0}
    assert S.object_names() == sorted(d["grasps"]) and len(S.object_names()) == 7
    for name in S.object_names():
        g = d["grasps"][name]
        assert len(g["grasp"]) == len(g["pre_grasp"]) >= 40
        # A pre-grasp backs off (about) 5 cm from its grasp, back along the approach (the
        # gripper frame's x).
        back = [(np.linalg.inv(S.pose_transform(a)) @ S.pose_transform(b))[:3, 3]
                for a, b in zip(g["grasp"], g["pre_grasp"])]
        assert np.median([b[0] for b in back]) == pytest.approx(-0.05, abs=2e-3)
        assert np.median([np.linalg.norm(b[1:]) for b in back]) < 5e-3
        assert 4 <= len(d["objects"][name]["hull"]) <= S.HULL_VERTICES
    tote = d["tote"]
    assert len(tote["parts"]) == 5 and 0.05 < tote["height"] < 0.2
    assert tote["footprint"]["lo"][0] < -0.3 and tote["footprint"]["hi"][1] > 0.3


def test_shipped_scene_is_what_the_fitter_computes(assets, tmp_path):
    out = tmp_path / "scene.json"
    subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "fit_pick_and_place.py"), "--assets", assets,
                    "--out", str(out)], check=True, capture_output=True)
    fitted = json.loads(out.read_text())
    assert fitted == S.scene_data()


def test_reduce_hull_keeps_the_extremes():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(500, 3))
    kept = S.reduce_hull(pts, 20)
    assert len(kept) == 20 and len(np.unique(kept, axis=0)) == 20
    # The farthest point from the centroid is always kept.
    far = pts[np.argmax(np.linalg.norm(pts - pts.mean(axis=0), axis=1))]
    assert any(np.allclose(k, far) for k in kept)
    assert len(S.reduce_hull(pts[:5], 20)) == 5


def test_physics_arm_and_gripper_frames_are_the_original_urdfs(assets):
    import pybullet as p
    from pybullet_utils import bullet_client
    pb = bullet_client.BulletClient(connection_mode=p.DIRECT)
    try:
        arm = S.add_arm(pb, S.link_shapes(pb), np.array([0, 0, 0, 0, 0, 0, 1.0]))
        ref = pb.loadURDF(os.path.join(assets, "ur5_robotiq", "ur5_robotiq.urdf"), useFixedBase=True)
        joint = {pb.getJointInfo(ref, j)[1].decode(): j for j in range(pb.getNumJoints(ref))}
        link = {pb.getJointInfo(ref, j)[12].decode(): j for j in range(pb.getNumJoints(ref))}
        names = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
                 "wrist_3_joint"]
        fingers = [j for j in S.scene_data()["gripper"]["joints"] if j["type"] == "revolute"]
        rng = np.random.default_rng(1)
        for _ in range(5):
            q, closure = rng.uniform(-3, 3, 6), rng.uniform(0, 0.7)
            for k in range(6):
                pb.resetJointState(arm.body, k, q[k])
                pb.resetJointState(ref, joint[names[k]], q[k])
            for j, m in zip(arm.finger_joints, arm.finger_multipliers):
                pb.resetJointState(arm.body, j, closure * m)
            for f in fingers:
                pb.resetJointState(ref, joint[f["name"]], closure * f["multiplier"])
            for name in ["robotiq_arg2f_base_link", "left_inner_finger_pad", "right_inner_finger_pad",
                         "right_outer_finger", "left_inner_knuckle"]:
                a = pb.getLinkState(arm.body, arm.links[name], computeForwardKinematics=True)
                b = pb.getLinkState(ref, link[name], computeForwardKinematics=True)
                assert np.allclose(a[4], b[4], atol=1e-6), name
                assert abs(abs(np.dot(a[5], b[5])) - 1) < 1e-6, name
                # The link's shape: its box agrees with the URDF mesh's to PyBullet's margin.
                assert np.allclose(pb.getAABB(arm.body, arm.links[name]), pb.getAABB(ref, link[name]), atol=3e-3)
    finally:
        pb.disconnect()


def test_observer_writes_the_envs_observations():
    tasks = armada.generate_tasks(1, arms=(4, 4), seed=5)
    task = tasks[0]
    env = armada.MultiArmEnv(tasks=tasks)
    obs, _ = env.reset(seed=0)
    observer = TeamObserver(task.base_poses)
    mine = observer.reset(np.asarray(task.start), np.asarray(task.target_poses))
    assert np.array_equal(mine["length"], obs["length"])
    assert np.abs(mine["sequence"] - obs["sequence"]).max() < 1e-6
    rng = np.random.default_rng(0)
    for _ in range(4):
        obs, *_ = env.step(rng.uniform(-0.2, 0.2, (4, 6)))
        q = np.stack([obs["sequence"][i, obs["length"][i] - 1, 6:12] for i in range(4)]).astype(float)
        mine = observer.observe(q, np.asarray(task.target_poses))
        assert np.abs(mine["sequence"] - obs["sequence"]).max() < 1e-5


def test_scripted_grasp_puts_the_object_in_the_tote():
    row = run_one(2, PickAndPlaceOptions(planner="joint", arms=(1,)))
    assert row["success"], row
    assert row["in_tote"] == [True] and row["phases"] == ["done"] * 4
    assert row["objects"][1] in S.object_names() and row["objects"][0] is None
    assert 2.0 < row["sim_seconds"] < 30.0


def test_a_seeded_run_ends_with_a_cause_and_reruns_the_same(tmp_path):
    options = PickAndPlaceOptions(planner_steps=30, objects=("cube", "sugar_box"))
    a = pick_and_place(1, seed=7, out=tmp_path / "a", options=options, progress=False)
    row = a["rows"][0]
    assert set(row["objects"]) <= {"cube", "sugar_box"} and row["steps"] > 0
    assert row["success"] == (row["cause"] == "")
    assert a["runs"] == 1 and sum(a["causes"].values()) == 1
    again = run_one(7, options)
    assert {k: again[k] for k in ("objects", "cause", "steps")} == {k: row[k] for k in ("objects", "cause", "steps")}
    # A rerun on the same directory keeps the row and runs nothing.
    kept = pick_and_place(1, seed=7, out=tmp_path / "a", options=options, progress=False)
    assert kept["rows"] == a["rows"]
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["runs"] == 1
    # The study prints the results page's table from the run's summary, and draws the scene.
    study = os.path.join(ROOT, "research", "pick_and_place.py")
    out = subprocess.run([sys.executable, study, "--table", str(tmp_path / "a"), "--picture", str(tmp_path / "s.png"),
                          "--seed", "7"], check=True, capture_output=True, text=True).stdout
    assert "| shipped (shipped spec, shield) | 1 |" in out
    assert (tmp_path / "s.png").stat().st_size > 10_000


def test_summary_counts_every_run_and_the_original_rule():
    rows = [{"success": True, "cause": "", "knocked": [], "hit_tote": False, "sim_seconds": 10, "wall_seconds": 2},
            {"success": False, "cause": "arm-arm", "knocked": [1], "hit_tote": False, "sim_seconds": 5,
             "wall_seconds": 1},
            {"success": False, "cause": "timeout: arm 0", "knocked": [], "hit_tote": False, "sim_seconds": 20,
             "wall_seconds": 3}]
    s = summarize(rows)
    assert s["success"] == pytest.approx(1 / 3)
    assert s["original_rule"] == {"runs": 2, "discarded": 1, "success": 0.5}
    assert s["causes"] == {"success": 1, "arm-arm": 1, "timeout": 1}
    assert s["sim_seconds"]["median"] == 10


def test_command_refuses_bad_input(capsys):
    from armada.cli import main
    assert main(["pick-and-place", "--runs", "0"]) == 2
    assert "runs must be at least 1" in capsys.readouterr().err
    assert main(["pick-and-place", "--runs", "1", "--objects", "anvil"]) == 2
    assert "unknown object 'anvil'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="arms must be"):
        PickAndPlaceOptions(arms=(5,))


@pytest.fixture
def tote_scene():
    """Run 4's scene with only arm 0 picking, its shield, the arms' scripts, arm 0's start q and
    ``inside``: arm 0's gripper straight down into the tote's floor near its corner."""
    from armada.pick_and_place.run import Run
    from armada.pick_and_place.script import ArmScript, solve_ik
    from armada.pick_and_place.shield import SceneShield
    run = Run(4, PickAndPlaceOptions(planner="joint", arms=(0,)))
    q = run.draw_start()
    run.place_objects()
    shield = SceneShield(run)
    try:
        scripts = [ArmScript(run, i, run.grasps[i]) for i in range(4)]
        down = S.transform([0.25, 0.25, 0.02], R=np.diag([1.0, -1.0, -1.0]) @ S.rpy_matrix([0, -np.pi / 2, 0]))
        inside = solve_ik(run.model, S.transform_pose(S.grasp_to_ee(down)), q[0], run.bases[0])
        assert inside is not None
        yield run, shield, scripts, q, inside
    finally:
        shield.close()
        run.close()


def test_shield_stops_moves_into_the_tote_and_lets_an_arm_back_away(tote_scene):
    run, shield, scripts, q, inside = tote_scene
    shield.sync(run, scripts, run.q())
    assert shield.clear(0, q[0], picking=0)
    assert shield.blocker(0, inside, picking=0) in ("tote", "floor")
    # From there, a step back toward the start is allowed (it does not bring the arm nearer).
    now = shield.gaps(0, inside, picking=0)
    assert shield.blocker(0, inside + 0.3 * (q[0] - inside), picking=0, now=now) is None
    # The filter stops (or scales) an action that drives the arm into the tote.
    action = np.zeros((4, 6))
    action[0] = (inside - q[0]) / 0.3
    out = shield.filter(run, scripts, q, action, [0])
    assert np.abs(out[0]).max() < np.abs(action[0]).max()
    assert np.array_equal(out[1:], action[1:])


def test_the_lookahead_finds_contacts_on_the_physics_and_puts_every_body_back(tote_scene):
    run, shield, scripts, q, inside = tote_scene
    # Put arm 0 at the last configuration on its way into the tote that the kinematic
    # checks clear, the others where they are.
    shield.sync(run, scripts, run.q())
    way = [q[0] + f * (inside - q[0]) for f in np.linspace(0.0, 1.0, 51)]
    near = way[max(k for k, c in enumerate(way) if shield.clear(0, c, picking=0))]
    assert not np.array_equal(near, inside)
    run.set_q(0, near)
    start_q = run.q()
    objects = {k: run.object_pose(k) for k in range(4) if run.objects[k] is not None}
    assert objects  # arm 0's object lies on the floor
    into = start_q.copy()
    into[0] = near + 5.0 * (inside - near)  # the joint target drives it on into the tote
    assert 0 in run.contacts_ahead(into)
    # Every body is put back: the joints and the objects as they were, and no event logged.
    np.testing.assert_allclose(run.q(), start_q, atol=1e-9)
    for k, pose in objects.items():
        np.testing.assert_allclose(run.object_pose(k), pose, atol=1e-9)
    assert run.events == [] and run.steps == 0
    # Holding still touches nothing.
    assert 0 not in run.contacts_ahead(start_q)
    # look_ahead scales the arm's action down until its rehearsed step touches nothing.
    actions = np.zeros((4, 6))
    actions[0] = into[0] - near
    targets = start_q.copy()
    targets[0] = into[0]
    shield.look_ahead(run, start_q, actions, targets, [0])
    assert np.abs(actions[0]).max() < np.abs(into[0] - near).max()
    np.testing.assert_allclose(targets[0], start_q[0] + actions[0])
    assert 0 not in run.contacts_ahead(targets) or not actions[0].any()
    assert shield.rehearsed >= 1


def test_planner_legs_are_valid_tasks_of_the_protocols_targets():
    from armada.pick_and_place.legs import planner_legs
    tasks = planner_legs(2, seed=300)
    assert len(tasks) == len(tasks.legs) >= 1 and set(tasks.legs) <= {"pre-grasp", "dump", "home"}
    model = armada.ArmModel.ur5()
    for k in range(len(tasks)):
        t = tasks[k]
        checker = armada.CollisionChecker(armada.Team(t.base_poses))
        assert not checker.in_collision(t.start) and not checker.in_collision(t.goal)
        for i in range(4):
            assert np.allclose(t.target_poses[i][:3], model.ee_pose(t.goal[i], t.base_poses[i])[:3])
    with pytest.raises(ValueError, match="count must be"):
        planner_legs(0)
    with pytest.raises(ValueError, match="unknown legs"):
        planner_legs(1, legs=("lunch",))
