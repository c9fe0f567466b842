"""The exact backend reproduces the original's collision geometry: PyBullet on the URDF (the
meshes' convex hulls with its 1 mm margin, the ee_link box, the 21 non-adjacent self pairs, the
plane at z = -0.01, other arms), and the default native backend gives the same verdicts."""
import numpy as np
import pytest

import armada

pybullet = pytest.importorskip("pybullet", reason="pybullet (PyPI) is the reference for the original's geometry")

LINKS = 8  # PyBullet link indices 0 (base_link) .. 7 (ee_link)


class PyBulletTeam:
    """The original's collision queries: one URDF per arm, self pairs that are not parent and
    child, the plane 1 cm below the bases."""

    def __init__(self, urdf, base_poses):
        self.client = pybullet.connect(pybullet.DIRECT)
        self.arms = [pybullet.loadURDF(urdf, basePosition=p[:3], baseOrientation=p[3:], useFixedBase=True,
                                       flags=pybullet.URDF_USE_SELF_COLLISION, physicsClientId=self.client)
                     for p in base_poses]
        plane = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=self.client)
        self.plane = pybullet.createMultiBody(0, plane, basePosition=[0, 0, -0.01], physicsClientId=self.client)
        self.self_pairs = [(a, b) for a in range(LINKS) for b in range(a + 2, LINKS)]

    def close(self):
        pybullet.disconnect(self.client)

    def _closest(self, body_a, body_b, **links):
        pts = pybullet.getClosestPoints(body_a, body_b, 2.0, physicsClientId=self.client, **links)
        return min((p[8] for p in pts), default=np.inf)

    def min_distance(self, Q):
        for arm, q in zip(self.arms, Q):
            for j in range(6):
                pybullet.resetJointState(arm, j + 1, q[j], physicsClientId=self.client)
        best = np.inf
        for i, arm in enumerate(self.arms):
            for a, b in self.self_pairs:
                best = min(best, self._closest(arm, arm, linkIndexA=a, linkIndexB=b))
            for link in range(2, LINKS):  # base_link and shoulder_link cannot reach the plane
                best = min(best, self._closest(arm, self.plane, linkIndexA=link))
            for other in self.arms[i + 1:]:
                best = min(best, self._closest(arm, other))
        return best


def test_the_model_checks_the_originals_21_self_pairs():
    model = armada.ArmModel.ur5()
    assert len(model.self_collision_pairs) == 21
    assert ("wrist_2_link", "ee_link") in model.self_collision_pairs
    assert ("base_link", "upper_arm_link") in model.self_collision_pairs


@pytest.mark.parametrize("arms", [1, 2])
def test_exact_distances_and_verdicts_match_pybullet(ur5_urdf, arms):
    rng = np.random.default_rng(arms)
    model = armada.ArmModel.ur5()
    poses = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [0.55, 0.25, 0.0, 0.0, 0.0, 0.9238795, 0.3826834]][:arms]
    team = armada.Team(np.array(poses))
    exact = armada.CollisionChecker(team, backend="exact")
    native = armada.CollisionChecker(team, backend="native")
    reference = PyBulletTeam(ur5_urdf, poses)
    try:
        errors, free, colliding = [], 0, 0
        for _ in range(150 if arms == 1 else 80):
            Q = rng.uniform(model.lower, model.upper, size=(arms, 6))
            if arms == 2:
                Q[:, 1:] = model.home[1:] + rng.uniform(-1.2, 1.2, size=(arms, 5))  # arms that meet
            d_ref, d = reference.min_distance(Q), exact.min_distance(Q)
            if d_ref > 1.5:
                continue
            errors.append(abs(d - d_ref))
            if abs(d_ref) > 1e-3:
                assert exact.in_collision(Q) == (d_ref <= 0), (Q, d, d_ref)
                assert native.in_collision(Q) == (d_ref <= 0), (Q, d, d_ref)
            free += d_ref > 0
            colliding += d_ref <= 0
        print(f"{arms} arm(s): {len(errors)} configurations ({free} free, {colliding} colliding), "
              f"max |exact - pybullet| = {max(errors) * 1000:.3f} mm")
        assert max(errors) <= 1e-3
        assert free >= 10 and colliding >= 10
    finally:
        reference.close()


def test_unknown_backend_lists_the_exact_ones():
    team = armada.Team(np.array([[0, 0, 0, 0, 0, 0, 1.0]]))
    with pytest.raises(ValueError, match="capsules"):
        armada.CollisionChecker(team, backend="hulls")
    assert {"native", "capsules", "exact"} <= set(armada.available_collision_backends())
