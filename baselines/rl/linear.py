"""The linear residual policy of the CMA-ES baseline (``train.linear_policy``): a = clip(W·z + b, −1, 1),
z = clip((o − μ)/σ, ±5).

The observation o is the env's (the same as the RL learners'), μ and σ its mean and standard deviation measured on
the law's own episodes before the search and fixed afterwards (:func:`observation_scale`), and (o − μ)/σ is clipped
to ±``Z_CLIP``. The action a is in the agent's [-1, 1] units (the protocol's RescaleAction). θ = (W, b) = 0 is the law
itself.

Why the scale is floored: under the law some observations hardly move. Its last action is identically 0, and a few
muscles stay at their minimum stimulation. Divided by their own σ (about 1e-3), they turn a weight of 0.05 into a
gain of 50. The last action then feeds back on itself (a_t = clip(50·a_{t−1} + ...)) and latches the residual at ±1,
the whole episode long: 3 of 7 sampled first-generation candidates tracked that badly (fitness about 1,900
against the law's 2,400). So the last action is scaled by its known range (μ 0, σ 1), and every other σ is floored at
``SIGMA_FLOOR_SHARE`` of the largest σ in its observation block. A run directory holds
``config.json`` (``"algo": "cma_linear"``), ``linear.npz`` (θ, μ, σ of the final mean) and ``checkpoints/``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.rl.protocol import TaskSpec

__all__ = ["LinearPolicy", "is_linear_run", "load_linear_policy", "observation_scale", "LINEAR_ALGO", "Z_CLIP",
           "SIGMA_FLOOR_SHARE"]

LINEAR_ALGO = "cma_linear"
Z_CLIP = 5.0
"""Bound of the normalised observation (o − μ)/σ (module docstring)."""
SIGMA_FLOOR_SHARE = 0.05
"""Floor of each observation's σ, as a share of the largest σ of its named block (module docstring)."""
ACTION_BLOCK = "last_action"
"""The observation block that holds the previous action, scaled by the action's range instead of its law σ."""


def observation_scale(mean: np.ndarray, sd: np.ndarray, structure: dict[str, slice]) -> tuple[np.ndarray, np.ndarray]:
    """(μ, σ) of the linear policy's normalisation from the law's observation mean and standard deviation.

    ``structure`` names the observation's blocks (:func:`coman_run_env.observation.observation_structure`). The
    ``last_action`` block gets μ = 0, σ = 1 (the action's range); every other σ is at least ``SIGMA_FLOOR_SHARE`` of
    its block's largest σ, and at least 1e-3 (the unit of a block that never moved).
    """
    mu = np.array(mean, dtype=np.float64).reshape(-1)
    sigma = np.array(sd, dtype=np.float64).reshape(-1)
    if mu.shape != sigma.shape:
        raise ValueError(f"mean and sd differ in shape: {mu.shape} against {sigma.shape}")
    covered = np.zeros(mu.shape[0], dtype=bool)
    for name, sl in structure.items():
        covered[sl] = True
        if name == ACTION_BLOCK:
            mu[sl], sigma[sl] = 0.0, 1.0
        else:
            sigma[sl] = np.maximum(sigma[sl], SIGMA_FLOOR_SHARE * float(np.max(sigma[sl], initial=0.0)))
    if not covered.all():
        raise ValueError(f"the observation structure covers {int(covered.sum())} of {mu.shape[0]} values")
    return mu, np.maximum(sigma, 1e-3)


@dataclass
class LinearPolicy:
    """a = clip(W·clip((o − μ)/σ, ±Z_CLIP) + b, −1, 1); θ = concat(W.ravel(), b) with W of shape (n_act, n_obs)."""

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
        o = np.clip((np.asarray(observation, dtype=np.float64).reshape(-1) - self.mu) / self.sigma, -Z_CLIP, Z_CLIP)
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
