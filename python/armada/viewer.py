"""A 3D viewer in the browser: a team's episode, or a live run, drawn with the links' real
shapes (their convex hulls, the exact collision geometry), the targets and the end effectors'
trajectories, scrubbable in time. Built on viser (``pip install ".[viewer]"``), which serves a
three.js page over a websocket.

    episode = armada.viewer.record(armada.pretrained_planner(), tasks, index=0)   # or any planner
    viewer = armada.viewer.Viewer(episode, port=8080)                       # http://127.0.0.1:8080
    viewer.wait()                                                           # until Ctrl-C

From the command line: ``armada view --arms 4 --seed 0`` (the shipped planner on a generated
task), ``armada view --tasks FILE --index K``, ``--live`` to watch the planner run step by step
instead of a recorded episode.

The page's controls: a "step" slider (the episode's time, 0.05 s per step), "play" and the
playback speed. An arm that collides is drawn red from its collision on, as the GIF renderer
draws it.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from . import _core
from .render import COLLISION_COLOR, PALETTE, link_hulls, team_frame


@dataclass
class Episode:
    """A team's trajectory: ``base_poses`` (n, 7), per step ``joints`` (T+1, n, 6), ``targets``
    (T+1, n, 7) and ``collided`` (T+1, n); ``success`` and the ``label`` of what planned it."""

    base_poses: np.ndarray
    joints: np.ndarray
    targets: np.ndarray
    collided: np.ndarray
    success: bool = False
    label: str = ""
    steps: int = field(init=False)

    def __post_init__(self):
        self.base_poses = np.asarray(self.base_poses, float).reshape(-1, 7)
        n = len(self.base_poses)
        self.joints = np.asarray(self.joints, float).reshape(-1, n, 6)
        self.targets = np.asarray(self.targets, float).reshape(len(self.joints), n, 7)
        self.collided = np.asarray(self.collided, bool).reshape(len(self.joints), n)
        self.steps = len(self.joints) - 1


def _one_task_env(tasks, index: int, config):
    """A MultiArmEnv that runs task ``index`` of the TaskSet ``tasks``."""
    from .envs import MultiArmEnv
    if not 0 <= int(index) < len(tasks):
        raise ValueError(f"expected a task index in [0, {len(tasks)}), got {index}")
    one = tasks.select([int(index)])
    return MultiArmEnv(num_arms=int(one.arm_counts[0]), tasks=one, config=config)


def _run(planner, tasks, index: int, config, seed: int, max_steps: int | None = None, each=None) -> Episode:
    """Runs ``planner`` on task ``index`` of ``tasks`` and returns its :class:`Episode`; ``each``
    (optional) is called with the bases, joints, targets and collision flags of the team after
    the reset and after every step, as they are taken."""
    from .escape import forget
    env = _one_task_env(tasks, index, config)
    forget(planner)
    obs, info = env.reset(seed=seed)
    c = env.core
    n = int(c.num_arms[0])
    bases, frames = c.base_poses[0, :n].copy(), []

    def keep() -> None:
        frames.append((c.joint_positions[0, :n].copy(), c.target_poses[0, :n].copy(), c.collided[0, :n].copy()))
        if each is not None:
            each(bases, *frames[-1])

    keep()
    limit = max_steps if max_steps is not None else env.config.max_steps
    done, steps = False, 0
    while not done and steps < limit:
        batch = {k: np.asarray(v)[None] for k, v in obs.items()}
        obs, _, terminated, truncated, info = env.step(np.asarray(planner.act(batch)).reshape(-1))
        steps += 1
        done = terminated or truncated
        keep()
    joints, targets, collided = (np.array(x) for x in zip(*frames))
    return Episode(bases, joints, targets, collided, success=bool(info["success"]),
                   label=getattr(planner, "label", type(planner).__name__))


def record(planner, tasks, index: int = 0, config=None, seed: int = 0, max_steps: int | None = None) -> Episode:
    """Runs ``planner`` (an object with ``act(observation)`` for a VecEnv's observations, as
    :func:`armada.run_episodes` takes) on task ``index`` of the TaskSet ``tasks`` and returns its
    :class:`Episode`."""
    return _run(planner, tasks, index, config, seed, max_steps)


def _wxyz(q_xyzw) -> tuple:
    x, y, z, w = (float(v) for v in q_xyzw)
    return (w, x, y, z)


class Viewer:
    """Serves a team in the browser (see the module docstring).

    Args:
        episode: the :class:`Episode` to show (its first step first); None for a team that
            :meth:`show` places step by step (a live run), whose ``base_poses`` must then be given.
        base_poses: the bases (n, 7), for a live run.
        host, port: where the page is served (default: this machine only, port 8080; 0 picks a
            free port, :attr:`port` says which).
        model: the arm model (default: the UR5).
    """

    def __init__(self, episode: Episode | None = None, base_poses=None, host: str = "127.0.0.1", port: int = 8080,
                 model: _core.ArmModel | None = None):
        try:
            import viser
        except ImportError as e:
            raise ImportError('the 3D viewer needs viser: pip install ".[viewer]" (or pip install viser)') from e
        if episode is None and base_poses is None:
            raise ValueError("expected an episode, or the base poses of a live run")
        self.model = model or _core.ArmModel.ur5()
        self.episode = episode
        bases = episode.base_poses if episode is not None else np.asarray(base_poses, float).reshape(-1, 7)
        self.bases = bases
        if int(port) == 0:
            import socket
            with socket.socket() as s:
                s.bind((host, 0))
                port = s.getsockname()[1]
        self.server = viser.ViserServer(host=host, port=int(port), verbose=False)
        self.host, self.port = host, int(port)
        self.url = f"http://{host}:{self.port}"
        self._hulls = [(link, v.astype(np.float32), f.astype(np.uint32)) for link, v, f in link_hulls(self.model)]
        scene = self.server.scene
        scene.set_up_direction("+z")
        # The first view: the team's centre from the GIF renderer's direction, far enough for
        # every arm's reach.
        centre, radius = team_frame(bases)
        camera = self.server.initial_camera
        camera.look_at = tuple(centre)
        camera.position = tuple(centre + 1.7 * radius * np.array([0.43, -0.75, 0.5]))
        camera.up = (0.0, 0.0, 1.0)
        scene.add_grid("/ground", width=6.0, height=6.0, cell_size=0.25, position=(0.0, 0.0, -0.001))
        self._links, self._targets = [], []
        for i, b in enumerate(bases):
            color = PALETTE[i % len(PALETTE)]
            scene.add_cylinder(f"/arm{i}/base_disc", radius=0.09, height=0.01, color=(90, 90, 90),
                               position=tuple(b[:3] - [0, 0, 0.005]))
            self._links.append([scene.add_mesh_simple(f"/arm{i}/{link}", v, f, color=color, flat_shading=True)
                                for link, v, f in self._hulls])
            self._targets.append(scene.add_frame(f"/arm{i}/target", axes_length=0.08, axes_radius=0.006))
        self._red = [False] * len(bases)
        self._step = 0
        if episode is not None:
            self._trajectories(episode)
            self._controls(episode)
            self.show_step(0)
        self.server.scene.set_global_visibility(True)

    # -- placing the team ----------------------------------------------------------------------
    def show(self, joints, targets=None, collided=None) -> None:
        """Places every arm at ``joints`` (n, 6), its target at ``targets`` (n, 7) and draws the
        arms with ``collided`` (n,) red."""
        q = np.asarray(joints, float).reshape(len(self.bases), 6)
        with self.server.atomic():
            for i, handles in enumerate(self._links):
                red = bool(collided[i]) if collided is not None else False
                for (link, _, _), handle in zip(self._hulls, handles):
                    pose = self.model.frame_pose(link, q[i], self.bases[i])
                    handle.position = tuple(pose[:3])
                    handle.wxyz = _wxyz(pose[3:])
                    if red != self._red[i]:
                        handle.color = COLLISION_COLOR if red else PALETTE[i % len(PALETTE)]
                self._red[i] = red
                if targets is not None:
                    t = np.asarray(targets, float).reshape(len(self.bases), 7)[i]
                    self._targets[i].position = tuple(t[:3])
                    self._targets[i].wxyz = _wxyz(t[3:])

    def show_step(self, step: int) -> None:
        """Shows step ``step`` of the episode."""
        e = self.episode
        k = int(np.clip(step, 0, e.steps))
        self._step = k
        self.show(e.joints[k], e.targets[k], e.collided[k])
        if int(self.slider.value) != k:
            self.slider.value = k  # its update handler finds the step shown

    def _trajectories(self, e: Episode) -> None:
        """Each end effector's path over the episode, as line segments in its arm's colour."""
        for i in range(len(e.base_poses)):
            points = np.array([self.model.ee_pose(e.joints[k, i], e.base_poses[i])[:3] for k in range(e.steps + 1)])
            if len(points) < 2:
                continue
            segments = np.stack([points[:-1], points[1:]], axis=1).astype(np.float32)
            color = np.array(PALETTE[i % len(PALETTE)], np.uint8)
            self.server.scene.add_line_segments(f"/arm{i}/trajectory", segments, np.broadcast_to(color, segments.shape),
                                                thickness=3.0, thickness_units="screen")

    def _controls(self, e: Episode) -> None:
        gui = self.server.gui
        gui.add_markdown(f"**{e.label}**: {'success' if e.success else 'failure'} after {e.steps} steps "
                         f"({e.steps * 0.05:.2f} s)")
        self.slider = gui.add_slider("step", min=0, max=max(e.steps, 1), step=1, initial_value=0)
        self.playing = gui.add_checkbox("play", initial_value=False)
        self.speed = gui.add_slider("speed (x real time)", min=0.1, max=4.0, step=0.1, initial_value=1.0)

        @self.slider.on_update
        def _(_event) -> None:
            if int(self.slider.value) != self._step:
                self.show_step(int(self.slider.value))

        def play() -> None:
            while not self._closed:
                if self.playing.value and e.steps > 0:
                    self.slider.value = (int(self.slider.value) + 1) % (e.steps + 1)
                time.sleep(0.05 / max(float(self.speed.value), 1e-3))

        self._closed = False
        threading.Thread(target=play, daemon=True).start()

    # -- serving -------------------------------------------------------------------------------
    def wait(self) -> None:
        """Blocks until interrupted (Ctrl-C), then stops the server."""
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self) -> None:
        """Stops the server."""
        self._closed = True
        self.server.stop()


def live(planner, tasks, index: int = 0, viewer_kwargs=None, seed: int = 0, realtime: bool = True,
         config=None) -> Episode:
    """Runs ``planner`` on task ``index`` of ``tasks`` while a :class:`Viewer` shows every step
    as it is taken (at the env's 0.05 s per step with ``realtime``); returns the episode, the
    viewer still serving (``episode.viewer``) so the caller can keep it open."""
    state = {"viewer": None, "shown": 0.0}

    def show(bases, joints, targets, collided) -> None:
        if state["viewer"] is None:
            state["viewer"] = Viewer(base_poses=bases, **(viewer_kwargs or {}))
        elif realtime:
            time.sleep(max(0.0, 0.05 - (time.perf_counter() - state["shown"])))
        state["viewer"].show(joints, targets, collided)
        state["shown"] = time.perf_counter()

    episode = _run(planner, tasks, index, config, seed, each=show)
    episode.viewer = state["viewer"]
    return episode


def _chromium(browser: str | None) -> str:
    import shutil
    exe = browser or next((shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome")
                           if shutil.which(b)), None)
    if exe is None:
        raise RuntimeError("no Chromium found (apt-get install chromium)")
    return exe


class _DevTools:
    """A page of a headless Chromium, driven over the DevTools protocol (a websocket; viser
    brings the ``websockets`` package)."""

    def __init__(self, exe: str, size, timeout: float):
        import os
        import subprocess
        import tempfile
        import time
        self._profile = tempfile.TemporaryDirectory(prefix="armada-chromium-")
        self._proc = subprocess.Popen(
            [exe, "--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--hide-scrollbars", "--no-first-run", "--remote-debugging-port=0",
             f"--user-data-dir={self._profile.name}", f"--window-size={size[0]},{size[1]}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        port_file = os.path.join(self._profile.name, "DevToolsActivePort")

        def port_line() -> str:  # the port's line, once Chromium has written it whole
            if not os.path.exists(port_file):
                return ""
            with open(port_file) as f:
                text = f.read()
            return text.split("\n", 1)[0] if "\n" in text else ""
        deadline = time.monotonic() + timeout
        while not port_line():
            if self._proc.poll() is not None:
                raise RuntimeError(f"chromium failed ({self._proc.returncode}): {self._proc.stderr.read()[-500:]}")
            if time.monotonic() > deadline:
                self.close()
                raise RuntimeError(f"chromium did not start within {timeout:.0f} s")
            time.sleep(0.05)
        port = int(port_line())
        import json
        import urllib.request
        from websockets.sync.client import connect
        # Loopback only: no proxy from the environment in the way.
        opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
        while True:  # the page target appears shortly after the port
            pages = [t for t in json.load(opener.open(f"http://127.0.0.1:{port}/json/list", timeout=10))
                     if t.get("type") == "page"]
            if pages or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        if not pages:
            self.close()
            raise RuntimeError("chromium opened no page")
        try:  # websockets >= 15 reads proxies from the environment unless told not to
            self._ws = connect(pages[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=timeout, proxy=None)
        except TypeError:
            self._ws = connect(pages[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=timeout)
        self._id = 0
        self.call("Emulation.setDeviceMetricsOverride",
                  width=int(size[0]), height=int(size[1]), deviceScaleFactor=1, mobile=False)

    def call(self, method: str, timeout: float = 60.0, **params):
        import json
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:  # events of the page come in between; the answer carries the id
            msg = json.loads(self._ws.recv(timeout=timeout))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"chromium: {method}: {msg['error'].get('message')}")
                return msg.get("result", {})

    def png(self) -> bytes:
        import base64
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        ws = getattr(self, "_ws", None)
        if ws is not None:
            ws.close()
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(10)
            except Exception:
                self._proc.kill()
        self._profile.cleanup()


def screenshot(url: str, path: str, size=(960, 720), wait_ms: int = 8000, browser: str | None = None,
               viewer: "Viewer | None" = None, timeout: float = 120.0) -> str:
    """Loads ``url`` in headless Chromium and writes its screenshot (PNG) to ``path``; returns
    the path. RuntimeError where no Chromium is installed (``apt-get install chromium``) or the
    page does not come up within ``timeout`` seconds.

    The picture is taken once the page has drawn the scene: with ``viewer`` (the
    :class:`Viewer` that serves ``url``), once the page has connected to it and has rendered a
    frame of everything sent before; without it, after ``wait_ms`` milliseconds. Either way the
    page is then given until two pictures half a second apart agree (at most ``wait_ms``)."""
    import time
    dev = _DevTools(_chromium(browser), size, timeout)
    try:
        dev.call("Page.enable")
        dev.call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout
        if viewer is not None:
            while not viewer.server.get_clients():
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the page at {url} did not connect within {timeout:.0f} s")
                time.sleep(0.1)
            client = next(iter(viewer.server.get_clients().values()))
            # Messages reach the page in order: the frame it renders on request comes after the
            # scene that was sent before it.
            client.get_render(64, 64, timeout=max(1.0, deadline - time.monotonic()))
        else:
            time.sleep(wait_ms / 1000)
        shot, settle = dev.png(), time.monotonic() + wait_ms / 1000
        while time.monotonic() < settle:
            time.sleep(0.5)
            again = dev.png()
            if again == shot:
                break
            shot = again
        with open(path, "wb") as f:
            f.write(shot)
    finally:
        dev.close()
    return path


def add_arguments(sub) -> None:
    """``armada view``'s arguments, on the CLI's subparsers ``sub``."""
    p = sub.add_parser("view", help="show a planner's episode in the browser, in 3D (needs viser)",
                       description="Runs the shipped planner (or --policy) on one task and serves the episode at "
                                   "http://HOST:PORT with the links' hulls, the targets and the end effectors' paths, "
                                   "scrubbable in time; --live shows the run as it happens. Ctrl-C stops it.")
    p.add_argument("--tasks", default=None, help="a task file (default: a generated task of --arms arms)")
    p.add_argument("--index", type=int, default=0, help="which task of --tasks")
    p.add_argument("--arms", type=int, default=4, help="arms of the generated task")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated task and of the planner")
    p.add_argument("--policy", default=None, help="policy file to run, as the shipped spec (default: the shipped one)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default: this machine only)")
    p.add_argument("--port", type=int, default=8080, help="port (0: a free one)")
    p.add_argument("--live", action="store_true", help="show the run step by step as it is planned")
    p.add_argument("--screenshot", default=None, metavar="PNG",
                   help="write a screenshot of the page (headless Chromium) and exit instead of serving")


def command(args) -> int:
    """``armada view``."""
    import sys
    import armada
    from .pretrained import load_planner
    try:
        if args.tasks:
            tasks = armada.TaskSet.load(args.tasks)
        else:
            if args.arms < 1:
                raise ValueError("--arms must be at least 1")
            tasks = armada.generate_tasks(1, arms=(args.arms, args.arms), seed=args.seed)
        planner = load_planner(args.policy, armada.pretrained_spec(), seed=args.seed)  # None: the shipped one
        if args.live:
            episode = live(planner, tasks, args.index, {"host": args.host, "port": args.port}, seed=args.seed)
            viewer = episode.viewer
        else:
            episode = record(planner, tasks, args.index, seed=args.seed)
            viewer = Viewer(episode, host=args.host, port=args.port)
    except (ImportError, ValueError, FileNotFoundError, OSError) as e:
        print(f"armada view: {e}", file=sys.stderr)
        return 2
    print(f"{episode.label}: {'success' if episode.success else 'failure'} after {episode.steps} steps; "
          f"serving {viewer.url}", flush=True)
    if args.screenshot:
        try:
            screenshot(viewer.url, args.screenshot, viewer=viewer)
        except RuntimeError as e:
            print(f"armada view: {e}", file=sys.stderr)
            return 2
        finally:
            viewer.close()
        print(f"wrote {args.screenshot}")
        return 0
    if args.live:
        # A live run ends on its last step; the page then shows the whole recorded episode.
        viewer.close()
        viewer = Viewer(episode, host=args.host, port=args.port)
        print(f"the run ended; its episode at {viewer.url}", flush=True)
    viewer.wait()
    return 0


__all__ = ["Episode", "record", "Viewer", "live", "screenshot"]
