"""Seed derivation: one rule for every seed made from another seed and an index."""

from __future__ import annotations

import numpy as np


def derive_seed(seed: int, index: int) -> int:
    """The 32-bit seed of item ``index`` of a run seeded ``seed``: the first word of
    ``numpy.random.SeedSequence([seed, index])`` (both non-negative integers).

    Distinct (seed, index) pairs give statistically independent seeds, and the value depends on nothing else (not on
    the process, the worker or the order of the calls).
    """
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])
