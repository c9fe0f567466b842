"""The policy's Eigen forward pass (no libtorch): a NumPy reference, the file format, the env."""

import numpy as np
import pytest

import armada


def reference_forward(arrays, seq, lengths):
    """PyTorch's LSTM (gates i, f, g, o; zero initial state) over each sequence's first
    `length` elements, then tanh MLP layers, in float64 NumPy."""
    sig = lambda x: 1 / (1 + np.exp(-x))  # noqa: E731
    Wih, Whh = arrays["lstm.weight_ih_l0"].astype(np.float64), arrays["lstm.weight_hh_l0"].astype(np.float64)
    b = arrays["lstm.bias_ih_l0"].astype(np.float64) + arrays["lstm.bias_hh_l0"].astype(np.float64)
    H = Whh.shape[1]
    flat, lens = seq.reshape(-1, *seq.shape[-2:]), lengths.reshape(-1)
    k = 0
    layers = []
    while f"mlp.{k}.weight" in arrays:
        layers.append((arrays[f"mlp.{k}.weight"].astype(np.float64), arrays[f"mlp.{k}.bias"].astype(np.float64)))
        k += 1
    out = np.zeros((len(flat), layers[-1][0].shape[0]))
    for a, (x, n) in enumerate(zip(flat, lens)):
        if n == 0:
            continue
        h, c = np.zeros(H), np.zeros(H)
        for t in range(n):
            g = Wih @ x[t] + Whh @ h + b
            i, f, gg, o = sig(g[:H]), sig(g[H:2 * H]), np.tanh(g[2 * H:3 * H]), sig(g[3 * H:])
            c = f * c + i * gg
            h = o * np.tanh(c)
        y = h
        for W, bias in layers:
            y = np.tanh(W @ y + bias)
        out[a] = y
    return out.reshape(*seq.shape[:-2], -1)


@pytest.fixture(scope="module")
def observations():
    env = armada.VecEnv(num_envs=6, tasks=armada.generate_tasks(12, arms=(1, 4), seed=3))
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.random.default_rng(0).uniform(-0.3, 0.3, env.action_space.shape))
    return obs


@pytest.mark.parametrize("hidden", [32, 256])
def test_eigen_forward_matches_the_reference(observations, hidden):
    policy = armada.Policy.random(hidden=hidden, mlp=[128, 64], seed=hidden)
    out = policy.forward(observations)
    assert out.shape == (6, 4, 12) and out.dtype == np.float32
    ref = reference_forward(policy.arrays(), observations["sequence"], observations["length"])
    np.testing.assert_allclose(out, ref, atol=1e-5)
    assert not out[observations["length"] == 0].any()


def test_act_gives_bounded_actions_for_every_front_end(observations):
    policy = armada.Policy.random(hidden=64, seed=1)
    actions = policy.act(observations)
    assert actions.shape == (6, 4, 6) and np.abs(actions).max() <= 1.0
    np.testing.assert_allclose(actions, policy.forward(observations)[..., :6], atol=0)
    env = armada.MultiArmEnv(num_arms=3)
    obs, _ = env.reset(seed=2)
    assert policy.act(obs).shape == (3, 6)
    env.step(policy.act(obs).reshape(-1))


def test_files_round_trip_and_corruption_is_detected(tmp_path):
    policy = armada.Policy.random(hidden=48, mlp=[32], seed=5)
    path = tmp_path / "p.policy"
    policy.save(str(path))
    back = armada.Policy.load(str(path))
    for k, v in policy.arrays().items():
        np.testing.assert_array_equal(back.arrays()[k], v)
    again = armada.Policy.from_arrays(policy.arrays())
    assert again.hidden == 48 and again.output_size == 12
    data = bytearray(path.read_bytes())
    data[100] ^= 0xFF
    (tmp_path / "bad.policy").write_bytes(bytes(data))
    with pytest.raises(ValueError, match="corrupt"):
        armada.Policy.load(str(tmp_path / "bad.policy"))
    (tmp_path / "short.policy").write_bytes(bytes(data[:50]))
    with pytest.raises(ValueError, match="truncated"):
        armada.Policy.load(str(tmp_path / "short.policy"))
    with pytest.raises(ValueError, match="not an armada policy"):
        armada.Policy.load(__file__)
    # A header that declares huge arrays, with a valid CRC: refused from the file's length, never
    # allocated (found by scripts/fuzz.py: it raised MemoryError).
    import struct
    import zlib
    body = bytearray(path.read_bytes()[:-4])
    body[16:20] = struct.pack("<I", 65536)
    (tmp_path / "huge.policy").write_bytes(bytes(body) + struct.pack("<I", zlib.crc32(bytes(body))))
    with pytest.raises(ValueError, match="do not match its length"):
        armada.Policy.load(str(tmp_path / "huge.policy"))


def test_bad_inputs_raise(observations):
    policy = armada.Policy.random(hidden=16, seed=0)
    with pytest.raises(ValueError, match="107"):
        policy.act(np.zeros((2, 3, 100), np.float32), np.ones(2, np.int32))
    with pytest.raises(ValueError, match="lengths"):
        policy.act(observations["sequence"], np.full((6, 4), 9, np.int32))
    # A NaN, an infinity or a float64 beyond float32's range inside a sequence's length is named;
    # the same value in the padding past the length is never read.
    seq = np.zeros((2, 3, 107))
    for value in (np.nan, np.inf, 1e300):
        seq[1, 1, 5] = value
        with pytest.raises(ValueError, match="sequence 1, element 1, value 5 is NaN or infinite"):
            policy.forward(seq, np.array([3, 2], np.int32))
        with pytest.raises(ValueError, match="finite observations"):
            policy.act({"sequence": seq, "length": np.array([3, 2], np.int32)})
        assert np.isfinite(policy.forward(seq, np.array([3, 1], np.int32))).all()
    bad = policy.arrays()
    bad["mlp.0.bias"] = bad["mlp.0.bias"][:-1]
    with pytest.raises(ValueError):
        armada.Policy.from_arrays(bad)


def test_the_safety_filter_cuts_a_teams_collisions_and_one_arms_self_contacts():
    # The shipped policy alone (sampled as recorded, no filter) on 4-arm tasks collides in about 5
    # of 10; behind the plain safety filter (each arm scales its action down where it would come
    # within 1 cm of a neighbour) far fewer do. Measured on 200 tasks (seed 2000): collisions
    # 0.46 -> 0.23, success 0.54 -> 0.68.
    tasks = armada.generate_tasks(48, arms=(4, 4), seed=2000)
    policy = armada.pretrained_policy()
    plain = armada.run_episodes(policy, tasks, num_envs=16)
    shielded = armada.Shielded(policy, 0.01)
    safe = armada.run_episodes(shielded, tasks, num_envs=16)
    assert plain["collided"].sum() >= 8
    assert safe["collided"].sum() <= plain["collided"].sum() // 2
    assert safe["success"].sum() > plain["success"].sum()
    assert 0 < shielded.scaled < shielded.arm_steps
    # One arm has no neighbour, but its self and ground contacts are filtered too (on 300 tasks,
    # seed 2001: collisions 2.0% -> 0.3%, success 98.0% -> 99.0%).
    one = armada.generate_tasks(48, arms=(1, 1), seed=2001)
    a = armada.run_episodes(policy, one, num_envs=16)
    b = armada.run_episodes(armada.Shielded(policy, 0.01), one, num_envs=16)
    assert b["collided"].sum() <= a["collided"].sum() and b["success"].sum() >= a["success"].sum()


def test_the_safety_filter_on_each_observation_layout_and_bad_input():
    f = armada.SafetyFilter(clearance=0.01)
    env = armada.VecEnv(num_envs=2, tasks=armada.generate_tasks(2, arms=(2, 3), seed=7))
    obs, _ = env.reset(seed=0)
    zero = np.zeros((2, env.max_arms, 6))
    out, applied = f.filter(obs, zero)
    assert out.shape == zero.shape and applied.shape == (2, env.max_arms)
    np.testing.assert_array_equal(applied, 1.0)  # standing still at a task's free start passes
    one_agent = {"sequence": obs["sequence"][0, 0], "length": obs["length"][0, :1]}
    a1, s1 = f.filter(one_agent, np.full(6, 0.1))
    assert a1.shape == (6,) and np.ndim(s1) == 0
    with pytest.raises(ValueError, match="actions of shape"):
        f.filter(obs, np.zeros((2, 6)))
    with pytest.raises(ValueError, match="finite"):
        f.filter(obs, np.full_like(zero, np.nan))
    bad = {"sequence": obs["sequence"].copy(), "length": obs["length"]}
    bad["sequence"][0, 0, 0, 6] = np.inf
    with pytest.raises(ValueError, match="finite joint positions"):
        f.filter(bad, zero)
    bad["sequence"][0, 0, 0, 6] = 0.0
    bad["sequence"][0, 0, 0, 103:107] = 0.0  # a zero quaternion is not a base pose
    with pytest.raises(ValueError, match="quaternion"):
        f.filter(bad, zero)
    # reach: the check at a fraction of the action. An action with the same direction and `reach`
    # times its size, checked at reach 1, gets the same verdicts.
    big = np.random.default_rng(3).uniform(-1, 1, zero.shape)
    _, at_step = armada.SafetyFilter(clearance=0.01, reach=0.3).filter(obs, big)
    _, shrunk = f.filter(obs, 0.3 * big)
    np.testing.assert_array_equal(at_step, shrunk)
    assert (f.filter(obs, big)[1] != at_step).any()  # and the whole action checked is another test
    assert armada.SafetyFilter(clearance=0.01, reach=0.3).options.reach == 0.3
    for kwargs in ({"clearance": -0.01}, {"scales": ()}, {"scales": (0.5, 1.0)}, {"backend": "nope"},
                   {"reach": 0.0}, {"reach": 1.5}, {"lead": -1.0}, {"resolution": -0.05}, {"lead": float("nan")},
                   {"yield_step": -1.0}, {"yield_distance": 0.0}, {"yield_tolerance": -0.02}, {"slide": -0.5}):
        with pytest.raises(ValueError):
            armada.SafetyFilter(**kwargs)
    with pytest.raises(TypeError, match="act"):
        armada.Shielded(object())
    with pytest.raises(ValueError, match="not birrt"):
        armada.evaluate("birrt", armada.generate_tasks(2, arms=(2, 2), seed=1), spec=_filtered(), progress=False)
    r = armada.evaluate("baseline", armada.generate_tasks(4, arms=(2, 2), seed=1), spec=_filtered(), progress=False)
    assert r.label.endswith("safety filter (1 cm)")
    # The reach reaches the filter: the same episodes as a Shielded planner with that filter.
    tasks = armada.generate_tasks(12, arms=(3, 3), seed=4)
    short = armada.evaluate("baseline", tasks, spec=_filtered(reach=0.2), progress=False, threads=1)
    assert "reach 0.2" in short.label and short.meta["spec"]["safety"]["reach"] == 0.2
    by_hand = armada.run_episodes(armada.Shielded(armada.JacobianBaseline(), armada.SafetyFilter(0.01, reach=0.2)),
                                  tasks, threads=1)
    np.testing.assert_array_equal(short.records["steps"], by_hand["steps"])
    np.testing.assert_array_equal(short.records["success"], by_hand["success"])
    at_target = armada.evaluate("baseline", tasks, spec=_filtered(), progress=False, threads=1)
    assert (at_target.records["steps"] != short.records["steps"]).any()  # these tasks tell the reaches apart
    # So do the lead and the resolution: arms that move, checked along the way.
    ahead = armada.evaluate("baseline", tasks, spec=_filtered(lead=3, resolution=0.05), progress=False, threads=1)
    assert "lead 3, resolution 0.05" in ahead.label
    assert ahead.meta["spec"]["safety"]["lead"] == 3 and ahead.meta["spec"]["safety"]["resolution"] == 0.05
    assert at_target.meta["spec"]["safety"] == armada._core.SafetyFilterOptions.defaults()
    assert (ahead.records["steps"] != at_target.records["steps"]).any()  # and these tasks tell them apart
    by_hand = armada.run_episodes(armada.Shielded(armada.JacobianBaseline(),
                                                  armada.SafetyFilter(0.01, lead=3, resolution=0.05)), tasks, threads=1)
    np.testing.assert_array_equal(ahead.records["steps"], by_hand["steps"])
    np.testing.assert_array_equal(ahead.records["success"], by_hand["success"])
    # Yielding: arms make way for stuck neighbours (the C++ suite checks the rule itself).
    crowded = armada.generate_tasks(8, arms=(4, 4), seed=5)  # tasks where the baseline's arms yield and slide
    yielding = armada.evaluate("baseline", crowded, spec=_filtered(yield_step=1.0), progress=False, threads=1)
    assert "yield_step 1" in yielding.label
    shielded = armada.Shielded(armada.JacobianBaseline(), armada.SafetyFilter(0.01, yield_step=1.0))
    by_hand = armada.run_episodes(shielded, crowded, threads=1)
    np.testing.assert_array_equal(yielding.records["steps"], by_hand["steps"])
    assert shielded.safety.core.yields > 0
    # Sliding: blocked arms go round their neighbours.
    sliding = armada.evaluate("baseline", crowded, spec=_filtered(yield_step=1.0, slide=0.5), progress=False,
                              threads=1)
    assert "yield_step 1, slide 0.5" in sliding.label
    shielded = armada.Shielded(armada.JacobianBaseline(), armada.SafetyFilter(0.01, yield_step=1.0, slide=0.5))
    by_hand = armada.run_episodes(shielded, crowded, threads=1)
    np.testing.assert_array_equal(sliding.records["steps"], by_hand["steps"])
    assert shielded.safety.core.slides > 0
    assert (sliding.records["steps"] != yielding.records["steps"]).any()
    with pytest.raises(ValueError, match="reach"):
        armada.evaluate("baseline", tasks, spec=_filtered(reach=0.0), progress=False)


def _filtered(**options):
    """A spec of the 1 cm safety filter with ``options``, and nothing else."""
    return armada.PlannerSpec(safety={"clearance": 0.01, **options})


def test_observation_parsers_take_empty_sequences():
    # Sequences of length 0 (S = 0) divided by zero in the baseline's parser before it was shared
    # with the safety filter: every arm has an empty sequence, so nothing moves.
    obs = {"sequence": np.zeros((2, 3, 0, 107), np.float32), "length": np.zeros((2, 3), np.int32)}
    np.testing.assert_array_equal(armada.JacobianBaseline().act(obs), np.zeros((2, 3, 6)))
    out, applied = armada.SafetyFilter().filter(obs, np.ones((2, 3, 6)))
    np.testing.assert_array_equal(out, np.ones((2, 3, 6)))
    np.testing.assert_array_equal(applied, np.ones((2, 3)))
