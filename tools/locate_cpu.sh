#!/usr/bin/env bash
# Whole-process cost of mfm_locate on the 36 IPIN walks (three folds, as tools/regress_trajectories.sh
# runs them: from the first landmark, --min-valid 0.5), one search thread: user+sys CPU and peak
# memory per walk from /usr/bin/time, and the pooled real-time factor (walk time over CPU time),
# for: amfm-pdr as a user runs it (the default: the phone's heading, so a seeded bank), the paper's
# single hypothesis (--hypotheses 1), the whole-floor start (no --init) and the PDR alone. For the
# seeded runs also the longest seeding search of a walk and its share of the walk time it is spread
# over (its tiles go a few per push: the search's load on the core while it runs).
# REG is an output folder of tools/regress_trajectories.sh (its imported walks and maps are
# reused); runs go to REG/cpu/.
#
#   tools/locate_cpu.sh BIN_DIR REG
set -euo pipefail
BIN=$(cd "$1" && pwd); REG=$2; OUT=$REG/cpu
mkdir -p "$OUT"
for t in 01 02 03 04 05 21 22 23 24 25 26 27; do for loc in 01 02 03; do
  rec=$REG/ipin/T${t}_r${loc}
  if [ "${t:0:1}" = 0 ]; then f=0; else f=2; fi
  read -r t0 x y < <(awk -F, 'NR==2{print $1, $2, $3}' "$rec/landmarks.csv")
  for v in amfm-pdr single floor pdr; do
    mode=amfm-pdr
    case $v in
      amfm-pdr) extra=(--init "$x,$y") ;;
      single) extra=(--init "$x,$y" --hypotheses 1) ;;
      floor) extra=() ;;
      pdr) mode=pdr extra=(--init "$x,$y") ;;
    esac
    args=(--mode "$mode" "${extra[@]}" --init-time "$t0" --min-valid 0.5 --threads 1 --force --out "$OUT/${v}_T${t}_r${loc}.csv")
    [ "$mode" = pdr ] || args+=(--map "$REG/maps/f${f}_loc${loc}.json")
    # the walk's span from the trajectory (first to last epoch), the CPU and the peak memory from
    # time, the seeding search's wall time from mfm_locate's summary
    /usr/bin/time -f "cpu $v %U %S %M" "$BIN/mfm_locate" "$rec" "${args[@]}" 2>&1 >/dev/null |
      awk -v f="$OUT/${v}_T${t}_r${loc}.csv" '/^mfm_locate: seeded/ { for (i = 1; i <= NF; ++i) if ($i == "over") { seed = $(i - 2); over = $(i + 1) } }
        /^cpu/ { line = $0 }
        END { cmd = "awk -F, '\''NR==2{a=$1} END{print $1-a}'\'' " f; cmd | getline span; close(cmd); print line, span, seed + 0, (over > 0 ? seed / over : 0) }'
  done
done; done | awk '{cpu[$2] += $3 + $4; walk[$2] += $6; if ($5 > rss[$2]) rss[$2] = $5; if ($7 > seed[$2]) seed[$2] = $7; if ($8 > load[$2]) load[$2] = $8; n[$2]++}
  END { for (m in cpu) printf "%-9s %d walks, %.0f s of walking, %.2f s CPU (user+sys): real-time factor %.0f; peak memory %.1f MB (largest walk); longest seeding search %.3f s, at most %.2f s of it per second of walk\n", m, n[m], walk[m], cpu[m], walk[m] / cpu[m], rss[m] / 1024, seed[m], load[m] }'
