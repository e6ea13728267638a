"""Scratch: the tau lead under session 7's random-command screen (commands 85000+, seeds 63000+, 70 s)."""

import json
import math
import sys
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))

from coman_run_env.params import ControllerParams
from coman_run_env.simulation import Simulation
from eval.track import make_command, tracking_rms

P = "assets/params/tracking_robust.json"
DT = 0.01
CAP = 1.575


def job(a):
    cseed, seed, k, tf = a
    prof = make_command({"command": "rand", "command_seed": cseed, "duration": 70.0})
    p = ControllerParams.load(P)
    sim = Simulation(p, seed=seed, torque_noise=True, duration=70.0)
    vf = None
    for i in range(7000):
        t = i * DT
        c = float(prof(np.array([t + 0.001]))[0])
        v = min(c, CAP)
        vf = v if vf is None else vf + (v - vf) * (1 - math.exp(-DT / tf))
        laws = np.asarray(p.speed_laws(v), float)
        if k:
            laws[0] = max(0.01, laws[0] + k * (laws[0] - float(p.speed_laws(vf)[0])))
        sim.set_speed_law_values(laws)
        sim.advance(v, 10, v_cmd=c)
        if sim.done:
            break
    r = sim.result()
    tr = r.trace
    rms = tracking_rms(tr["t"], tr["v_mean_1s"], tr["v_cmd"]) if not r.fell else float("nan")
    return {"cseed": cseed, "seed": seed, "k": k, "fell": bool(r.fell), "t_end": float(r.t_end), "rms": float(rms)}


if __name__ == "__main__":
    ks = [float(x) for x in sys.argv[1].split(",")]
    tf = float(sys.argv[2])
    nseeds = int(sys.argv[3])
    s0 = int(sys.argv[4]) if len(sys.argv) > 4 else 63000
    jobs = [(85000 + j, s0 + s, k, tf) for k in ks for j in range(20) for s in range(nseeds)]
    with Pool(2) as pool:
        res = pool.map(job, jobs, chunksize=1)
    json.dump(res, open(f"eval/results/tau_lead/tauleadrand_{sys.argv[1]}_{tf}_{nseeds}_{s0}.json", "w"))
    for k in ks:
        rr = [r for r in res if r["k"] == k]
        ok = [r["rms"] for r in rr if not r["fell"]]
        rms = np.sqrt(np.mean(np.square(ok)))
        print(f"k={k} T_f={tf}: falls {sum(r['fell'] for r in rr)}/{len(rr)}, survivors' RMS {rms:.3f}")
