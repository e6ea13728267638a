"""Session 14: the paper set's fall hazard under physics steps and the pack's ambiguous model flags.

    python eval/results/step_study/variants.py NAME[,NAME...] [SEEDS] [NOISY_SPEED]

For each variant (``VARIANTS``): noise-free runs at 1.475 and 1.5 m/s, then SEEDS noisy seeds (30000+, default 20) at
NOISY_SPEED (default 1.475 m/s), 70 s, 2 worker processes. Prints one line per variant and writes
``variants_<first name>_<speed>.json`` here. The variants of session 14 were run in these groups (``run.sh``).
``toe_inertia_x10`` is a diagnostic, not the model: the toe plates' inertia tensors times 10.
"""
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
TOE = 'mass="0.2449" fullinertia="0.00017346 3.3161e-05 0.00019029 0 0 0"'
TOE_X10 = 'mass="0.2449" fullinertia="0.0017346 3.3161e-04 0.0019029 0 0 0"'
VARIANTS = {
    "default_125us": {"timestep": 125e-6}, "rk4_125us": {"integrator": "rk4", "timestep": 125e-6},
    "friction_dissipative_125us": {"friction_sign": "dissipative", "timestep": 125e-6},
    "no_stiction_quirk_125us": {"stiction_quirk": False, "timestep": 125e-6},
    "no_init_quirk_125us": {"init_quirk": False, "timestep": 125e-6},
    "weld_held_125us": {"weld_held": True, "timestep": 125e-6},
    "toe_inertia_x10_125us": {"model": "toe_x10", "timestep": 125e-6},
    "frozen_100us": {"timestep": 100e-6, "inertia_refresh": 4},
    "frozen_62us_refresh4": {"timestep": 62.5e-6, "inertia_refresh": 4},
    "frozen_62us": {"timestep": 62.5e-6}, "rk4_62us": {"integrator": "rk4", "timestep": 62.5e-6},
    "frozen_31us_refresh4": {"timestep": 31.25e-6, "inertia_refresh": 4},
    "rk4_31us": {"integrator": "rk4", "timestep": 31.25e-6},
    "frozen_15us_refresh4": {"timestep": 15.625e-6, "inertia_refresh": 4},
}


def _kwargs(name: str) -> dict:
    kw = dict(VARIANTS[name])
    if kw.pop("model", None) == "toe_x10":
        text = (ROOT / "assets" / "coman.xml").read_text()
        assert TOE in text
        f = tempfile.NamedTemporaryFile("w", suffix=".xml", delete=False)
        f.write(text.replace(TOE, TOE_X10))
        f.close()
        kw["model_path"] = f.name
    return kw


def job(a):
    name, seed, speed, noise = a
    from coman_run_env import ControllerParams, simulate

    r = simulate(ControllerParams.paper(), speed, duration=70.0, seed=seed, torque_noise=noise, **_kwargs(name))
    tr = r.trace
    t = tr["t"]
    sr = t[tr["strike_r"] > 0.5]
    sr = sr[(sr > 3.0) & (sr < r.t_end - 1.0)]
    f = (len(sr) - 1) / (sr[-1] - sr[0]) if len(sr) > 3 else float("nan")
    m = (t > 3.0) & (t < r.t_end - 1.0)
    v = float(np.mean(tr["v"][m])) if m.any() else float("nan")
    return {"variant": name, "seed": seed, "speed": speed, "noise": noise, "t_end": r.t_end, "fell": r.fell,
            "stride_freq": f, "v": v}


if __name__ == "__main__":
    names = sys.argv[1].split(",")
    nseed = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    vs = float(sys.argv[3]) if len(sys.argv) > 3 else 1.475
    jobs = [(n, 0, s, False) for n in names for s in (1.475, 1.5)]
    jobs += [(n, 30000 + k, vs, True) for n in names for k in range(nseed)]
    t0 = time.time()
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as ex:
        out = list(ex.map(job, jobs))
    (HERE / f"variants_{names[0]}_{vs}.json").write_text(json.dumps(out, indent=1))
    for n in names:
        nf = [r for r in out if r["variant"] == n and not r["noise"]]
        ny = [r for r in out if r["variant"] == n and r["noise"]]
        exposure, falls = sum(r["t_end"] for r in ny), sum(r["fell"] for r in ny)
        print(f"{n:28s} noise-free 1.475/1.5: {nf[0]['t_end']:.1f}/{nf[1]['t_end']:.1f} s | noisy {vs}: "
              f"{sum(not r['fell'] for r in ny)}/{len(ny)} survive, median {np.median([r['t_end'] for r in ny]):.1f} s,"
              f" hazard {100 * falls / exposure:.2f}/100 s, f {np.nanmean([r['stride_freq'] for r in ny]):.3f} Hz,"
              f" v {np.nanmean([r['v'] for r in ny]):.3f}", flush=True)
    print(f"{time.time() - t0:.0f} s")
