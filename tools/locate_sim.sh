#!/usr/bin/env bash
# Locates the simulated test walks of a scenario (mfm_sim scenario: SIM/tests/*) on MAP as
# tools/regress_trajectories.sh does (amfm-pdr from the true pose at 4 s, 1 m sigma), with the
# start given as START says, and scores them against the truth: per walk and the mean of the RMS
# (mfm_eval traj), and the convergence of tools/convergence.py. Runs go to OUT/.
#   START=full  --init X,Y,HEADING (default)     START=pos   --init X,Y (heading from the phone)
#   START=none  no --init (anywhere on the map)  INIT_DX / INIT_DY: metres added to X, Y
#   SIGMA: the start's --init-sigma (default 1)
#   MODE: the mfm_locate --mode (default amfm-pdr)
#   tools/locate_sim.sh BIN_DIR SIM MAP OUT [MFM_LOCATE_OPTIONS...]
set -euo pipefail
BIN=$(cd "$1" && pwd); SIM=$2; MAP=$3; OUT=$4; shift 4
mkdir -p "$OUT"
START=${START:-full} DX=${INIT_DX:-0} DY=${INIT_DY:-0} SIGMA=${SIGMA:-1}
pairs=()
for w in "$SIM"/tests/*; do
  name=$(basename "$w")
  read -r t0 x y hdg < <(awk -F, 'NR>1 && $1>=4 {qw=$5;qx=$6;qy=$7;qz=$8; ux=2*(qx*qy-qz*qw)-2*(qx*qz+qy*qw);
    uy=(1-2*(qx*qx+qz*qz))-2*(qy*qz-qx*qw); printf "%s %.17g %.17g %.4f\n", $1, $2, $3, 90-atan2(uy,ux)*180/3.14159265358979; exit}' "$w/truth.csv")
  x=$(awk -v a="$x" -v d="$DX" 'BEGIN{printf "%.17g", a + d}'); y=$(awk -v a="$y" -v d="$DY" 'BEGIN{printf "%.17g", a + d}')
  case $START in
    full) init=(--init "$x,$y,$hdg") ;;
    pos) init=(--init "$x,$y") ;;
    none) init=() ;;
    *) echo "START must be full, pos or none" >&2; exit 2 ;;
  esac
  "$BIN/mfm_locate" "$w" --mode "${MODE:-amfm-pdr}" --map "$MAP" "${init[@]}" --init-time "$t0" --init-sigma "$SIGMA" --force \
    --out "$OUT/$name.csv" "$@" 2> "$OUT/$name.log" >/dev/null
  pairs+=(--rec "$w" --traj "$OUT/$name.csv")
done
"$BIN/mfm_eval" traj "${pairs[@]}" | tee "$OUT/score.txt"
args=()
for w in "$SIM"/tests/*; do args+=("$w" "$OUT/$(basename "$w").csv"); done
python3 "$(dirname "$0")/convergence.py" "${args[@]}" | tee "$OUT/convergence.txt"
