#!/usr/bin/env bash
# Locates the 36 IPIN walks as three folds (each repetition on the per-floor maps of the other two,
# from its first landmark's position and time, --min-valid 0.5) with extra mfm_locate options, and
# scores them at the landmarks: RMS per walk, per fold and pooled (mfm_eval traj). REG is an output
# folder of tools/regress_trajectories.sh (its imported walks and maps are reused); runs go to
# REG/folds/NAME/. Two walks run at a time, one search thread each. INIT_DX / INIT_DY (env, metres)
# displace the start position given to mfm_locate from the landmark (the scoring is unchanged);
# NO_INIT=1 gives no position at all (only the first landmark's time: the whole-floor start);
# TRUE_HEADING=1 adds the heading from the first to the second landmark (--heading-sigma 10: the
# issue's "heading known", a diagnosis that uses the truth); START_DT (seconds) moves the start
# time given (the noise of a start without a position to move); TRACK_MAPS (a folder of maps named as
# REG/maps/) adds --track-map with the walk's map from there (e.g. GP maps to track, REG's to acquire).
# MODE (default amfm-pdr) is the mfm_locate --mode.
#
#   tools/locate_folds.sh BIN_DIR REG NAME [MFM_LOCATE_OPTIONS...]
#   e.g. tools/locate_folds.sh build/apps build/regress/x bank12 --hypotheses 12 --heading-source none
set -euo pipefail
BIN=$(cd "$1" && pwd); REG=$2; NAME=$3; shift 3
OUT=$REG/folds/$NAME
mkdir -p "$OUT"
jobs=()
for t in 01 02 03 04 05 21 22 23 24 25 26 27; do for loc in 01 02 03; do jobs+=("$t $loc"); done; done
export MODE=${MODE:-amfm-pdr} BIN REG OUT EXTRA="$*" INIT_DX=${INIT_DX:-0} INIT_DY=${INIT_DY:-0} NO_INIT=${NO_INIT:-0} TRUE_HEADING=${TRUE_HEADING:-0} START_DT=${START_DT:-0} TRACK_MAPS=${TRACK_MAPS:-}
one() {  # route repetition
  local t=$1 loc=$2 f=2 rec=$REG/ipin/T$1_r$2 t0 x y
  [ "${t:0:1}" = 0 ] && f=0
  read -r t0 x y h < <(awk -F, -v dx="$INIT_DX" -v dy="$INIT_DY" 'NR==2{t=$1; x=$2; y=$3} NR==3{printf "%s %.17g %.17g %.4f\n",
    t, x + dx, y + dy, atan2($2 - x, $3 - y) * 180 / 3.14159265358979}' "$rec/landmarks.csv")
  t0=$(awk -v a="$t0" -v d="$START_DT" 'BEGIN{printf "%.6f", a + d}')
  local init=(--init "$x,$y")
  [ "$TRUE_HEADING" = 1 ] && init=(--init "$x,$y,$h" --heading-sigma 10)
  [ "$NO_INIT" = 1 ] && init=()
  [ -n "$TRACK_MAPS" ] && init+=(--track-map "$TRACK_MAPS/f${f}_loc${loc}.json")
  # shellcheck disable=SC2086
  "$BIN/mfm_locate" "$rec" --mode "$MODE" --map "$REG/maps/f${f}_loc${loc}.json" "${init[@]}" --init-time "$t0" \
    --min-valid 0.5 --threads 1 --force --out "$OUT/T${t}_r${loc}.csv" $EXTRA 2> "$OUT/T${t}_r${loc}.log" >/dev/null
}
export -f one
printf '%s\n' "${jobs[@]}" | xargs -P 2 -L 1 bash -c 'one "$@"' _
for loc in 01 02 03; do
  args=()
  for t in 01 02 03 04 05 21 22 23 24 25 26 27; do args+=(--rec "$REG/ipin/T${t}_r${loc}" --traj "$OUT/T${t}_r${loc}.csv"); done
  echo "== fold rep $loc"
  "$BIN/mfm_eval" traj "${args[@]}" | tail -n +2
done | tee "$OUT/score.txt"
args=()
for t in 01 02 03 04 05 21 22 23 24 25 26 27; do for loc in 01 02 03; do args+=(--rec "$REG/ipin/T${t}_r${loc}" --traj "$OUT/T${t}_r${loc}.csv"); done; done
echo "== all 36" | tee -a "$OUT/score.txt"
"$BIN/mfm_eval" traj "${args[@]}" | tail -2 | tee -a "$OUT/score.txt"
