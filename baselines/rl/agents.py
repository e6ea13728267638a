"""Learner factories: the algorithms the baselines train (SB3's PPO and SAC, sb3-contrib's TQC and RecurrentPPO)
and how a fresh agent is built from a parsed hyperparameter entry."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sb3_contrib import TQC, RecurrentPPO
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from baselines.rl.hyperparams import AgentConfig

__all__ = ["ALGOS", "is_off_policy", "make_agent", "zero_action_head"]

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "tqc": TQC, "ppo_lstm": RecurrentPPO}
"""Algorithm name (as in the RL Zoo and ``train/hyperparams/<name>.yml``) → class."""


def is_off_policy(algo: str) -> bool:
    """Whether ``algo`` learns from a replay buffer (which a checkpoint must then carry for ``--resume``)."""
    return issubclass(ALGOS[algo], OffPolicyAlgorithm)


def make_agent(algo: str, env: VecEnv, config: AgentConfig, *, seed: int = 0, tensorboard_log: str | None = None,
               verbose: int = 0, device: str = "cpu", overrides: Mapping[str, Any] | None = None,
               zero_action_mean: bool = False) -> BaseAlgorithm:
    """A fresh agent on ``env`` with the parsed hyperparameters (``overrides`` win over the file).

    ``zero_action_mean``: start from a policy whose deterministic action is exactly 0 (:func:`zero_action_head`);
    with ``ResidualAction`` that is the polynomial-law baseline itself, so training starts from it.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; expected one of {tuple(ALGOS)}")
    kwargs = dict(config.algo_kwargs)
    kwargs.update(overrides or {})
    model = ALGOS[algo](config.policy, env, policy_kwargs=dict(config.policy_kwargs) or None, seed=seed,
                        tensorboard_log=tensorboard_log, verbose=verbose, device=device, **kwargs)
    if zero_action_mean:
        zero_action_head(model, log_std_init=dict(config.policy_kwargs).get("log_std_init"))
    return model


def zero_action_head(model: BaseAlgorithm, log_std_init: float | None = None) -> None:
    """Zero the weights and bias of the layer giving the policy's action mean (PPO / RecurrentPPO
    ``policy.action_net``, SAC / TQC ``actor.mu``), so that the deterministic action is 0 for every observation
    (SAC/TQC: tanh(0) = 0, the centre of the rescaled box). The hidden layers keep their initialisation, and the
    zeroed layer still receives gradients (they are proportional to its inputs).

    Exploration: PPO keeps its ``log_std`` parameter (set from ``log_std_init`` by SB3). SAC/TQC ignore
    ``log_std_init`` without gSDE and predict log σ with a freshly initialised layer (σ ≈ 1 before the tanh); with
    ``log_std_init`` given, that layer starts at the constant ``log_std_init`` (zero weights, bias =
    log_std_init), which is what the hyperparameter files ask for. With gSDE (``use_sde``) SB3 itself starts the
    exploration matrix's log σ at ``log_std_init``, and the mean is a Linear followed by a clipping Hardtanh.
    """
    import torch

    actor = getattr(model, "actor", None)
    layer = actor.mu if actor is not None and hasattr(actor, "mu") else model.policy.action_net
    if isinstance(layer, torch.nn.Sequential):      # SAC/TQC with gSDE: the Linear, then a Hardtanh that clips it
        layer = next(m for m in layer if isinstance(m, torch.nn.Linear))
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
        if actor is not None and log_std_init is not None and isinstance(actor.log_std, torch.nn.Linear):
            actor.log_std.weight.zero_()
            actor.log_std.bias.fill_(float(log_std_init))
