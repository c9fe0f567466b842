import os

import pytest

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared")
UR5_URDF = os.path.abspath(os.path.join(SHARED, "assets", "ur5", "ur5.urdf"))


@pytest.fixture
def ur5_urdf():
    if not os.path.exists(UR5_URDF):
        pytest.skip(f"UR5 assets not found at {UR5_URDF} (../shared/assets/ur5 beside the repository)")
    return UR5_URDF
