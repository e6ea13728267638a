"""Golden trajectories: what the shipped parameter sets do, recorded bit for bit.

The recording uses the public API only (``simulate`` and ``gym.make("ComanRun-v0")``), with every option spelled out,
so that a change of a default does not move it. For each of ``paper.json``, ``tracking.json``, ``fast.json``,
``tracking_cma.json`` and ``tracking_pso.json``, under the fidelity the file records:

- ``simulate`` for 5 s at a constant 1.5 m/s (torque noise on, seed 2), and for 5 s under a seeded piecewise-random
  command with torque and stimulation noise on (command seed 11, run seed 2): the whole 10 ms trace, the fitness
  components, the end.
- the environment for 200 steps of 0.05 s in each action mode, under the ``"random"`` profile, reset with seed 3,
  with a fixed deterministic action sequence: every observation block (by name), every reward and end flag.

``tests/test_golden_trajectories.py`` replays these and asks for equality of every float, bit for bit. A change
that moves a number on purpose re-records the file in its own commit, which says why and by how much::

    python tests/golden_trajectories.py --write
"""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

import numpy as np

GOLDEN_FILE = Path(__file__).parent / "data" / "golden_trajectories.npz"
SETS = ("paper", "tracking", "fast", "tracking_cma", "tracking_pso")
SIM_DURATION = 5.0
ENV_STEPS = 200
CONTROL_DT = 0.05
ACTION_MODES = ("speed", "params")


def _params_path(name: str) -> Path:
    return Path(__file__).resolve().parents[1] / "assets" / "params" / f"{name}.json"


def _load(name: str):
    import json

    from coman_run_env import ControllerParams

    path = _params_path(name)
    fidelity = json.loads(path.read_text(encoding="utf-8"))["fidelity"]
    return ControllerParams.load(path, fidelity=fidelity), fidelity


def _sim_runs(name: str) -> dict[str, np.ndarray]:
    from coman_run_env import simulate
    from coman_run_env.task.speed_profiles import constant, piecewise_random

    params, fidelity = _load(name)
    out: dict[str, np.ndarray] = {}
    runs = {
        "const": dict(speed_profile=constant(1.5), seed=2, torque_noise=True, stim_noise=False),
        "random": dict(speed_profile=piecewise_random(11, duration=SIM_DURATION), seed=2, torque_noise=True,
                       stim_noise=True),
    }
    for run, kw in runs.items():
        r = simulate(params, duration=SIM_DURATION, fidelity=fidelity, training_ground=False, **kw)
        key = f"{name}/sim_{run}"
        for k, v in r.trace.items():
            out[f"{key}/trace/{k}"] = np.asarray(v, dtype=np.float64)
        comps = r.fitness.components
        out[f"{key}/fitness_names"] = np.array(sorted(comps))
        out[f"{key}/fitness"] = np.array([comps[c] for c in sorted(comps)] + [r.fitness.total])
        out[f"{key}/end"] = np.array([float(r.fell), r.t_end, float(r.status)])
    return out


def _action(mode: str, k: int, law_values: np.ndarray) -> np.ndarray:
    """The fixed action of step ``k``: a slow sine around 1.45 m/s, or around the laws' values at 1.5 m/s."""
    if mode == "speed":
        return np.array([1.45 + 0.1 * math.sin(0.05 * k)], dtype=np.float32)
    return (law_values * (1.0 + 0.02 * math.sin(k / 7.0))).astype(np.float32)


def _env_run(name: str, mode: str) -> dict[str, np.ndarray]:
    import gymnasium as gym

    import coman_run_env  # noqa: F401  (registers ComanRun-v0)

    params, fidelity = _load(name)
    env = gym.make("ComanRun-v0", params=str(_params_path(name)), fidelity=fidelity, action_mode=mode,
                   speed_profile="random", control_dt=CONTROL_DT, duration=70.0, reward_mode="dense",
                   torque_noise=True, stim_noise=False, training_ground=False)
    structure = env.unwrapped.observation_structure
    law_values = np.asarray(params.speed_laws(1.5), dtype=np.float64)
    obs, _ = env.reset(seed=3)
    observations, rewards, ends = [obs], [], []
    for k in range(ENV_STEPS):
        obs, reward, terminated, truncated, _ = env.step(_action(mode, k, law_values))
        observations.append(obs)
        rewards.append(reward)
        ends.append((float(terminated), float(truncated)))
        if terminated or truncated:
            break
    env.close()
    o = np.asarray(observations, dtype=np.float32)
    key = f"{name}/env_{mode}"
    out = {f"{key}/obs/{block}": o[:, sl] for block, sl in structure.items()}
    out[f"{key}/reward"] = np.asarray(rewards, dtype=np.float64)
    out[f"{key}/ends"] = np.asarray(ends, dtype=np.float64)
    return out


def record(names: tuple[str, ...] = SETS) -> dict[str, np.ndarray]:
    """Every golden array, keyed ``<set>/<run>/<what>``."""
    out: dict[str, np.ndarray] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in names:
            out.update(_sim_runs(name))
            for mode in ACTION_MODES:
                out.update(_env_run(name, mode))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"re-record {GOLDEN_FILE}")
    args = ap.parse_args()
    data = record()
    if args.write:
        GOLDEN_FILE.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(GOLDEN_FILE, **data)
        print(f"wrote {len(data)} arrays to {GOLDEN_FILE}")
    else:
        print(f"recorded {len(data)} arrays (not written; pass --write)")


if __name__ == "__main__":
    main()
