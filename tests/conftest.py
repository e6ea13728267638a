"""Test-suite settings.

Hypothesis' per-example deadline is off for the whole suite: many property tests call numba-compiled functions whose
first call compiles (or loads the on-disk cache), which can take far longer than the 200 ms default on a cold or
loaded machine (CI starts with an empty cache). The deadline is a timing check, not an assertion about results; the
speed targets have their own benchmarks and start-up tests.

Stable-Baselines3 creates an (empty) ``SB3-<date>`` folder in the system temporary directory for every agent trained
without a tensorboard folder; ``SB3_LOGDIR`` points those at the session's pytest temporary directory instead, so the
suite leaves nothing behind in /tmp.
"""

import os

import pytest
from hypothesis import settings

settings.register_profile("coman", deadline=None)
settings.load_profile("coman")


@pytest.fixture(autouse=True, scope="session")
def _sb3_log_folder(tmp_path_factory):
    old = os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3_logs"))
    yield
    if old is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = old
