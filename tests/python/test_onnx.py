"""ONNX export (issue 35, item 2): the exported graph, run by ONNX Runtime, acts as Policy.act
does (sampling off) to 1e-5 on real 1-10-arm observations, for the shipped mixture policy and
for a single-Gaussian policy with both input features."""

import subprocess
import sys

import numpy as np
import pytest

import armada
from armada.onnx_export import OnnxPolicy, agreement, export_onnx

pytest.importorskip("onnx", reason="the onnx package (pip install '.[onnx]') is not installed")
pytest.importorskip("onnxruntime", reason="onnxruntime (pip install '.[onnx]') is not installed")


def _observations(arms, envs=3, steps=4, seed=0):
    """Observations of a few steps of envs of ``arms`` arms (an int or a (lo, hi) range), driven by
    random actions so that the arms move."""
    env = armada.VecEnv(num_envs=envs, arms=arms, threads=1)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        out.append({k: np.array(v) for k, v in obs.items()})
        obs, *_ = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
    return out


def test_the_shipped_policy_exported_acts_as_policy_act_on_1_to_10_arms(tmp_path):
    policy = armada.pretrained_policy()
    policy.set_sampling(0.0, 0)
    path = export_onnx(policy, tmp_path / "ur5.onnx")
    runner = OnnxPolicy(path)
    for n in range(1, 11):
        for obs in _observations(n, seed=n):
            expected = policy.act(obs)
            got = runner.act(obs)
            assert got.shape == expected.shape == obs["length"].shape + (6,)
            assert np.abs(got - expected).max() < 1e-5, n
            # The raw outputs too (the mixture's means, spreads and logits).
            _, head = runner.run(obs)
            assert np.abs(head - np.asarray(policy.forward(obs))).max() < 1e-4


def test_teams_of_mixed_sizes_padding_slots_act_zero(tmp_path):
    # Envs of 1-4 arms in one batch: the slots past an env's arm count have length 0.
    policy = armada.Policy.random(hidden=32, mlp=[16], seed=3, features=["relative_target", "joint_sincos"])
    path = export_onnx(policy, tmp_path / "random.onnx")
    runner = OnnxPolicy(path)
    for obs in _observations((1, 4), envs=6, seed=7):
        assert (obs["length"] == 0).any()
        got, expected = runner.act(obs), policy.act(obs)
        assert np.abs(got - expected).max() < 1e-5
        assert np.all(got[obs["length"] == 0] == 0)


def test_agreement_and_the_cli(tmp_path):
    out = tmp_path / "cli.onnx"
    r = subprocess.run([sys.executable, "-m", "armada.cli", "export-onnx", "ur5", str(out), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert out.exists() and "largest difference" in r.stdout
    assert agreement("ur5", out, arms=[2, 5], envs=2, steps=2) < 1e-5


def test_bad_input_is_refused(tmp_path):
    path = export_onnx(armada.Policy.random(hidden=8, mlp=[8], seed=0), tmp_path / "small.onnx")
    runner = OnnxPolicy(path)
    with pytest.raises(ValueError, match="expected sequences"):
        runner.act({"sequence": np.zeros((2, 3, 100), np.float32), "length": np.ones(2, np.int32)})
    with pytest.raises(TypeError, match="expected an armada.Policy"):
        export_onnx(object(), tmp_path / "x.onnx")
    r = subprocess.run([sys.executable, "-m", "armada.cli", "export-onnx", str(tmp_path / "missing.armadapl"),
                        str(tmp_path / "y.onnx")], capture_output=True, text=True)
    assert r.returncode == 2 and "armada export-onnx" in r.stderr
