"""The training budget of a run directory (``budget.json``): agent steps, simulated seconds and wall time, kept
across ``--resume`` sessions and written atomically."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

__all__ = ["BudgetTracker"]


class BudgetTracker:
    """Training budget of a run directory, kept in ``budget.json`` across ``--resume`` sessions.

    Fields written: ``timesteps`` (agent steps learned from), ``train_sim_seconds`` (simulated time of those steps
    [s], exact: summed from ``info["t"]`` by the episode logger; ``timesteps`` × control_dt would count a step cut
    short by a fall as a whole one), ``eval_sim_seconds`` (simulated time of the evaluation episodes [s], not
    learned from), ``sim_seconds`` (their sum), ``wall_seconds`` / ``wall_hours`` (wall time of all sessions,
    including time lost after the last checkpoint of an interrupted session), ``sessions``.
    """

    def __init__(self, path: str | Path, control_dt: float, n_envs: int) -> None:
        self.path = Path(path)
        self.control_dt = float(control_dt)
        self.n_envs = int(n_envs)
        prior = json.loads(self.path.read_text()) if self.path.exists() else {}
        self.prior_wall_s = float(prior.get("wall_seconds", 0.0))
        self.eval_sim_s = float(prior.get("eval_sim_seconds", 0.0))
        self.train_sim_s = float(prior.get("train_sim_seconds", 0.0))
        self.sessions = list(prior.get("sessions", []))
        self.t_start = time.time()
        self.session_start_steps: int | None = None
        self.timesteps = int(prior.get("timesteps", 0))

    def wall_seconds(self) -> float:
        """Wall time of all sessions so far [s]."""
        return self.prior_wall_s + (time.time() - self.t_start)

    def as_dict(self) -> dict[str, Any]:
        train = self.train_sim_s
        wall = self.wall_seconds()
        return {"timesteps": self.timesteps, "control_dt": self.control_dt, "n_envs": self.n_envs,
                "train_sim_seconds": train, "eval_sim_seconds": self.eval_sim_s, "sim_seconds": train + self.eval_sim_s,
                "wall_seconds": wall, "wall_hours": wall / 3600.0,
                "sessions": self.sessions + [{"start": self.t_start, "wall_seconds": time.time() - self.t_start,
                                              "from_timesteps": self.session_start_steps,
                                              "to_timesteps": self.timesteps}]}

    def write(self, timesteps: int | None = None) -> dict[str, Any]:
        """Record ``timesteps`` (if given) and rewrite ``budget.json`` (write then rename: never half-written)."""
        if timesteps is not None:
            self.timesteps = int(timesteps)
            if self.session_start_steps is None:
                self.session_start_steps = int(timesteps)
        d = self.as_dict()
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(d, indent=1))
        tmp.replace(self.path)
        return d
