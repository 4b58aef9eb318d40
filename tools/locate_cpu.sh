#!/usr/bin/env bash
# Whole-process cost of mfm_locate on the 36 IPIN walks (three folds, as tools/regress_trajectories.sh
# runs them: from the first landmark, --min-valid 0.5), one search thread: user+sys CPU and peak
# memory per walk from /usr/bin/time, for amfm-pdr and for the PDR alone, and the pooled real-time
# factor (walk time over CPU time). REG is an output folder of tools/regress_trajectories.sh (its
# imported walks and maps are reused); runs go to REG/cpu/.
#
#   tools/locate_cpu.sh BIN_DIR REG
set -euo pipefail
BIN=$(cd "$1" && pwd); REG=$2; OUT=$REG/cpu
mkdir -p "$OUT"
for t in 01 02 03 04 05 21 22 23 24 25 26 27; do for loc in 01 02 03; do
  rec=$REG/ipin/T${t}_r${loc}
  if [ "${t:0:1}" = 0 ]; then f=0; else f=2; fi
  read -r t0 x y < <(awk -F, 'NR==2{print $1, $2, $3}' "$rec/landmarks.csv")
  for mode in amfm-pdr pdr; do
    args=(--mode "$mode" --init "$x,$y" --init-time "$t0" --min-valid 0.5 --threads 1 --force --out "$OUT/${mode}_T${t}_r${loc}.csv")
    [ "$mode" = pdr ] || args+=(--map "$REG/maps/f${f}_loc${loc}.json")
    # the walk's span from the trajectory (first to last epoch), the CPU and the peak memory from time
    /usr/bin/time -f "cpu $mode %U %S %M" "$BIN/mfm_locate" "$rec" "${args[@]}" 2>&1 >/dev/null | grep '^cpu' |
      awk -v f="$OUT/${mode}_T${t}_r${loc}.csv" '{ cmd = "awk -F, '\''NR==2{a=$1} END{print $1-a}'\'' " f; cmd | getline span; close(cmd); print $0, span }'
  done
done; done | awk '{cpu[$2] += $3 + $4; walk[$2] += $6; if ($5 > rss[$2]) rss[$2] = $5; n[$2]++}
  END { for (m in cpu) printf "%-9s %d walks, %.0f s of walking, %.2f s CPU (user+sys): real-time factor %.0f; peak memory %.1f MB (largest walk)\n", m, n[m], walk[m], cpu[m], walk[m] / cpu[m], rss[m] / 1024 }'
