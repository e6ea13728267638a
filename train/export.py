"""Export a parameter set from an optimisation run folder: its best evaluation, or the CMA-ES mean.

With one noisy evaluation per candidate, the best-ever candidate is partly the luckiest draw; the CMA-ES mean is
the strategy's own estimate of the optimum. Both are worth re-scoring on unseen seeds (``python -m eval.survival``)
before one is shipped.

Usage::

    python -m train.export runs/cma_full --what mean --out assets/params/tracking_cma.json
    python -m train.export runs/pso_full --what best --out /tmp/pso_best.json
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from baselines.optim.checkpoint import load_checkpoint
from baselines.optim.spaces import make_space
from coman_run_env.params import ControllerParams

WHAT = ("best", "mean")


def cma_mean_params(run_dir: Path) -> tuple[ControllerParams, dict[str, Any]]:
    """The CMA-ES mean of the run's last checkpoint as a parameter set, with provenance."""
    state = load_checkpoint(run_dir / "checkpoint.pkl")
    es = getattr(state.backend, "es", None)
    if es is None:
        raise ValueError(f"{run_dir}: the run is not a CMA-ES run ({state.config.algo}); it has no mean")
    spec = state.spec
    base = ControllerParams.from_dict(spec["base_params"])
    space = make_space(spec["space"], base=base, speed=spec.get("space_speed"), fidelity=spec["fidelity"])
    x = np.clip(np.asarray(es.mean, dtype=float), 0.0, 1.0)
    run = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").exists() else {}
    provenance = {"created_by": "train.export", "what": "cma-es mean", "run_dir": str(run_dir),
                  "command": run.get("command"), "generation": state.generation, "n_evals": state.n_evals,
                  "sim_seconds": state.sim_seconds, "sigma": float(es.sigma), "space": spec["space"],
                  "speeds": list(spec["speeds"]), "duration_s": spec["duration"], "fidelity": spec["fidelity"],
                  # None: a run.json from before the step was recorded (the paper profile's step was then
                  # 125 µs or 62.5 µs, unless its command gives --timestep)
                  "physics_step_s": run.get("physics_step_s"),
                  "best_fitness_seen": None if state.best is None else state.best.fitness}
    params = space.to_params(x)
    if provenance["physics_step_s"] is not None:       # the step the set was optimised at, not its start's
        params = params.with_options(physics_step=provenance["physics_step_s"])
    return params, provenance


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m train.export", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path, help="optimisation run folder (train.optimize --out)")
    ap.add_argument("--what", choices=WHAT, default="mean", help="best: the best evaluation (best.json); mean: the "
                    "CMA-ES mean of the last checkpoint (default)")
    ap.add_argument("--out", type=Path, required=True, help="parameter JSON file to write")
    a = ap.parse_args(argv)
    if not a.run_dir.is_dir():
        ap.error(f"{a.run_dir} is not a run folder")
    if a.what == "best":
        src = a.run_dir / "best.json"
        if not src.exists():
            ap.error(f"{src} does not exist yet")
        ControllerParams.load(src)                     # validates
        shutil.copyfile(src, a.out)
    else:
        if not (a.run_dir / "checkpoint.pkl").exists():
            ap.error(f"{a.run_dir}/checkpoint.pkl does not exist yet")
        try:
            params, prov = cma_mean_params(a.run_dir)
        except ValueError as e:
            ap.error(str(e))
        params.save(a.out, provenance=prov)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
