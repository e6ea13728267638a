"""ComanRun-v0's rendering: rgb_array frames, the default camera, human mode without a display, video files.

Episodes are a few 0.05 s steps; the frame tests skip where no OpenGL backend loads (``MUJOCO_GL=egl`` headless).
"""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest
from env_helpers import FAST, GAIT, GAIT_FID, HAS_GL, quiet_fidelity_warning  # noqa: F401

from coman_run_env.env import ComanRunEnv


@pytest.mark.skipif(not HAS_GL, reason="no OpenGL backend (set MUJOCO_GL=egl)")
def test_rgb_array_render_returns_a_frame_of_the_robot():
    env = ComanRunEnv(render_mode="rgb_array", width=160, height=120, **GAIT)
    env.reset(seed=0)
    f0 = env.render()
    for _ in range(3):
        env.step([1.5])
    f1 = env.render()
    assert f0.shape == (120, 160, 3) and f0.dtype == np.uint8
    assert f0.std() > 1.0 and not np.array_equal(f0, f1)
    env.close()
    env.close()


@pytest.mark.skipif(not HAS_GL, reason="no OpenGL backend (set MUJOCO_GL=egl)")
def test_default_camera_is_the_tracking_camera():
    frames = []
    for camera in (None, "track"):
        env = ComanRunEnv(render_mode="rgb_array", width=96, height=64, camera=camera, **GAIT)
        env.reset(seed=0)
        env.step([1.5])
        frames.append(env.render())
        env.close()
    np.testing.assert_array_equal(frames[0], frames[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is Linux-only")
def test_human_render_without_a_display_warns_once_and_renders_nothing(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = ComanRunEnv(render_mode="human", **FAST)
    with pytest.warns(RuntimeWarning, match="needs a display"):
        env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step([1.5])
        assert env.render() is None
    env.close()


def test_render_without_mode_returns_none():
    env = ComanRunEnv(**FAST)
    env.reset(seed=0)
    assert env.render() is None


@pytest.mark.skipif(not HAS_GL, reason="no OpenGL backend (set MUJOCO_GL=egl)")
def test_record_video_writes_an_mp4(tmp_path):
    pytest.importorskip("imageio")
    pytest.importorskip("imageio_ffmpeg")
    from coman_run_env.video import record_video

    out = record_video(tmp_path / "v.mp4", duration=0.2, fidelity=GAIT_FID, width=160, height=120)
    assert out.is_file() and out.stat().st_size > 1000


def test_write_mp4_without_imageio_gives_a_clear_error(monkeypatch, tmp_path):
    import builtins

    from coman_run_env import video

    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name.startswith("imageio"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ImportError, match=r"\[video\] extra"):
        video.write_mp4(tmp_path / "x.mp4", [np.zeros((8, 8, 3), np.uint8)])
