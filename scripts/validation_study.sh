#!/usr/bin/env bash
# The validation study of docs/validation.md at the paper's budget (pop 91, 10 generations): the 12-cell
# matrix with the per-cell regressions, then the comparison on seeds 1-3.
# Usage: scripts/validation_study.sh OUT [--allow-falls]   (no flag: falls are a constraint, the default;
# --allow-falls: the paper's setup). Resumable: rerunning the same command finishes what is missing.
set -euo pipefail
out=${1:?usage: scripts/validation_study.sh OUT [--allow-falls]}; shift
flags=("$@")
M=${MODGAIT:-modgait}
mkdir -p "$out"
$M matrix "${flags[@]}" --quiet --out "$out/matrix" --json > "$out/matrix.json"
for c in "$out"/matrix/[46]_*/; do
  $M regress "$c" --json > "$c/regression.json"
done
for s in 1 2 3; do
  $M compare --robot hexapod --gait tetrapod --terrain flat --seed "$s" "${flags[@]}" --quiet \
    --out "$out/compare-s$s" --json > "$out/compare-s$s.json"
done
