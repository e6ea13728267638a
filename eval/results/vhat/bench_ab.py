"""Alternate 20 s runs at 1.5 m/s on a base checkout and on this one, one process per run (one core).

    git worktree add /tmp/base_wt13 4327f8f && python eval/results/vhat/bench_ab.py
"""
import subprocess
import sys

code = r'''
import sys, time
sys.path.insert(0, sys.argv[1])
from coman_run_env import ControllerParams, simulate
import coman_run_env
assert coman_run_env.__file__.startswith(sys.argv[1]), coman_run_env.__file__
p = ControllerParams.load(sys.argv[1] + "/assets/params/" + sys.argv[2])
simulate(p, 1.5, duration=1.0, seed=1, torque_noise=True)
t0 = time.perf_counter(); r = simulate(p, 1.5, duration=20.0, seed=1, torque_noise=True); dt = time.perf_counter() - t0
print(f"{20.0 / dt:.2f}")
'''
res = {"base": [], "head": [], "base_fbup": [], "head_fbup": []}
for _rep in range(int(sys.argv[1]) if len(sys.argv) > 1 else 3):
    for name, root, f in (("base", "/tmp/base_wt13", "tracking.json"), ("head", "/work/main", "tracking.json"),
                          ("base_fbup", "/tmp/base_wt13", "tracking_lead05_fbup.json"),
                          ("head_fbup", "/work/main", "tracking_lead05_fbup.json")):
        out = subprocess.run([sys.executable, "-c", code, root, f], capture_output=True, text=True, check=True)
        res[name].append(float(out.stdout.strip().splitlines()[-1]))
        print(name, res[name][-1], flush=True)
print({k: v for k, v in res.items()})
# Session 13 results: bench_ab.txt (6 alternations against 4327f8f). bench_const.txt is the same script against a
# worktree of this commit with the compiled-in constant Δt/0.5 s put back in place of cp[CP_VHAT_ALPHA] (the "base"
# rows there), to tell a real cost from the machine's noise.
