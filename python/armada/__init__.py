"""armada: decentralized multi-arm motion planning.

The C++ core lives in the extension ``armada._core`` (no libtorch). This package re-exports its
public classes:

- :class:`ArmModel` -- arm kinematics (FK, Jacobian, IK) and the capsule collision model;
  ``ArmModel.ur5()`` is the shipped UR5.
- :class:`Team` -- n arms at fixed base poses ``(n, 7)`` ``[x, y, z, qx, qy, qz, qw]``.
- :class:`CollisionChecker` -- self, arm-arm and ground checks on composite configurations
  ``Q (n, 6)``, with backends ``"native"`` (default), ``"fcl"`` and ``"bullet"``.
- :func:`generate_tasks` / :class:`TaskSet` -- the paper's task generator and task files.
- :class:`VecEnv`, :class:`MultiArmEnv` (``armada/MultiArm-v0``), :func:`envs.parallel_env` --
  the multi-arm environment for Gymnasium and PettingZoo, stepped in C++ (:mod:`armada.envs`);
  :class:`EnvConfig` its options.
- :class:`BiRRT` (native / OMPL), :func:`path_to_actions`, :func:`plan_experts` /
  :class:`ExpertSet` -- the centralized expert and its demonstrations (:mod:`armada.expert`);
  :class:`ReplanningBiRRT` -- the paper's replanning BiRRT baseline for dynamic targets.
- :class:`Policy` -- the decentralized policy's Eigen forward pass (no libtorch), batched over
  every arm of every env; ``Policy.load(path)``, ``policy.act(observations)``.
  :data:`INPUT_FEATURES` names the features a network may derive from each observation element
  (``"relative_target"``: the target relative to the end effector; ``"joint_sincos"``).
- :class:`JacobianBaseline` -- the no-learning planner; :class:`Homing` gives any planner's arms
  its step near their targets, :class:`Escape` to arms that make no progress;
  :class:`SafetyFilter` and :class:`Shielded` scale any planner's actions down where an arm
  would come near a neighbour (decentralized); :mod:`armada.render` draws teams and writes
  episodes as GIF / MP4.
- :class:`PlannerSpec` -- how a policy runs as a planner (sampling temperature, homing, escape,
  safety filter), in one spec that records, evaluation, training, Ray and the CLI take whole.
- :func:`pretrained_policy` -- the shipped, trained policy; :func:`pretrained_planner` -- that policy
  run as it is shipped (its :func:`pretrained_spec`: sampled, homing, behind its safety
  filter); :mod:`armada.train` trains new ones (SAC with expert demonstrations, needs
  ``armada._learn``).
- :func:`evaluate` / :class:`EvaluationResult` / :func:`report` -- the paper's evaluation
  (:mod:`armada.evaluate`).
- :data:`isa` -- which build of the core this process runs (a portable wheel holds one per
  x86-64 level and picks the best this CPU runs).
- :func:`export_onnx` / :class:`OnnxPolicy` -- a policy network as an ONNX model, and that
  model run by ONNX Runtime (:mod:`armada.onnx_export`; the ``onnx`` extra).
"""

# First: the build of the C++ core this process runs (armada.isa; see armada._isa).
from ._isa import loaded as isa  # noqa: F401
from ._core import (ArmModel, CollisionChecker, IkResult, Team,  # noqa: F401
                    available_collision_backends)
from ._core import TaskSamplerOptions, check_layout, layout_difficulty, workcell_layout  # noqa: F401
from .layout import random_layout, sample_free_configuration  # noqa: F401
from .tasks import Task, TaskSet, difficulty_bin, generate_tasks  # noqa: F401
from ._core import INPUT_FEATURES, BatchedEnv, CurriculumLevel, EnvConfig, Policy  # noqa: F401
from . import envs  # noqa: F401  (registers armada/MultiArm-v0 with Gymnasium)
from .envs import MultiArmEnv, VecEnv, load_env_config, make_env, parallel_env  # noqa: F401
from .baselines import Homing, JacobianBaseline, ReplanningBiRRT  # noqa: F401
from .escape import Escape  # noqa: F401
from .episodes import run_episodes  # noqa: F401
from .safety import SafetyFilter, Shielded  # noqa: F401
from .planner import PlannerSpec  # noqa: F401
from .expert import (BiRRT, ExpertSet, PlanResult, available_planner_backends, decimate_path,  # noqa: F401
                     path_to_actions, plan_experts)
from .pretrained import available_policies, pretrained_planner, pretrained_policy, pretrained_spec  # noqa: F401
from .evaluate import EvaluationResult, evaluate  # noqa: F401
from .report import report  # noqa: F401
from .distill import DistillOptions, distill  # noqa: F401
from .onnx_export import OnnxPolicy, export_onnx  # noqa: F401  (onnx and onnxruntime load when used)

__version__ = "0.1.0"
__all__ = ["ArmModel", "CollisionChecker", "IkResult", "Team", "available_collision_backends",
           "random_layout", "sample_free_configuration", "TaskSamplerOptions", "layout_difficulty",
           "workcell_layout", "check_layout", "Task",
           "TaskSet", "difficulty_bin", "generate_tasks", "BatchedEnv", "CurriculumLevel", "EnvConfig", "envs",
           "MultiArmEnv", "VecEnv", "load_env_config", "make_env", "parallel_env", "JacobianBaseline", "Homing", "Escape",
           "run_episodes", "SafetyFilter", "Shielded", "PlannerSpec", "Policy", "INPUT_FEATURES", "ReplanningBiRRT",
           "BiRRT", "ExpertSet", "PlanResult", "available_planner_backends",
           "decimate_path", "path_to_actions", "plan_experts", "available_policies", "pretrained_policy",
           "pretrained_planner", "pretrained_spec",
           "EvaluationResult", "evaluate", "report", "DistillOptions", "distill", "export_onnx", "OnnxPolicy"]
