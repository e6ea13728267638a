"""Videos of ``ComanRun-v0``: :func:`record_video` runs an episode and writes an mp4, :func:`write_mp4` writes frames.
Offscreen rendering needs an OpenGL backend (headless: ``MUJOCO_GL=egl`` set before mujoco is imported); videos need
the ``[video]`` extra (imageio + imageio-ffmpeg).

Example::

    from coman_run_env.video import record_video
    record_video("runs/run.mp4", target_speed=1.5, duration=5.0, seed=0, fidelity="paper")
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["record_video", "write_mp4", "pass_through_policy", "DEFAULT_VIDEO_FPS"]

DEFAULT_VIDEO_FPS = 50.0
"""Frames per second of :func:`record_video`: one frame per 20 ms step (a whole number of 1 ms controller ticks)."""
_VIDEO_HINT = "writing mp4 videos needs the [video] extra: pip install 'coman-run[video]' (imageio, imageio-ffmpeg)"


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
