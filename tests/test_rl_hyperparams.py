"""RL Zoo-format hyperparameter files and their parsing without ``eval``."""

from __future__ import annotations

import pickle

import pytest
import torch.nn as nn

from baselines.rl.agents import ALGOS
from baselines.rl.hyperparams import (
    literal_python,
    load_hyperparams,
    parse_hyperparams,
    parse_policy_kwargs,
)
from baselines.rl.protocol import ACTION_MODES


@pytest.mark.parametrize("algo", sorted(ALGOS))
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_hyperparameter_files_hold_an_rl_zoo_entry_per_algo_and_mode(algo, mode):
    raw = load_hyperparams(algo, mode)
    for key in ("n_envs", "n_timesteps", "normalize", "policy_kwargs", "policy"):
        assert key in raw, f"{algo}/{mode} misses {key}"
    cfg = parse_hyperparams(raw)
    assert cfg.n_envs >= 1 and cfg.n_timesteps > 0
    assert cfg.normalize is not None and cfg.normalize["norm_obs"] is True
    assert isinstance(cfg.policy_kwargs, dict) and cfg.policy_kwargs


def test_unknown_hyperparameter_entry_or_file_is_a_clear_error(tmp_path):
    p = tmp_path / "ppo.yml"
    p.write_text("ComanRun-v0-speed: {n_envs: 1}\n")
    with pytest.raises(KeyError, match="ComanRun-v0-params"):
        load_hyperparams("ppo", "params", p)
    with pytest.raises(FileNotFoundError, match="no hyperparameter file"):
        load_hyperparams("a2c", "speed")


def test_linear_schedule_and_normalize_take_rl_zoo_semantics():
    cfg = parse_hyperparams({"learning_rate": "lin_3e-4", "gamma": 0.95,
                             "normalize": "{'norm_obs': True, 'norm_reward': False}", "n_timesteps": 1e5})
    lr = cfg.algo_kwargs["learning_rate"]
    assert lr(1.0) == pytest.approx(3e-4) and lr(0.5) == pytest.approx(1.5e-4) and lr(0.0) == 0.0
    assert pickle.loads(pickle.dumps(lr))(0.25) == pytest.approx(7.5e-5)     # saved with the model
    assert cfg.normalize == {"norm_obs": True, "norm_reward": False, "gamma": 0.95}
    assert cfg.n_timesteps == 100_000
    assert parse_hyperparams({"normalize": False}).normalize is None
    assert parse_hyperparams({"normalize": "dict(norm_obs=False)"}).normalize == {"norm_obs": False, "gamma": 0.99}
    with pytest.raises(ValueError, match="lin_"):
        parse_hyperparams({"learning_rate": "exp_3e-4"})


def test_policy_kwargs_strings_are_parsed_as_literals_dicts_and_torch_nn_classes():
    kw = parse_policy_kwargs("dict(activation_fn=nn.ReLU, log_std_init=-1.5, net_arch=dict(pi=[8], vf=[8]))")
    assert kw == {"activation_fn": nn.ReLU, "log_std_init": -1.5, "net_arch": {"pi": [8], "vf": [8]}}
    assert literal_python("{'a': (1, -2.0), 'b': None}") == {"a": (1, -2.0), "b": None}


@pytest.mark.parametrize("text", ["__import__('os').getcwd()", "os.system('true')", "nn.functional.relu",
                                  "nn.Tanh()", "dict(**x)", "[i for i in (1, 2)]", "nn.init", "open('f')"])
def test_hyperparameter_expressions_refuse_anything_but_literals(text):
    with pytest.raises(ValueError):
        literal_python(text)


def test_policy_kwargs_must_be_a_dict():
    with pytest.raises(ValueError, match="dict"):
        parse_policy_kwargs("[1, 2]")
