"""Cheap analytic objectives behind the same task interface as the simulator, for testing and benchmarking the
optimisation machinery (crashes, hangs, errors and delays on chosen tasks): ``"analytic:<name>[;opt=value...]"``.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.optim.tasks import EvalOutcome, EvalTask
from coman_run_env.validation import check_choice


def _parse_keys(text: str) -> frozenset[tuple[int, int]]:
    keys = set()
    for item in text.split("+"):
        g, i = item.split(".")
        keys.add((int(g), int(i)))
    return frozenset(keys)


@dataclass(frozen=True)
class AnalyticObjective:
    """A cheap function of the unit vector behind the same task interface as the simulator.

    Spelled ``"analytic:<name>[;opt=value...]"``. Functions (``n`` = dimension, optimum ``x*`` from
    :func:`analytic_optimum`, all fitness values in [0, n], maximised):

    * ``sphere``: ``n − ‖x − x*‖²``.
    * ``noisy_sphere``: ``sphere`` plus N(0, 0.01²) noise drawn from the task's seeds (exercises seed derivation).

    Options (for testing the machinery): ``delay=S`` sleep S seconds per evaluation; ``log=DIR`` append one line per
    executed evaluation to ``DIR/<pid>.log``; ``crash=G.I+G.I`` kill the worker process (``os._exit``) on those
    tasks; ``crash_dir=DIR`` only on their first attempt (a marker file in DIR remembers it); ``hang=G.I+...`` sleep
    forever on those tasks; ``hang_dir=DIR`` only on their first attempt; ``raise=G.I+...`` raise inside the worker
    on those tasks.
    """

    name: str
    delay_s: float = 0.0
    log_dir: str | None = None
    crash: frozenset[tuple[int, int]] = frozenset()
    crash_dir: str | None = None
    hang: frozenset[tuple[int, int]] = frozenset()
    hang_dir: str | None = None
    raises: frozenset[tuple[int, int]] = frozenset()

    FUNCTIONS = ("sphere", "noisy_sphere")

    @classmethod
    def parse(cls, objective: str) -> AnalyticObjective:
        """Parse ``"analytic:<name>[;opt=value...]"``; ValueError on anything else."""
        if not objective.startswith("analytic:"):
            raise ValueError(f"not an analytic objective: {objective!r}")
        name, *opts = objective[len("analytic:"):].split(";")
        check_choice("analytic function", name, cls.FUNCTIONS)
        kw: dict[str, Any] = {}
        for opt in opts:
            if not opt:
                continue
            k, _, v = opt.partition("=")
            if k == "delay":
                kw["delay_s"] = float(v)
            elif k == "log":
                kw["log_dir"] = v
            elif k == "crash":
                kw["crash"] = _parse_keys(v)
            elif k == "crash_dir":
                kw["crash_dir"] = v
            elif k == "hang":
                kw["hang"] = _parse_keys(v)
            elif k == "hang_dir":
                kw["hang_dir"] = v
            elif k == "raise":
                kw["raises"] = _parse_keys(v)
            else:
                raise ValueError(f"unknown analytic objective option {k!r} in {objective!r}")
        return cls(name=name, **kw)

    def __call__(self, task: EvalTask) -> EvalOutcome:
        key = task.key
        if self.log_dir is not None:
            with open(Path(self.log_dir) / f"{os.getpid()}.log", "a") as fh:
                fh.write(f"{key[0]} {key[1]}\n")
        if key in self.crash and _first_time(self.crash_dir, "crashed", key):
            os._exit(17)
        if key in self.hang and _first_time(self.hang_dir, "hung", key):
            while True:
                time.sleep(3600.0)
        if key in self.raises:
            raise RuntimeError(f"analytic objective told to raise on task {key}")
        if self.delay_s > 0:
            time.sleep(self.delay_s)
        x = np.asarray(task.x, dtype=float)
        d2 = float(np.sum((x - analytic_optimum(x.size)) ** 2))
        value = x.size - d2
        if self.name == "noisy_sphere":
            rng = np.random.default_rng(np.random.SeedSequence(list(task.seeds)))
            value += 0.01 * float(rng.standard_normal())
        return EvalOutcome(value, {"value": value, "sq_distance": d2},
                           task.spec.nominal_sim_seconds(len(task.seeds)), {})


def _first_time(folder: str | None, what: str, key: tuple[int, int]) -> bool:
    """True if no marker folder is used, or if this is the first call for ``key`` (then the marker is created)."""
    if folder is None:
        return True
    marker = Path(folder) / f"{what}_{key[0]}_{key[1]}"
    if marker.exists():
        return False
    marker.touch()
    return True


def analytic_optimum(dim: int) -> np.ndarray:
    """Optimum ``x*`` of the analytic functions in [0, 1]^dim: spread over [0.2, 0.8] (golden-ratio sequence)."""
    golden = 0.5 * (math.sqrt(5.0) - 1.0)
    return 0.2 + 0.6 * np.mod(np.arange(1, dim + 1) * golden, 1.0)
