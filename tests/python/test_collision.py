import numpy as np
import pytest

import armada


def team_of(*xy_yaw):
    poses = [[x, y, 0, 0, 0, np.sin(t / 2), np.cos(t / 2)] for x, y, t in xy_yaw]
    return armada.Team(np.array(poses, dtype=float))


@pytest.mark.parametrize("backend", armada.available_collision_backends())
def test_verdicts_shapes_and_distance(backend):
    model = armada.ArmModel.ur5()
    c = armada.CollisionChecker(team_of((0, 0, 0), (0.05, 0, 0.3)), backend)
    Q = np.stack([model.home, model.home])
    assert c.in_collision(Q) is True
    assert c.colliding_arms(Q).tolist() == [True, True]
    assert c.min_distance(Q) <= 0
    far = armada.CollisionChecker(team_of((0, 0, 0), (1.6, 0, 0)), backend)
    assert far.in_collision(Q) is False
    assert far.min_distance(Q) > 0
    batch = far.in_collision(np.stack([Q, Q, Q]))
    assert batch.shape == (3,) and batch.dtype == bool and not batch.any()


def test_arm_distance_leaves_out_self_pairs_and_the_ground():
    # A folded elbow is a self-collision: min_distance sees it, the arms' separation does not.
    model = armada.ArmModel.ur5()
    folded = model.home.copy()
    folded[2] = 3.1
    c = armada.CollisionChecker(team_of((0, 0, 0), (1.6, 0, 0)))
    Q = np.stack([folded, model.home])
    assert c.in_collision(Q) and c.min_distance(Q) <= 0
    assert c.arm_distance(Q) > 0.1
    one = armada.CollisionChecker(team_of((0, 0, 0)))
    assert one.arm_distance(model.home[None]) == np.inf
    with pytest.raises(ValueError):
        c.arm_distance(model.home[None])
    # Capped: the same distance where it is within the cap, something above the cap where not.
    d = c.arm_distance(Q)
    assert c.arm_distance_within(Q, d + 0.01) == d
    assert c.arm_distance_within(Q, d - 0.05) > d - 0.05
    with pytest.raises(ValueError, match="nan"):
        c.arm_distance_within(Q, float("nan"))


def test_backends_agree_on_random_configurations():
    # Two collision models: the exact geometry (native, exact) and the capsules (capsules, fcl,
    # bullet). Backends of one model give the same verdicts; the capsules are conservative.
    rng = np.random.default_rng(3)
    team = armada.Team(armada.random_layout(2, rng))
    model = team.model
    Q = rng.uniform(model.lower, model.upper, size=(300, 2, 6))
    Q[:, :, 1:] = model.home[1:] + rng.uniform(-1.0, 1.0, size=(300, 2, 5))
    by_model = {}
    for b in armada.available_collision_backends():
        c = armada.CollisionChecker(team, b)
        by_model.setdefault("exact" if b in ("native", "exact") else "capsules", []).append((c, c.in_collision(Q)))
    for model_name, checkers in by_model.items():
        for _, v in checkers[1:]:
            np.testing.assert_array_equal(v, checkers[0][1], err_msg=model_name)
        c, v = checkers[0]
        assert 0 < v.sum() < len(Q), "the sample should mix free and colliding configurations"
        d = np.array([c.min_distance(q) for q in Q])
        np.testing.assert_array_equal(d <= 0, v)
    exact, capsules = by_model["exact"][0][1], by_model["capsules"][0][1]
    # Conservative except for the pairs the capsule model alone skips (base_link/upper_arm_link).
    assert (capsules | ~exact).mean() > 0.97 and capsules.sum() >= exact.sum()


@pytest.mark.parametrize("arms", [1, 2, 3, 5])
def test_a_batch_gives_the_verdicts_of_one_by_one(arms):
    # (B, n, 6) is one C++ call that fills the native backend's SIMD lanes with several
    # configurations; each verdict must be the single query's, partial last batches included.
    rng = np.random.default_rng(10 + arms)
    team = armada.Team(armada.random_layout(arms, rng))
    model = team.model
    # Small and large moves from home, so that every team size mixes free and colliding ones.
    Q = model.home + rng.uniform(-1.0, 1.0, size=(203, arms, 6)) * rng.choice([0.2, 1.5], size=(203, 1, 1))
    for backend in ("native", "capsules"):
        batched, single = armada.CollisionChecker(team, backend), armada.CollisionChecker(team, backend)
        v = batched.in_collision(Q)
        expected = np.array([single.in_collision(q) for q in Q])
        np.testing.assert_array_equal(v, expected, err_msg=backend)
        assert 0 < expected.sum() < len(Q)
        assert batched.checks == len(Q)
        # An empty batch is a batch: an empty (0,) array, not a verdict read from no data (the
        # ASan build of the extension found that read; a bare bool broadcasts to an empty array,
        # so the shape is asserted on its own).
        empty = batched.in_collision(Q[:0])
        assert isinstance(empty, np.ndarray) and empty.shape == (0,) and empty.dtype == bool


def test_motion_in_collision():
    model = armada.ArmModel.ur5()
    c = armada.CollisionChecker(team_of((0, 0, 0), (1.2, 0, np.pi)))
    q = model.home.copy()
    q[1], q[2] = -1.0, 0.5
    a, b = q.copy(), q.copy()
    a[0], b[0] = -0.8, 0.8
    Qa, Qb = np.stack([a, a]), np.stack([b, b])
    assert not c.in_collision(Qa) and not c.in_collision(Qb)
    assert c.motion_in_collision(Qa, Qb) is True
    assert c.motion_in_collision(Qa, Qa, resolution=0.05) is False


def test_bad_input_raises_clear_errors():
    team = team_of((0, 0, 0), (1, 0, 0))
    c = armada.CollisionChecker(team)
    with pytest.raises(ValueError, match=r"\(2, 6\) or \(B, 2, 6\)"):
        c.in_collision(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="finite"):
        c.in_collision(np.full((2, 6), np.nan))
    with pytest.raises(ValueError, match="unknown collision backend 'ode'"):
        armada.CollisionChecker(team, "ode")
    with pytest.raises(ValueError, match="unit quaternion"):
        armada.Team(np.array([[0, 0, 0, 0, 0, 0, 3.0]]))
    with pytest.raises(ValueError, match=r"\(n, 7\)"):
        armada.Team(np.zeros((2, 6)))
    with pytest.raises(ValueError, match="at least 1 arm"):
        armada.Team(np.zeros((0, 7)))
    with pytest.raises(ValueError, match="resolution"):
        c.motion_in_collision(np.zeros((2, 6)), np.zeros((2, 6)), resolution=0.0)


def test_moving_arm_collisions_are_colliding_arms_verdicts_for_the_last_arm():
    rng = np.random.default_rng(5)
    model = armada.ArmModel.ur5()
    poses = np.array([[0.55 * i, 0.2 * (i % 2), 0, 0, 0, 0, 1] for i in range(3)], float)
    checker = armada.CollisionChecker(armada.Team(poses), clearance=0.02)
    Q = model.home + rng.uniform(-1.2, 1.2, (3, 6))
    samples = model.home + rng.uniform(-1.2, 1.2, (17, 6))
    out = checker.moving_arm_collisions(Q, samples)
    expected = []
    for s in samples:
        q = Q.copy()
        q[-1] = s
        expected.append(checker.colliding_arms(q)[-1])
    assert out.tolist() == expected and 0 < sum(expected) < len(expected)
    with pytest.raises(ValueError, match="samples"):
        checker.moving_arm_collisions(Q, samples[:, :5])
    with pytest.raises(ValueError, match="finite"):
        checker.moving_arm_collisions(Q, np.full((2, 6), np.nan))
