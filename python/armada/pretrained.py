"""The policies shipped with armada (python/armada/policies/, inside the wheel).

Each shipped policy is an ARMADAPL file (:meth:`armada.Policy.load`) with a JSON sidecar that
records how it was trained (preset, run, budget) and what it reached.
"""

from __future__ import annotations

import json
from pathlib import Path

from . import _core

POLICY_DIR = Path(__file__).resolve().parent / "policies"
DEFAULT = "ur5-static"


def available_policies() -> list[str]:
    """Names of the shipped policies."""
    return sorted(p.stem for p in POLICY_DIR.glob("*.armadapl"))


def pretrained_path(name: str = DEFAULT) -> Path:
    """The file of a shipped policy; FileNotFoundError naming the available ones otherwise."""
    path = POLICY_DIR / f"{name}.armadapl"
    if not path.exists():
        raise FileNotFoundError(f"no shipped policy {name!r}; available: {available_policies()}")
    return path


def pretrained_policy(name: str = DEFAULT) -> "_core.Policy":
    """A shipped policy, loaded for Eigen inference (no libtorch)."""
    return _core.Policy.load(str(pretrained_path(name)))


def pretrained_info(name: str = DEFAULT) -> dict:
    """The training record of a shipped policy (its JSON sidecar), or {} when it has none."""
    sidecar = pretrained_path(name).with_suffix(".json")
    return json.loads(sidecar.read_text()) if sidecar.exists() else {}
