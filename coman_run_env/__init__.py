"""coman-run: the Harding et al. neuromuscular running controller for COMAN, in MuJoCo, as ``ComanRun-v0``.

Importing the package registers the Gymnasium environment ``ComanRun-v0``: the tracking benchmark, 70 s episodes
(the paper's horizon) of 280 steps at the default ``control_dt`` of 0.25 s. The episode limit follows ``control_dt``
(the registered :class:`~coman_run_env.wrappers.EpisodeDurationLimit`). The simulation layer is usable without
Gymnasium::

    from coman_run_env import ControllerParams, simulate, evaluate, constant
    result = simulate(ControllerParams.paper(), constant(1.475), duration=20.0, seed=0)
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

__version__ = "0.2.0"

MAX_EPISODE_STEPS = 280
"""Steps of a default ``ComanRun-v0`` episode: 70 s / 0.25 s (the paper's horizon at the default control_dt). The
registered limit is not this fixed number but ⌈duration / control_dt⌉ of each env (EpisodeDurationLimit)."""


def assets_dir() -> Path:
    """Directory of the shipped assets (MJCF model, parameter files), in a checkout or an installed wheel."""
    here = Path(__file__).resolve().parent
    installed = here / "assets"
    if installed.is_dir():
        return installed
    return here.parent / "assets"


def _configure_numba_cache() -> None:
    """Key numba's on-disk cache by a hash of the package's sources.

    numba invalidates a cached function only when its *own* file changes, so the compiled simulation loop (which
    inlines physics, controller and metrics kernels from other modules) would silently keep stale code after an
    edit elsewhere. A cache directory per source hash makes every edit recompile once and never run stale code.
    ``NUMBA_CACHE_DIR`` set by the user wins.
    """
    import hashlib
    import os
    import sys

    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    h = hashlib.sha1()
    root = Path(__file__).resolve().parent
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(p.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "coman-run" / "numba"
    path = str(base / h.hexdigest()[:16])
    os.environ["NUMBA_CACHE_DIR"] = path
    if "numba" in sys.modules:  # numba already imported: its config was read; set it directly
        sys.modules["numba"].config.CACHE_DIR = path


_configure_numba_cache()


def _register() -> None:
    from gymnasium.envs.registration import WrapperSpec, register, registry

    if "ComanRun-v0" not in registry:
        # no fixed max_episode_steps: a fixed TimeLimit would cut episodes of another control_dt before `duration`
        limit = WrapperSpec("EpisodeDurationLimit", "coman_run_env.wrappers:EpisodeDurationLimit", {})
        register(id="ComanRun-v0", entry_point="coman_run_env.env:ComanRunEnv", additional_wrappers=(limit,))


_register()

_LAZY = {
    "ControllerParams": ("coman_run_env.params", "ControllerParams"),
    "Simulation": ("coman_run_env.simulation", "Simulation"),
    "SimResult": ("coman_run_env.simulation", "SimResult"),
    "EvalReport": ("coman_run_env.evaluation", "EvalReport"),
    "simulate": ("coman_run_env.simulation", "simulate"),
    "evaluate": ("coman_run_env.evaluation", "evaluate"),
    "stress_evaluate": ("coman_run_env.evaluation", "stress_evaluate"),
    "ComanRunEnv": ("coman_run_env.env", "ComanRunEnv"),
    "EnvConfig": ("coman_run_env.env_config", "EnvConfig"),
    "TaskConfig": ("coman_run_env.env_config", "TaskConfig"),
    "ActionConfig": ("coman_run_env.env_config", "ActionConfig"),
    "SimConfig": ("coman_run_env.env_config", "SimConfig"),
    "RenderConfig": ("coman_run_env.env_config", "RenderConfig"),
    "constant": ("coman_run_env.task.speed_profiles", "constant"),
    "steps": ("coman_run_env.task.speed_profiles", "steps"),
    "ramp": ("coman_run_env.task.speed_profiles", "ramp"),
    "piecewise_random": ("coman_run_env.task.speed_profiles", "piecewise_random"),
    "fig3_like": ("coman_run_env.task.speed_profiles", "fig3_like"),
    "shaped_reference": ("coman_run_env.task.speed_profiles", "shaped_reference"),
}

__all__ = ["assets_dir", "MAX_EPISODE_STEPS", *_LAZY]


def __getattr__(name: str) -> Any:  # lazy exports keep `import coman_run_env` cheap (no numba compilation)
    if name in _LAZY:
        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'coman_run_env' has no attribute {name!r}")
