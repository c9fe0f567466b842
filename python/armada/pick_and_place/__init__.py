"""Bin pick-and-place with four UR5 + Robotiq 2F-85 arms on Bullet physics (the paper's
section 5.2), driven by the shipped planner. Needs PyBullet: ``pip install "armada[pick-and-place]"``.

- :func:`pick_and_place`: N seeded runs, their rows and a summary (``armada pick-and-place``).
- :func:`run_one`: one run; :class:`PickAndPlaceOptions`: what a run may vary.
- :mod:`.scene`: the scene built from the shipped data (``scene.json``); :mod:`.observe`: the
  planner's observations of arms that the physics moves.
"""

from .batch import pick_and_place, summarize  # noqa: F401
from .run import PickAndPlaceOptions, run_one  # noqa: F401
from .scene import object_names  # noqa: F401

__all__ = ["pick_and_place", "summarize", "PickAndPlaceOptions", "run_one", "object_names"]
