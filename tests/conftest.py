"""Test-suite settings.

Hypothesis' per-example deadline is off for the whole suite: many property tests call numba-compiled functions whose
first call compiles (or loads the on-disk cache), which can take far longer than the 200 ms default on a cold or
loaded machine (CI starts with an empty cache). The deadline is a timing check, not an assertion about results; the
speed targets have their own benchmarks and start-up tests.

Under continuous integration (the ``CI`` environment variable set, as every CI service does) the ``ci`` profile is
loaded instead: ``derandomize=True`` makes every property test draw the same examples on every run, so a CI failure
reproduces on any machine with the same command, and ``print_blob=True`` prints the failing example's reproduction
blob (``@reproduce_failure``). Locally the ``coman`` profile keeps Hypothesis' random search (and its example
database), which explores more inputs over many runs. ``HYPOTHESIS_PROFILE`` names a profile explicitly.

Stable-Baselines3 creates an (empty) ``SB3-<date>`` folder in the system temporary directory for every agent trained
without a tensorboard folder; ``SB3_LOGDIR`` points those at the session's pytest temporary directory instead, so the
suite leaves nothing behind in /tmp.
"""

import os

import pytest
from hypothesis import settings

settings.register_profile("coman", deadline=None, print_blob=True)
settings.register_profile("ci", deadline=None, print_blob=True, derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "coman"))


@pytest.fixture(autouse=True, scope="session")
def _sb3_log_folder(tmp_path_factory):
    old = os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3_logs"))
    yield
    if old is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = old
