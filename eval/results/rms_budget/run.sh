#!/bin/bash
# Session 13: RMS budget of three shipped sets on the same 60 runs (commands 86000+ x seeds 97000+, 70 s).
cd /work/main
for n in tracking tracking_lead05 tracking_lead05_fbup; do
  python eval/results/rms_budget/decompose.py assets/params/$n.json --out eval/results/rms_budget/$n.json > eval/results/rms_budget/$n.log 2>&1
done
