"""What the env's test files share: the short episode settings, the fidelity-warning filter, and whether this machine
can render offscreen (the frame tests skip without an OpenGL backend)."""

from __future__ import annotations

import os
import warnings

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering when a test file runs alone (make test sets it too)


def gl_available() -> bool:
    """True when MuJoCo can open a tiny offscreen renderer."""
    try:
        import mujoco

        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom type='sphere' size='.1'/></worldbody></mujoco>")
        r = mujoco.Renderer(m, 16, 16)
        r.close()
        return True
    except Exception:
        return False


HAS_GL = gl_available()

FAST = dict(fidelity="fast", duration=0.5, speed_profile="constant", control_dt=0.05)
"""The env's mechanics on a cheap gait (a constant command, 0.05 s steps; not the benchmark task)."""
GAIT_FID = "paper"
GAIT = dict(fidelity=GAIT_FID, duration=0.5, speed_profile="constant", control_dt=0.05)
"""For tests that need the robot to keep running for a while (several steps, a command change, a non-trivial
fitness): the reference fidelity, whose gait the project validates against the paper; "fast" may fall early."""


@pytest.fixture(autouse=True)
def quiet_fidelity_warning():
    """paper.json loaded under "fast" warns (no fast.json ships); that warning is tested on its own."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        yield
