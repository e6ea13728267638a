"""Regression guard for the shipped speed-tracking controller, ``assets/params/tracking.json``.

It must run 20 s at the ends of the acceptance range with torque noise on, without a fall and at the commanded
speed, and 20 s of a random command within the project's tracking bar, so that a later change to the body, the
controller or the task that breaks the gait fails CI. The seed is fixed (and far from the optimisers' and the
evaluation scripts' seeds).

Both speeds are strict: 20 of 20 unseen seeds survive 70 s at every command from 1.2 to 1.7 m/s
(eval/results/tracking/survival.json). A change that only perturbs the chaotic trajectory can still flip one
seed, rarely. If that happens, check the survival statistics (``python -m eval.survival --params tracking
--speeds 1.3,1.6 --seeds 20 --duration 20``) before blaming or excusing the change.
"""

from __future__ import annotations

import numpy as np
import pytest

from coman_run_env import ControllerParams, assets_dir, simulate

TRACKING = assets_dir() / "params" / "tracking.json"
SEED = 424242
SPEED_BAND = 0.05
"""m/s: the tracking benchmark's speed-error bar, on the mean waist speed from 5 s to the end
(docs/results.md#bars)."""
TRACKING_RMS_BAR = 0.06
"""m/s: the tracking benchmark's RMS bar on the 1 s mean speed against the command (docs/results.md#bars)."""


@pytest.mark.parametrize("speed", [1.3, 1.6])
def test_tracking_set_runs_20_s_with_torque_noise_within_the_speed_band(speed: float) -> None:
    params = ControllerParams.load(TRACKING)
    r = simulate(params, speed, duration=20.0, seed=SEED, torque_noise=True)
    assert not r.fell, f"fell at {r.t_fall:.2f} s"
    tr = r.trace
    running = tr["t"] >= 5.0
    mean_speed = (tr["x"][running][-1] - tr["x"][running][0]) / (tr["t"][running][-1] - tr["t"][running][0])
    assert abs(mean_speed - speed) <= SPEED_BAND, f"mean speed {mean_speed:.3f} m/s for a {speed} m/s command"
    assert np.count_nonzero(tr["strike_r"]) > 20 and np.count_nonzero(tr["strike_l"]) > 20


def test_tracking_set_follows_a_random_command_for_20_s_without_a_fall() -> None:
    """``tracking.json`` under a piecewise-random command (holds of 2–6 s, ramps at 0.25 m/s² within [1.25, 1.7]
    m/s), torque noise on: no fall in 20 s, and the 1 s mean speed follows the command within the project's bar
    (RMS from 5 s below 0.06 m/s; the set's mean over the 400 random-command runs of eval.track is 0.0599 m/s, in
    docs/results.md). Exercises the command lead and the speed feedback on τ."""
    from coman_run_env.task.speed_profiles import piecewise_random
    from coman_run_env.task.stress import tracking_rms

    command = piecewise_random(SEED, duration=20.0)
    r = simulate(ControllerParams.load(TRACKING), command, duration=20.0, seed=SEED, torque_noise=True)
    assert not r.fell, f"fell at {r.t_fall:.2f} s"
    tr = r.trace
    rms = tracking_rms(tr["t"], tr["v_mean_1s"], tr["v_cmd"])
    assert rms < TRACKING_RMS_BAR, f"tracking RMS {rms:.4f} m/s"
