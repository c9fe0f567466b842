"""Drawing multi-arm teams: a small perspective renderer of the arms' collision geometry
(Pillow), and helpers that record an episode as an animated GIF or MP4.

The renderer draws what the collision checker sees: by default every link's convex hull (the
exact geometry of the native backend, flat-shaded, back faces culled), or with
``style="capsules"`` every capsule of the conservative model; an arm that collides is red. It
also draws the bases, a ground grid and each arm's target as a coordinate triad. It needs no
OpenGL or display.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import _core

# Arm colours (RGB); red is kept for colliding arms.
PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75), (227, 119, 194),
           (127, 127, 127), (188, 189, 34), (23, 190, 207), (57, 59, 121)]
COLLISION_COLOR = (214, 39, 40)


def _quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def team_frame(bases: np.ndarray) -> tuple[np.ndarray, float]:
    """(centre (3,), radius) of the view that frames a team with bases (n, 7): the bases' mean
    at 0.35 m up, and a disk round every base with room for the arms' reach."""
    bases = np.asarray(bases, float).reshape(-1, 7)
    centre = np.array([bases[:, 0].mean(), bases[:, 1].mean(), 0.35])
    return centre, float(np.max(np.linalg.norm(bases[:, :2] - centre[:2], axis=1))) + 0.9


def link_hulls(model: _core.ArmModel) -> list:
    """Each link's convex hull as (link name, vertices (k, 3) float64 in the link frame,
    triangles (m, 3) int64, counter-clockwise seen from outside): the model's exact geometry."""
    return [(h["link"], np.asarray(h["vertices"], float), np.asarray(h["triangles"], np.int64))
            for h in model.convex_polytopes()]


class Renderer:
    """Perspective drawings of teams of arms.

    Args:
        width, height: image size in pixels.
        azimuth, elevation: camera direction in degrees (the camera looks at the team's centre).
        model: the arm model (default: the UR5).
        zoom: magnification over the default framing, which fits a disk round every base into
            the image's shorter side (a long line of arms fills a wide image at about 2).
        style: "hulls" (the links' convex hulls, the exact collision geometry; the default) or
            "capsules" (the conservative capsule model).
    """

    STYLES = ("hulls", "capsules")

    def __init__(self, width: int = 640, height: int = 480, azimuth: float = -60.0, elevation: float = 30.0,
                 model: _core.ArmModel | None = None, zoom: float = 1.0, style: str = "hulls"):
        if width < 16 or height < 16:
            raise ValueError(f"expected an image of at least 16 x 16 pixels, got {width} x {height}")
        if not zoom > 0:
            raise ValueError(f"expected a zoom > 0, got {zoom}")
        if style not in self.STYLES:
            raise ValueError(f"expected a style in {self.STYLES}, got {style!r}")
        self.style = style
        self.zoom = float(zoom)
        self.width, self.height = int(width), int(height)
        self.azimuth, self.elevation = math.radians(azimuth), math.radians(elevation)
        self.model = model or _core.ArmModel.ur5()
        self._frame_key = None
        self._hulls = None

    # -- camera ---------------------------------------------------------------------------------
    def _fit_camera(self, bases: np.ndarray) -> None:
        centre, radius = team_frame(bases)
        key = (tuple(np.round(centre, 6)), round(radius, 6))
        if key == self._frame_key:
            return
        self._frame_key = key
        d = np.array([math.cos(self.elevation) * math.cos(self.azimuth),
                      math.cos(self.elevation) * math.sin(self.azimuth), math.sin(self.elevation)])
        distance = 3.0 * radius
        self.eye = centre + distance * d
        self.forward = -d
        self.right = np.cross(self.forward, [0.0, 0.0, 1.0])
        self.right /= np.linalg.norm(self.right)
        self.up = np.cross(self.right, self.forward)
        self.focal = self.zoom * 0.5 * min(self.width, self.height) / (0.8 * radius / distance)
        self.ground_centre, self.ground_radius = centre, radius

    def project(self, points: np.ndarray):
        """Pixel coordinates (N, 2) and depths (N,) of world points (N, 3)."""
        v = np.asarray(points, dtype=float) - self.eye
        depth = v @ self.forward
        depth = np.maximum(depth, 1e-6)
        u = 0.5 * self.width + self.focal * (v @ self.right) / depth
        w = 0.5 * self.height - self.focal * (v @ self.up) / depth
        return np.stack([u, w], axis=1), depth

    # -- drawing --------------------------------------------------------------------------------
    def draw_team(self, base_poses, joint_positions, target_poses=None, colliding=None, caption: str = "") -> np.ndarray:
        """An RGB image (height, width, 3) uint8 of a team: base_poses (n, 7), joint_positions
        (n, 6), optional target_poses (n, 7) and colliding flags (n,)."""
        from PIL import Image, ImageDraw

        bases = np.asarray(base_poses, dtype=float).reshape(-1, 7)
        q = np.asarray(joint_positions, dtype=float).reshape(-1, 6)
        if len(q) != len(bases):
            raise ValueError(f"expected joint_positions of shape ({len(bases)}, 6), got {q.shape}")
        n = len(bases)
        colliding = np.zeros(n, bool) if colliding is None else np.asarray(colliding, bool).reshape(n)
        self._fit_camera(bases)
        img = Image.new("RGB", (self.width, self.height), (246, 246, 243))
        draw = ImageDraw.Draw(img)
        self._draw_ground(draw)

        # Bases: dark discs on the ground.
        for b in bases:
            ring = b[:3] + 0.09 * np.stack([np.cos(np.linspace(0, 2 * np.pi, 24)),
                                            np.sin(np.linspace(0, 2 * np.pi, 24)), np.zeros(24)], axis=1)
            ring[:, 2] = -0.01
            px, _ = self.project(ring)
            draw.polygon([tuple(p) for p in px], fill=(90, 90, 90))

        if self.style == "hulls":
            self._draw_hulls(draw, bases, q, colliding)
        else:
            self._draw_capsules(draw, bases, q, colliding)

        # Targets: a coordinate triad and a ring in the arm's colour.
        if target_poses is not None:
            targets = np.asarray(target_poses, dtype=float).reshape(-1, 7)
            for i, t in enumerate(targets):
                R = _quat_to_matrix(t[3:])
                origin, _ = self.project(t[None, :3])
                o = tuple(origin[0])
                for axis, col in zip(R.T, [(220, 40, 40), (40, 170, 40), (40, 70, 220)]):
                    tip, _ = self.project((t[:3] + 0.08 * axis)[None])
                    draw.line([o, tuple(tip[0])], fill=col, width=3)
                ring = 6
                draw.ellipse([o[0] - ring, o[1] - ring, o[0] + ring, o[1] + ring],
                             outline=PALETTE[i % len(PALETTE)], width=2)
        if caption:
            draw.text((8, 8), caption, fill=(20, 20, 20))
        return np.asarray(img)

    def _draw_capsules(self, draw, bases, q, colliding) -> None:
        """Every capsule far to near (painter's algorithm), outlined for legibility."""
        items = []
        for i in range(len(bases)):
            caps = self.model.capsules(q[i], bases[i])
            color = COLLISION_COLOR if colliding[i] else PALETTE[i % len(PALETTE)]
            for c in caps:
                px, depth = self.project(c[:6].reshape(2, 3))
                items.append((float(depth.mean()), px, float(self.focal * c[6] / depth.mean()), color))
        items.sort(key=lambda it: -it[0])
        near, far = (min(it[0] for it in items), max(it[0] for it in items)) if items else (1.0, 1.0)
        for depth, px, r, color in items:
            shade = 1.0 - 0.35 * (depth - near) / max(far - near, 1e-9)
            fill = tuple(int(255 - (255 - ch) * shade) for ch in color)
            edge = tuple(int(ch * 0.55) for ch in fill)
            self._capsule(draw, px, r + 1.2, edge)
            self._capsule(draw, px, r, fill)

    def _draw_hulls(self, draw, bases, q, colliding) -> None:
        """Every link's convex hull: its front faces, far to near, flat-shaded by a light from
        over the camera's left shoulder (faces turned to it take the arm's colour itself)."""
        if self._hulls is None:
            self._hulls = link_hulls(self.model)
        light = -self.forward + 0.6 * self.up - 0.4 * self.right
        light /= np.linalg.norm(light)
        depths, polygons, colors = [], [], []
        for i in range(len(bases)):
            color = np.array(COLLISION_COLOR if colliding[i] else PALETTE[i % len(PALETTE)], float)
            for link, vertices, triangles in self._hulls:
                pose = self.model.frame_pose(link, q[i], bases[i])
                world = vertices @ _quat_to_matrix(pose[3:]).T + pose[:3]
                tri = world[triangles]                                   # (m, 3, 3)
                normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
                normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
                centre = tri.mean(axis=1)
                front = np.einsum("ij,ij->i", normal, centre - self.eye) < 0
                if not front.any():
                    continue
                tri, normal, centre = tri[front], normal[front], centre[front]
                px, _ = self.project(tri.reshape(-1, 3))
                shade = np.clip(0.45 + 0.75 * (normal @ light), 0.35, 1.0)
                depths.append((centre - self.eye) @ self.forward)
                polygons.append(px.reshape(-1, 3, 2))
                colors.append(np.rint(color[None] * shade[:, None]).astype(int))
        if not depths:
            return
        depth, poly, rgb = np.concatenate(depths), np.concatenate(polygons), np.concatenate(colors)
        for k in np.argsort(-depth, kind="stable"):
            draw.polygon([tuple(p) for p in poly[k]], fill=tuple(int(c) for c in rgb[k]))

    def _draw_ground(self, draw) -> None:
        c, r = self.ground_centre, self.ground_radius
        ticks = np.arange(-math.ceil(r / 0.25), math.ceil(r / 0.25) + 1) * 0.25
        for t in ticks:
            for a, b in (((c[0] + t, c[1] - r), (c[0] + t, c[1] + r)), ((c[0] - r, c[1] + t), (c[0] + r, c[1] + t))):
                px, _ = self.project(np.array([[a[0], a[1], -0.01], [b[0], b[1], -0.01]]))
                draw.line([tuple(px[0]), tuple(px[1])], fill=(214, 214, 208), width=1)

    @staticmethod
    def _capsule(draw, px: np.ndarray, r: float, color) -> None:
        (x0, y0), (x1, y1) = px
        r = max(r, 0.8)
        draw.line([(x0, y0), (x1, y1)], fill=color, width=max(1, int(round(2 * r))))
        for x, y in ((x0, y0), (x1, y1)):
            draw.ellipse([x - r, y - r, x + r, y + r], fill=color)


def save_animation(frames, path: str, fps: int = 20) -> str:
    """Writes RGB frames (each (H, W, 3) uint8) as an animated GIF (Pillow) or, for a path
    ending in .mp4, an MP4 (needs imageio with imageio-ffmpeg). Returns the path."""
    frames = [np.asarray(f, dtype=np.uint8) for f in frames]
    if not frames:
        raise ValueError("expected at least one frame")
    suffix = Path(path).suffix.lower()
    if suffix == ".gif":
        from PIL import Image
        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=max(1, int(1000 / fps)), loop=0,
                       optimize=False)
    elif suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError as e:
            raise ImportError("writing MP4 needs imageio and imageio-ffmpeg: pip install imageio imageio-ffmpeg") from e
        imageio.mimsave(path, frames, fps=fps)
    else:
        raise ValueError(f"expected a .gif or .mp4 path, got {path!r}")
    return path


def record_episode(env, policy, path: str | None = None, seed: int | None = None, max_steps: int | None = None,
                   fps: int = 20, every: int = 1) -> dict:
    """Runs one episode of a :class:`armada.MultiArmEnv` (created with render_mode="rgb_array")
    with ``policy(observation) -> action`` and records it; writes a GIF / MP4 when ``path`` is
    given. Returns a dict with frames, steps, success, collided (per arm) and the final errors."""
    if env.render_mode != "rgb_array":
        raise ValueError("expected an env created with render_mode='rgb_array'")
    obs, info = env.reset(seed=seed)
    frames = [env.render()]
    steps, terminated, truncated = 0, False, False
    limit = max_steps if max_steps is not None else env.config.max_steps
    while not (terminated or truncated) and steps < limit:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        steps += 1
        if steps % every == 0 or terminated or truncated:
            frames.append(env.render())
    n = int(info["num_arms"])
    result = {"frames": frames, "steps": steps, "success": bool(info["success"]),
              "collided": np.asarray(info["collided"][:n]), "reached": np.asarray(info["reached"][:n]),
              "position_error": np.asarray(info["position_error"][:n]),
              "orientation_error": np.asarray(info["orientation_error"][:n])}
    if path:
        save_animation(frames, path, fps=fps)
    return result
