#!/usr/bin/env bash
# Runs every positioning mode over the 36 IPIN 2023 walks (three folds: each repetition located on
# per-floor maps of the other two, from its first landmark, heading from the phone, one hypothesis:
# the paper's modes as such, --hypotheses 1; tools/locate_folds.sh scores the default) and over the 16
# simulated seed-1 test walks (from the true pose at 4 s), writing one trajectory and one match log
# per walk and mode under OUT. Two such folders (before and after a change) are compared by
# tools/compare_trajectories.py. Everything it writes goes under OUT (a build-tree folder).
#
#   tools/regress_trajectories.sh BIN_DIR OUT [DATA_DIR]
#
# BIN_DIR holds mfm_import, mfm_map, mfm_sim and mfm_locate (e.g. build/apps).
# With DUMP_SEARCHES=1 the amfm-pdr runs also write every search's input to OUT/searches/NAME.json
# (mfm_locate --dump-searches), for bench/bench_replay.cpp: e.g.
#   build/bench/mfm_bench_replay build/regress/X/searches/ipin_*.json
set -euo pipefail
BIN=$(cd "$1" && pwd); OUT=$2; DATA=${3:-$(dirname "$0")/../../shared/data}
LOGS=$DATA/ipin2023_track3/logs
MODES=(pdr mfm mfm-pdr amfm-pdr)
mkdir -p "$OUT"
IPIN=$OUT/ipin; SIM=$OUT/sim
if [ ! -d "$IPIN" ]; then
  mkdir -p "$IPIN.tmp"
  for t in 01 02 03 04 05 21 22 23 24 25 26 27; do for r in 01 02 03; do
    "$BIN/mfm_import" getsensordata --origin 49.46115181,11.11114911 \
      "$LOGS/IPIN2023_T3_TrainingTrial${t}_repetition${r}.txt.gz" "$IPIN.tmp/T${t}_r${r}" >/dev/null 2>&1
  done; done
  mv "$IPIN.tmp" "$IPIN"
fi
# Maps per floor and fold (the fold is the repetition located; its map is from the other two).
mkdir -p "$OUT/maps"
for loc in 01 02 03; do
  others=(); for r in 01 02 03; do [ "$r" = "$loc" ] || others+=("$r"); done
  for floor in 0 -2; do
    if [ "$floor" = 0 ]; then routes=(01 02 03 04 05); else routes=(21 22 23 24 25 26 27); fi
    recs=(); for t in "${routes[@]}"; do for r in "${others[@]}"; do recs+=("$IPIN/T${t}_r${r}"); done; done
    m=$OUT/maps/f${floor#-}_loc${loc}.json
    [ -f "$m" ] || "$BIN/mfm_map" build --poses landmarks --bias zero --floor "$floor" --out "$m" "${recs[@]}" >/dev/null
  done
done
run_one() {  # rec map init init_time name
  local rec=$1 map=$2 init=$3 t0=$4 name=$5 extra=${6:-}
  for mode in "${MODES[@]}"; do
    mkdir -p "$OUT/traj/$mode"
    local args=(--mode "$mode" --init "$init" --init-time "$t0" --out "$OUT/traj/$mode/$name.csv" --force)
    [ "$mode" = pdr ] || args+=(--map "$map" --match-log "$OUT/traj/$mode/$name.matches.csv")
    if [ -n "${DUMP_SEARCHES:-}" ] && [ "$mode" = amfm-pdr ]; then
      mkdir -p "$OUT/searches"; args+=(--dump-searches "$OUT/searches/$name.json")
    fi
    # shellcheck disable=SC2086
    "$BIN/mfm_locate" "$rec" "${args[@]}" $extra >/dev/null
  done
}
for t in 01 02 03 04 05 21 22 23 24 25 26 27; do for loc in 01 02 03; do
  rec=$IPIN/T${t}_r${loc}
  if [ "${t:0:1}" = 0 ]; then f=0; else f=2; fi
  read -r t0 x y < <(awk -F, 'NR==2{print $1, $2, $3}' "$rec/landmarks.csv")
  run_one "$rec" "$OUT/maps/f${f}_loc${loc}.json" "$x,$y" "$t0" "ipin_T${t}_r${loc}" "--min-valid 0.5 --hypotheses 1"
done; done
# Simulation, seed 1: the survey map (Eq. 6 radius 1.5 m) and the 16 test walks from their true pose at 4 s.
if [ ! -d "$SIM" ]; then "$BIN/mfm_sim" scenario --out "$SIM" --seed 1 >/dev/null; fi
[ -f "$OUT/maps/sim_r15.json" ] || "$BIN/mfm_map" build --radius 1.5 --vertical-uT -32.55 --out "$OUT/maps/sim_r15.json" "$SIM/survey" >/dev/null
for w in "$SIM"/tests/*; do
  read -r t0 init < <(awk -F, 'NR>1 && $1>=4 {qw=$5;qx=$6;qy=$7;qz=$8; ux=2*(qx*qy-qz*qw)-2*(qx*qz+qy*qw);
    uy=(1-2*(qx*qx+qz*qz))-2*(qy*qz-qx*qw); printf "%s %s,%s,%.2f\n", $1, $2, $3, 90-atan2(uy,ux)*180/3.14159265358979; exit}' "$w/truth.csv")
  run_one "$w" "$OUT/maps/sim_r15.json" "$init" "$t0" "sim_$(basename "$w")" "--init-sigma 1"
done
echo "wrote $OUT/traj/{${MODES[*]}}"
