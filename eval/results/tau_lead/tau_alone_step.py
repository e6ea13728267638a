"""Scratch: speed step response when only tau steps, when all laws step, and when all but tau step."""

import json
import sys
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
from coman_run_env.params import ControllerParams
from coman_run_env.simulation import Simulation

P = "assets/params/tracking_robust.json"
LO, HI = 1.35, 1.55


def job(a):
    seed, cond = a
    p = ControllerParams.load(P)
    lo = np.asarray(p.speed_laws(LO), float)
    hi = np.asarray(p.speed_laws(HI), float)
    if cond == "all":
        step = hi
    elif cond == "tau":
        step = lo.copy()
        step[0] = hi[0]
    else:
        step = hi.copy()
        step[0] = lo[0]
    sim = Simulation(p, seed=seed, torque_noise=True, duration=45.0)
    sim.set_speed_law_values(lo)
    for k in range(4500):
        if k == 1500:
            sim.set_speed_law_values(step)
        if k == 3000:
            sim.set_speed_law_values(lo)
        cmd = HI if 1500 <= k < 3000 else LO
        sim.advance(cmd, 10)
        if sim.done:
            break
    r = sim.result()
    return {"seed": seed, "cond": cond, "fell": bool(r.fell), "t": r.trace["t"].tolist(), "v": r.trace["v"].tolist()}


if __name__ == "__main__":
    jobs = [(75000 + k, c) for c in ("all", "tau", "rest") for k in range(10)]
    with Pool(2) as pool:
        res = pool.map(job, jobs)
    json.dump(res, open("eval/results/tau_lead/taustep.json", "w"))
    from eval.track_bound import fit_steps

    for cond in ("all", "tau", "rest"):
        ok = [r for r in res if r["cond"] == cond and not r["fell"]]
        print(cond, "survived", len(ok), "of 10")
        if ok:
            for f in fit_steps(ok[0]["t"], [r["v"] for r in ok], ((15.0, LO, HI), (30.0, HI, LO))):
                print(f"  step at {f['t_step']}: dv {f['dv']:+.3f} dead {f['dead_time']:.2f} s tau {f['tau']:.2f} s")
