"""Session 17 screen sets: tracking_s16.json with the τ feedback's brake clip and the command lead, or one reflex
parameter, changed; run from the repository root: ``python eval/results/s17/make_params.py NAME`` writes
eval/results/s17/screen_NAME/params.json."""
import json
import sys
from pathlib import Path

from coman_run_env.params import ControllerParams

BASE = Path("assets/params/tracking_s16.json")
SCREENS = {                     # options (with_options), then parameter values (replace)
    "b075_T05": ({"tau_feedback_brake_clip": 0.075, "command_lead_time": 0.5}, {}),
    "b10_T05": ({"tau_feedback_brake_clip": 0.1, "command_lead_time": 0.5}, {}),
    "phi0166": ({}, {"phi_k_th_sw": 0.0166}),   # the best step of the hard-command screen (sensitivity_hard.json)
}

for name in sys.argv[1:] or SCREENS:
    opts, values = SCREENS[name]
    out = Path(f"eval/results/s17/screen_{name}/params.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    prov = dict(json.loads(BASE.read_text())["provenance"])
    prov["note"] = f"session 17 screen: {BASE} with options {opts} and values {values}"
    ControllerParams.load(BASE).with_options(**opts).replace(**values).save(out, provenance=prov)
    print(out)
