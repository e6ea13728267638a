"""RL baselines on top of the reflex-CPG layer of ``ComanRun-v0`` (SB3 and sb3-contrib learners).

Modules, one concern each (the protocol wrappers themselves live in :mod:`coman_run_env.wrappers`):

* :mod:`~baselines.rl.protocol` — the protocol's fixed numbers and the :class:`~baselines.rl.protocol.TaskSpec` of
  an experiment;
* :mod:`~baselines.rl.envs` — the wrapped env, single or vectorised;
* :mod:`~baselines.rl.policies` — the paper's controller driven by the command, as ``predict`` policies;
* :mod:`~baselines.rl.hyperparams` — RL Zoo-format hyperparameter files, parsed without ``eval``;
* :mod:`~baselines.rl.agents` — the learners (PPO, SAC, TQC, RecurrentPPO) and their factory;
* :mod:`~baselines.rl.metrics` — fitness, tracking error and per-episode accumulation;
* :mod:`~baselines.rl.episodes` — one scored deterministic episode of any policy;
* :mod:`~baselines.rl.callbacks` — episode logging, fitness evaluation, rolling checkpoints, budget;
* :mod:`~baselines.rl.budget` — the ``budget.json`` ledger;
* :mod:`~baselines.rl.runs` — run directories: checkpoints, resume options, loading a trained agent.

``train.rl`` is the command line.
"""
