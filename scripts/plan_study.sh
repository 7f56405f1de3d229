#!/usr/bin/env bash
# The plan study of docs/plan.md: flat ground, a 10 deg slope and a 10 cm step; candidates quadruped, hexapod and
# the design-space example examples/design_space_short.toml; every gait each can walk.
#   POP=91 GENS=10 scripts/plan_study.sh          # the paper's budget (the default)
#   POP=20 GENS=4 scripts/plan_study.sh           # the budget docs/plan.md reports (about 20 min on 2 busy cores)
# Results: $OUT/{flat,slope,step}/ (plan.md, plan.json, report.html and one run folder per cell); rerunning the
# same command reuses the finished cells.
set -euo pipefail
POP=${POP:-91}
GENS=${GENS:-10}
OUT=${OUT:-runs/plan-study-p${POP}-g${GENS}}
MODGAIT=${MODGAIT:-.venv/bin/modgait}
common=(--candidates quadruped,hexapod --design-space examples/design_space_short.toml --pop "$POP"
        --generations "$GENS" --seed 1 --quiet)
"$MODGAIT" plan "${common[@]}" --terrain flat --out "$OUT/flat"
"$MODGAIT" plan "${common[@]}" --terrain slope --slope-deg 10 --out "$OUT/slope"
"$MODGAIT" plan "${common[@]}" --terrain step --step-height-m 0.10 --out "$OUT/step"
