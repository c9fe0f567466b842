"""armada._learn (libtorch): the actor network agrees with the Eigen forward pass, and importing
armada never loads libtorch."""

import subprocess
import sys

import numpy as np
import pytest

import armada

learn = pytest.importorskip("armada._learn", reason="armada._learn not built (libtorch-dev not installed)")


def test_importing_armada_does_not_load_libtorch():
    code = ("import armada, armada.envs; env = armada.VecEnv(arms=2); env.reset(seed=0); "
            "maps = open('/proc/self/maps').read(); print('libtorch' in maps or 'libc10' in maps)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"


@pytest.mark.parametrize("hidden,features", [(64, []), (256, []), (64, ["relative_target", "joint_sincos"])])
def test_eigen_forward_agrees_with_libtorch_to_1e5(hidden, features):
    policy = armada.Policy.random(hidden=hidden, seed=hidden, features=features)
    assert policy.features == features and policy.input_size == 107 + 6 * len(features) + 6 * ("joint_sincos" in features)
    actor = learn.TorchActor(policy.arrays())
    env = armada.VecEnv(num_envs=4, tasks=armada.generate_tasks(8, arms=(1, 4), seed=1))
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.random.default_rng(1).uniform(-0.3, 0.3, env.action_space.shape))
    seq, length = obs["sequence"].reshape(-1, 4, 107), obs["length"].reshape(-1)
    keep = length > 0
    eigen = policy.forward(seq[keep], length[keep])
    torch_out = actor.forward(seq[keep], length[keep])
    assert np.abs(eigen - torch_out).max() < 1e-5


def test_torch_actor_rejects_bad_input():
    actor = learn.TorchActor(armada.Policy.random(hidden=16, seed=0).arrays())
    with pytest.raises(ValueError):
        actor.forward(np.zeros((2, 3, 107), np.float32), np.array([0, 1], np.int32))
    bad = armada.Policy.random(hidden=16, seed=0).arrays()
    bad["mlp.0.weight"] = bad["mlp.0.weight"][:, :5]
    with pytest.raises(ValueError):
        learn.TorchActor(bad)


def test_input_features_survive_files_and_arrays(tmp_path):
    policy = armada.Policy.random(hidden=16, seed=2, features=["relative_target"])
    policy.save(str(tmp_path / "p.armadapl"))
    back = armada.Policy.load(str(tmp_path / "p.armadapl"))
    assert back.features == ["relative_target"] and back.input_size == 113
    obs = np.random.default_rng(0).normal(size=(3, 2, 107)).astype(np.float32)
    length = np.array([2, 1, 2], np.int32)
    np.testing.assert_array_equal(back.forward(obs, length), policy.forward(obs, length))
    np.testing.assert_allclose(learn.TorchActor(back.arrays()).forward(obs, length), policy.forward(obs, length),
                               atol=1e-5)
    with pytest.raises(ValueError, match="relative_target"):
        armada.Policy.random(hidden=16, features=["relative_goal"])
    with pytest.raises(ValueError, match="107"):
        policy.forward(np.zeros((3, 2, 113), np.float32), length)  # elements are 107 floats, features or not
