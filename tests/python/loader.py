"""The one loader of the repository's tool and study scripts (scripts/, research/) as modules, for
the tests that call their functions."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def load(relative: str):
    """The module of the script at ``relative`` (to the repository root), e.g. "research/team_gap.py"."""
    path = ROOT / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    return module
