"""Session 15 screens: one row per eval.track folder under eval/results/s15/ (same 210 runs each: the Fig. 3-like
command and 20 random commands 35000+ x 10 noise seeds 34000+, 70 s). Usage: python eval/results/s15/summarise.py"""
from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> None:
    rows = {}
    for f in sorted(HERE.glob("screen_*/track.json")):
        d = json.loads(f.read_text())
        if not d.get("complete"):
            continue
        o = d["overall"]
        rows[f.parent.name] = {"runs": o["n"], "falls": o["n"] - o["survived"], "rms": round(o["rms"]["mean"], 4),
                               "rms_centred": round(o["rms_centred"]["mean"], 4),
                               "acc": round(o["acc_max"]["mean"], 3), "dec": round(o["dec_min"]["mean"], 3),
                               "commands_at_bar": len(d["random_commands_at_bar"]["passed"])}
    print(f"{'screen':24s} {'falls':>9s} {'RMS':>7s} {'centred':>8s} {'acc':>7s} {'dec':>7s} {'at bar':>7s}")
    for k, r in rows.items():
        print(f"{k:24s} {r['falls']:3d}/{r['runs']:<5d} {r['rms']:7.3f} {r['rms_centred']:8.3f} {r['acc']:+7.3f} "
              f"{r['dec']:+7.3f} {r['commands_at_bar']:4d}/20")
    (HERE / "screens.json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
