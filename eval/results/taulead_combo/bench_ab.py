"""Alternate 20 s runs at 1.5 m/s on a base checkout and on this one, one process per run (one core).

    git worktree add /tmp/base_wt 3e80b53 && python eval/results/taulead_combo/bench_ab.py            (session 12)
    git worktree add /tmp/base_wt13 4327f8f && python eval/results/taulead_combo/bench_ab.py /tmp/base_wt13 6 \
        > eval/results/vhat/bench_ab.txt                                                               (session 13)

Arguments: the base checkout (default /tmp/base_wt) and the number of alternations (default 3). The
tracking_lead05_fbup.json rows run on the base too when it has that file. The last line printed is the dict of
real-time factors per row.
"""
import subprocess
import sys
from pathlib import Path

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
base = sys.argv[1] if len(sys.argv) > 1 else "/tmp/base_wt"
reps = int(sys.argv[2]) if len(sys.argv) > 2 else 3
head = str(Path(__file__).resolve().parents[3])
rows = [("base", base, "tracking.json"), ("head", head, "tracking.json")]
if (Path(base) / "assets/params/tracking_lead05_fbup.json").exists():
    rows.append(("base_fbup", base, "tracking_lead05_fbup.json"))
rows.append(("head_fbup", head, "tracking_lead05_fbup.json"))
res = {name: [] for name, _, _ in rows}
for _rep in range(reps):
    for name, root, f in rows:
        out = subprocess.run([sys.executable, "-c", code, root, f], capture_output=True, text=True, check=True)
        res[name].append(float(out.stdout.strip().splitlines()[-1]))
        print(name, res[name][-1], flush=True)
print({k: v for k, v in res.items()})
