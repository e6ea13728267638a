#!/usr/bin/env bash
# Session 14 step study of the paper set (see README.md here). From the repository root, about 16 min on 2 cores.
set -euo pipefail
S=eval/results/step_study/variants.py
python $S default_125us,rk4_125us,friction_dissipative_125us,no_stiction_quirk_125us,no_init_quirk_125us,weld_held_125us,rk4_62us
python $S frozen_62us_refresh4,frozen_62us
python $S frozen_31us_refresh4,frozen_100us
python $S frozen_62us_refresh4 20 1.5
python $S rk4_31us
python $S toe_inertia_x10_125us
python $S frozen_15us_refresh4
