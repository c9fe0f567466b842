"""Property-based fuzz targets of the Python entry points that take arrays or files (Hypothesis).

Each target draws an input (arrays of any shape and dtype, with NaN / inf / huge values, wrong
team sizes, non-array objects, and valid files with bytes flipped, cut off or appended) and
calls one entry point. The property: the call returns, or raises one of :data:`REJECTIONS` with
a message that says something; never a crash (a crash ends the process) or a hang (Hypothesis'
deadline). ``tests/python/test_fuzz.py`` runs every target briefly with a fixed seed;
``scripts/fuzz.py`` runs the long campaign and writes its result.
"""

from __future__ import annotations

import os
import tempfile
import warnings

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import armada

#: What a rejection may raise: each names what was wrong in its message.
REJECTIONS = (ValueError, TypeError, IndexError, KeyError, OverflowError, OSError, RuntimeError)

_SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, np.pi, 1e-300, 1e300, -1e300, np.inf, -np.inf, np.nan, 1e15, 7.0]
_DTYPES = [np.float64, np.float32, np.int64, np.int32, np.uint8, np.bool_, np.complex128]


def rejected_properly(call) -> str:
    """Runs ``call()``; returns "ok" or the rejection's type name. Any other exception, a
    rejection with an empty message, or complex values cast to real (NumPy's ComplexWarning, made
    an error here) fails the property."""
    try:
        with warnings.catch_warnings():
            # Complex values cast to real drop their imaginary part: silent garbage, not a rejection.
            warnings.simplefilter("error", np.exceptions.ComplexWarning)
            call()
        return "ok"
    except REJECTIONS as e:
        assert str(e).strip(), f"{type(e).__name__} without a message"
        return type(e).__name__


@st.composite
def arrays(draw, shapes=None):
    """An array of a drawn dtype and shape (or a given shape strategy) filled with ordinary and
    extreme values, or now and then something that is not an array at all."""
    kind = draw(st.integers(0, 19))
    if kind == 0:
        return draw(st.sampled_from([None, "abc", 3, 2.5, [], [[1, 2], [3]], {"a": 1}, b"\x00"]))
    # Half the arrays are float64 with ordinary values only, so valid inputs reach the C++ code.
    clean = draw(st.booleans())
    dtype = np.float64 if clean else draw(st.sampled_from(_DTYPES))
    shape = draw(shapes if shapes is not None else hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=8))
    values = st.floats(-3, 3) if clean else st.one_of(st.sampled_from(_SPECIAL), st.floats(-10, 10, allow_nan=False))
    a = draw(hnp.arrays(np.float64, shape, elements=values))
    with np.errstate(all="ignore"):
        return a.astype(dtype) if dtype != np.float64 else a


def near(width: int, rows: int | None = None):
    """Shapes that are often right for an (n, width) argument: n (``rows`` more often than not, else
    0..11) by width or one off, or any shape."""
    n = st.integers(0, 11) if rows is None else st.one_of(st.just(rows), st.just(rows), st.integers(0, 11))
    return st.one_of(st.tuples(n, st.sampled_from([width, width, width, width - 1, width + 1])),
                     st.tuples(n, st.sampled_from([width, width, width - 1, width + 1])),
                     hnp.array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=8))


def _valid_poses(n: int) -> np.ndarray:
    poses = np.zeros((n, 7))
    poses[:, 0] = np.arange(n) * 1.0
    poses[:, 6] = 1.0
    return poses


# -- targets (each takes Hypothesis' ``data`` and returns the outcome name) -------------------------

def team(data) -> str:
    poses = data.draw(arrays(near(7)))
    if isinstance(poses, np.ndarray) and poses.ndim == 2 and poses.shape[1] == 7 and data.draw(st.booleans()):
        with np.errstate(all="ignore"):  # unit quaternions half the time, so teams are made too
            poses = poses.astype(np.float64)
            poses[:, 3:] /= np.linalg.norm(poses[:, 3:], axis=1, keepdims=True)
    return rejected_properly(lambda: armada.Team(poses))


def collision_checker(data) -> str:
    n = data.draw(st.integers(1, 4))
    checker = armada.CollisionChecker(armada.Team(_valid_poses(n)),
                                      backend=data.draw(st.sampled_from(["native", "capsules"])))
    # also batches (B, n, 6), several lane fills
    shapes = st.one_of(near(6, n), st.tuples(st.integers(0, 20), st.just(n), st.just(6)))
    return rejected_properly(lambda: checker.in_collision(data.draw(arrays(shapes))))


def generate_tasks(data) -> str:
    num = data.draw(st.integers(-2, 4))
    arms = data.draw(st.one_of(st.integers(-1, 12), st.tuples(st.integers(-1, 5), st.integers(-1, 5)),
                               st.sampled_from([None, "2", (1, 2, 3), 2.5])))
    mode = data.draw(st.sampled_from(["static", "dynamic", "moving", ""]))
    seed = data.draw(st.one_of(st.integers(-5, 2**64 + 5), st.sampled_from([None, 1.5])))
    return rejected_properly(lambda: armada.generate_tasks(num, arms=arms, mode=mode, seed=seed, threads=1))


def _mutated(data, valid: bytes) -> bytes:
    """``valid`` with a drawn mutation: bytes flipped, cut off, appended, or a slice repeated."""
    b = bytearray(valid)
    how = data.draw(st.integers(0, 4))
    if how == 0 and b:
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(b) - 1))
            b[i] ^= data.draw(st.integers(1, 255))
    elif how == 1:
        b = b[:data.draw(st.integers(0, len(b)))]
    elif how == 2:
        b += data.draw(st.binary(min_size=1, max_size=64))
    elif how == 3 and b:
        i = data.draw(st.integers(0, len(b) - 1))
        b = b[:i] + b[i:i + 16] * 2 + b[i + 16:]
    else:
        b = bytearray(data.draw(st.binary(max_size=256)))
    return bytes(b)


class _Files:
    """Valid files of each format, made once per process."""
    _made: dict = {}

    @classmethod
    def get(cls, kind: str) -> tuple[bytes, str]:
        if kind not in cls._made:
            d = tempfile.mkdtemp(prefix="armada-fuzz-")
            ts = armada.generate_tasks(3, arms=(1, 2), seed=1, threads=1)
            if kind == "tasks":
                path = os.path.join(d, "x.tasks")
                ts.save(path)
            elif kind == "policy":
                path = os.path.join(d, "x.armadapl")
                armada.Policy.random(hidden=8, mlp=[8, 12], seed=0).save(path)
            elif kind == "policy_mixture":  # version 3: a mixture head
                path = os.path.join(d, "x.armadapl")
                armada.Policy.random(hidden=8, mlp=[8], seed=0, components=3).save(path)
            elif kind == "replay":
                path = os.path.join(d, "x.bin")
                buf = armada._core.ReplayBuffer(100, seed=0)
                env = armada.VecEnv(num_envs=2, arms=2)
                obs, _ = env.reset(seed=0)
                nxt, _, term, _, info = env.step(np.zeros(env.action_space.shape))
                buf.add_batch(obs, np.zeros(env.action_space.shape), info["arm_rewards"], nxt,
                              np.repeat(term[:, None], 2, 1))
                buf.save(path)
            else:  # an expert chunk
                path = os.path.join(d, "x.experts")
                armada.plan_experts(ts, threads=1).save(path)
            with open(path, "rb") as f:
                cls._made[kind] = (f.read(), os.path.splitext(path)[1])
        return cls._made[kind]


def _load_mutated(data, kind: str, load) -> str:
    valid, suffix = _Files.get(kind)
    with tempfile.NamedTemporaryFile(suffix=suffix, delete=False) as f:
        f.write(_mutated(data, valid))
        path = f.name
    try:
        return rejected_properly(lambda: load(path))
    finally:
        os.unlink(path)


def taskset_load(data) -> str:
    return _load_mutated(data, "tasks", armada.TaskSet.load)


def policy_load(data) -> str:
    return _load_mutated(data, data.draw(st.sampled_from(["policy", "policy_mixture"])), armada.Policy.load)


def replay_load(data) -> str:
    buf = armada._core.ReplayBuffer(100, seed=0)
    return _load_mutated(data, "replay", buf.load)


def expert_load(data) -> str:
    return _load_mutated(data, "experts", armada.ExpertSet.load)


def vec_env_step(data) -> str:
    arms = data.draw(st.integers(1, 3))
    env = armada.VecEnv(num_envs=data.draw(st.integers(1, 3)), arms=arms)
    env.reset(seed=data.draw(st.integers(0, 100)))
    shape = st.one_of(st.just(env.action_space.shape), hnp.array_shapes(min_dims=0, max_dims=4, max_side=7))
    return rejected_properly(lambda: env.step(data.draw(arrays(shape))))


def parallel_env_step(data) -> str:
    env = armada.parallel_env(num_arms=data.draw(st.integers(1, 3)))
    env.reset(seed=0)
    agents = list(env.agents) + data.draw(st.lists(st.sampled_from(["arm_9", "x", 3]), max_size=2))
    actions = {a: data.draw(arrays(st.sampled_from([(6,), (5,), (7,), (2, 6), ()]))) for a in
               data.draw(st.lists(st.sampled_from(agents), max_size=4))}
    return rejected_properly(lambda: env.step(actions))


def birrt_plan(data) -> str:
    n = data.draw(st.integers(1, 3))
    planner = armada.BiRRT(armada.Team(_valid_poses(n)), max_iterations=data.draw(st.integers(1, 50)),
                           seed=data.draw(st.integers(0, 9)))
    start, goal = data.draw(arrays(near(6, n))), data.draw(arrays(near(6, n)))
    return rejected_properly(lambda: planner.plan(start, goal))


def path_to_actions(data) -> str:
    path = data.draw(arrays(st.one_of(st.tuples(st.integers(0, 6), st.sampled_from([6, 12, 18, 5])),
                                      hnp.array_shapes(min_dims=0, max_dims=3, max_side=6))))
    tol = data.draw(st.sampled_from([0.01, 0.0, -1.0, np.nan, 1e9]))
    return rejected_properly(lambda: armada.path_to_actions(path, angle_tolerance=tol))


def policy_forward(data) -> str:
    mixture = data.draw(st.booleans())
    policy = armada.Policy.random(hidden=8, mlp=[8] if mixture else [8, 12], seed=0, components=3 if mixture else 1)
    shapes = st.one_of(st.tuples(st.integers(0, 3), st.integers(0, 4), st.sampled_from([107, 106, 108])),
                       hnp.array_shapes(min_dims=0, max_dims=4, max_side=5))
    obs = data.draw(arrays(shapes))
    if isinstance(obs, np.ndarray) and obs.ndim >= 2 and data.draw(st.booleans()):  # lengths that fit, mostly
        S = obs.shape[-2]
        lengths = data.draw(hnp.arrays(np.int32, obs.shape[:-2], elements=st.integers(0 if S == 0 else 1, max(S, 1))))
    else:
        lengths = data.draw(arrays(hnp.array_shapes(min_dims=0, max_dims=2, max_side=4)))
    act = data.draw(st.booleans())
    return rejected_properly(lambda: policy.act(obs, lengths) if act else policy.forward(obs, lengths))


_SAFETY_OBS = None


def safety_filter(data) -> str:
    """SafetyFilter.filter on a VecEnv's observation of 1-4 arm teams and random actions, with
    one part replaced by a drawn array or some of its floats overwritten (joints, base poses),
    and filters of drawn options."""
    global _SAFETY_OBS
    if _SAFETY_OBS is None:
        env = armada.VecEnv(num_envs=3, tasks=armada.generate_tasks(3, arms=(2, 4), seed=5))
        obs, _ = env.reset(seed=0)
        _SAFETY_OBS = {k: np.array(v) for k, v in obs.items()}
    seq, length = _SAFETY_OBS["sequence"].copy(), _SAFETY_OBS["length"].copy()
    actions = data.draw(hnp.arrays(np.float64, length.shape + (6,), elements=st.floats(-1.5, 1.5)))
    what = data.draw(st.integers(0, 5))
    if what == 1:
        seq = data.draw(arrays(st.one_of(st.just(seq.shape), hnp.array_shapes(min_dims=1, max_dims=5, max_side=5))))
    elif what == 2:
        length = data.draw(arrays(st.one_of(st.just(length.shape), hnp.array_shapes(min_dims=0, max_dims=3, max_side=5))))
    elif what == 3:
        actions = data.draw(arrays(st.one_of(st.just(actions.shape), hnp.array_shapes(min_dims=0, max_dims=4, max_side=5))))
    elif what == 4:  # overwrite joints or base-pose floats of some element
        for _ in range(data.draw(st.integers(1, 4))):
            e, a, j = (data.draw(st.integers(0, d - 1)) for d in seq.shape[:3])
            k = data.draw(st.sampled_from(list(range(6, 12)) + list(range(100, 107))))
            seq[e, a, j, k] = data.draw(st.sampled_from(_SPECIAL))
    try:
        f = armada.SafetyFilter(clearance=data.draw(st.sampled_from([0.0, 0.01, 0.05, -1.0, float("nan")])),
                                scales=data.draw(st.sampled_from([(1.0, 0.5), (1.0,), (), (0.5, 1.0), (1.0, 0.0)])),
                                backend=data.draw(st.sampled_from(["native", "native", "capsules", "nope"])),
                                reach=data.draw(st.sampled_from([1.0, 1.0, 0.43, 0.0, 1.5, float("nan")])))
    except ValueError as e:
        assert str(e).strip(), "ValueError without a message"
        return "ValueError"
    return rejected_properly(lambda: f.filter({"sequence": seq, "length": length}, actions))


_UR5_YAML = None


def arm_model(data) -> str:
    """The arm model's array methods (kinematics, Jacobian, IK, limits) with drawn joints, base
    poses and targets, or a model file (the shipped UR5's YAML, mutated)."""
    global _UR5_YAML
    model = armada.ArmModel.ur5()
    what = data.draw(st.integers(0, 7))
    q = data.draw(arrays(near(6, 1).map(lambda s: s[1:] if len(s) > 1 else s)))
    base = data.draw(st.one_of(st.none(), arrays(st.sampled_from([(7,), (7,), (6,), (3,), (2, 7)]))))
    if what == 0:
        return rejected_properly(lambda: model.ee_pose(q, base))
    if what == 1:
        frame = data.draw(st.sampled_from(list(model.frame_names) + ["", "no_such_link"]))
        return rejected_properly(lambda: model.frame_pose(frame, q, base))
    if what == 2:
        return rejected_properly(lambda: model.link_positions(q, base))
    if what == 3:
        return rejected_properly(lambda: model.capsules(q, base))
    if what == 4:
        return rejected_properly(lambda: model.jacobian(q, base))
    if what == 5:
        target = data.draw(arrays(st.sampled_from([(7,), (7,), (3,), (6,), (2, 7)])))
        position_only = data.draw(st.booleans())
        iterations = data.draw(st.sampled_from([-1, 0, 1, 50, 200]))
        tol = data.draw(st.sampled_from([1e-4, 0.0, -1.0, float("nan"), float("inf")]))
        return rejected_properly(lambda: model.ik(target, q, position_only, iterations, tol, tol, base))
    if what == 6:
        return rejected_properly(lambda: model.within_limits(q))
    if _UR5_YAML is None:
        from armada.envs import config_dir
        _UR5_YAML = (config_dir() / "robot" / "ur5.yaml").read_bytes()
    with tempfile.NamedTemporaryFile(suffix=".yaml", delete=False) as f:
        f.write(_mutated(data, _UR5_YAML))
        path = f.name
    try:
        return rejected_properly(lambda: armada.ArmModel.from_yaml(path))
    finally:
        os.unlink(path)


_ORIGINAL_TASK = None


def taskset_import(data) -> str:
    """TaskSet.from_original on a task file of the original format: a valid one with its bytes
    mutated, or with one field replaced by a drawn value."""
    global _ORIGINAL_TASK
    import json
    if _ORIGINAL_TASK is None:
        t = armada.generate_tasks(1, arms=(2, 2), seed=3, threads=1)[0]
        pose = lambda p: [list(map(float, p[:3])), list(map(float, p[3:]))]  # noqa: E731
        _ORIGINAL_TASK = {"base_poses": [pose(p) for p in t.base_poses],
                          "target_eff_poses": [pose(p) for p in t.target_poses],
                          "start_config": t.start.tolist(), "goal_config": t.goal.tolist(),
                          "difficulty": 0.3, "ur5_count": 2}
    task = dict(_ORIGINAL_TASK)
    if data.draw(st.booleans()):
        raw = _mutated(data, json.dumps(task).encode())
    else:
        key = data.draw(st.sampled_from(sorted(task) + ["start_goal_config", "dynamic_speed"]))
        value = data.draw(st.one_of(arrays(), st.sampled_from([None, "x", [], [[1, 2]], {"a": 1}, 3])))
        task[key] = value.tolist() if isinstance(value, np.ndarray) else value
        if data.draw(st.booleans()):
            task.pop(data.draw(st.sampled_from(sorted(task))))
        try:
            raw = json.dumps(task).encode()
        except (TypeError, ValueError):  # complex values: not JSON
            return "unencodable"
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        f.write(raw)
        path = f.name
    try:
        return rejected_properly(lambda: armada.TaskSet.from_original(path, log=False))
    finally:
        os.unlink(path)


def replay_add(data) -> str:
    """ReplayBuffer.add_batch: a consistent batch of N transitions ((N, S, 107) sequences, lengths,
    (N, 6) actions, rewards, terminal flags) with one part replaced by a drawn value, or missing."""
    buf = armada._core.ReplayBuffer(50, seed=0)
    n, s_len = data.draw(st.integers(0, 5)), data.draw(st.integers(1, 3))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    parts = {"sequence": rng.standard_normal((n, s_len, 107)).astype(np.float32),
             "length": rng.integers(1, s_len + 1, n).astype(np.int32),
             "next_sequence": rng.standard_normal((n, s_len, 107)).astype(np.float32),
             "next_length": rng.integers(1, s_len + 1, n).astype(np.int32),
             "actions": rng.uniform(-1, 1, (n, 6)), "rewards": rng.standard_normal(n),
             "terminal": rng.integers(0, 2, n).astype(np.uint8)}
    key = data.draw(st.sampled_from(sorted(parts) + ["none"]))
    if key != "none":
        parts[key] = data.draw(st.one_of(arrays(), st.just(None)))
    obs = {"sequence": parts["sequence"], "length": parts["length"]}
    nxt = {"sequence": parts["next_sequence"], "length": parts["next_length"]}
    if data.draw(st.integers(0, 9)) == 0:
        obs.pop(data.draw(st.sampled_from(["sequence", "length"])))
    return rejected_properly(lambda: buf.add_batch(obs, parts["actions"], parts["rewards"], nxt, parts["terminal"]))


TARGETS = {f.__name__: f for f in (team, collision_checker, generate_tasks, taskset_load, policy_load, replay_load,
                                    expert_load, vec_env_step, parallel_env_step, birrt_plan, path_to_actions,
                                    policy_forward, arm_model, taskset_import, replay_add, safety_filter)}
