"""The policies shipped with armada (python/armada/policies/, inside the wheel).

Each shipped policy is an ARMADAPL file (:meth:`armada.Policy.load`) with a JSON sidecar that
records how it was trained (preset, run, budget), what it reached, and how it is meant to run:
its "planner" entry, an :class:`armada.PlannerSpec` (:func:`pretrained_spec`: the temperature at
which each arm samples its mixture component, the radius within which an arm homes on its target,
and the safety filter its actions pass through). :func:`pretrained_planner` gives a shipped policy
run that way (what ``armada evaluate`` and ``armada demo`` run by default);
:func:`pretrained_policy` gives the network alone, sampling as recorded.
"""

from __future__ import annotations

import json
from pathlib import Path

from . import _core
from .planner import PlannerSpec

POLICY_DIR = Path(__file__).resolve().parent / "policies"
DEFAULT = "ur5"


def available_policies() -> list[str]:
    """Names of the shipped policies."""
    return sorted(p.stem for p in POLICY_DIR.glob("*.armadapl"))


def pretrained_path(name: str = DEFAULT) -> Path:
    """The file of a shipped policy; FileNotFoundError naming the available ones otherwise."""
    path = POLICY_DIR / f"{name}.armadapl"
    if not path.exists():
        raise FileNotFoundError(f"no shipped policy {name!r}; available: {available_policies()}")
    return path


def policy_for_arms(num_arms: int) -> str:
    """The name of the shipped policy trained on the team size nearest ``num_arms`` (by the
    "arms" range of its training record; among equally near ranges the narrowest, so a
    specialist comes before a general policy that also holds the size; then the larger teams),
    or DEFAULT when no record says."""
    best, best_key = None, None
    for name in available_policies():
        arms = pretrained_info(name).get("arms")
        if not arms:
            continue
        gap = 0 if arms[0] <= num_arms <= arms[1] else min(abs(num_arms - arms[0]), abs(num_arms - arms[1]))
        key = (gap, arms[1] - arms[0], -arms[1])
        if best_key is None or key < best_key:
            best, best_key = name, key
    return best or DEFAULT


def _resolve(name: str | None, num_arms: int | None) -> str:
    if name is None:
        name = policy_for_arms(num_arms) if num_arms is not None else DEFAULT
    return name


def pretrained_spec(name: str = DEFAULT) -> PlannerSpec:
    """How a shipped policy is meant to run: the :class:`armada.PlannerSpec` its training record
    stores as "planner" (sampling temperature, homing radius, safety filter); the empty spec (the
    network alone, deterministic) where the record names none."""
    return PlannerSpec.from_dict(pretrained_info(name).get("planner"))


def pretrained_policy(name: str | None = None, num_arms: int | None = None, seed: int = 0) -> "_core.Policy":
    """A shipped policy, loaded for Eigen inference (no libtorch): ``name``, or the one trained
    for teams nearest ``num_arms`` (see :func:`policy_for_arms`), or DEFAULT. A mixture head samples
    its components at the temperature of its spec (:func:`pretrained_spec`; ``Policy.set_sampling(T,
    seed)``); ``set_sampling(0)`` makes it deterministic. The network alone: :func:`pretrained_planner`
    adds the homing and the safety filter of its spec."""
    name = _resolve(name, num_arms)
    spec = PlannerSpec(temperature=pretrained_spec(name).temperature)
    return spec.build(_core.Policy.load(str(pretrained_path(name))), seed=seed)


def load_planner(path=None, spec: PlannerSpec | None = None, seed: int = 0):
    """The policy in the file ``path`` run as ``spec`` (:meth:`armada.PlannerSpec.build`, from
    ``seed``). ``path`` None: the DEFAULT shipped network, run as its record says where ``spec`` is
    None; a file with ``spec`` None: the network alone as it is (deterministic)."""
    if path is None:
        return pretrained_planner(DEFAULT, seed=seed, spec=spec)
    policy = _core.Policy.load(str(path))
    return policy if spec is None else spec.build(policy, seed=seed)


def pretrained_planner(name: str | None = None, num_arms: int | None = None, seed: int = 0,
                       spec: PlannerSpec | None = None):
    """A shipped policy as it is evaluated and demonstrated: its network run as the spec of its
    record (:func:`pretrained_spec`; ``spec`` replaces it), sampling from ``seed``: each arm homing
    near its target (:class:`armada.Homing`), behind the safety filter (:class:`armada.Shielded`);
    each part only where the spec names it. ``act(obs)`` takes VecEnv, MultiArmEnv or PettingZoo
    observations like :meth:`armada.Policy.act`; :func:`sampling_policy` finds the policy inside."""
    name = _resolve(name, num_arms)
    spec = pretrained_spec(name) if spec is None else spec
    planner = spec.build(_core.Policy.load(str(pretrained_path(name))), seed=seed)
    if not isinstance(planner, _core.Policy):
        planner.label = f"{name}{spec.label()}"
    return planner


def innermost(planner):
    """The planner inside a planner made of wrappers (:class:`armada.Shielded`,
    :class:`armada.Homing`: each holds the one it wraps as ``planner``); itself if it wraps none."""
    while hasattr(planner, "planner"):
        planner = planner.planner
    return planner


def sampling_policy(planner) -> "_core.Policy":
    """The :class:`armada.Policy` inside a planner made of wrappers (:func:`innermost`)."""
    policy = innermost(planner)
    if not isinstance(policy, _core.Policy):
        raise TypeError(f"expected a policy or a wrapper of one, got {type(policy).__name__}")
    return policy


def pretrained_info(name: str = DEFAULT) -> dict:
    """The training record of a shipped policy (its JSON sidecar), or {} when it has none."""
    sidecar = pretrained_path(name).with_suffix(".json")
    return json.loads(sidecar.read_text()) if sidecar.exists() else {}


class ShippedPolicies:
    """The shipped policies as one planner: each env's team is driven by the policy trained for
    the nearest team size (:func:`policy_for_arms`), run as its spec says (:func:`pretrained_planner`).
    ``act`` takes VecEnv observations (E, A, S, 107) or a MultiArmEnv observation (A, S, 107) like
    :meth:`armada.Policy.act`.

    Args:
        spec: a :class:`armada.PlannerSpec` that every shipped policy runs as instead of its
            record's (``evaluate(spec=...)`` with the shipped policies); None: each its own.
        seed: the first seed of the sampling streams (see :meth:`reseed`).
    """

    def __init__(self, spec: PlannerSpec | None = None, seed: int = 0):
        self.spec = spec
        self.seed = int(seed)
        self._by_name: dict = {}
        self._by_arms: dict = {}
        names = sorted({policy_for_arms(n) for n in range(1, 11)})
        settings = "; ".join(f"{n}{self.spec_of(n).label()}" for n in names)
        self.label = f"policy (shipped {settings})"
        """The evaluation label: the policies each team size gets from :func:`policy_for_arms`
        for 1-10 arms (today ``ur5`` for every size), with their specs."""

    def spec_of(self, name: str) -> PlannerSpec:
        """The spec the shipped policy ``name`` runs as here."""
        return pretrained_spec(name) if self.spec is None else self.spec

    def _name(self, num_arms: int) -> str:
        # Resolved once per team size: act() runs every step, the training records are files.
        if num_arms not in self._by_arms:
            self._by_arms[num_arms] = policy_for_arms(num_arms)
        return self._by_arms[num_arms]

    def _planner(self, name: str):
        if name not in self._by_name:
            self._by_name[name] = pretrained_planner(name, seed=self.seed, spec=self.spec)
        return self._by_name[name]

    def reseed(self, seed: int) -> None:
        """Restarts every sampling policy's stream at ``seed`` (``evaluate`` does so at each
        chunk, so that reruns, resumed chunks and Ray workers draw the same components)."""
        self.seed = int(seed)
        for planner in self._by_name.values():
            policy = sampling_policy(planner)
            if policy.temperature > 0:
                policy.set_sampling(policy.temperature, self.seed)

    def reset(self) -> None:
        """Forgets what the planners remember of earlier episodes (:func:`armada.escape.forget`)."""
        from .escape import forget
        for planner in self._by_name.values():
            forget(planner)

    def act(self, observation: dict):
        import numpy as np
        seq, length = np.asarray(observation["sequence"]), np.asarray(observation["length"])
        if seq.ndim == 3:  # one env
            return self._planner(self._name(max(1, int((length > 0).sum())))).act(observation)
        teams = (length > 0).sum(axis=1)
        names = np.array([self._name(max(1, int(n))) for n in teams])
        if (names == names[0]).all():  # one policy for every team: one call, as the policy alone
            return self._planner(str(names[0])).act(observation)
        out = np.zeros(length.shape + (6,))
        for name in np.unique(names):  # each policy acts on its teams together
            rows = names == name
            out[rows] = self._planner(str(name)).act({"sequence": seq[rows], "length": length[rows]})
        return out
