"""A strip of snapshots of one running stride (a foot strike to the next strike of the same foot), as in the paper's
Fig. 4: the controller runs at a constant command until ``--t-start``, then the frames of the next full right-foot
stride are rendered offscreen (``mujoco.Renderer``, the model's default scene and its side "track" camera) and
written side by side as one PNG under ``runs/snapshots/`` (or ``--out``).

Usage: ``python -m eval.snapshots [--params tracking|paper|FILE] [--speed 1.42] [--frames 7] [--seed 0]
[--t-start 6] [--width 240] [--height 300] [--out DIR]`` (headless: ``MUJOCO_GL=egl``, set by default on Linux
without a display).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np


def stride_states(sim: Any, command: float, t_start: float, max_stride: float = 2.0
                  ) -> tuple[list[float], list[np.ndarray]]:
    """Run ``sim`` at ``command`` [m/s] to ``t_start`` [s], then tick by tick to the next right strike and on to the
    one after; returns the tick times [s] and qpos copies from the first strike to the second, both included.

    Raises RuntimeError if the robot falls or no full stride starts and ends within ``max_stride`` seconds.
    """
    from coman_run_env import layout as L
    from coman_run_env.simulation import TICK

    def right_strike() -> bool:
        sim.advance(command, 1)
        if sim.done:
            raise RuntimeError(f"the robot fell at t = {sim.t:.2f} s before the stride was complete")
        return bool(sim.cout[L.C_STRIKE_R] > 0.5)

    sim.advance(command, int(round(t_start / TICK)))
    if sim.done:
        raise RuntimeError(f"the robot fell at t = {sim.t:.2f} s, before --t-start")
    limit = int(round(max_stride / TICK))
    if not any(right_strike() for _ in range(limit)):
        raise RuntimeError(f"no right-foot strike within {max_stride} s after t = {t_start} s")
    _, data = render_state(sim)
    times, states = [sim.t], [data.qpos.copy()]
    for _ in range(limit):
        struck = right_strike()
        times.append(sim.t)
        states.append(data.qpos.copy())
        if struck:
            return times, states
    raise RuntimeError(f"the stride from t = {times[0]:.3f} s did not end within {max_stride} s")


def render_state(sim: Any) -> tuple[Any, Any]:
    """The MjModel and MjData of a Simulation (one place to switch to a public accessor)."""
    return sim.physics.model, sim.physics.data


def pick_frames(times: list[float], n: int) -> list[int]:
    """Indices of ``n`` ≥ 2 frames evenly spaced in time from the first to the last of ``times``."""
    t = np.asarray(times)
    targets = np.linspace(t[0], t[-1], n)
    return [int(np.argmin(np.abs(t - x))) for x in targets]


def render_frames(model: Any, qpos: list[np.ndarray], width: int, height: int) -> list[np.ndarray]:
    """Offscreen frames (height, width, 3) uint8 of the states ``qpos`` through the model's "track" camera."""
    import mujoco

    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    data = mujoco.MjData(model)
    cam = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track"))
    frames = []
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for q in qpos:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam if cam >= 0 else -1)
            frames.append(renderer.render().copy())
    return frames


def label_strip(frames: list[np.ndarray], labels: list[str]) -> np.ndarray:
    """Frames side by side (1 px dark separators), each labelled at its top left."""
    from PIL import Image, ImageDraw

    h, w = frames[0].shape[:2]
    strip = Image.new("RGB", (len(frames) * (w + 1) - 1, h), (40, 40, 40))
    for i, (f, text) in enumerate(zip(frames, labels, strict=True)):
        tile = Image.fromarray(f)
        ImageDraw.Draw(tile).text((6, 4), text, fill=(235, 235, 235))
        strip.paste(tile, (i * (w + 1), 0))
    return np.asarray(strip)


def main(argv: list[str] | None = None) -> int:
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        os.environ.setdefault("MUJOCO_GL", "egl")
    ap = argparse.ArgumentParser(prog="python -m eval.snapshots", description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="tracking", help="assets/params name (default tracking), paper, or a file")
    ap.add_argument("--speed", type=float, default=1.42, help="constant command [m/s] (default 1.42)")
    ap.add_argument("--frames", type=int, default=7, help="frames over the stride, both strikes included (default 7)")
    ap.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    ap.add_argument("--t-start", type=float, default=6.0, help="the stride starts at the first right strike after "
                                                               "this time [s] (default 6)")
    ap.add_argument("--width", type=int, default=240, help="frame width [px] (default 240)")
    ap.add_argument("--height", type=int, default=300, help="frame height [px] (default 300)")
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    ap.add_argument("--out", default=None, help="output folder (default runs/snapshots)")
    a = ap.parse_args(argv)
    if a.frames < 2 or a.width < 16 or a.height < 16:
        ap.error("need --frames >= 2 and frames of at least 16 x 16 px")
    if not (a.speed > 0 and math.isfinite(a.speed) and a.t_start >= 0):
        ap.error("need a positive --speed and --t-start >= 0")

    from coman_run_env.simulation import Simulation
    from eval.play import resolve_params

    try:
        params, source = resolve_params(a.params, a.fidelity)
    except (FileNotFoundError, ValueError) as exc:
        ap.error(str(exc))
    sim = Simulation(params, fidelity=a.fidelity, seed=a.seed, duration=a.t_start + 5.0)
    print(f"snapshots: {source} at {a.speed} m/s, seed {a.seed}: running to t = {a.t_start:g} s ...", flush=True)
    try:
        times, states = stride_states(sim, a.speed, a.t_start)
    except RuntimeError as exc:
        print(f"snapshots: {exc}", file=sys.stderr)
        return 1
    idx = pick_frames(times, a.frames)
    model, _ = render_state(sim)
    frames = render_frames(model, [states[i] for i in idx], a.width, a.height)
    t0 = times[0]
    labels = [f"t0 + {1e3 * (times[i] - t0):.0f} ms" for i in idx]
    labels[0], labels[-1] = f"R strike, t0 = {t0:.3f} s", f"next R strike, +{1e3 * (times[-1] - t0):.0f} ms"
    out = Path(a.out) if a.out else Path("runs") / "snapshots"
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"snapshots_{Path(source).stem}_{a.speed:g}.png"
    from PIL import Image

    Image.fromarray(label_strip(frames, labels)).save(path, optimize=True)
    print(f"snapshots: stride of {times[-1] - t0:.3f} s ({1.0 / (times[-1] - t0):.2f} Hz), {a.frames} frames -> "
          f"{path} ({path.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
