"""What an optimisation run logs: ``evaluations.csv`` (one row per evaluation) and TensorBoard curves (one point per
generation)."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from baselines.optim.checkpoint import atomic_write_text

if TYPE_CHECKING:
    from baselines.optim.loop import EvalRecord, GenerationStats, RunState

CSV_NAME = "evaluations.csv"
TENSORBOARD_DIR = "tensorboard"


class CsvLog:
    """``evaluations.csv``: one row per evaluation, appended each generation; rewritten from the checkpoint on
    resume (so it never holds rows of a lost generation)."""

    FIXED = ("generation", "index", "fitness", "ok", "attempts", "reason", "sim_seconds", "wall_s", "seeds")

    def __init__(self, path: Path, names: Sequence[str], physical: Callable[[np.ndarray], np.ndarray] | None) -> None:
        self.path = Path(path)
        self.names = list(names)
        self.physical = physical
        self.components: list[str] = []

    def _header(self) -> list[str]:
        cols = list(self.FIXED) + self.components + [f"u_{n}" for n in self.names]
        if self.physical is not None:
            cols += [f"p_{n}" for n in self.names]
        return cols

    def _row(self, r: EvalRecord) -> list[Any]:
        row: list[Any] = [r.generation, r.index, repr(r.fitness), int(r.ok), r.attempts, r.reason,
                          repr(r.sim_seconds), f"{r.wall_s:.4f}", " ".join(str(s) for s in r.seeds)]
        row += [repr(r.components[c]) if c in r.components else "" for c in self.components]
        row += [repr(float(v)) for v in r.x]
        if self.physical is not None:
            row += [repr(float(v)) for v in self.physical(r.x)]
        return row

    def _learn(self, records: Sequence[EvalRecord]) -> bool:
        new = [c for r in records for c in r.components if c not in self.components]
        for c in new:
            if c not in self.components:
                self.components.append(c)
        return bool(new)

    def rewrite(self, records: Sequence[EvalRecord]) -> None:
        self._learn(records)
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(self._header())
        for r in records:
            w.writerow(self._row(r))
        atomic_write_text(self.path, buf.getvalue())

    def append(self, new: Sequence[EvalRecord], all_records: Sequence[EvalRecord]) -> None:
        if self._learn(new) or not self.path.exists():
            self.rewrite(all_records)
            return
        with open(self.path, "a", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            for r in new:
                w.writerow(self._row(r))


def import_summary_writer() -> Any:
    """tensorboardX's SummaryWriter, imported without pulling in torch when torch is not loaded yet.

    tensorboardX imports torch at module level only to recognise tensors; the scalars logged here are plain floats,
    and skipping that import saves seconds at every start. torch stays importable afterwards.
    """
    import sys

    if "tensorboardX" in sys.modules or "torch" in sys.modules:
        from tensorboardX import SummaryWriter

        return SummaryWriter
    sys.modules["torch"] = None  # type: ignore[assignment]  # makes "import torch" raise ImportError
    try:
        from tensorboardX import SummaryWriter
    finally:
        del sys.modules["torch"]
    return SummaryWriter


def log_tensorboard(writer: Any, s: GenerationStats, state: RunState) -> None:
    step = s.generation
    writer.add_scalar("fitness/best", s.best, step)
    writer.add_scalar("fitness/mean", s.mean, step)
    writer.add_scalar("fitness/worst", s.worst, step)
    writer.add_scalar("fitness/best_so_far", s.best_so_far, step)
    for k, v in state.best.components.items():
        writer.add_scalar(f"best_components/{k}", v, step)
    writer.add_scalar("evals/failed", s.n_failed, step)
    writer.add_scalar("evals/total", s.n_evals, step)
    if s.n_fresh > 0:
        writer.add_scalar("throughput/evals_per_s", s.evals_per_s, step)
        writer.add_scalar("throughput/sim_s_per_s", s.sim_s_per_s, step)
    for k, v in state.backend.scalars().items():
        writer.add_scalar(k, v, step)
