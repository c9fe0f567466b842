"""The policies shipped with armada (python/armada/policies/, inside the wheel).

Each shipped policy is an ARMADAPL file (:meth:`armada.Policy.load`) with a JSON sidecar that
records how it was trained (preset, run, budget) and what it reached.
"""

from __future__ import annotations

import json
from pathlib import Path

from . import _core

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


def pretrained_policy(name: str | None = None, num_arms: int | None = None) -> "_core.Policy":
    """A shipped policy, loaded for Eigen inference (no libtorch): ``name``, or the one trained
    for teams nearest ``num_arms`` (see :func:`policy_for_arms`), or DEFAULT."""
    if name is None:
        name = policy_for_arms(num_arms) if num_arms is not None else DEFAULT
    return _core.Policy.load(str(pretrained_path(name)))


def pretrained_info(name: str = DEFAULT) -> dict:
    """The training record of a shipped policy (its JSON sidecar), or {} when it has none."""
    sidecar = pretrained_path(name).with_suffix(".json")
    return json.loads(sidecar.read_text()) if sidecar.exists() else {}


class ShippedPolicies:
    """The shipped policies as one planner: each env's team is driven by the policy trained for
    the nearest team size (:func:`policy_for_arms`). ``act`` takes VecEnv observations (E, A, S,
    107) or a MultiArmEnv observation (A, S, 107) like :meth:`armada.Policy.act`."""

    label = "policy (shipped)"
    """The evaluation label. Each team size gets the policy :func:`policy_for_arms` names (today
    ``ur5`` for every size)."""

    def __init__(self):
        self._by_name: dict[str, "_core.Policy"] = {}
        self._by_arms: dict[int, "_core.Policy"] = {}

    def _policy(self, num_arms: int) -> "_core.Policy":
        # Resolved once per team size: act() runs every step, the training records are files.
        if num_arms not in self._by_arms:
            name = policy_for_arms(num_arms)
            if name not in self._by_name:
                self._by_name[name] = pretrained_policy(name)
            self._by_arms[num_arms] = self._by_name[name]
        return self._by_arms[num_arms]

    def act(self, observation: dict):
        import numpy as np
        seq, length = np.asarray(observation["sequence"]), np.asarray(observation["length"])
        if seq.ndim == 3:  # one env
            return self._policy(max(1, int((length > 0).sum()))).act(observation)
        teams = (length > 0).sum(axis=1)
        out = np.zeros(length.shape + (6,))
        for n in np.unique(teams):
            rows = teams == n
            out[rows] = self._policy(max(1, int(n))).act({"sequence": seq[rows], "length": length[rows]})
        return out
