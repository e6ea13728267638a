"""The shipped parameter sets reproduce their recorded trajectories bit for bit (tests/golden_trajectories.py)."""

from __future__ import annotations

import numpy as np
import pytest
from golden_trajectories import ACTION_MODES, GOLDEN_FILE, SETS, record


@pytest.fixture(scope="module")
def golden() -> dict[str, np.ndarray]:
    with np.load(GOLDEN_FILE) as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def replay() -> dict[str, np.ndarray]:
    return record()


def _keys(golden: dict[str, np.ndarray], prefix: str) -> list[str]:
    keys = [k for k in golden if k.startswith(prefix + "/")]
    assert keys, f"no golden arrays under {prefix!r}"
    return keys


def _assert_bit_identical(golden, replay, prefix: str) -> None:
    for k in _keys(golden, prefix):
        assert k in replay, f"{k} is no longer produced"
        g, r = golden[k], replay[k]
        assert g.shape == r.shape, f"{k}: shape {r.shape}, recorded {g.shape}"
        if g.dtype.kind in "fc":
            same = np.array_equal(g.view(np.uint8), np.ascontiguousarray(r, dtype=g.dtype).view(np.uint8))
            if not same:
                diff = np.nanmax(np.abs(g.astype(np.float64) - r.astype(np.float64)))
                raise AssertionError(f"{k}: differs from the recording (max |Δ| = {diff:.3g})")
        else:
            assert np.array_equal(g, r), f"{k}: differs from the recording"


@pytest.mark.parametrize("name", SETS)
@pytest.mark.parametrize("run", ["sim_const", "sim_random"])
def test_simulate_reproduces_the_recorded_trace_bit_for_bit(golden, replay, name, run):
    _assert_bit_identical(golden, replay, f"{name}/{run}")


@pytest.mark.parametrize("name", SETS)
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_env_reproduces_the_recorded_observations_and_rewards_bit_for_bit(golden, replay, name, mode):
    _assert_bit_identical(golden, replay, f"{name}/env_{mode}")


def test_the_recording_covers_a_running_gait(golden):
    """The recorded runs are worth guarding: every 5 s run stands and moves forward at a running speed."""
    for name in SETS:
        for run in ("sim_const", "sim_random"):
            fell, t_end, _ = golden[f"{name}/{run}/end"]
            assert fell == 0.0 and t_end == pytest.approx(5.0)
            x = golden[f"{name}/{run}/trace/x"]
            assert (x[-1] - x[0]) / 5.0 > 1.0
