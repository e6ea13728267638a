#!/bin/bash
# Session 15: the session-13 RMS budget under the 62.5 us default step, for the two matched-budget sets of
# sessions 14 (CMA-ES) and 15 (PSO); the same 60 runs (commands 86000+ x seeds 97000+, 70 s) as run.sh.
cd /work/main
for n in tracking_s14 tracking_pso_s15; do
  python eval/results/rms_budget/decompose.py assets/params/$n.json --out eval/results/rms_budget/$n.json > eval/results/rms_budget/$n.log 2>&1
done
python eval/results/rms_budget/fit_budget.py eval/results/rms_budget/tracking_s14.npz eval/results/rms_budget/tracking_pso_s15.npz \
  --out eval/results/rms_budget/fit_budget_s15.json
