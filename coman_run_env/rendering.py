"""Frames and videos of ``ComanRun-v0``: :class:`EnvFrames` renders an environment's Simulation through Gymnasium's
``MujocoRenderer`` (``render_mode`` ``"rgb_array"`` or ``"human"``); :func:`record_video` runs an episode and writes an
mp4, :func:`write_mp4` writes frames. Offscreen rendering needs an OpenGL backend (headless: ``MUJOCO_GL=egl`` set
before mujoco is imported); videos need the ``[video]`` extra (imageio + imageio-ffmpeg).

Example::

    from coman_run_env.rendering import record_video
    record_video("runs/run.mp4", target_speed=1.5, duration=5.0, seed=0, fidelity="paper")
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["EnvFrames", "record_video", "write_mp4", "pass_through_policy", "DEFAULT_VIDEO_FPS"]

DEFAULT_VIDEO_FPS = 50.0
"""Frames per second of :func:`record_video`: one frame per 20 ms step (a whole number of 1 ms controller ticks)."""

_VIDEO_HINT = "writing mp4 videos needs the [video] extra: pip install 'coman-run[video]' (imageio, imageio-ffmpeg)"


# Free camera of a model without the "track" camera: side view of the start, 2.6 m away, slightly from above.
FREE_CAMERA = {"distance": 2.6, "azimuth": 90.0, "elevation": -5.0, "lookat": np.array([0.0, 0.0, 0.45])}


class EnvFrames:
    """Renders a :class:`~coman_run_env.simulation.Simulation` with Gymnasium's ``MujocoRenderer``.

    The renderer (and its OpenGL context or window) is made on the first :meth:`render`, on a copy of the model's
    state (:meth:`Simulation.copy_state_to`, refreshed at every frame), with the camera ``camera_id`` (a fixed MJCF
    camera such as the tracking camera "track"; −1: :data:`FREE_CAMERA`). ``"human"`` on Linux without a display warns
    once and renders nothing (GLFW's failed initialisation would exit the process), as does a failing window viewer.

    Args:
        sim: the Simulation to show (its model's offscreen buffer is enlarged to ``width`` × ``height`` if needed).
        render_mode: ``"rgb_array"``, ``"human"`` or ``None`` (renders nothing).
        width, height: frame size [px].
        camera_id: MJCF camera id, or −1.
    """

    def __init__(self, sim: Any, render_mode: str | None, width: int, height: int, camera_id: int) -> None:
        self.sim, self.render_mode = sim, render_mode
        self.width, self.height, self.camera_id = int(width), int(height), int(camera_id)
        self._renderer: Any = None
        self._data: Any = None
        self._disabled = render_mode is None

    def render(self) -> np.ndarray | None:
        """The current frame ((height, width, 3) uint8) for ``"rgb_array"``; ``None`` otherwise."""
        if self._disabled or (self.render_mode == "human" and not self._display_available()):
            return None
        first = self._renderer is None
        if first:
            self._renderer = self._make_renderer()
        self.sim.copy_state_to(self._data)
        try:
            return self._renderer.render(self.render_mode)
        except Exception as exc:
            if not first:
                raise
            self.close()
            if self.render_mode == "rgb_array":
                raise RuntimeError(
                    "offscreen rendering failed: no usable OpenGL backend. Headless machines need MUJOCO_GL=egl (or "
                    f"osmesa) set before mujoco is imported. Original error: {exc}") from exc
            self._disabled = True   # human rendering is a convenience, never fatal
            warnings.warn(f"render_mode='human' needs a display for the MuJoCo viewer ({exc}); rendering disabled",
                          RuntimeWarning, stacklevel=3)
            return None

    def close(self) -> None:
        """Release the renderer and its viewers (safe to call more than once)."""
        if self._renderer is not None:
            try:
                self._renderer.close()
            finally:
                self._renderer = None
        self._data = None

    def _make_renderer(self) -> Any:
        import mujoco
        from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

        model = self.sim.model
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        self._data = self.sim.copy_state_to(mujoco.MjData(model))
        if self.camera_id >= 0:   # the window viewer starts on the same camera as the offscreen one
            cam = {"type": mujoco.mjtCamera.mjCAMERA_FIXED, "fixedcamid": self.camera_id}
        else:
            cam = FREE_CAMERA
        return MujocoRenderer(model, self._data, default_cam_config=cam, width=self.width, height=self.height,
                              camera_id=self.camera_id)

    def _display_available(self) -> bool:
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            self._disabled = True
            warnings.warn("render_mode='human' needs a display (DISPLAY / WAYLAND_DISPLAY unset); rendering disabled "
                          "— use render_mode='rgb_array' on headless machines", RuntimeWarning, stacklevel=4)
            return False
        return True


def _imageio():  # noqa: ANN202 - the imageio.v2 module
    try:
        import imageio.v2 as iio
    except ImportError:
        raise ImportError(_VIDEO_HINT) from None
    try:
        import imageio_ffmpeg  # noqa: F401  (the mp4 backend of imageio)
    except ImportError:
        raise ImportError(_VIDEO_HINT + " — imageio is installed but imageio-ffmpeg is missing") from None
    return iio


def write_mp4(path: str | Path, frames: Iterable[np.ndarray], fps: float = DEFAULT_VIDEO_FPS) -> Path:
    """Write (H, W, 3) uint8 ``frames`` to an H.264 mp4 at ``fps`` frames per second; returns the path.

    Raises:
        ImportError: imageio or imageio-ffmpeg missing (the ``[video]`` extra).
        ValueError: no frames, or a non-positive fps.
    """
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    iio = _imageio()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = 0
    with iio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=8) as writer:
        for frame in frames:
            writer.append_data(np.asarray(frame, dtype=np.uint8))
            n += 1
    if n == 0:
        path.unlink(missing_ok=True)
        raise ValueError("write_mp4 got no frames")
    return path


def pass_through_policy(obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
    """Speed-mode policy of the paper's controller: the target speed is the task's command."""
    return np.array([info["commanded_speed"]], dtype=np.float64)


def record_video(path: str | Path, *, env: Any | None = None,
                 policy: Callable[[np.ndarray, Mapping[str, Any]], Any] | None = None, params: Any = None,
                 target_speed: float = 1.5, speed_profile: str | Callable = "constant", duration: float = 5.0,
                 seed: int | None = 0, fidelity: str = "paper", fps: float = DEFAULT_VIDEO_FPS, width: int = 640,
                 height: int = 480, **env_kwargs: Any) -> Path:
    """Run one episode and write it as an mp4 (one frame per step, the first at reset); returns the path.

    Args:
        path: output file (parent folders are created).
        env: a ``ComanRunEnv`` (or a wrapper of one) built with ``render_mode="rgb_array"``; if given, the episode
            runs on it with its own settings and ``params``/``target_speed``/``speed_profile``/``duration``/
            ``fidelity``/``fps``/size/``env_kwargs`` are ignored (frames at 1 / control_dt per second). It is not
            closed.
        policy: callable (obs, info) → action; default: pass the commanded speed through (speed mode only).
        params, target_speed, speed_profile, duration, fidelity, env_kwargs: the environment to build
            (see :class:`~coman_run_env.env.ComanRunEnv`).
        seed: ``reset(seed=...)`` of the episode.
        fps: frames per second; the built environment's ``control_dt`` is 1 / fps (must be a whole number of ms).
        width, height: frame size [px].

    Raises:
        ImportError: imageio or imageio-ffmpeg missing (the ``[video]`` extra), checked before running anything.
        RuntimeError: no OpenGL backend (set ``MUJOCO_GL=egl`` on headless machines).
        ValueError: a params-mode environment without a policy, or an fps that is not 1 / (a whole number of ms).
    """
    _imageio()
    own = env is None
    if own:
        from .env import ComanRunEnv

        env = ComanRunEnv(params=params, target_speed=target_speed, speed_profile=speed_profile, duration=duration,
                          fidelity=fidelity, control_dt=1.0 / float(fps), render_mode="rgb_array", width=width,
                          height=height, **env_kwargs)
    base = env.unwrapped
    if base.render_mode != "rgb_array":
        raise ValueError("record_video needs an environment built with render_mode='rgb_array'")
    if policy is None:
        if base.action_mode != "speed":
            raise ValueError("record_video needs a policy for action_mode='params'")
        policy = pass_through_policy
    try:
        obs, info = env.reset(seed=seed)
        frames = [base.render()]
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs, info))
            frames.append(base.render())
            done = terminated or truncated
        return write_mp4(path, frames, fps=1.0 / base.control_dt)
    finally:
        if own:
            env.close()
