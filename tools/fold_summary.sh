#!/usr/bin/env bash
# One line per fold run of tools/locate_folds.sh: pooled RMS at the landmarks of folds rep 01, 02, 03
# and all 36, and the worst walk.   tools/fold_summary.sh REG/folds/NAME...
for d in "$@"; do
  awk -v name="$(basename "$d")" '
    /^== /{fold=$NF}
    /^all \(pooled\)/{r[++n]=$4}
    /^T[0-9]/{if ($3 > worst) {worst=$3; w=$1}}
    END{printf "%-24s rep01 %6.3f  rep02 %6.3f  rep03 %6.3f  all %6.3f  worst %s %.2f\n", name, r[1], r[2], r[3], r[4], w, worst}' "$d/score.txt"
done
