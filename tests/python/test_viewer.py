"""The 3D viewer (issue 35, item 4): an episode served to a browser with the links' hulls,
targets and trajectories, scrubbable in time; checked by loading the page in headless Chromium."""

import shutil

import numpy as np
import pytest
from PIL import Image

import armada
from armada import viewer
from armada.render import PALETTE

pytest.importorskip("viser", reason="the 3D viewer needs viser (pip install '.[viewer]')")


@pytest.fixture(scope="module")
def episode():
    tasks = armada.generate_tasks(2, arms=(2, 2), seed=4)
    return viewer.record(armada.JacobianBaseline(), tasks, index=1, max_steps=30)


def test_record_keeps_the_team_s_trajectory(episode):
    e = episode
    assert e.joints.shape == (e.steps + 1, 2, 6) and e.targets.shape == (e.steps + 1, 2, 7)
    assert 0 < e.steps <= 30 and e.collided.shape == (e.steps + 1, 2)
    assert np.abs(e.joints[-1] - e.joints[0]).max() > 0.01  # the arms moved
    with pytest.raises(ValueError, match="task index"):
        viewer.record(armada.JacobianBaseline(), armada.generate_tasks(1, arms=(1, 1), seed=0), index=3)


def test_the_viewer_places_each_link_at_its_frame_and_scrubs_in_time(episode):
    v = viewer.Viewer(episode, port=0)
    try:
        model = armada.ArmModel.ur5()
        k = episode.steps
        v.show_step(k)
        assert int(v.slider.value) == k
        for i in range(2):
            for (link, _, _), handle in zip(v._hulls, v._links[i]):
                pose = model.frame_pose(link, episode.joints[k, i], episode.base_poses[i])
                np.testing.assert_allclose(handle.position, pose[:3], atol=1e-9)
        before = np.array(v._links[0][3].position)
        v.show_step(0)
        assert np.abs(np.array(v._links[0][3].position) - before).max() > 1e-4
    finally:
        v.close()
    with pytest.raises(ValueError, match="base poses"):
        viewer.Viewer()


@pytest.mark.skipif(not any(shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome")),
                    reason="no Chromium to load the page in (apt-get install chromium)")
def test_the_page_shows_the_arms_in_headless_chromium(episode, tmp_path):
    v = viewer.Viewer(episode, port=0)
    try:
        path = viewer.screenshot(v.url, str(tmp_path / "page.png"), size=(800, 600), viewer=v)
    finally:
        v.close()
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    assert img.shape == (600, 800, 3)
    # Each arm's hull meshes are on the page in (shades of) its colour: pixels whose colour
    # points the same way as the arm's, away from the grey of the grid and the white page.
    for i in range(2):
        c = np.array(PALETTE[i], float)
        norm = np.linalg.norm(img, axis=-1) * np.linalg.norm(c) + 1e-9
        similar = (img @ c) / norm > 0.985
        saturated = img.max(-1) - img.min(-1) > 60
        # On failure, say what the page showed instead (CI keeps only the text).
        white = float((img.min(-1) > 245).mean())
        assert (similar & saturated).sum() > 200, (
            f"arm {i}: {(similar & saturated).sum()} pixels of its colour; the page is {white:.0%} white, "
            f"{len(np.unique(img.reshape(-1, 3), axis=0))} distinct colours")


def test_live_runs_the_planner_through_the_viewer():
    tasks = armada.generate_tasks(1, arms=(1, 1), seed=2)
    e = viewer.live(armada.JacobianBaseline(), tasks, viewer_kwargs={"port": 0}, realtime=False,
                    config={"max_steps": 10})
    try:
        assert 1 <= e.steps <= 10 and e.joints.shape == (e.steps + 1, 1, 6)
    finally:
        e.viewer.close()
