#!/usr/bin/env bash
# The fault table of wave 2's 4/6 (docs/results.md): the 12 walks of one fold of the IPIN folds,
# each with one injected sensor fault (tools/inject_faults.py, at the walk's middle landmark),
# located as tools/locate_folds.sh does (default mode, from the first landmark, heading from the
# phone, the fold's per-floor map), against the clean walk. Prints per fault and walk the RMS at
# the landmarks, the clean RMS, the bound max(2 x clean, clean + 1.5 m), whether the output is
# finite, and the sigma just before and at the end of a dropout.
#
#   tools/fault_table.sh BIN_DIR REG [LOC]       (REG from tools/regress_trajectories.sh; LOC 01)
#   env FAULTS_ONLY="clean bias-jump" a subset; EXTRA="--cadence-ratio 0" more mfm_locate options;
#   NAME the output folder under REG/faults/ (default repLOC)
set -euo pipefail
BIN=$(cd "$1" && pwd); REG=$2; LOC=${3:-01}
HERE=$(cd "$(dirname "$0")" && pwd)
OUT=$REG/faults/${NAME:-rep$LOC}
FAULTS=(${FAULTS_ONLY:-clean mag-dropout imu-gap-1 imu-gap-5 magnet bias-jump stop-2min})
mkdir -p "$OUT"
export BIN REG OUT LOC HERE EXTRA=${EXTRA:-}
one() {  # fault route
  local fault=$1 t=$2 f=2 rec=$REG/ipin/T$2_r$LOC
  [ "${t:0:1}" = 0 ] && f=0
  local dir=$OUT/$fault; mkdir -p "$dir"
  local r=$rec
  if [ "$fault" != clean ]; then
    r=$dir/T${t}_r$LOC.rec
    rm -rf "$r"
    python3 "$HERE/inject_faults.py" "$rec" "$r" "$fault"
  fi
  read -r t0 x y < <(awk -F, 'NR==2{print $1, $2, $3}' "$r/landmarks.csv")
  local rc=0
  "$BIN/mfm_locate" "$r" --mode amfm-pdr --map "$REG/maps/f${f}_loc${LOC}.json" --init "$x,$y" --init-time "$t0" \
    --min-valid 0.5 --threads 1 --force --out "$dir/T${t}.csv" $EXTRA 2> "$dir/T${t}.log" >/dev/null || rc=$?
  echo "$rc" > "$dir/T${t}.rc"
}
export -f one
for fault in "${FAULTS[@]}"; do for t in 01 02 03 04 05 21 22 23 24 25 26 27; do echo "$fault $t"; done; done |
  xargs -P 2 -L 1 bash -c 'one "$@"' _
python3 - "$OUT" "$REG" "$LOC" "${FAULTS[@]}" <<'EOF'
import csv, json, math, os, subprocess, sys
out, reg, loc, faults = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
routes = ["01", "02", "03", "04", "05", "21", "22", "23", "24", "25", "26", "27"]
bin_eval = os.path.join(os.environ["BIN"], "mfm_eval")
def rms(fault, t):
    d = os.path.join(out, fault)
    rec = os.path.join(reg, "ipin", f"T{t}_r{loc}") if fault == "clean" else os.path.join(d, f"T{t}_r{loc}.rec")
    if open(os.path.join(d, f"T{t}.rc")).read().strip() != "0":
        return None, False
    rows = list(csv.DictReader(open(os.path.join(d, f"T{t}.csv"))))
    finite = all(math.isfinite(float(r["x_m"])) and math.isfinite(float(r["y_m"])) and float(r["sigma_m"]) > 0 for r in rows)
    p = subprocess.run([bin_eval, "traj", "--rec", rec, "--traj", os.path.join(d, f"T{t}.csv")], capture_output=True, text=True)
    line = [l for l in p.stdout.splitlines() if l.startswith("all (pooled)")][0]
    return float(line.split()[3]), finite
clean = {t: rms("clean", t)[0] for t in routes}
print(f"fold rep {loc}: RMS at the landmarks [m] per walk; * = above max(2 x clean, clean + 1.5)")
print("%-12s %s   within  finite" % ("fault", " ".join("T%-5s" % t for t in routes)))
for fault in faults:
    cells, ok, fin = [], 0, 0
    for t in routes:
        e, finite = rms(fault, t)
        if e is None:
            cells.append("fail  ")
            continue
        bound = max(2 * clean[t], clean[t] + 1.5)
        cells.append("%5.2f%s" % (e, "*" if e > bound else " "))
        ok += e <= bound
        fin += finite
    print("%-12s %s   %2d/12   %2d/12" % (fault, " ".join(cells), ok, fin))
# sigma through the magnetometer dropout: just before it and at its end
print("\nsigma_m before / at the end of the 10 s magnetometer dropout:")
for t in routes:
    d = os.path.join(out, "mag-dropout")
    at = json.load(open(os.path.join(d, f"T{t}_r{loc}.rec", "meta.json")))["provenance"]["injected_fault"]["at_s"]
    rows = list(csv.DictReader(open(os.path.join(d, f"T{t}.csv"))))
    b = [float(r["sigma_m"]) for r in rows if float(r["t_s"]) <= at]
    e = [float(r["sigma_m"]) for r in rows if float(r["t_s"]) <= at + 10]
    print("  T%s %.2f / %.2f" % (t, b[-1] if b else float("nan"), e[-1] if e else float("nan")))
EOF
