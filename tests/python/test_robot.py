import numpy as np
import pytest

import armada


@pytest.fixture
def model():
    return armada.ArmModel.ur5()


def test_contract_attributes(model):
    assert model.dof == 6
    np.testing.assert_allclose(model.home, [-np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0], atol=1e-9)
    np.testing.assert_allclose(model.upper, [6.28318530718, 6.28318530718, 3.14159265359] + [6.28318530718] * 3)
    np.testing.assert_allclose(model.lower, -model.upper)
    np.testing.assert_allclose(model.velocity_limits, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])


def test_ee_pose_at_zero_matches_urdf_by_hand(model):
    pose = model.ee_pose(np.zeros(6))
    assert pose.shape == (7,)
    np.testing.assert_allclose(pose[:3], [0.81725, 0.23915, -0.005491], atol=1e-9)
    assert abs(np.linalg.norm(pose[3:]) - 1) < 1e-12


def test_batched_shapes_and_base_pose(model):
    q = np.random.default_rng(0).uniform(-3, 3, size=(5, 6))
    assert model.ee_pose(q).shape == (5, 7)
    assert model.link_positions(q).shape == (5, 10, 3)
    assert model.link_positions(q[0]).shape == (10, 3)
    assert model.capsules(q).shape == (5, model.num_capsules, 7)
    base = np.array([1.0, 2.0, 0.0, 0, 0, 1, 0])  # yaw pi: (x, y) -> (-x, -y), then translate
    p0, p1 = model.ee_pose(q[0]), model.ee_pose(q[0], base)
    np.testing.assert_allclose(p1[:3], [1 - p0[0], 2 - p0[1], p0[2]], atol=1e-12)


def test_link_positions_are_the_reference_points(model):
    lp = model.link_positions(np.zeros(6))
    np.testing.assert_allclose(lp[0], 0, atol=1e-12)                       # base_link
    np.testing.assert_allclose(lp[1], [0, 0, 0.089159], atol=1e-12)        # shoulder
    np.testing.assert_allclose(lp[2], [0.28, 0.13585, 0.089159], atol=1e-9)  # upper arm + 0.28 z
    np.testing.assert_allclose(lp[7], model.ee_pose(np.zeros(6))[:3], atol=1e-12)
    np.testing.assert_allclose(lp[8], model.frame_pose("tool0", np.zeros(6))[:3], atol=1e-12)
    np.testing.assert_allclose(lp[9], 0, atol=1e-12)                       # base


def test_ik_round_trip(model):
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = model.home + rng.uniform(-0.4, 0.4, 6)
        target = model.ee_pose(q)
        r = model.ik(target, seed=model.home)
        assert r.success, r
        got = model.ee_pose(r.q)
        assert np.linalg.norm(got[:3] - target[:3]) < 1e-4
        assert np.all(r.q >= model.lower) and np.all(r.q <= model.upper)


def test_jacobian_matches_finite_differences(model):
    q = np.array([0.3, -1.0, 1.2, -0.5, 0.7, 0.1])
    J = model.jacobian(q)
    h = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        v = (model.ee_pose(q + dq)[:3] - model.ee_pose(q)[:3]) / h
        np.testing.assert_allclose(v, J[:3, j], atol=1e-5)


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((2, 7)), np.full(6, np.nan), "abc"])
def test_bad_q_raises_value_error(model, bad):
    with pytest.raises(ValueError, match="q"):
        model.ee_pose(bad)


def test_bad_base_pose_raises(model):
    with pytest.raises(ValueError, match="unit quaternion"):
        model.ee_pose(np.zeros(6), np.array([0, 0, 0, 0, 0, 0, 2.0]))
    with pytest.raises(ValueError, match=r"\(7,\)"):
        model.ee_pose(np.zeros(6), np.zeros(3))


@pytest.mark.parametrize("bad", ["abc", [[1, 2], [3]], {"q": 1}])
def test_within_limits_of_something_that_is_not_an_array_raises(model, bad):
    # It crashed the process (found by the arm_model fuzz target).
    with pytest.raises(TypeError, match="q"):
        model.within_limits(bad)
    assert model.within_limits(model.home) and not model.within_limits(np.full(6, np.nan))
    with pytest.raises(ValueError, match=r"\(6,\)"):
        model.within_limits(np.zeros(5))
