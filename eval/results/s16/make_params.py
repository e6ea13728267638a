"""Session 16 screen sets: tracking_s15.json (tracking.json then) with options changed; run from the repository root."""
import json
import sys
from pathlib import Path

from coman_run_env.params import ControllerParams

BASE = Path("assets/params/tracking_s15.json")  # = tracking.json when the screens ran
SCREENS = {
    "k13": {"tau_feedback_gain": 1.3},          # stopped after 7 runs (2 falls) to free the cores; not kept
    "k15": {"tau_feedback_gain": 1.5},
    "k175": {"tau_feedback_gain": 1.75},
    "k15_vhat03": {"tau_feedback_gain": 1.5, "speed_estimate_time": 0.3},
    "k15_taulead05": {"tau_feedback_gain": 1.5, "tau_lead_gain": 0.5},
    "k10_lead04": {"command_lead_time": 0.4, "command_lead_window": 0.4},
    "k15_lead02": {"tau_feedback_gain": 1.5, "command_lead_time": 0.2, "command_lead_window": 0.4},
    "k10_lead04_w08": {"command_lead_time": 0.4, "command_lead_window": 0.8},
    "k10_lead04_gap0": {"command_lead_time": 0.4, "command_lead_window": 0.4, "command_lead_gap": 0.0},
}

for name in sys.argv[1:] or SCREENS:
    opts = SCREENS[name]
    out = Path(f"eval/results/s16/screen_{name}/params.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    prov = dict(json.loads(BASE.read_text())["provenance"])
    prov["note"] = f"session 16 screen: {BASE} with {opts}"
    ControllerParams.load(BASE).with_options(**opts).save(out, provenance=prov)
    print(out)
