"""The Hypothesis profiles of tests/conftest.py: under CI every property test draws the same examples on every run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from hypothesis import settings

TESTS = Path(__file__).resolve().parent

_LOADED = """
import runpy, sys
sys.path.insert(0, {tests!r})
runpy.run_path({conftest!r})
from hypothesis import settings
d = settings.default
print(d.derandomize, d.print_blob, d.deadline)
"""


def _loaded_profile(env: dict[str, str]) -> str:
    code = _LOADED.format(tests=str(TESTS), conftest=str(TESTS / "conftest.py"))
    clean = {k: v for k, v in os.environ.items() if k not in ("CI", "HYPOTHESIS_PROFILE")}
    r = subprocess.run([sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True,
                       timeout=120, check=True)
    return r.stdout.strip()


def test_the_ci_profile_is_derandomised_prints_the_reproduction_blob_and_has_no_deadline():
    ci = settings.get_profile("ci")
    assert ci.derandomize is True and ci.print_blob is True and ci.deadline is None


def test_setting_ci_loads_the_derandomised_profile():
    assert _loaded_profile({"CI": "true"}) == "True True None"


def test_without_ci_the_search_stays_random_without_a_deadline():
    assert _loaded_profile({}) == "False True None"
