#!/usr/bin/env bash
# The connector study of docs/connectors.md: does the paper's mean-load objective protect the detachable connectors,
# and how much better does detach_risk do? Hexapod tetrapod on flat ground and tripod on the step, seeds 1-3, three
# objective sets:
#   speed   speed,stability            the paper's comparative ("speed-only") method: modgait's NSGA-III needs two
#                                      objectives, so stability stays beside speed (docs/connectors.md)
#   load    speed,stability,load       the paper's method
#   detach  speed,stability,detach_risk
# every run with --no-connector-limit, so that the objectives alone decide (with the default constraint every Pareto
# gait would hold its locks by construction). Budget: the paper's (POP=91, GENERATIONS=10; partitions fitted to
# the population). Extra arguments go to every `modgait optimize` (e.g. --max-walk-s 3 for a quick test).
# Usage: [POP=91] [GENERATIONS=10] scripts/connector_study.sh OUT [optimize flags...]
# Resumable: rerunning the same command finishes what is missing (a finished run is left as it is, an interrupted
# one is resumed). Then: python benchmarks/connector_study_table.py OUT
set -euo pipefail
out=${1:?usage: scripts/connector_study.sh OUT [optimize flags...]}; shift
flags=("$@")
M=${MODGAIT:-modgait}
PY=${PYTHON:-python3}
pop=${POP:-91}
gens=${GENERATIONS:-10}
mkdir -p "$out"
declare -A OBJ=([speed]=speed,stability [load]=speed,stability,load [detach]=speed,stability,detach_risk)
# Seeds outermost: an interrupted study has whole seeds of every cell and arm (each run is independent of the order).
for s in ${SEEDS:-1 2 3}; do
  for cell in tripod-step tetrapod-flat; do
    gait=${cell%-*}; terrain=${cell#*-}
    for arm in speed load detach; do
      objectives=${OBJ[$arm]}
      n_obj=$(tr ',' '\n' <<< "$objectives" | wc -l)
      parts=$($PY -c "from modgait.problem.optimize_config import fit_partitions; print(fit_partitions($n_obj, $pop))")
      d="$out/$cell/$arm-s$s"
      if [ -f "$d/run.sqlite" ]; then
        $M resume "$d" --no-progress --json > "$d.json"
      else
        mkdir -p "$out/$cell"
        $M optimize --robot hexapod --gait "$gait" --terrain "$terrain" --objectives "$objectives" --seed "$s" \
          --pop "$pop" --generations "$gens" --partitions "$parts" --no-connector-limit --no-progress \
          "${flags[@]}" --out "$d" --json > "$d.json"
      fi
    done
  done
done
$PY "$(dirname "$0")/../benchmarks/connector_study_table.py" "$out"
