"""The policy network as an ONNX model, for ONNX Runtime and the tools that read ONNX.

:func:`export_onnx` writes a policy (an :class:`armada.Policy`, or a policy file) as one ONNX
graph that takes the observation exactly as the env gives it and returns the deterministic
action, the same as ``Policy.act`` with sampling off (to float rounding):

=========== ========= ===================================================================
name        type      shape and meaning
=========== ========= ===================================================================
sequence    float32   (N, S, 107): N arms' sequences, S elements each, the observing arm's
                      element last among its ``length`` (the env's ``observation["sequence"]``
                      with its leading axes flattened; elements past ``length`` are ignored)
length      int32     (N,): elements in each arm's sequence (0: no arm, action 0)
action      float32   (N, 6): output, joint steps (rad); for a mixture head the mean of the
                      component with the largest logit (``Policy.act`` at temperature 0)
head        float32   (N, O): output, the network's raw outputs (``Policy.forward``): for a
                      mixture of K Gaussians the K means, K spreads and K tanh'd logits, from
                      which a caller can draw a component as ``Policy.set_sampling`` does
=========== ========= ===================================================================

N and S are dynamic (any team size). The element layout is ``armada.OBSERVATION_LAYOUT``; the
input features the policy was trained with (``relative_target``, ``joint_sincos``) are
computed inside the graph, in double precision as ``Policy`` computes them. The LSTM is ONNX's
own ``LSTM`` operator (gates reordered from PyTorch's i, f, g, o to ONNX's i, o, f, c), the MLP
``Gemm`` and ``Tanh``.

    armada.export_onnx(armada.pretrained_policy(), "ur5.onnx")     # or: armada export-onnx ur5 ur5.onnx
    runner = armada.OnnxPolicy("ur5.onnx")                         # needs onnxruntime
    actions = runner.act(obs)                                      # obs as Policy.act takes it

Writing needs the ``onnx`` package and running ``onnxruntime`` (``pip install ".[onnx]"``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import _core
from .envs import OBSERVATION_LAYOUT

#: The opset the exported graph declares (LSTM, Gemm and Where as in ONNX opset 17).
OPSET = 17
_ELEMENT = 107
_LOGIT_SCALE = 10.0  # kMixtureLogitScale (learn/policy.hpp)
_FEATURE_BITS = {"relative_target": 1, "joint_sincos": 2}


def _require(module: str):
    try:
        return __import__(module)
    except ImportError as e:
        raise ImportError(f"ONNX export needs the '{module}' package: pip install \".[onnx]\" "
                          f"(or pip install {module})") from e


def _policy(policy) -> "_core.Policy":
    if isinstance(policy, (str, Path)):
        from .pretrained import pretrained_policy
        path = Path(policy)
        return _core.Policy.load(str(path)) if path.suffix or path.exists() else pretrained_policy(str(policy))
    if not hasattr(policy, "arrays"):
        raise TypeError(f"expected an armada.Policy or a policy file, got {type(policy).__name__}")
    return policy


class _Graph:
    """A small builder of ONNX nodes with fresh names."""

    def __init__(self, onnx):
        self.onnx, self.h, self.nodes, self.inits, self._n = onnx, onnx.helper, [], [], 0

    def name(self, hint: str) -> str:
        self._n += 1
        return f"{hint}_{self._n}"

    def const(self, value, dtype=np.float32, hint="c") -> str:
        name = self.name(hint)
        self.inits.append(self.onnx.numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(self, op_type: str, *inputs, outputs: int = 1, hint: str | None = None, **attrs):
        names = [self.name(hint or op_type.lower()) for _ in range(outputs)]
        self.nodes.append(self.h.make_node(op_type, list(inputs), names, **attrs))
        return names[0] if outputs == 1 else names

    def slice(self, x: str, start: int, stop: int, axis: int = -1) -> str:
        return self.op("Slice", x, self.const([start], np.int64), self.const([stop], np.int64),
                       self.const([axis], np.int64))


def _relative_target(g: _Graph, seq: str) -> str:
    """features::compute's relative_target, (N, S, 6): 10 (target - ee) and 10 times the rotation
    vector of target * ee^-1, the shorter way round, in double precision."""
    ee, tgt = OBSERVATION_LAYOUT["ee"], OBSERVATION_LAYOUT["target"]
    d = g.op("Cast", seq, to=g.onnx.TensorProto.DOUBLE)
    ten = g.const(10.0, np.float64)
    position = g.op("Mul", g.op("Sub", g.slice(d, tgt, tgt + 3), g.slice(d, ee, ee + 3)), ten)
    a = [g.slice(d, tgt + 3 + k, tgt + 4 + k) for k in range(4)]           # target quaternion x, y, z, w
    b = [g.slice(d, ee + 3 + k, ee + 4 + k) for k in range(4)]             # end effector's
    b = [g.op("Neg", b[0]), g.op("Neg", b[1]), g.op("Neg", b[2]), b[3]]    # its conjugate
    ax, ay, az, aw = a
    bx, by, bz, bw = b

    def mul(p, q):
        return g.op("Mul", p, q)

    def add(*terms):
        out = terms[0]
        for t in terms[1:]:
            out = g.op("Add", out, t)
        return out

    x = add(mul(aw, bx), mul(ax, bw), mul(ay, bz), g.op("Neg", mul(az, by)))
    y = add(mul(aw, by), g.op("Neg", mul(ax, bz)), mul(ay, bw), mul(az, bx))
    z = add(mul(aw, bz), mul(ax, by), g.op("Neg", mul(ay, bx)), mul(az, bw))
    w = add(mul(aw, bw), g.op("Neg", mul(ax, bx)), g.op("Neg", mul(ay, by)), g.op("Neg", mul(az, bz)))
    zero, one = g.const(0.0, np.float64), g.const(1.0, np.float64)
    sign = g.op("Where", g.op("Less", w, zero), g.const(-1.0, np.float64), one)
    x, y, z, w = (mul(v, sign) for v in (x, y, z, w))
    s = g.op("Sqrt", add(mul(x, x), mul(y, y), mul(z, z)))
    # 2 atan2(s, w) / s for s > 1e-12 (w >= 0 here: atan(s / w), or pi / 2 where w is 0);
    # else 2 / w for w > 0, else 0 (the zero quaternion of padding).
    two = g.const(2.0, np.float64)
    w_positive = g.op("Greater", w, zero)
    # (ONNX Runtime has no double Atan: the arctangent alone runs in float32.)
    ratio = g.op("Cast", g.op("Div", s, w), to=g.onnx.TensorProto.FLOAT)
    atan = g.op("Cast", g.op("Atan", ratio), to=g.onnx.TensorProto.DOUBLE)
    angle = g.op("Where", w_positive, atan, g.const(np.pi / 2, np.float64))
    k = g.op("Where", g.op("Greater", s, g.const(1e-12, np.float64)), g.op("Div", mul(two, angle), s),
             g.op("Where", w_positive, g.op("Div", two, w), zero))
    rotation = g.op("Mul", g.op("Concat", mul(k, x), mul(k, y), mul(k, z), axis=-1), ten)
    both = g.op("Concat", g.op("Cast", position, to=g.onnx.TensorProto.FLOAT),
                g.op("Cast", rotation, to=g.onnx.TensorProto.FLOAT), axis=-1)
    return both


def _joint_sincos(g: _Graph, seq: str) -> str:
    """features::compute's joint_sincos, (N, S, 12): sin and cos of the joints, zeros for padding
    (an element whose end-effector quaternion is all zeros)."""
    j, ee = OBSERVATION_LAYOUT["joints"], OBSERVATION_LAYOUT["ee"]
    q = g.op("Cast", g.slice(seq, j, j + 6), to=g.onnx.TensorProto.DOUBLE)
    trig = g.op("Cast", g.op("Concat", g.op("Sin", q), g.op("Cos", q), axis=-1), to=g.onnx.TensorProto.FLOAT)
    quat_abs = g.op("ReduceSum", g.op("Abs", g.slice(seq, ee + 3, ee + 7)), g.const([-1], np.int64), keepdims=1)
    pad = g.op("Equal", quat_abs, g.const(0.0))
    return g.op("Where", pad, g.const(0.0), trig)


def export_onnx(policy, path, opset: int = OPSET) -> Path:
    """Writes ``policy`` (an :class:`armada.Policy`, a policy file, or a shipped policy's name) to
    ``path`` as an ONNX model with the inputs and outputs of the module's table, and checks it
    with ``onnx.checker``. Returns the path. ImportError without the ``onnx`` package."""
    onnx = _require("onnx")
    policy = _policy(policy)
    arrays = policy.arrays()
    features = int(np.asarray(arrays["features"]).ravel()[0])
    K = int(np.asarray(arrays["components"]).ravel()[0])
    w_ih, w_hh = np.asarray(arrays["lstm.weight_ih_l0"]), np.asarray(arrays["lstm.weight_hh_l0"])
    H = w_hh.shape[1]
    g = _Graph(onnx)
    seq, length = "sequence", "length"
    parts = [seq]
    if features & _FEATURE_BITS["relative_target"]:
        parts.append(_relative_target(g, seq))
    if features & _FEATURE_BITS["joint_sincos"]:
        parts.append(_joint_sincos(g, seq))
    x = g.op("Concat", *parts, axis=-1) if len(parts) > 1 else seq
    if w_ih.shape[1] != _ELEMENT + sum(6 if b == 1 else 12 for b in _FEATURE_BITS.values() if features & b):
        raise ValueError(f"the policy's LSTM takes {w_ih.shape[1]} inputs, which its features do not explain")
    # PyTorch's gate blocks (i, f, g, o) in ONNX's order (i, o, f, c).
    order = [0, 3, 1, 2]

    def gates(m):
        return np.concatenate([m[k * H:(k + 1) * H] for k in order], axis=0)

    W = g.const(gates(w_ih)[None])
    R = g.const(gates(w_hh)[None])
    B = g.const(np.concatenate([gates(np.asarray(arrays["lstm.bias_ih_l0"])),
                                gates(np.asarray(arrays["lstm.bias_hh_l0"]))])[None])
    running = g.op("Greater", length, g.const(0, np.int32))
    lens = g.op("Max", length, g.const(1, np.int32))  # an empty sequence runs one (ignored) step
    time_major = g.op("Transpose", x, perm=[1, 0, 2])
    _, y_h = g.op("LSTM", time_major, W, R, B, lens, outputs=2, hidden_size=H)
    h = g.op("Squeeze", y_h, g.const([0], np.int64))
    layer = 0
    while f"mlp.{layer}.weight" in arrays:
        h = g.op("Tanh", g.op("Gemm", h, g.const(arrays[f"mlp.{layer}.weight"]), g.const(arrays[f"mlp.{layer}.bias"]),
                              transB=1))
        layer += 1
    keep = g.op("Unsqueeze", running, g.const([1], np.int64))
    head = g.op("Where", keep, h, g.const(0.0), hint="head")
    if K == 1:
        action = g.slice(head, 0, 6)
    else:
        logits = g.op("Mul", g.slice(head, 12 * K, 13 * K), g.const(_LOGIT_SCALE))
        best = g.op("ArgMax", logits, axis=1, keepdims=1)  # the first of equal logits, as Policy.act
        means = g.op("Reshape", g.slice(head, 0, 6 * K), g.const([0, K, 6], np.int64))
        index = g.op("Expand", g.op("Unsqueeze", best, g.const([2], np.int64)), g.const([1, 1, 6], np.int64))
        action = g.op("Reshape", g.op("GatherElements", means, index, axis=1), g.const([-1, 6], np.int64))
    g.nodes.append(g.h.make_node("Identity", [action], ["action"]))
    g.nodes.append(g.h.make_node("Identity", [head], ["head"]))
    float_t, int_t = onnx.TensorProto.FLOAT, onnx.TensorProto.INT32
    graph = g.h.make_graph(
        g.nodes, "armada_policy",
        [g.h.make_tensor_value_info("sequence", float_t, ["N", "S", _ELEMENT]),
         g.h.make_tensor_value_info("length", int_t, ["N"])],
        [g.h.make_tensor_value_info("action", float_t, ["N", 6]),
         g.h.make_tensor_value_info("head", float_t, ["N", int(policy.output_size)])],
        initializer=g.inits)
    model = g.h.make_model(graph, producer_name="armada", opset_imports=[g.h.make_opsetid("", int(opset))])
    model.doc_string = ("armada policy: inputs sequence (N, S, 107) float32 and length (N,) int32; outputs action "
                        "(N, 6) float32 (deterministic) and head (N, O) float32 (raw outputs). See armada.onnx_export.")
    onnx.checker.check_model(model)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(path))
    return path


class OnnxPolicy:
    """An exported policy run by ONNX Runtime, with ``act`` as :class:`armada.Policy`'s (sampling
    off): observations {"sequence": (..., S, 107), "length": (...)} give actions (..., 6), float64.

    Args:
        path: a model written by :func:`export_onnx`.
        threads: ONNX Runtime's intra-op threads (1: one core, as the env's planners run).
    """

    uses_env = False

    def __init__(self, path, threads: int = 1):
        ort = _require("onnxruntime")
        options = ort.SessionOptions()
        options.intra_op_num_threads = int(threads)
        options.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        self.label = f"onnx ({Path(path).stem})"

    def run(self, observation: dict) -> tuple[np.ndarray, np.ndarray]:
        """(actions (..., 6) float32, raw outputs (..., O) float32) for ``observation``."""
        seq = np.asarray(observation["sequence"], np.float32)
        length = np.asarray(observation["length"], np.int32)
        if seq.shape[-1] != _ELEMENT or seq.shape[:-2] != length.shape:
            raise ValueError(f"expected sequences (..., S, {_ELEMENT}) and lengths (...), got {seq.shape} and "
                             f"{length.shape}")
        lead = length.shape
        action, head = self.session.run(["action", "head"], {
            "sequence": np.ascontiguousarray(seq.reshape(-1, *seq.shape[-2:])), "length": length.reshape(-1)})
        return action.reshape(*lead, 6), head.reshape(*lead, head.shape[-1])

    def act(self, observation: dict) -> np.ndarray:
        """The deterministic actions for ``observation`` (see the class)."""
        return self.run(observation)[0].astype(np.float64)




def add_arguments(sub) -> None:
    """``armada export-onnx``'s arguments, on the CLI's subparsers ``sub``."""
    p = sub.add_parser("export-onnx", help="write a policy network as an ONNX model (needs the onnx package)",
                       description="Writes POLICY (a policy file, or a shipped policy's name such as ur5) as an "
                                   "ONNX model: inputs sequence (N, S, 107) float32 and length (N,) int32, outputs "
                                   "action (N, 6) and head (N, O). With --check, ONNX Runtime runs it on env "
                                   "observations of 1-10 arms against Policy.act.")
    p.add_argument("policy", help="policy file (.armadapl) or shipped policy name")
    p.add_argument("out", help="the .onnx file to write")
    p.add_argument("--opset", type=int, default=OPSET, help=f"ONNX opset to declare (default {OPSET})")
    p.add_argument("--check", action="store_true",
                   help="also compare ONNX Runtime's actions with Policy.act's (needs onnxruntime)")


def agreement(policy, path, arms=range(1, 11), envs: int = 4, steps: int = 5, seed: int = 0) -> float:
    """The largest difference (rad) between ``Policy.act`` (sampling off) and ONNX Runtime's actions
    for the model at ``path`` on env observations of each team size in ``arms`` (``envs`` envs,
    ``steps`` steps each, the policy driving)."""
    from .envs import VecEnv
    policy = _policy(policy)
    saved = float(policy.temperature)
    policy.set_sampling(0.0, 0)
    runner, worst = OnnxPolicy(path), 0.0
    try:
        for n in arms:
            env = VecEnv(num_envs=envs, arms=n, threads=1)
            obs, _ = env.reset(seed=seed + n)
            for _ in range(steps):
                a = policy.act(obs)
                worst = max(worst, float(np.abs(a - runner.act(obs)).max()))
                obs, *_ = env.step(a)
    finally:
        policy.set_sampling(saved, 0)
    return worst


def command(args) -> int:
    """``armada export-onnx POLICY OUT``."""
    import sys
    try:
        policy = _policy(args.policy)  # loaded once, for the export and the check
        path = export_onnx(policy, args.out, opset=args.opset)
    except (ImportError, ValueError, FileNotFoundError, RuntimeError, TypeError) as e:
        print(f"armada export-onnx: {e}", file=sys.stderr)
        return 2
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, opset {args.opset})")
    if args.check:
        try:
            worst = agreement(policy, path)
        except ImportError as e:
            print(f"armada export-onnx: {e}", file=sys.stderr)
            return 2
        print(f"ONNX Runtime against Policy.act on 1-10-arm observations: largest difference {worst:.2e} rad")
        return 0 if worst <= 1e-5 else 1
    return 0


__all__ = ["export_onnx", "OnnxPolicy", "agreement", "OPSET"]
