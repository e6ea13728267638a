"""Test-suite settings.

Hypothesis' per-example deadline is off for the whole suite: many property tests call numba-compiled functions whose
first call compiles (or loads the on-disk cache), which can take far longer than the 200 ms default on a cold or
loaded machine (CI starts with an empty cache). The deadline is a timing check, not an assertion about results; the
speed targets have their own benchmarks and start-up tests.
"""

from hypothesis import settings

settings.register_profile("coman", deadline=None)
settings.load_profile("coman")
