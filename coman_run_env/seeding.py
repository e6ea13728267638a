"""Seed derivation: one rule for every seed made from another seed and one or more indices."""

from __future__ import annotations

import numpy as np


def derive_seed(seed: int, *index: int) -> int:
    """The 32-bit seed of item ``index`` (one or more non-negative integers) of a run seeded ``seed``: the first word
    of ``numpy.random.SeedSequence([seed, *index])``.

    Distinct keys give statistically independent seeds, and the value depends on nothing else (not on the process,
    the worker or the order of the calls).
    """
    if not index:
        raise TypeError("derive_seed needs at least one index after the seed")
    return int(np.random.SeedSequence([int(seed), *(int(i) for i in index)]).generate_state(1)[0])
