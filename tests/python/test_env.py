"""The multi-arm env through its Python front ends: VecEnv, armada/MultiArm-v0, PettingZoo."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import armada


def _quat_angle(a, b):
    return 2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0, 1))


@pytest.fixture(scope="module")
def tasks():
    return armada.generate_tasks(24, arms=(1, 4), seed=5)


def rollout(env, steps, seed, action_seed=1):
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs["sequence"].copy()]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
        out += [obs["sequence"].copy(), r.copy(), term.copy(), info["task_index"].copy()]
    return out


def test_vecenv_shapes_dtypes_and_spaces(tasks):
    env = armada.VecEnv(num_envs=5, tasks=tasks)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, info = env.reset(seed=0)
    assert obs["sequence"].shape == (5, 4, 4, 107) and obs["sequence"].dtype == np.float32
    assert obs["length"].shape == (5, 4) and obs["length"].dtype == np.int32
    assert env.observation_space.contains(obs)
    n = info["num_arms"]
    for e in range(5):
        assert (obs["length"][e, :n[e]] >= 1).all() and (obs["length"][e, n[e]:] == 0).all()
        assert not obs["sequence"][e, n[e]:].any()
    obs, rewards, term, trunc, info = env.step(env.action_space.sample())
    assert rewards.shape == (5,) and term.dtype == bool and trunc.dtype == bool
    for key in ("collided", "reached", "position_error", "orientation_error", "arm_rewards"):
        assert info[key].shape == (5, 4)
    assert info["success"].shape == (5,)


def test_outputs_give_every_step_buffer_in_one_call_as_copies_or_views(tasks):
    env = armada.VecEnv(num_envs=3, tasks=tasks)
    env.reset(seed=0)
    rng = np.random.default_rng(2)
    env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
    names = ("observations", "lengths", "num_arms", "rewards", "terminated", "truncated", "success", "collided",
             "reached", "position_error", "orientation_error", "episode_steps", "task_keys")
    copies, views = env.core.outputs(), env.core.outputs(copy=False)
    assert sorted(copies) == sorted(names) == sorted(views)
    for name in names:
        buffer = getattr(env.core, name)
        assert copies[name].dtype == buffer.dtype and copies[name].shape == buffer.shape, name
        np.testing.assert_array_equal(copies[name], buffer)
        assert not np.shares_memory(copies[name], buffer) and np.shares_memory(views[name], buffer), name
    before = {k: v.copy() for k, v in copies.items()}
    env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
    assert all(np.array_equal(copies[k], before[k]) for k in names)  # copies keep the old step
    assert not np.array_equal(views["observations"], before["observations"])  # views follow the buffers
    # VecEnv's step returns the same figures, as copies by default and as views with copy=False.
    for copy in (True, False):
        env = armada.VecEnv(num_envs=3, tasks=tasks, copy=copy)
        env.reset(seed=0)
        obs, rewards, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        assert np.shares_memory(obs["sequence"], env.core.observations) == (not copy)
        assert not np.shares_memory(term, env.core.terminated)  # done flags are always copies
        np.testing.assert_array_equal(info["arm_rewards"], env.core.rewards)
        np.testing.assert_array_equal(rewards, env.core.rewards.sum(axis=1) / np.maximum(env.core.num_arms, 1))
        np.testing.assert_array_equal(info["arm_mask"], env.core.lengths > 0)


def test_same_seed_reproduces_a_trajectory_bit_for_bit(tasks):
    a = rollout(armada.VecEnv(num_envs=4, tasks=tasks, threads=1), 30, seed=7)
    b = rollout(armada.VecEnv(num_envs=4, tasks=tasks, threads=2), 30, seed=7)
    c = rollout(armada.VecEnv(num_envs=4, tasks=tasks, threads=1), 30, seed=8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_flags_agree_with_the_checker_and_the_kinematics(tasks):
    env = armada.VecEnv(num_envs=6, tasks=tasks, threads=2)
    model = armada.ArmModel.ur5()
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    collisions = reached = 0
    for _ in range(40):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        st = env.state
        for e in range(env.num_envs):
            n = st["num_arms"][e]
            bases, q = st["base_poses"][e, :n], st["joint_positions"][e, :n]
            checker = armada.CollisionChecker(armada.Team(bases))
            np.testing.assert_array_equal(info["collided"][e, :n], checker.colliding_arms(q))
            ee = np.stack([model.ee_pose(q[i], bases[i]) for i in range(n)])
            targets = st["target_poses"][e, :n]
            pe = np.linalg.norm(ee[:, :3] - targets[:, :3], axis=1)
            oe = _quat_angle(ee[:, 3:], targets[:, 3:])
            np.testing.assert_allclose(info["position_error"][e, :n], pe, atol=1e-12)
            np.testing.assert_allclose(info["orientation_error"][e, :n], oe, atol=1e-6)
            np.testing.assert_array_equal(info["reached"][e, :n], (pe < 0.02) & (oe < 0.1))
            collisions += info["collided"][e, :n].sum()
            reached += info["reached"][e, :n].sum()
    assert collisions > 0  # the comparison is not vacuous


def test_next_step_autoreset():
    # Start == goal: every episode succeeds at its first step; the next step resets.
    ts = armada.generate_tasks(3, arms=2, seed=2)
    ts.start[:] = ts.goal
    env = armada.VecEnv(num_envs=3, tasks=ts, task_order="sequential")
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    _, r, term, trunc, info = env.step(zero)
    assert term.all() and info["success"].all() and (r > 1.0).all()
    _, r, term, trunc, info = env.step(zero)
    assert not term.any() and not trunc.any() and (r == 0).all() and (info["episode_steps"] == 0).all()


def test_the_own_element_matches_the_arm_model():
    env = armada.VecEnv(num_envs=2, arms=3)
    obs, info = env.reset(seed=4)
    obs, *_ = env.step(np.full(env.action_space.shape, 0.2))
    model = armada.ArmModel.ur5()
    st = env.state
    for e in range(2):
        for a in range(3):
            own = obs["sequence"][e, a, obs["length"][e, a] - 1]
            q = st["joint_positions"][e, a]
            np.testing.assert_allclose(own[6:12], q, atol=1e-6)
            np.testing.assert_allclose(own[100:107], [0, 0, 0, 0, 0, 0, 1], atol=1e-6)
            ee = model.ee_pose(q)  # identity base: the arm's own frame
            np.testing.assert_allclose(own[19:22], ee[:3], atol=1e-5)
            assert _quat_angle(own[22:26], ee[3:]) < 1e-3
            np.testing.assert_allclose(own[70:100].reshape(10, 3), model.link_positions(q), atol=1e-5)


def test_gymnasium_env_passes_check_env_and_make_vec():
    env = gym.make("armada/MultiArm-v0", num_arms=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no checker warnings either
        check_env(env.unwrapped)
    assert env.action_space.shape == (18,)
    vec = gym.make_vec("armada/MultiArm-v0", num_envs=3, vectorization_mode="vector_entry_point", num_arms=2)
    assert isinstance(vec, armada.VecEnv) and vec.action_space.shape == (3, 2, 6)
    obs, _ = vec.reset(seed=0)
    assert vec.observation_space.contains(obs)


def test_gymnasium_env_episode_and_errors():
    env = armada.MultiArmEnv(num_arms=2, config={"max_steps": 3})
    env.reset(seed=0)
    done = False
    for _ in range(3):
        _, reward, term, trunc, info = env.step(np.zeros(12))
        assert isinstance(reward, float)
        done = term or trunc
        if done:
            break
    assert done
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))


def test_pettingzoo_parallel_api_and_seed_tests():
    from pettingzoo.test import parallel_api_test, parallel_seed_test
    parallel_api_test(armada.parallel_env(num_arms=3), num_cycles=100)
    parallel_seed_test(lambda: armada.parallel_env(num_arms=2))
    env = armada.parallel_env(num_arms=2)
    obs, infos = env.reset(seed=3)
    assert env.agents == ["arm_0", "arm_1"] and obs["arm_0"]["sequence"].shape == (2, 107)
    assert set(infos["arm_1"]) == {"collided", "reached", "position_error", "orientation_error", "success"}


def test_bad_input_raises_value_errors(tasks):
    env = armada.VecEnv(num_envs=2, tasks=tasks)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(2, 4, 6\)"):
        env.step(np.zeros((2, 3, 6)))
    bad = np.zeros((2, 4, 6))
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        env.step(bad)
    with pytest.raises(TypeError, match="complex"):  # a cast would drop the imaginary part
        env.step(np.zeros((2, 4, 6)) + 1j)
    with pytest.raises(TypeError, match="numbers"):
        env.step(np.full((2, 4, 6), "a"))
    with pytest.raises(ValueError, match="unknown key 'kpp'"):
        armada.VecEnv(config={"kpp": 1})
    with pytest.raises(ValueError, match="num_envs"):
        armada.VecEnv(num_envs=0)
    with pytest.raises(ValueError, match="task_order"):
        armada.VecEnv(task_order="shuffled")
    with pytest.raises(FileNotFoundError):
        armada.VecEnv(config="no-such-preset")
    with pytest.raises(ValueError, match="max_arms"):
        armada.VecEnv(tasks=tasks, max_arms=2)
    with pytest.raises(RuntimeError, match="reset"):
        armada.VecEnv().step(np.zeros((1, 4, 6)))


def test_config_presets_and_curriculum():
    assert armada.load_env_config("default").to_yaml() == armada.EnvConfig().to_yaml()
    cur = armada.load_env_config("curriculum")
    assert cur.curriculum.enabled and len(cur.curriculum.levels) == 22
    env = armada.VecEnv(num_envs=2, config="curriculum", arms=1)
    env.reset(seed=0)
    assert env.curriculum_level == 0 and env.core.position_tolerance == pytest.approx(0.10)
    assert armada.VecEnv(arms=1).curriculum_level is None


def test_dynamic_targets_move():
    env = armada.VecEnv(num_envs=2, arms=2, mode="dynamic")
    env.reset(seed=2)
    before = env.state["target_poses"]
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape))
    after = env.state["target_poses"]
    running = env.core.episode_steps == 5
    assert running.any()
    assert (np.linalg.norm(after[running, :, :3] - before[running, :, :3], axis=-1) > 1e-4).any()


def test_jacobian_baseline_reaches_most_single_arm_targets():
    ts = armada.generate_tasks(40, arms=1, seed=11)
    res = armada.run_episodes(armada.JacobianBaseline(), ts, num_envs=8)
    assert res["success"].shape == (40,)
    assert res["success_rate"] >= 0.5, res["success_rate"]  # the misses are mostly ground contacts
    assert not (res["success"] & res["collided"]).any()
    assert (res["success"] | res["collided"] | res["truncated"]).all()
    # The env's collision queries: at least one per substep of every step, and only a share of
    # them need an exact polytope test (the capsules and the joint-space bounds settle the rest).
    q = res["collision_queries"]
    assert q["checks"] >= res["steps"].sum()
    assert 0 < q["exact"] < 0.6 * q["checks"], q
    assert q["gjk"] <= q["exact"]


def test_jacobian_baseline_ignores_neighbours():
    env = armada.VecEnv(num_envs=1, arms=3)
    obs, _ = env.reset(seed=1)
    base = armada.JacobianBaseline()
    actions = base.act(obs)
    alone = {"sequence": obs["sequence"].copy(), "length": obs["length"].copy()}
    # Zero every neighbour element and move each own element to the front: same actions.
    for a in range(3):
        n = alone["length"][0, a]
        own = alone["sequence"][0, a, n - 1].copy()
        alone["sequence"][0, a] = 0
        alone["sequence"][0, a, 0] = own
        alone["length"][0, a] = 1
    np.testing.assert_allclose(base.act(alone), actions, atol=1e-12)
