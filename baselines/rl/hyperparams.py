"""RL Zoo-format hyperparameter files (``train/hyperparams/<algo>.yml``), read without ``eval``.

One entry per env id and action mode (``ComanRun-v0-speed_residual``, ``ComanRun-v0-params_residual``,
``ComanRun-v0-speed``, ``ComanRun-v0-params``). As in the RL Zoo, the keys ``n_envs``, ``n_timesteps``, ``policy``,
``normalize``, ``frame_stack`` (VecFrameStack of that many observations) and ``policy_kwargs`` are ours and
everything else goes to
the algorithm's constructor; ``"lin_<x>"`` is a linear schedule from x to 0 (SB3's ``LinearSchedule``);
``normalize`` is a bool or a dict of ``VecNormalize`` kwargs (given as a mapping or as the Zoo's Python string) and
receives the agent's ``gamma``. The Zoo ``eval``s its Python strings; here they go through :func:`literal_python`,
which accepts only literals, ``dict(...)`` and ``nn.<Module>`` (torch activation classes).
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.utils import LinearSchedule

from baselines.rl.protocol import ACTION_MODES, ENV_ID

__all__ = ["AgentConfig", "HYPERPARAMS_DIR", "hyperparams_key", "load_hyperparams", "literal_python",
           "linear_schedule", "parse_hyperparams", "parse_policy_kwargs"]

HYPERPARAMS_DIR = Path(__file__).resolve().parents[2] / "train" / "hyperparams"
_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
_LIN = re.compile(r"^lin_([-+0-9.eE]+)$")


@dataclass
class AgentConfig:
    """One parsed hyperparameter entry.

    Attributes:
        n_envs: parallel envs; n_timesteps: default training budget [agent steps]; policy: SB3 policy name;
        normalize: ``VecNormalize`` kwargs, or ``None`` for no normalisation; frame_stack: observations stacked
        (``VecFrameStack``; 1: none); policy_kwargs: parsed dict;
        algo_kwargs: everything else, passed to the algorithm's constructor (schedules already built);
        raw: the entry as read (stored in the run's config.json).
    """

    n_envs: int = 1
    n_timesteps: int = 1_000_000
    policy: str = "MlpPolicy"
    normalize: dict[str, Any] | None = None
    frame_stack: int = 1
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)


def hyperparams_key(action_mode: str, env_id: str = ENV_ID) -> str:
    """Key of the hyperparameter entry: ``"ComanRun-v0-speed"`` / ``"ComanRun-v0-params"``."""
    if action_mode not in ACTION_MODES:
        raise ValueError(f"unknown action_mode {action_mode!r}; expected one of {ACTION_MODES}")
    return f"{env_id}-{action_mode}"


def load_hyperparams(algo: str, action_mode: str, path: str | Path | None = None) -> dict[str, Any]:
    """The raw yml entry for (algo, action mode) from ``train/hyperparams/<algo>.yml`` (or ``path``)."""
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        raise FileNotFoundError(f"no hyperparameter file {path} for algo {algo!r}")
    with open(path) as fh:
        doc = yaml.safe_load(fh) or {}
    key = hyperparams_key(action_mode)
    if key not in doc:
        raise KeyError(f"{path} has no entry {key!r} (entries: {sorted(doc)})")
    return dict(doc[key])


def linear_schedule(initial: float) -> LinearSchedule:
    """RL Zoo ``lin_<x>``: value = progress_remaining × x (progress_remaining goes 1 → 0); picklable."""
    return LinearSchedule(float(initial), 0.0, 1.0)


def _torch_nn_class(name: str) -> type:
    import torch.nn as nn

    value = getattr(nn, name, None)
    if not (isinstance(value, type) and issubclass(value, nn.Module)):
        raise ValueError(f"nn.{name} is not a torch.nn module class")
    return value


def _literal(node: ast.AST) -> Any:
    """Value of one node of a literal-Python expression (see :func:`literal_python`)."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _literal(node.operand)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError("a sign applies only to numbers")
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_literal(e) for e in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Dict):
        return {_literal(k): _literal(v) for k, v in zip(node.keys, node.values, strict=True)}
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args
            and all(kw.arg is not None for kw in node.keywords)):
        return {kw.arg: _literal(kw.value) for kw in node.keywords}
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
        return _torch_nn_class(node.attr)
    raise ValueError(f"not allowed in a hyperparameter expression: {ast.unparse(node)!r}")


def literal_python(text: str) -> Any:
    """Parse an RL Zoo Python string without evaluating it: literals (numbers, strings, booleans, None, lists,
    tuples, ``{...}``), ``dict(key=value, ...)`` and ``nn.<Name>`` for a ``torch.nn`` module class. Anything else
    (names, other calls, attribute chains) is a ``ValueError``."""
    try:
        tree = ast.parse(str(text).strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"cannot parse hyperparameter expression {text!r}: {exc.msg}") from None
    return _literal(tree.body)


def parse_policy_kwargs(spec: str | Mapping[str, Any] | None) -> dict[str, Any]:
    """RL Zoo ``policy_kwargs``: a mapping, or a string such as ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``
    parsed by :func:`literal_python`."""
    if spec is None:
        return {}
    value = dict(spec) if isinstance(spec, Mapping) else literal_python(spec)
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must be a dict, got {value!r}")
    return value


def _normalize_kwargs(norm: Any, norm_kwargs: Any, gamma: float) -> dict[str, Any] | None:
    """VecNormalize kwargs from the Zoo's ``normalize`` (bool, mapping or string) and ``normalize_kwargs``."""
    if isinstance(norm, str):
        norm_kwargs, norm = literal_python(norm), True
    elif isinstance(norm, Mapping):
        norm_kwargs, norm = dict(norm), True
    if not norm:
        return None
    if norm_kwargs is not None and not isinstance(norm_kwargs, Mapping):
        raise ValueError(f"normalize must give a dict of VecNormalize kwargs, got {norm_kwargs!r}")
    out = dict(norm_kwargs or {})
    out.setdefault("gamma", float(gamma))
    return out


def _schedule(key: str, value: Any) -> Any:
    if not isinstance(value, str):
        return value
    m = _LIN.match(value)
    if not m:
        raise ValueError(f"cannot parse schedule {key}={value!r} (only 'lin_<value>' is supported)")
    return linear_schedule(float(m.group(1)))


def parse_hyperparams(raw: Mapping[str, Any]) -> AgentConfig:
    """Turn one entry into an :class:`AgentConfig` (``normalize`` gets the agent's gamma, as in the Zoo)."""
    d = dict(raw)
    cfg = AgentConfig(raw=dict(raw))
    cfg.n_envs = int(d.pop("n_envs", 1))
    cfg.n_timesteps = int(float(d.pop("n_timesteps", 1e6)))
    cfg.policy = str(d.pop("policy", "MlpPolicy"))
    cfg.frame_stack = int(d.pop("frame_stack", 1))
    if cfg.frame_stack < 1:
        raise ValueError(f"frame_stack must be >= 1, got {cfg.frame_stack}")
    cfg.policy_kwargs = parse_policy_kwargs(d.pop("policy_kwargs", None))
    cfg.normalize = _normalize_kwargs(d.pop("normalize", False), d.pop("normalize_kwargs", None),
                                      float(d.get("gamma", 0.99)))
    for key in _SCHEDULE_KEYS:
        if key in d:
            d[key] = _schedule(key, d[key])
    if isinstance(d.get("train_freq"), list):
        d["train_freq"] = tuple(d["train_freq"])
    cfg.algo_kwargs = d
    return cfg
