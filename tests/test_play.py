"""Live play (coman_run_env.live, speed_profiles.recorded, eval.play as a program): keys, recording, exact replay,
the headless exit and real-time pacing under a virtual display."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coman_run_env import ControllerParams, assets_dir
from coman_run_env import live as lv
from coman_run_env.simulation import TICK, Simulation, simulate
from coman_run_env.task.speed_profiles import TRACKING_RANGE, recorded

ROOT = Path(__file__).resolve().parents[1]
TRACKING = assets_dir() / "params" / "tracking.json"


# ------------------------------------------------------------------------------------------------ keys
def test_arrow_keys_move_the_command_by_the_papers_key_step():
    c = lv.LiveCommand(v_initial=1.5)
    assert c.press(lv.KEY_UP) is lv.KeyAction.COMMAND
    assert c.v == pytest.approx(1.50225, abs=1e-12)
    c.press(lv.KEY_DOWN)
    c.press(lv.KEY_DOWN)
    assert c.v == pytest.approx(1.49775, abs=1e-12)


def test_page_keys_move_the_command_by_005():
    c = lv.LiveCommand(v_initial=1.5)
    c.press(lv.KEY_PAGE_UP)
    assert c.v == pytest.approx(1.55, abs=1e-12)
    c.press(lv.KEY_PAGE_DOWN)
    c.press(lv.KEY_PAGE_DOWN)
    assert c.v == pytest.approx(1.45, abs=1e-12)


def test_repeated_key_steps_do_not_drift():
    c = lv.LiveCommand(v_initial=1.5)
    for _ in range(80):
        c.press(lv.KEY_UP)
    for _ in range(80):
        c.press(lv.KEY_DOWN)
    assert c.v == 1.5


def test_command_is_clamped_to_the_tracking_range():
    c = lv.LiveCommand(v_initial=1.5)
    for _ in range(10):
        c.press(lv.KEY_PAGE_UP)
    assert c.v == TRACKING_RANGE.v_max == 1.70
    c.press(lv.KEY_UP)
    assert c.v == 1.70
    for _ in range(20):
        c.press(lv.KEY_PAGE_DOWN)
    assert c.v == TRACKING_RANGE.v_min == 1.25
    c.press(lv.KEY_DOWN)
    assert c.v == 1.25


def test_pause_key_toggles_pause():
    c = lv.LiveCommand()
    assert c.press(lv.KEY_SPACE) is lv.KeyAction.PAUSE and c.paused
    assert c.press(lv.KEY_P) is lv.KeyAction.PAUSE and not c.paused


def test_reset_key_restores_the_initial_command_and_resumes():
    c = lv.LiveCommand(v_initial=1.42)
    c.press(lv.KEY_PAGE_UP)
    c.press(lv.KEY_SPACE)
    assert c.press(lv.KEY_R) is lv.KeyAction.RESET
    assert c.v == 1.42 and not c.paused
    c.press(lv.KEY_UP)
    assert c.press(lv.KEY_BACKSPACE) is lv.KeyAction.RESET and c.v == 1.42


def test_noise_key_toggles_torque_noise_and_restarts():
    c = lv.LiveCommand(torque_noise=True)
    c.press(lv.KEY_UP)
    assert c.press(lv.KEY_N) is lv.KeyAction.NOISE
    assert c.torque_noise is False and c.v == c.v_initial
    c.press(lv.KEY_N)
    assert c.torque_noise is True


def test_home_key_and_unknown_keys():
    c = lv.LiveCommand(v_initial=1.5)
    c.press(lv.KEY_PAGE_UP)
    assert c.press(lv.KEY_HOME) is lv.KeyAction.COMMAND and c.v == 1.5
    assert c.press(ord("Z")) is lv.KeyAction.NONE and c.v == 1.5


def test_initial_command_outside_the_range_is_rejected():
    with pytest.raises(ValueError, match="outside"):
        lv.LiveCommand(v_initial=1.9)


def test_key_codes_are_glfws():
    glfw = pytest.importorskip("glfw")
    assert (lv.KEY_UP, lv.KEY_DOWN, lv.KEY_PAGE_UP, lv.KEY_PAGE_DOWN, lv.KEY_HOME) == (
        glfw.KEY_UP, glfw.KEY_DOWN, glfw.KEY_PAGE_UP, glfw.KEY_PAGE_DOWN, glfw.KEY_HOME)
    assert (lv.KEY_SPACE, lv.KEY_P, lv.KEY_R, lv.KEY_BACKSPACE, lv.KEY_N) == (
        glfw.KEY_SPACE, glfw.KEY_P, glfw.KEY_R, glfw.KEY_BACKSPACE, glfw.KEY_N)


# ------------------------------------------------------------------------------------------------ clock
def test_clock_gives_the_ticks_due_at_the_speed_up():
    clock = lv.RealTimeClock(speed_up=2.0)
    clock.anchor(10.0, 0)
    assert clock.due(10.0, 0) == 0
    assert clock.due(10.025, 0) == 50           # 25 ms wall at 2x = 50 ticks of 1 ms
    assert clock.due(10.025, 50) == 0
    assert clock.resyncs == 0


def test_clock_resyncs_instead_of_racing_after_a_stall():
    clock = lv.RealTimeClock(speed_up=1.0, max_lag=0.1)
    clock.anchor(0.0, 0)
    assert clock.due(1.0, 0) == 100             # 1 s behind: run 0.1 s, not 1 s
    assert clock.resyncs == 1
    assert clock.due(1.01, 100) == 10           # on time again from the new anchor


# ------------------------------------------------------------------------------------------------ record / replay
def test_recorder_writes_what_recorded_reads_exactly(tmp_path):
    rec = lv.CommandRecorder(tmp_path / "c.csv")
    values = [1.5, 1.50225, 1.1 + 0.2, 1.7]
    times = [0.0, 0.004, 0.123, 2.5]
    for t, v in zip(times, values, strict=True):
        rec.record(t, v)
    rec.record(3.0, 1.7)                         # unchanged value: no row
    rec.close()
    prof = recorded(tmp_path / "c.csv")
    assert prof.times.tolist() == times and prof.values.tolist() == values
    assert prof(0.0039) == 1.5 and prof(0.004) == 1.50225 and prof(10.0) == 1.7
    assert not prof.is_constant and "c.csv" in repr(prof)


def test_recorded_rejects_bad_files(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,v\n0,1.5\n")
    with pytest.raises(ValueError, match="header"):
        recorded(bad)
    bad.write_text("time_s,command_mps\n0,1.5\n0,1.6\n")
    with pytest.raises(ValueError, match="increasing"):
        recorded(bad)
    bad.write_text("time_s,command_mps\n0,fast\n")
    with pytest.raises(ValueError, match="row 2"):
        recorded(bad)
    with pytest.raises(ValueError, match="cannot read"):
        recorded(tmp_path / "missing.csv")


def _live_run(csv: Path, seed: int, duration: float) -> lv.LiveRun:
    """A live run driven like eval.play: uneven frames of ticks, key events applied between frames."""
    params = ControllerParams.load(TRACKING)
    run = lv.LiveRun(Simulation(params, seed=seed, duration=duration), 1.5, lv.CommandRecorder(csv))
    live = lv.LiveCommand(v_initial=1.5)
    rng = np.random.default_rng(7)
    keys = [lv.KEY_UP, lv.KEY_UP, lv.KEY_DOWN, lv.KEY_PAGE_UP, lv.KEY_PAGE_DOWN]
    while not run.done:
        for _ in range(int(rng.integers(0, 3)) if rng.random() < 0.3 else 0):    # 0-2 key events per frame
            live.press(int(rng.choice(keys)))
            run.set_command(live.v)
        run.advance(int(rng.integers(1, 40)))
    return run


def test_live_run_replays_bit_for_bit_through_simulate(tmp_path):
    run = _live_run(tmp_path / "command.csv", seed=5, duration=3.0)
    summary = run.summary()
    assert summary["n_changes"] > 10 and not summary["fell"]
    replay = simulate(ControllerParams.load(TRACKING), speed_profile=recorded(tmp_path / "command.csv"),
                      duration=3.0, seed=5)
    live_trace = run.sim.trace()
    for key, arr in live_trace.items():
        assert np.array_equal(arr.view(np.uint8), replay.trace[key].view(np.uint8)), key
    assert lv.trace_digest(replay.trace) == summary["trace_sha256"]
    assert replay.fitness.total == summary["fitness"]

    # the check is sensitive: the same trace with one change one tick late is another trajectory (a change after
    # the 6th strike, from which the controller follows the command)
    prof = recorded(tmp_path / "command.csv")
    times = prof.times.copy()
    late_ones = np.flatnonzero((times > 2.0) & (times < 2.9))
    assert late_ones.size
    times[late_ones[0]] += TICK
    late = simulate(ControllerParams.load(TRACKING), speed_profile=type(prof)("late", times, prof.values),
                    duration=3.0, seed=5)
    assert lv.trace_digest(late.trace) != summary["trace_sha256"]


def test_changes_between_two_ticks_record_the_one_the_tick_uses(tmp_path):
    run = lv.LiveRun(Simulation(ControllerParams.load(TRACKING), seed=0, duration=0.1), 1.5,
                     lv.CommandRecorder(tmp_path / "c.csv"))
    run.advance(10)
    run.set_command(1.6)
    run.set_command(1.55)
    run.advance(5)
    run.set_command(1.5)
    run.set_command(1.55)                       # back to the value in force: no row
    run.advance(5)
    run.recorder.close()
    prof = recorded(tmp_path / "c.csv")
    assert prof.times.tolist() == [0.0, 11 * TICK] and prof.values.tolist() == [1.5, 1.55]
    assert run.sim.trace()["v_cmd"][1] == 1.55   # the 20 ms sample ran under the recorded value


def test_strike_count_counts_rising_edges_of_both_feet():
    tr = {"strike_r": np.array([0, 1, 1, 0, 1, 0]), "strike_l": np.array([1, 0, 0, 1, 0, 0])}
    assert lv.strike_count(tr) == 4


# ------------------------------------------------------------------------------------------------ eval.play
def _env_without_display() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = env.get("MUJOCO_GL", "egl")
    return env


@pytest.mark.skipif(sys.platform == "darwin", reason="macOS always has a window system")
def test_play_without_a_display_points_to_the_demo_and_exits_2():
    p = subprocess.run([sys.executable, "-m", "eval.play", "--duration", "1"], cwd=ROOT, env=_env_without_display(),
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "eval.demo" in p.stderr and "Traceback" not in p.stderr + p.stdout


def test_play_under_xvfb_keeps_real_time_and_its_record_replays(tmp_path):
    if shutil.which("xvfb-run") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("xvfb-run is missing on CI (.ci/run installs it)")
        pytest.skip("xvfb-run is not installed (apt-get install xvfb) — eval.play smoke test skipped")
    out = tmp_path / "play"
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 800x600x24", sys.executable, "-m", "eval.play", "--duration", "2",
           "--auto-exit", "--seed", "3", "--out", str(out)]
    p = subprocess.run(cmd, cwd=ROOT, env=_env_without_display(), capture_output=True, text=True, timeout=400)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    summary = json.loads((out / "run_00" / "summary.json").read_text())
    timing = summary["timing"]
    assert summary["t_end"] == pytest.approx(2.0) and timing["sim_seconds"] == pytest.approx(2.0)
    assert abs(timing["wall_seconds"] / timing["sim_seconds"] - 1.0) <= 0.10, timing
    replay = simulate(ControllerParams.load(TRACKING), speed_profile=recorded(out / "run_00" / "command.csv"),
                      duration=2.0, seed=3)
    assert lv.trace_digest(replay.trace) == summary["trace_sha256"]


def test_snapshots_writes_a_strip_of_one_stride(tmp_path):
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    cmd = [sys.executable, "-m", "eval.snapshots", "--speed", "1.42", "--t-start", "2", "--frames", "3", "--width",
           "64", "--height", "80", "--out", str(tmp_path)]
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    from PIL import Image

    with Image.open(tmp_path / "snapshots_tracking_1.42.png") as im:
        assert im.size == (3 * 65 - 1, 80)
        px = np.asarray(im.convert("RGB"))
    assert px.std() > 10.0                              # a rendered scene, not a blank image
    assert "stride of" in p.stdout
