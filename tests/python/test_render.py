"""Rendering: the hull and capsule renderer and episode recording."""

import numpy as np
import pytest
from PIL import Image

import armada
from armada.render import COLLISION_COLOR, Renderer, record_episode, save_animation


def test_rgb_array_draws_the_team():
    env = armada.MultiArmEnv(num_arms=2, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    background = np.array([246, 246, 243])
    drawn = np.any(frame != background, axis=-1).mean()
    assert 0.02 < drawn < 0.9


def test_colliding_arms_are_drawn_red():
    r = Renderer(320, 240)
    bases = np.array([[0, 0, 0, 0, 0, 0, 1.0]])
    q = armada.ArmModel.ur5().home[None]
    red = np.all(r.draw_team(bases, q, colliding=[True]) == COLLISION_COLOR, axis=-1).sum()
    assert red > 50
    assert np.all(r.draw_team(bases, q, colliding=[False]) == COLLISION_COLOR, axis=-1).sum() == 0
    with pytest.raises(ValueError):
        r.draw_team(bases, np.zeros((2, 6)))


def test_record_episode_writes_a_gif(tmp_path):
    env = armada.MultiArmEnv(num_arms=2, render_mode="rgb_array", config={"max_steps": 6})
    path = tmp_path / "episode.gif"
    result = record_episode(env, armada.JacobianBaseline(), str(path), seed=3)
    assert path.exists()
    with Image.open(path) as gif:
        assert gif.n_frames == len(result["frames"]) == result["steps"] + 1
    with pytest.raises(ValueError, match="gif"):
        save_animation(result["frames"], str(tmp_path / "x.avi"))
    with pytest.raises(ValueError, match="render_mode"):
        record_episode(armada.MultiArmEnv(num_arms=1), armada.JacobianBaseline())


def test_save_animation_writes_an_mp4(tmp_path):
    frames = [np.full((64, 80, 3), 40 * k, np.uint8) for k in range(5)]
    path = save_animation(frames, str(tmp_path / "clip.mp4"), fps=10)
    data = open(path, "rb").read()
    assert len(data) > 100 and b"ftyp" in data[:64]


def test_links_are_drawn_as_their_hulls_by_default_capsules_on_request():
    bases = np.array([[0, 0, 0, 0, 0, 0, 1.0]])
    q = armada.ArmModel.ur5().home[None]
    background = np.array([246, 246, 243])
    hulls = Renderer(320, 240).draw_team(bases, q)
    capsules = Renderer(320, 240, style="capsules").draw_team(bases, q)
    arm = np.array(armada.render.PALETTE[0])
    # Both draw the arm in its colour (the hulls flat-shaded: faces turned to the light take it whole).
    for img in (hulls, capsules):
        assert np.any(np.all(np.abs(img.astype(int) - arm) <= 40, axis=-1))
    # The capsules contain the hulls: the conservative model covers more of the image.
    drawn_h = np.any(hulls != background, axis=-1).sum()
    drawn_c = np.any(capsules != background, axis=-1).sum()
    assert drawn_h < drawn_c
    assert np.any(hulls != capsules)
    with pytest.raises(ValueError, match="style"):
        Renderer(style="meshes")
