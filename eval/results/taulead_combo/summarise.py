"""Table of the session 12 screens: python eval/results/taulead_combo/summarise.py [track.json ...]

The first screen ran `python -m eval.track --params FILE --seed-base 63000 --command-seed-base 85000 --seeds 6
--commands 20 --duration 70 --workers 2` (run_screen.sh): the Fig. 3-like command and 20 random commands, 6 noisy
seeds each, 70 s; the second (run_screen2.sh, files s2_*) the same on fresh seeds, --seed-base 96000
--command-seed-base 89000 --seeds 10.  Prints a markdown table; without arguments (every screen here) it also
rewrites summary.json beside this file.
"""
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OPTIONS = ("v_ref_max", "v_ref_lead_max", "tau_lead_gain", "tau_lead_time", "tau_feedback_gain", "tau_feedback_clip",
           "tau_feedback_brake_clip", "speed_estimate_time")


def row(path: Path) -> dict:
    d = json.loads(path.read_text())
    runs = d["runs"]
    params = json.loads(Path(runs[0]["params"]).read_text()) if Path(runs[0]["params"]).exists() else {}
    ok = [r for r in runs if r["t_end"] >= r["duration"] - 1e-6]
    rms = [r["rms"] for r in ok]
    rmsc = [r["rms_centred"] for r in ok]
    seeds = sorted({r["seed"] for r in runs})
    cmd_seeds = sorted({r["command_seed"] for r in runs if r["command_seed"] is not None})
    return {"screen": path.parent.name, "params": runs[0]["params"],
            "seeds": f"{seeds[0]}-{seeds[-1]}", "command_seeds": f"{cmd_seeds[0]}-{cmd_seeds[-1]}",
            "options": {k: params[k] for k in OPTIONS if k in params},
            "runs": len(runs), "falls": len(runs) - len(ok),
            "rms_survivors": float(np.mean(rms)), "rms_centred_survivors": float(np.mean(rmsc)),
            "random_commands_all_survived": len(d.get("random_commands_at_bar", {}).get("passed", []))}


def main() -> None:
    paths = [Path(p) for p in sys.argv[1:]]
    rows = [row(p) for p in paths or sorted(HERE.glob("screen_*/track.json"))]
    if not paths:                                  # only the full table replaces summary.json
        (HERE / "summary.json").write_text(json.dumps(rows, indent=1))
    print("| screen | seeds × commands | options | falls / runs | random commands without a fall "
          "| RMS trailing [m/s] | RMS centred [m/s] |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        opts = ", ".join(f"{k} {v:g}" for k, v in r["options"].items())
        print(f"| {r['screen']} | {r['seeds']} × {r['command_seeds']} | {opts} | {r['falls']}/{r['runs']} | "
              f"{r['random_commands_all_survived']} | "
              f"{r['rms_survivors']:.3f} | {r['rms_centred_survivors']:.3f} |")


if __name__ == "__main__":
    main()
