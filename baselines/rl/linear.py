"""The linear residual policy of the CMA-ES baseline (``train.linear_policy``): a = clip(W·(o − μ)/σ + b, −1, 1).

The observation o is the env's (the same as the RL learners'), μ and σ its mean and standard deviation measured on
the law's own episodes before the search (fixed afterwards; σ floored at 1e-3 of the unit), the action a in the
agent's [-1, 1] units (the protocol's RescaleAction). θ = (W, b) = 0 is the law itself. A run directory holds
``config.json`` (``"algo": "cma_linear"``), ``linear.npz`` (θ, μ, σ of the final mean) and ``checkpoints/``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.rl.protocol import TaskSpec

__all__ = ["LinearPolicy", "is_linear_run", "load_linear_policy", "LINEAR_ALGO"]

LINEAR_ALGO = "cma_linear"


@dataclass
class LinearPolicy:
    """a = clip(W (o − μ)/σ + b, −1, 1); θ = concat(W.ravel(), b) with W of shape (n_act, n_obs)."""

    theta: np.ndarray
    mu: np.ndarray
    sigma: np.ndarray
    n_act: int
    task: TaskSpec | None = None

    @property
    def n_obs(self) -> int:
        return int(self.mu.shape[0])

    @staticmethod
    def size(n_obs: int, n_act: int) -> int:
        """Number of parameters θ of a policy for ``n_obs`` observations and ``n_act`` actions."""
        return (n_obs + 1) * n_act

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action of one observation (float32, in [-1, 1])."""
        o = (np.asarray(observation, dtype=np.float64).reshape(-1) - self.mu) / self.sigma
        w = self.theta[: self.n_act * self.n_obs].reshape(self.n_act, self.n_obs)
        b = self.theta[self.n_act * self.n_obs:]
        return np.clip(w @ o + b, -1.0, 1.0).astype(np.float32)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-style ``predict`` (single or batched observations)."""
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return self.act(obs), None
        return np.stack([self.act(o) for o in obs]), None

    def save(self, path: str | Path) -> None:
        np.savez(path, theta=self.theta, mu=self.mu, sigma=self.sigma, n_act=self.n_act)


def is_linear_run(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` was written by ``train.linear_policy``."""
    cfg = Path(run_dir) / "config.json"
    return cfg.exists() and json.loads(cfg.read_text()).get("algo") == LINEAR_ALGO


def load_linear_policy(run_dir: str | Path) -> LinearPolicy:
    """The final (or, without one, the newest checkpoint's) mean policy of a ``train.linear_policy`` run."""
    run_dir = Path(run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    path = run_dir / "linear.npz"
    if not path.exists():
        ckpts = sorted((run_dir / "checkpoints").glob("linear_*.npz"), key=lambda p: float(p.stem.split("_")[1]))
        if not ckpts:
            raise FileNotFoundError(f"no linear.npz or checkpoint in {run_dir}")
        path = ckpts[-1]
    with np.load(path) as f:
        return LinearPolicy(theta=f["theta"], mu=f["mu"], sigma=f["sigma"], n_act=int(f["n_act"]),
                            task=TaskSpec.from_dict(cfg["task"]))
