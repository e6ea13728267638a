"""Speed benchmarks, every ratio measured within one run (the machine is noisy).

Sections: physics (raw ``mj_step`` vs our contact + SEA step; real-time factors of the paper and fast profiles),
controller (µs per tick), the closed loop (``Simulation.advance``: real-time factor and the controller's share of
it), and the Gymnasium env (``env.step`` overhead over ``Simulation.advance``, ``make_vec`` scaling).

Sections run in this process, one after the other (timings must not compete for the cores); ``soak`` (not in the
default list) is the memory soak test of ``ComanRun-v0`` (:mod:`eval.bench_soak`).

Usage: ``python -m eval.bench [--sections physics,controller,loop,env] [--out runs/bench]`` (writes ``bench.json``)
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

from baselines.command_line import add_out_argument

ORIGINAL_ORDER_125US = {"timestep": 125e-6, "contact_state": "last_stage"}
"""The paper profile at the original's 125 µs with its order of work (contact states on the last RK4 stage), the
candidate default that :func:`bench_loop` compares with the default (docs/model.md#integration-and-the-physics-step)."""


def bench_loop(seconds: float = 5.0, repeats: int = 3) -> dict:
    """Closed-loop real-time factor of ``Simulation.advance`` (controller + physics, paper set at 1.475 m/s) for the
    paper default, the 125 µs step with either contact-state arrangement (:data:`ORIGINAL_ORDER_125US`), full RK4 at
    the default step and the fast profile: simulated seconds per CPU second of this process, best of ``repeats``;
    ``speedup_125us_last_stage_over_default`` is the ratio of the first two."""
    from coman_run_env.simulation import Simulation

    out: dict = {}
    configs = {"paper": ("paper", None), "paper_125us_last_stage": ("paper", ORIGINAL_ORDER_125US),
               "paper_125us_accepted": ("paper", {"timestep": 125e-6, "contact_state": "accepted"}),
               "paper_rk4_reference": ("paper", {"integrator": "rk4"}), "fast": ("fast", None)}
    for name, (fid, kw) in configs.items():
        sim = Simulation(fidelity=fid, seed=0, duration=seconds * (repeats + 1) + 1, physics_kwargs=kw)
        sim.advance(1.475, 50)  # compile / warm
        best = float("inf")
        for _ in range(repeats):
            sim.reset(0)
            t0 = time.process_time()
            sim.advance(1.475, int(seconds * 1000))
            best = min(best, (time.process_time() - t0) / max(sim.t, 1e-9))
        out[name] = {"cpu_s_per_sim_s": best, "realtime_factor": 1.0 / best, "fell": sim.done, "t": sim.t,
                     "physics": dict(sim.physics.settings)}
    out["speedup_125us_last_stage_over_default"] = (out["paper_125us_last_stage"]["realtime_factor"]
                                                    / out["paper"]["realtime_factor"])
    return out


SECTIONS = {
    "physics": ("eval.bench_physics", "run"),
    "controller": ("eval.bench_controller", "run"),
    "env": ("eval.bench_env", "run"),
    "soak": ("eval.bench_soak", "run"),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default="physics,controller,loop,env")
    add_out_argument(ap, "bench")
    args = ap.parse_args(argv)
    report: dict = {}
    for name in args.sections.split(","):
        name = name.strip()
        print(f"\n=== {name} ===", flush=True)
        if name == "loop":
            report[name] = bench_loop()
            for fid, r in report[name].items():
                if isinstance(r, dict):
                    st = r["physics"]
                    print(f"  Simulation.advance, {fid:22s}: {r['realtime_factor']:5.1f}x real time "
                          f"({st['integrator']}, {st['timestep'] * 1e6:g} us, {st['contact_state']})")
            print(f"  125 us with the original's order over the default: "
                  f"{report[name]['speedup_125us_last_stage_over_default']:.2f}x")
            continue
        if name not in SECTIONS:
            print(f"  unknown section {name!r}")
            continue
        module, fn = SECTIONS[name]
        try:
            mod = importlib.import_module(module)
            report[name] = getattr(mod, fn)()
        except ImportError as exc:
            print(f"  skipped: {exc}")
            continue
        if hasattr(mod, "summary"):
            print(mod.summary(report[name]))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(report, indent=1, default=float))
    print(f"wrote {out / 'bench.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
