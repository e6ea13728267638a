"""Frames of ``ComanRun-v0``: :class:`EnvFrames` renders an environment's Simulation through Gymnasium's
``MujocoRenderer`` (``render_mode`` ``"rgb_array"`` or ``"human"``). Offscreen rendering needs an OpenGL backend
(headless: ``MUJOCO_GL=egl`` set before mujoco is imported). Videos: :mod:`coman_run_env.video`.
"""

from __future__ import annotations

import os
import sys
import warnings
from typing import Any

import numpy as np

__all__ = ["EnvFrames", "FREE_CAMERA"]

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


