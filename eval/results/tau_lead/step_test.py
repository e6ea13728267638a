"""Scratch: a feed-forward lead on tau alone. Every 10 ms the 8 speed-modulated parameters are set to their laws at
v_ref, except tau = tau(v_ref) + k * (tau(v_ref) - tau(v_f)), v_f = v_ref low-passed with time constant T_f."""

import json
import math
import sys
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
from coman_run_env.params import ControllerParams
from coman_run_env.simulation import Simulation
from coman_run_env.task.speed_profiles import steps

P = "assets/params/tracking_robust.json"
DT = 0.01


def run(seed, k, tf, profile, duration):
    p = ControllerParams.load(P)
    sim = Simulation(p, seed=seed, torque_noise=True, duration=duration)
    vf = None
    n = int(round(duration / DT))
    for i in range(n):
        t = i * DT
        v = float(np.minimum(profile(np.array([t + 0.001]))[0], 1.575))
        vf = v if vf is None else vf + (v - vf) * (1 - math.exp(-DT / tf))
        laws = np.asarray(p.speed_laws(v), float)
        tau_f = float(p.speed_laws(vf)[0])
        laws[0] = max(0.01, laws[0] + k * (laws[0] - tau_f))
        sim.set_speed_law_values(laws)
        sim.advance(v, 10)
        if sim.done:
            break
    return sim.result()


def step_job(a):
    seed, k, tf = a
    r = run(seed, k, tf, steps([0.0, 15.0, 30.0], [1.35, 1.55, 1.35]), 45.0)
    return {
        "seed": seed,
        "k": k,
        "tf": tf,
        "fell": bool(r.fell),
        "t": r.trace["t"].tolist(),
        "v": r.trace["v"].tolist(),
    }


if __name__ == "__main__":
    ks = [float(x) for x in sys.argv[1].split(",")]
    tf = float(sys.argv[2])
    jobs = [(75000 + s, k, tf) for k in ks for s in range(10)]
    with Pool(2) as pool:
        res = pool.map(step_job, jobs)
    json.dump(res, open(f"eval/results/tau_lead/taulead_{sys.argv[1]}_{tf}.json", "w"))
    from eval.track_bound import fit_steps

    for k in ks:
        ok = [r for r in res if r["k"] == k and not r["fell"]]
        falls = [round(r["t"][-1], 1) for r in res if r["k"] == k and r["fell"]]
        print(f"k={k} T_f={tf}: survived {len(ok)}/10, falls at {falls}")
        if not ok:
            continue
        t = np.asarray(ok[0]["t"])
        vc = np.convolve(np.mean([r["v"] for r in ok], axis=0), np.ones(100) / 100, mode="same")
        for f in fit_steps(t, [r["v"] for r in ok], ((15.0, 1.35, 1.55), (30.0, 1.55, 1.35))):
            w = (t > f["t_step"]) & (t < f["t_step"] + 10)
            extreme = np.max(vc[w]) if f["to"] > f["from"] else np.min(vc[w])
            print(f"   step {f['t_step']}: dead {f['dead_time']:.2f} tau {f['tau']:.2f} extreme {extreme:.3f}")
