"""Parameter files of format 1 (flat reference options) rewritten in format 2 (the reference pipeline's stages).

Format 1 wrote the reference options as top-level keys. Those that have a stage today map to it, in the order the
format-1 controller applied them (command lead, then lead bound, then the feedback on τ)::

    command_lead_time T > 0, command_lead_window h, command_lead_gap g   →  {"stage": "command_lead", ...}
    v_ref_lead_max d < ∞                                                 →  {"stage": "lead_limit", "max_lead": d}
    tau_feedback_gain k > 0, tau_feedback_clip, tau_feedback_brake_clip  →  {"stage": "tau_feedback", ...}

The other format-1 options (speed limit, rise and fall rates, rise gate, lead on τ, another speed-estimate time) have
no stage: a file that uses one is refused, naming it. Options at their format-1 defaults (off) are dropped. Format 1
kept the physics step, when it was recorded, in ``provenance["physics_step_s"]``; it becomes ``physics_step``.

Use it to load a set from the project's history::

    git show COMMIT:assets/params/NAME.json > /tmp/NAME_v1.json
    python -m coman_run_env.params.upgrade /tmp/NAME_v1.json NAME.json
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .parameter_set import FORMAT, FORMAT_VERSION, ControllerParams

__all__ = ["upgrade_format_1", "main"]

_KEPT = ("fidelity", "v_c", "hip_ref_convention", "cpg_input_variant", "min_stance", "values")
_OFF = {"v_ref_max": math.inf, "v_ref_rise_rate": math.inf, "v_ref_fall_rate": math.inf,
        "v_ref_rise_lead_max": math.inf, "tau_lead_gain": 0.0, "speed_estimate_time": 0.5}
"""Format-1 options without a stage today, with the value that turns each off."""
_STAGED = ("command_lead_time", "command_lead_window", "command_lead_gap", "v_ref_lead_max", "tau_feedback_gain",
           "tau_feedback_clip", "tau_feedback_brake_clip")
_IGNORED_WHEN_OFF = {"tau_lead_time"}           # meaningful only with tau_lead_gain > 0


def upgrade_format_1(d: Mapping[str, Any]) -> dict[str, Any]:
    """The format-2 dict of a format-1 parameter dict (ValueError for an option that has no stage today)."""
    if d.get("format") != FORMAT or d.get("format_version") != 1:
        raise ValueError(f"not a format-1 parameter file (format {d.get('format')!r}, version "
                         f"{d.get('format_version')!r})")
    known = {"format", "format_version", "provenance", *_KEPT, *_OFF, *_STAGED, *_IGNORED_WHEN_OFF}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(f"unknown format-1 field(s) {unknown}")
    for name, off in _OFF.items():
        if name in d and d[name] != off:
            raise ValueError(f"format-1 option {name} = {d[name]!r} has no reference stage today")
    out = {k: d[k] for k in _KEPT if k in d}
    out.update(format=FORMAT, format_version=FORMAT_VERSION, reference=_stages(d))
    prov = dict(d.get("provenance", {}))
    out["physics_step"] = prov.pop("physics_step_s", None)
    out["provenance"] = prov
    return out


def _stages(d: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The stages of a format-1 dict's reference options, in the format-1 controller's order."""
    stages = []
    if d.get("command_lead_time", 0.0) > 0.0:
        gap = d.get("command_lead_gap", math.inf)
        stages.append({"stage": "command_lead", "time": d["command_lead_time"],
                       "window": d.get("command_lead_window", 0.25), "gap": None if gap == math.inf else gap})
    if d.get("v_ref_lead_max", math.inf) < math.inf:
        stages.append({"stage": "lead_limit", "max_lead": d["v_ref_lead_max"]})
    if d.get("tau_feedback_gain", 0.0) > 0.0:
        stages.append({"stage": "tau_feedback", "gain": d["tau_feedback_gain"],
                       "clip": d.get("tau_feedback_clip", 0.2), "brake_clip": d.get("tau_feedback_brake_clip", 0.2)})
    return stages


def main(argv: list[str] | None = None) -> None:
    """``python -m coman_run_env.params.upgrade OLD.json NEW.json``: write OLD's format-2 form to NEW."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="a format-1 parameter file")
    ap.add_argument("new", type=Path, help="where to write its format-2 form")
    args = ap.parse_args(argv)
    d = upgrade_format_1(json.loads(args.old.read_text(encoding="utf-8")))
    p = ControllerParams.from_dict(d)                # validates every value and stage
    p.save(args.new)
    print(f"wrote {args.new}: reference {[s.STAGE for s in p.reference]}, physics_step {p.physics_step}")


if __name__ == "__main__":
    main()
