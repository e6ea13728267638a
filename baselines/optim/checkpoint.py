"""Crash-safe files of an optimisation run: atomic writes, the checkpoint, and the journal of the generation in flight.

The checkpoint (``checkpoint.pkl``: the pickled optimiser object -- which holds its random generator --, every
evaluation so far, the best, counters) is written after every generation to a temporary file that then replaces the
old one (:func:`atomic_write_bytes`), so a kill at any moment leaves a complete checkpoint. Completed evaluations of
the generation in flight are appended to ``partial.jsonl`` (:class:`Journal`); on resume they are reused when the
re-asked candidate and its seeds are bit-identical, so a kill loses at most the evaluations that were running.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from baselines.optim.tasks import EvalOutcome, EvalTask

if TYPE_CHECKING:
    from baselines.optim.loop import RunState

CHECKPOINT_FORMAT = "coman-run/optimizer-checkpoint"
CHECKPOINT_VERSION = 1
CHECKPOINT_NAME = "checkpoint.pkl"
JOURNAL_NAME = "partial.jsonl"


def atomic_write_bytes(path: Path, data: bytes, fsync: bool = True) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file in the same folder, then ``os.replace``.

    A killed process leaves either the old or the new file, never a torn one. ``fsync=True`` also flushes the data to
    disk before the replace, so that the same holds after a machine crash (used for the checkpoint).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        if fsync:
            fh.flush()
            os.fsync(fh.fileno())
    os.replace(tmp, path)


def atomic_write_text(path: Path, text: str, fsync: bool = False) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text (no fsync by default: logs and summaries)."""
    atomic_write_bytes(path, text.encode("utf-8"), fsync=fsync)


def save_checkpoint(path: Path, state: RunState) -> None:
    """Pickle ``state`` atomically."""
    payload = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "state": state}
    atomic_write_bytes(path, pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL))


def load_checkpoint(path: Path) -> RunState:
    """Load a checkpoint written by :func:`save_checkpoint` (ValueError if it is not one)."""
    with open(path, "rb") as fh:
        payload = pickle.load(fh)
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a coman-run optimiser checkpoint")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path}: checkpoint version {payload.get('version')} is not supported")
    return payload["state"]


class Journal:
    """Append-only record of the evaluations of the generation in flight (``partial.jsonl``).

    One JSON line per finished evaluation. On resume, :meth:`lookup` returns the outcomes whose generation, index,
    candidate and seeds equal the re-asked task bit for bit (JSON floats round-trip exactly); torn or stale lines are
    ignored.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._fh: io.TextIOBase | None = None

    def lookup(self, tasks: Sequence[EvalTask]) -> dict[int, EvalOutcome]:
        found: dict[int, EvalOutcome] = {}
        if not self.path.exists():
            return found
        by_index = {t.index: t for t in tasks}
        with open(self.path, encoding="utf-8") as fh:
            for line in fh:
                try:
                    d = json.loads(line)
                except json.JSONDecodeError:
                    continue
                t = by_index.get(d.get("index"))
                if (t is None or d.get("generation") != t.generation or d.get("x") != list(t.x)
                        or d.get("seeds") != list(t.seeds)):
                    continue
                found[t.index] = EvalOutcome(d["fitness"], d["components"], d["sim_seconds"], d["info"])
        return found

    def start(self, keep: Sequence[tuple[EvalTask, EvalOutcome]] = ()) -> None:
        """Begin a generation: the journal then holds exactly ``keep``."""
        self.close()
        if keep:
            atomic_write_text(self.path, "".join(self._line(t, o) for t, o in keep))
            self._fh = open(self.path, "a", encoding="utf-8")
        else:
            self._fh = open(self.path, "w", encoding="utf-8")

    def append(self, task: EvalTask, out: EvalOutcome) -> None:
        assert self._fh is not None
        self._fh.write(self._line(task, out))
        self._fh.flush()

    def clear(self) -> None:
        self.close()
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.path)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    @staticmethod
    def _line(task: EvalTask, out: EvalOutcome) -> str:
        d = {"generation": task.generation, "index": task.index, "x": list(task.x), "seeds": list(task.seeds),
             "fitness": out.fitness, "components": out.components, "sim_seconds": out.sim_seconds,
             "info": out.info}
        return json.dumps(d, default=str) + "\n"
