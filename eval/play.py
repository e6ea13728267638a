"""Run COMAN live in MuJoCo's viewer and steer its speed from the keyboard, as the paper's operator did (Fig. 3).

The simulation is paced to real time (``--speed-up`` simulated seconds per wall second); the camera follows the
robot. Keys (also printed at start):

    Up / Down          command ± 0.00225 m/s per key event (the paper's key step; holding a key repeats it at the
                       system's key-repeat rate: ``xset r rate 250 100`` gives 100 events/s ≈ 0.23 m/s², the paper's)
    PageUp / PageDown  command ± 0.05 m/s
    Home               command back to its initial value
    Space or P         pause / resume
    R or Backspace     reset: a new run (next seed) at the initial command
    N                  toggle the torque noise (restarts the run, so that every recorded run replays exactly)

The command is clamped to the tracking range [1.25, 1.70] m/s (``speed_profiles.TRACKING_RANGE``). The overlay
shows the command, the 1 s mean speed, the time, the strike count, the fitness so far and a plot of speed and
command over the last 10 s.

Every run writes ``command.csv`` (time [s], command [m/s], one row per change, at the 1 ms tick from which it
applies) and ``summary.json`` (survival, tracking RMS, fitness, the trace digest and the real-time timing) under
``runs/play/<timestamp>/run_NN/`` (or ``--out``). Replay a run bit for bit::

    simulate(params, recorded("runs/play/.../run_00/command.csv"), duration=D, seed=S, torque_noise=N)

with D, S, N from its summary (``trace_sha256`` of the replay's trace equals the summary's). With ``--policy RUN_DIR``
(a ``train.rl`` run) the trained agent acts on the environment built from its own task, the human's command being
the env's speed profile (speed mode: the agent's v_ref, or its residual around the command when trained so).

Without a display (``DISPLAY`` and ``WAYLAND_DISPLAY`` unset, not macOS) it says so and exits with code 2.

Usage: ``python -m eval.play [--params tracking|paper|FILE] [--speed 1.5] [--seed 0] [--duration 70]
[--speed-up 1] [--no-torque-noise] [--policy RUN_DIR] [--out DIR] [--auto-exit]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

HEADLESS_MESSAGE = ("eval.play needs a display for MuJoCo's viewer (DISPLAY and WAYLAND_DISPLAY are unset). On a "
                    "headless machine run `python -m eval.demo` instead (a summary and a video), or run eval.play "
                    "under a virtual display: `xvfb-run -a python -m eval.play ...`.")
FRAME_RATE = 60.0
"""Viewer frames per second [Hz]."""
OVERLAY_PERIOD = 0.1
"""Seconds of wall time between overlay refreshes."""
PLOT_WINDOW = 10.0
"""Span of the speed plot [s]."""


def has_display() -> bool:
    """Whether a window can be opened: macOS, or a set DISPLAY / WAYLAND_DISPLAY."""
    return sys.platform == "darwin" or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def resolve_params(spec: str, fidelity: str) -> tuple[Any, str]:
    """``paper`` → the published set; a bare name → ``assets/params/<name>.json``; else a file path."""
    from coman_run_env import ControllerParams, assets_dir

    if spec == "paper":
        return ControllerParams.paper(), "paper"
    path = Path(spec)
    if not path.suffix and len(path.parts) == 1:
        path = assets_dir() / "params" / f"{spec}.json"
    if not path.is_file():
        raise FileNotFoundError(f"--params: no parameter file {str(path)!r}")
    return ControllerParams.load(path, fidelity=fidelity), str(path)


def render_state(sim: Any) -> tuple[Any, Any]:
    """The MjModel and MjData of a Simulation (one place to switch to a public accessor)."""
    return sim.physics.model, sim.physics.data


# ------------------------------------------------------------------------------------------------ runs
@dataclass
class RunTimer:
    """Wall time of a run's simulated part (running, not paused) and where each frame's time went."""

    wall_s: float = 0.0
    compute_s: float = 0.0
    draw_s: float = 0.0
    frames: int = 0

    def report(self, sim_seconds: float, resyncs: int, speed_up: float) -> dict[str, float | int | None]:
        busy = self.compute_s + self.draw_s
        return {
            "sim_seconds": sim_seconds, "wall_seconds": self.wall_s, "speed_up": speed_up, "frames": self.frames,
            "real_time_ratio": sim_seconds / self.wall_s if self.wall_s > 0 else None,
            "compute_wall_per_sim_second": self.compute_s / sim_seconds if sim_seconds > 0 else None,
            "draw_ms_per_frame": 1e3 * self.draw_s / self.frames if self.frames else None,
            "frame_period_ms": 1e3 * self.wall_s / self.frames if self.frames else None,
            "spare_share": 1.0 - busy / self.wall_s if self.wall_s > 0 else None,
            "resyncs": resyncs,
        }


class LiveProfile:
    """The live command as a speed profile (for the env of ``--policy``): the current value at every time."""

    is_constant = False

    def __init__(self, v: float) -> None:
        self.v = float(v)

    def __call__(self, t: Any) -> Any:
        import numpy as np

        arr = np.asarray(t, dtype=np.float64)
        return float(self.v) if arr.ndim == 0 else np.full(arr.shape, self.v)

    def __repr__(self) -> str:
        return "live keyboard command"


class PolicyRun:
    """A live run in which a trained SB3 agent acts every ``control_dt`` on the env built from its task; the human's
    command is the env's speed profile, changed only between agent steps (and recorded at that tick)."""

    def __init__(self, agent: Any, command: float, recorder: Any, seed: int, duration: float,
                 torque_noise: bool) -> None:
        import gymnasium as gym
        import numpy as np
        from gymnasium.wrappers import RescaleAction

        from baselines.rl.protocol import ENV_ID, with_task
        from coman_run_env.wrappers import ResidualAction

        self.agent, self.recorder = agent, recorder
        self.profile = LiveProfile(command)
        task = with_task(agent.task, speed_profile=self.profile, duration=float(duration))
        env = gym.make(ENV_ID, max_episode_steps=task.max_episode_steps + 1, torque_noise=torque_noise,
                       **task.env_kwargs())
        if task.residual:
            env = ResidualAction(env)
        shape = env.action_space.shape
        self.env = RescaleAction(env, np.full(shape, -1.0, np.float32), np.full(shape, 1.0, np.float32))
        self.obs, _ = self.env.reset(seed=seed, options={"sim_seed": int(seed)})
        self.step_ticks = int(round(task.control_dt * 1000))
        self.ended = False
        self._pending = 0
        recorder.record(0.0, self.profile.v)

    @property
    def sim(self) -> Any:
        return self.env.unwrapped.sim

    @property
    def command(self) -> float:
        return self.profile.v

    @property
    def done(self) -> bool:
        return self.ended

    def set_command(self, v: float) -> None:
        self.profile.v = float(v)

    def advance(self, n_ticks: int) -> int:
        from coman_run_env.simulation import TICK

        before = self.sim.ticks
        self._pending += int(n_ticks)
        while self._pending >= self.step_ticks and not self.ended:
            self.recorder.record((self.sim.ticks + 1) * TICK, self.profile.v)    # only a change adds a row
            action, _ = self.agent.predict(self.obs, deterministic=True)
            self.obs, _, terminated, truncated, _ = self.env.step(action)
            self.ended = bool(terminated or truncated)
            self._pending -= self.step_ticks
        return self.sim.ticks - before

    def summary(self, **extra: Any) -> dict[str, Any]:
        from coman_run_env.live import run_summary

        self.recorder.close()
        return run_summary(self.sim, command_csv=str(self.recorder.path), n_changes=len(self.recorder.times) - 1,
                           policy=str(self.agent.run_dir), **extra)


@dataclass
class Session:
    """The runs of one ``eval.play`` session: settings, the current run and where records go."""

    args: argparse.Namespace
    params: Any
    params_source: str
    out: Path
    agent: Any = None
    clock: Any = None
    index: int = -1
    run: Any = None
    timer: RunTimer = field(default_factory=RunTimer)
    saved: bool = True
    summaries: list[dict] = field(default_factory=list)

    def new_run(self, torque_noise: bool) -> None:
        """Save the current run (if any) and start the next, seed ``--seed`` + run index."""
        from coman_run_env.live import CommandRecorder, LiveRun
        from coman_run_env.simulation import Simulation

        self.save()
        self.index += 1
        a = self.args
        seed = a.seed + self.index
        recorder = CommandRecorder(self.out / f"run_{self.index:02d}" / "command.csv")
        if self.agent is not None:
            self.run = PolicyRun(self.agent, a.speed, recorder, seed, a.duration, torque_noise)
        else:
            sim = Simulation(self.params, fidelity=a.fidelity, seed=seed, duration=a.duration,
                             torque_noise=torque_noise)
            self.run = LiveRun(sim, a.speed, recorder)
        self.timer = RunTimer()
        if self.clock is not None:
            self.clock.resyncs = 0
        self.saved = False

    def save(self) -> dict | None:
        """Write the current run's summary.json (once); returns the summary."""
        if self.saved or self.run is None:
            return None
        sim = self.run.sim
        resyncs = 0 if self.clock is None else self.clock.resyncs
        timing = self.timer.report(sim.t, resyncs, self.args.speed_up)
        s = self.run.summary(params=self.params_source, timing=timing, run_index=self.index)
        path = self.out / f"run_{self.index:02d}" / "summary.json"
        path.write_text(json.dumps(s, indent=2) + "\n", encoding="utf-8")
        self.saved = True
        self.summaries.append(s)
        rms = "n/a" if s["tracking_rms"] is None else f"{s['tracking_rms']:.4f} m/s"
        rt, spare = timing["real_time_ratio"], timing["spare_share"]
        pace = "" if rt is None or spare is None else f"; {rt:.3f} sim s per wall s, spare share {spare:.3f}"
        print(f"run {self.index:02d}: {'fell' if s['fell'] else 'ran'} to t = {s['t_end']:.2f} s, fitness "
              f"{s['fitness']:.1f}, tracking RMS {rms}, {s['strikes']} strikes{pace} -> {path}", flush=True)
        return s


# ------------------------------------------------------------------------------------------------ overlay
def make_figure() -> Any:
    """The speed plot: command, 1 s mean speed and waist speed [m/s] against time [s]."""
    import mujoco

    fig = mujoco.MjvFigure()
    mujoco.mjv_defaultFigure(fig)
    fig.title = "speed [m/s] vs time [s]"
    fig.flg_legend = 1
    fig.gridsize[:] = (5, 5)
    fig.figurergba[:] = (0.1, 0.1, 0.1, 0.6)
    for i, (name, rgb) in enumerate((("command", (1.0, 0.3, 0.3)), ("1 s mean", (0.3, 1.0, 0.3)),
                                     ("speed", (0.4, 0.6, 1.0)))):
        fig.linename[i] = name
        fig.linergb[i] = rgb
    fig.range[1][:] = (1.0, 2.0)
    return fig


def update_figure(fig: Any, trace: dict) -> None:
    """Load the last PLOT_WINDOW seconds of ``trace`` into ``fig`` (every 2nd 10 ms sample)."""
    import numpy as np

    t = trace["t"]
    if t.size == 0:
        return
    sel = slice(int(np.searchsorted(t, t[-1] - PLOT_WINDOW)), None, 2)
    for i, key in enumerate(("v_cmd", "v_mean_1s", "v")):
        x, y = t[sel], np.nan_to_num(trace[key][sel], nan=float(trace["v_cmd"][sel][0]))
        n = min(x.size, fig.linedata.shape[1] // 2)
        fig.linedata[i][0:2 * n:2] = x[-n:]
        fig.linedata[i][1:2 * n:2] = y[-n:]
        fig.linepnt[i] = n
    fig.range[0][:] = (max(0.0, float(t[-1]) - PLOT_WINDOW), max(PLOT_WINDOW, float(t[-1])))


def overlay_texts(session: Session, live: Any, trace: dict, fitness: float) -> list[tuple]:
    """The viewer text blocks: state (top left) and keys (bottom left)."""
    import mujoco

    from coman_run_env.live import strike_count

    run = session.run
    sim = run.sim
    v1 = trace["v_mean_1s"][-1] if trace["t"].size else float("nan")
    state = "PAUSED" if live.paused else ("FELL (R: new run)" if sim.done else (
        "END (R: new run)" if run.done else "running"))
    labels = "command\n1 s mean speed\ntime\nstrikes\nfitness so far\ntorque noise\nrun / seed\nstate"
    values = (f"{run.command:.5f} m/s\n{'—' if math.isnan(v1) else f'{v1:.3f} m/s'}\n"
              f"{sim.t:.2f} / {sim.duration:g} s\n{strike_count(trace)}\n{fitness:.1f} / 2600\n"
              f"{'on' if sim.torque_noise else 'off'}\n{session.index} / {sim.seed}\n{state}")
    keys = ("Up/Down ±0.00225   PgUp/PgDn ±0.05   Home initial\n"
            "Space/P pause   R/Backspace reset   N noise (restarts)")
    return [(mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT, labels, values),
            (mujoco.mjtFontScale.mjFONTSCALE_100, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, keys, "")]


def figure_rect(viewer: Any) -> Any:
    """Bottom-right third of the window."""
    import mujoco

    vp = viewer.viewport
    w, h = (vp.width, vp.height) if vp is not None else (1200, 900)
    return mujoco.MjrRect(int(w * 0.62), 0, int(w * 0.38), int(h * 0.35))


# ------------------------------------------------------------------------------------------------ viewer loop
class ViewerMirror:
    """A private MjData for the viewer, filled from the simulation before each frame (the run's own data is never
    touched by rendering, so live and replayed runs stay bit-identical)."""

    def __init__(self, model: Any) -> None:
        import mujoco

        self.model = model
        self.data = mujoco.MjData(model)

    def update(self, sim: Any) -> None:
        import mujoco
        import numpy as np

        model, data = render_state(sim)
        self.data.qpos[:] = np.nan_to_num(data.qpos)
        self.data.qvel[:] = np.nan_to_num(data.qvel)
        self.data.time = sim.t
        mujoco.mj_forward(self.model, self.data)


def follow_camera(viewer: Any, model: Any) -> None:
    """A tracking camera on the waist, seen from the side (mouse orbit and zoom still work)."""
    import mujoco

    viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    viewer.cam.trackbodyid = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "waist"))
    viewer.cam.distance, viewer.cam.azimuth, viewer.cam.elevation = 3.0, 90.0, -8.0


def apply_keys(keys: queue.SimpleQueue, live: Any, session: Session, clock: Any) -> None:
    """Apply the key events that arrived since the last frame, at this tick boundary."""
    from coman_run_env.live import KeyAction

    while True:
        try:
            key = keys.get_nowait()
        except queue.Empty:
            return
        was_paused = live.paused
        action = live.press(key)
        if action is KeyAction.COMMAND:
            session.run.set_command(live.v)
        elif action in (KeyAction.RESET, KeyAction.NOISE):
            session.new_run(live.torque_noise)
            clock.anchor(time.perf_counter(), 0)
        elif action is KeyAction.PAUSE and was_paused:
            clock.anchor(time.perf_counter(), session.run.sim.ticks)


class OverlayThread(threading.Thread):
    """Hands the overlay to the viewer off the simulation loop: ``viewer.set_texts`` waits for the viewer's next
    rendered frame (hundreds of ms with software OpenGL), which must not stall the paced simulation. Only the latest
    overlay is kept."""

    def __init__(self, viewer: Any) -> None:
        super().__init__(name="play-overlay", daemon=True)
        self.viewer = viewer
        self._box: queue.Queue = queue.Queue(maxsize=1)
        self._stop_flag = threading.Event()

    def push(self, texts: list, trace: dict) -> None:
        try:
            self._box.get_nowait()
        except queue.Empty:
            pass
        self._box.put_nowait((texts, trace))

    def run(self) -> None:
        fig = make_figure()
        while not self._stop_flag.is_set():
            try:
                texts, trace = self._box.get(timeout=0.1)
            except queue.Empty:
                continue
            if not self.viewer.is_running():
                return
            update_figure(fig, trace)
            self.viewer.set_figures([(figure_rect(self.viewer), fig)])
            self.viewer.set_texts(texts)

    def stop(self) -> None:
        self._stop_flag.set()
        self.join(timeout=5.0)


def draw(viewer: Any, mirror: ViewerMirror, overlay: OverlayThread, live: Any, session: Session,
         last_overlay: float) -> float:
    """One viewer frame: the scene, and the overlay every OVERLAY_PERIOD s of wall time and at a run's end;
    returns the wall time of the last overlay refresh."""
    run = session.run
    now = time.perf_counter()
    if now - last_overlay >= OVERLAY_PERIOD or run.done:
        trace, fitness = run.sim.trace(), float(run.sim.metrics.fitness().total)
        overlay.push(overlay_texts(session, live, trace, fitness), trace)
        last_overlay = now
    with viewer.lock():
        mirror.update(run.sim)
    viewer.sync()
    return last_overlay


def play_loop(viewer: Any, mirror: ViewerMirror, keys: queue.SimpleQueue, live: Any, session: Session) -> None:
    """Pace the run to real time, refresh the overlay, sync the viewer, until the window closes (or the run ends
    with ``--auto-exit``)."""
    from coman_run_env.live import RealTimeClock

    clock = session.clock = RealTimeClock(session.args.speed_up)
    overlay = OverlayThread(viewer)
    overlay.start()
    try:
        _paced_frames(viewer, mirror, overlay, keys, live, session, clock)
    finally:
        overlay.stop()


def _paced_frames(viewer: Any, mirror: ViewerMirror, overlay: OverlayThread, keys: queue.SimpleQueue, live: Any,
                  session: Session, clock: Any) -> None:
    a = session.args
    frame = 1.0 / FRAME_RATE
    last_overlay = draw(viewer, mirror, overlay, live, session, -math.inf)
    clock.anchor(time.perf_counter(), 0)
    while viewer.is_running():
        t_frame = time.perf_counter()
        apply_keys(keys, live, session, clock)
        run, timer = session.run, session.timer
        running = not live.paused and not run.done
        if running:
            run.advance(clock.due(time.perf_counter(), run.sim.ticks))
        t_drawn = time.perf_counter()
        last_overlay = draw(viewer, mirror, overlay, live, session, last_overlay)
        if running:
            timer.compute_s += t_drawn - t_frame
            timer.draw_s += time.perf_counter() - t_drawn
        if run.done and not session.saved:
            if running:
                timer.wall_s += time.perf_counter() - t_frame
                timer.frames += 1
            session.save()
            if a.auto_exit:
                return
            continue
        time.sleep(max(0.0, t_frame + frame - time.perf_counter()))
        if running:
            timer.wall_s += time.perf_counter() - t_frame
            timer.frames += 1


def open_viewer(model: Any, mirror: ViewerMirror, keys: queue.SimpleQueue) -> tuple[Any, list]:
    """Launch the passive viewer; returns it and the viewer threads (joined on close, so that GLFW shuts down
    before the interpreter does)."""
    import mujoco.viewer

    before = set(threading.enumerate())
    viewer = mujoco.viewer.launch_passive(model, mirror.data, key_callback=keys.put, show_left_ui=False,
                                          show_right_ui=False)
    return viewer, [t for t in threading.enumerate() if t not in before]


def warm_up(params: Any, fidelity: str) -> None:
    """Compile (or load) the simulation kernels on a throwaway run, so the paced part starts at once."""
    from coman_run_env.live import run_summary
    from coman_run_env.simulation import Simulation

    sim = Simulation(params, fidelity=fidelity, seed=0, duration=0.01)
    sim.advance(1.5, 2)
    run_summary(sim)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m eval.play", description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="tracking",
                    help="parameter set: a name in assets/params (default tracking), 'paper', or a JSON file")
    ap.add_argument("--speed", type=float, default=1.5, help="initial command [m/s] (default 1.5)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first run; run i uses seed + i (default 0)")
    ap.add_argument("--duration", type=float, default=70.0, help="horizon of each run [s] (default 70, the paper's)")
    ap.add_argument("--speed-up", type=float, default=1.0, help="simulated seconds per wall second (default 1)")
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    ap.add_argument("--no-torque-noise", action="store_true", help="start without the ±0.4 N·m torque noise")
    ap.add_argument("--policy", default=None, help="a train.rl run directory: its agent acts, you give the command")
    ap.add_argument("--out", default=None, help="output folder (default runs/play/<timestamp>)")
    ap.add_argument("--auto-exit", action="store_true", help="quit when the first run ends (horizon or fall)")
    return ap


def check_args(ap: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    from coman_run_env.task.speed_profiles import TRACKING_RANGE as R

    if not (R.v_min <= a.speed <= R.v_max):
        ap.error(f"--speed must lie in the tracking range [{R.v_min}, {R.v_max}] m/s, got {a.speed}")
    if not (a.duration > 0 and math.isfinite(a.duration)):
        ap.error(f"--duration must be a positive number of seconds, got {a.duration}")
    if not (a.speed_up > 0 and math.isfinite(a.speed_up)):
        ap.error(f"--speed-up must be a positive number, got {a.speed_up}")


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    check_args(ap, a)
    if not has_display():
        print(HEADLESS_MESSAGE, file=sys.stderr)
        return 2
    from coman_run_env.live import KEY_MAP, LiveCommand

    try:
        params, source = resolve_params(a.params, a.fidelity)
    except (FileNotFoundError, ValueError) as exc:
        ap.error(str(exc))
    agent = None
    if a.policy:
        from baselines.rl.runs import load_agent

        agent = load_agent(a.policy)
        source = f"policy {a.policy} (its own task's parameter set)"
    out = Path(a.out) if a.out else Path("runs") / "play" / time.strftime("%Y%m%d-%H%M%S")
    print(f"coman-run live: {source}, initial command {a.speed} m/s, {a.duration:g} s runs, speed-up "
          f"{a.speed_up:g}, records under {out}")
    for key, what in KEY_MAP.items():
        print(f"  key {key:>3}: {what}")
    warm_up(params, a.fidelity)
    if agent is not None:
        from coman_run_env.live import CommandRecorder

        PolicyRun(agent, a.speed, CommandRecorder(None), 0, 1.0, True).advance(200)   # env kernels, torch
    live = LiveCommand(v_initial=a.speed, torque_noise=not a.no_torque_noise)
    session = Session(args=a, params=params, params_source=source, out=out, agent=agent)
    session.new_run(live.torque_noise)
    model, _ = render_state(session.run.sim)
    mirror = ViewerMirror(model)
    mirror.update(session.run.sim)
    keys: queue.SimpleQueue = queue.SimpleQueue()
    viewer, threads = open_viewer(model, mirror, keys)
    try:
        follow_camera(viewer, model)
        play_loop(viewer, mirror, keys, live, session)
    except KeyboardInterrupt:
        print("interrupted")
    finally:
        session.save()
        viewer.close()
        for t in threads:
            t.join(timeout=5.0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
