import os

import pytest

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared")
UR5_URDF = os.path.abspath(os.path.join(SHARED, "assets", "ur5", "ur5.urdf"))


@pytest.fixture
def ur5_urdf():
    if not os.path.exists(UR5_URDF):
        pytest.skip(f"UR5 assets not found at {UR5_URDF} (../shared/assets/ur5 beside the repository)")
    return UR5_URDF


# The order in which scripts/test.sh's workers take the test files (`--dist loadfile
# --no-loadscope-reorder`: each file runs whole on one worker, in this order): the longest files
# (seconds on a 2-core machine, from `pytest --durations`) first, so that the short ones fill in
# beside them instead of one long file running alone at the end. Each worker also queues the
# file after its first, so the third and fourth are quick ones: the worker that runs test_ray.py
# does not hold a long file back behind it.
LONGEST_FIRST = ("test_ray.py", "test_policy.py", "test_rooms.py", "test_robot.py", "test_train.py", "test_bc.py",
                 "test_golden.py", "test_notebooks.py", "test_pretrained.py", "test_pick_and_place.py",
                 "test_fit_capsules.py", "test_distill.py")


def pytest_collection_modifyitems(config, items):
    def rank(item):
        name = os.path.basename(str(item.fspath))
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)
    items.sort(key=rank)  # stable: the tests of a file keep their order
