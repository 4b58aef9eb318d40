#!/usr/bin/env bash
# mfm build driver. Every command first installs what is missing (Debian 12 packages).
#
#   ./build.sh demo        build, then run the demo on the default data
#   ./build.sh test        build and run the whole test suite (ctest; the Python module's pytest suite in it)
#   ./build.sh sanitize    build with ASan + UBSan (clang) in build-asan/ (typed core tests on double only,
#                          line-table debug info) and run the test suite there
#   ./build.sh tsan        build the threaded-search tests with ThreadSanitizer in build-tsan/ and run them
#   ./build.sh fuzz        build the libFuzzer targets (clang) in build-fuzz/ and run each for FUZZ_SECONDS
#                          (default 15) from seeds of the real logs; a crash, hang or leak fails
#   ./build.sh bench       build and run the Google Benchmark programs in bench/
#   ./build.sh embedded    build the core Locator<float> for a Cortex-M4F (arm-none-eabi, no heap) and report
#                          its flash and RAM (embedded/size_check.sh)
#   ./build.sh aarch64     cross-compile the core tests for 64-bit ARM Linux (build-aarch64/) and run them
#                          under qemu-user
#   ./build.sh import-ipin import all 36 IPIN 2023 logs into build/ipin/ and time it
#   ./build.sh deps        only install the dependencies (of every command: fuzz's, embedded's, aarch64's too,
#                          and the Python packages)
#   ./build.sh build       only configure and build (build/)
#
# Environment: MFM_SKIP_DEPS=1 skips the package check (dependencies installed another way); PYTHON
# names the interpreter of the Python module (default python3);
# MFM_DATA_DIR overrides the real-data folder (default ../shared/data); JOBS sets parallelism.
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}
DATA_DIR=${MFM_DATA_DIR:-$ROOT/../shared/data}

PACKAGES=(g++ cmake ninja-build pkg-config libeigen3-dev libceres-dev libgtest-dev libgmock-dev
          libbenchmark-dev libcli11-dev libgeographiclib-dev nlohmann-json3-dev zlib1g-dev pybind11-dev)
# The Python module's interpreter (the first python3 on PATH unless PYTHON is set) and the PyPI
# packages its package and tests import (installed with that interpreter's pip when missing).
PYTHON=${PYTHON:-python3}
PY_MODULES=(numpy matplotlib pytest)
# The fuzz targets' compiler and libFuzzer (./build.sh fuzz only).
FUZZ_PACKAGES=(clang libclang-rt-14-dev)
# The Cortex-M4F cross compiler and its C and C++ libraries (./build.sh embedded only).
EMBEDDED_PACKAGES=(gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib)
# The aarch64 cross compiler, the user-mode emulator and GoogleTest's sources (./build.sh aarch64 only).
AARCH64_PACKAGES=(g++-aarch64-linux-gnu qemu-user googletest)

say() { printf '[build.sh] %s\n' "$*" >&2; }

deps() {  # extra package names may be given
  [ "${MFM_SKIP_DEPS:-0}" = 1 ] && return 0
  local wanted=("${PACKAGES[@]}" "$@")
  if ! command -v dpkg-query >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1; then
    say "this is not a Debian-like system (no dpkg-query/apt-get)."
    say "install the equivalents of: ${wanted[*]}"
    say "then run again with MFM_SKIP_DEPS=1."
    exit 1
  fi
  local missing=()
  for p in "${wanted[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" -ne 0 ]; then
    say "missing Debian packages: ${missing[*]}"
    say "not root, so not installing them. Run:  sudo apt-get install -y ${missing[*]}"
    exit 1
  fi
  say "installing missing Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q >/dev/null
  apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
}

py_deps() {
  [ "${MFM_SKIP_DEPS:-0}" = 1 ] && return 0
  command -v "$PYTHON" >/dev/null 2>&1 || { say "no $PYTHON on PATH: install Python 3 with pip (or set PYTHON)"; exit 1; }
  "$PYTHON" -c 'import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' ||
    { say "$PYTHON has no development headers (Python.h): install them (Debian: python3-dev)"; exit 1; }
  local missing=() m
  for m in "${PY_MODULES[@]}"; do "$PYTHON" -c "import $m" 2>/dev/null || missing+=("$m"); done
  [ ${#missing[@]} -eq 0 ] && return 0
  say "installing missing Python packages with $PYTHON -m pip: ${missing[*]}"
  "$PYTHON" -m pip install -q --disable-pip-version-check "${missing[@]}" ||
    { say "pip could not install them (an externally managed Python?): install ${missing[*]} for $PYTHON and run again"; exit 1; }
}

# The main build tree: library, tools, tests, benchmarks and the Python module.
configure_main() {
  py_deps
  configure_and_build build -DMFM_BUILD_PYTHON=ON -DPython_EXECUTABLE="$(command -v "$PYTHON")"
}

configure_and_build() {  # $1 = build dir, rest = extra cmake args
  local dir=$1; shift
  cmake -S "$ROOT" -B "$dir" -G Ninja -DMFM_DATA_DIR="$DATA_DIR" "$@" >/dev/null
  cmake --build "$dir" -j "$JOBS"
}

run_tests() {  # $1 = build dir, rest = extra ctest args
  local dir=$1; shift
  ctest --test-dir "$dir" -j "$JOBS" --output-on-failure --timeout 1200 "$@"
}

# Left out of the sanitizer run only (./build.sh test runs them): five slow tests under ASan
# (25-85 s there, 2-4 s here) whose code paths other tests drive under the sanitizers too: the
# matching of a whole simulated walk (MatchingOnTheTrueFieldBeatsThePdr; also
# Locator.LocatesASimulatedWalkInEveryMode, cli_mfm_locate), the 12-heading bank
# (ConvergesFromAnUnknownHeading; also ConvergesFromACompassFortyDegreesOff), the bank's position
# observations and the Wi-Fi start (PositionObservationsWeighTheHypotheses,
# SimulatedWalkWithNoPositionStartsFromWifi; also the Wi-Fi start of
# MfmRun.RealWalkWithoutAHeadingIsFoundByTheBank), the full scenario's generation
# (SameSeedSameBytesAndAllRecordingsRead; also cli_mfm_sim), the GP field model's fit on a known field
# (FitOnAKnownFieldBeatsTheCellMeansAndFindsTheNoise; also TiledPosteriorIsTheExactGps... and
# cli_mfm_map's small GP build) and the bank's re-spread for its step scale
# (AStepScaleOutsideItsBandReSpreadsTheBest; its re-spread also in ConvergesFromACompassFortyDegreesOff's
# code path) and the bank's tracking map (MatchesOnTheTrackMapOnceConverged: three bank runs; its
# switch is a few lines on the path every bank test drives). Keeps CI under 30 minutes.
SANITIZE_EXCLUDE='^(FieldGp\.FitOnAKnownFieldBeatsTheCellMeansAndFindsTheNoise|HypothesisBank\.AStepScaleOutsideItsBandReSpreadsTheBest<.*>|HypothesisBank\.MatchesOnTheTrackMapOnceConverged<.*>|MfmRun\.MatchingOnTheTrueFieldBeatsThePdr|HypothesisBank\.ConvergesFromAnUnknownHeading<.*>|HypothesisBank\.PositionObservationsWeighTheHypotheses<.*>|MfmRun\.SimulatedWalkWithNoPositionStartsFromWifi|SimScenario\.SameSeedSameBytesAndAllRecordingsRead)$'

# The demo runs what exists of the pipeline. Today: simulate the default floor (a survey walk and
# 8 phones x 2 test walks, with truth), draw its true field, build the map of the simulated survey
# (P-POS poses, bias by Eqs. 1-5) and score it against the truth, compare the field statistics with
# the real IPIN logs, import them, build the map of real floor 0 from its walks' landmarks, and run
# the PDR over one real walk. The pictures are drawn by the Python package (python -m mfm).
# The figures: the Python package's command line (python -m mfm, matplotlib) on the build tree's module.
figure() { PYTHONPATH="$ROOT/build/python${PYTHONPATH:+:$PYTHONPATH}" "$PYTHON" -m mfm "$@"; }

demo() {
  local out=build/demo logs=$DATA_DIR/ipin2023_track3/logs
  rm -rf "$out" && mkdir -p "$out"
  build/apps/mfm_sim scenario --out "$out/sim" --seed 1
  figure map "$out/sim/truth_map.json" --png "$out/truth_map.png" --title "mfm_sim default floor: true field at 1.3 m"
  echo
  echo "== Field along the 16 simulated test walks (true field, true path) =="
  build/apps/mfm_eval field-stats "$out"/sim/tests/*
  echo
  echo "== Map of the simulated survey (auto poses = P-POS; bias with the floor's vertical field -32.55 uT) =="
  build/apps/mfm_map build --vertical-uT -32.55 --out "$out/sim_map.json" "$out/sim/survey"
  figure map "$out/sim_map.json" --png "$out/sim_map.png" --title "map of the simulated survey (mfm_map build)"
  echo "-- the map against the true field (cells), then predicting the true field along the 16 test walks --"
  build/apps/mfm_map diff "$out/sim/truth_map.json" "$out/sim_map.json" | grep -v '(B interpolated)'
  build/apps/mfm_eval field --map "$out/sim_map.json" "$out"/sim/tests/* | grep -v nearest
  echo
  echo "== Magnetic matching: a simulated test walk located on the survey's map (Eq. 6 radius 1.5 m), from its true pose at 4 s =="
  build/apps/mfm_map build --radius 1.5 --vertical-uT -32.55 --out "$out/sim_map_r15.json" "$out/sim/survey" | tail -1
  local w=$out/sim/tests/pixel2_walk1 t0 init
  # The true pose at 4 s: position and the device heading (compass) of truth.csv's quaternion.
  read -r t0 init < <(awk -F, 'NR>1 && $1>=4 {qw=$5;qx=$6;qy=$7;qz=$8; ux=2*(qx*qy-qz*qw)-2*(qx*qz+qy*qw);
    uy=(1-2*(qx*qx+qz*qz))-2*(qy*qz-qx*qw); printf "%s %s,%s,%.2f\n", $1, $2, $3, 90-atan2(uy,ux)*180/3.14159265358979; exit}' "$w/truth.csv")
  for mode in pdr amfm-pdr; do
    build/apps/mfm_locate "$w" --map "$out/sim_map_r15.json" --mode $mode --init "$init" --init-time "$t0" \
      --out "$out/locate_$mode.csv"
    build/apps/mfm_eval traj --rec "$w" --traj "$out/locate_$mode.csv" | tail -1
    figure traj --rec "$w" --traj "$out/locate_$mode.csv" --map "$out/sim_map_r15.json" --plot-dir "$out/locate_plots_$mode"
  done
  if [ -d "$logs" ]; then
    mkdir -p "$out/ipin"
    for f in "$logs"/*.txt.gz; do
      build/apps/mfm_import getsensordata --origin 49.46115181,11.11114911 "$f" "$out/ipin/$(basename "$f" .txt.gz)" 2>/dev/null
    done
    echo
    echo "== Field along the 36 real IPIN 2023 walks (Android-calibrated magnetometer, positions from landmarks) =="
    build/apps/mfm_eval field-stats "$out"/ipin/* | sed -n '1p;$p'
    echo
    echo "== Map of real floor 0 from repetitions 01-02 of its 5 routes (landmark poses; Android-calibrated magnetometer) =="
    build/apps/mfm_map build --bias zero --floor 0 --out "$out/ipin_floor0_map.json" \
      "$out"/ipin/IPIN2023_T3_TrainingTrial0[1-5]_repetition0[12] | tail -4
    figure map "$out/ipin_floor0_map.json" --png "$out/ipin_floor0_map.png" --title "IPIN 2023 floor 0 (mfm_map build)"
    echo
    echo "== PDR (mfm_locate --mode pdr) of a real walk from its first landmark, heading from the phone =="
    local rec=$out/ipin/IPIN2023_T3_TrainingTrial05_repetition02 t x y
    read -r t x y < <(awk -F, 'NR==2{print $1, $2, $3}' "$rec/landmarks.csv")
    build/apps/mfm_locate "$rec" --mode pdr --init "$x,$y" --init-time "$t" --out "$out/pdr_T05r02.csv"
    build/apps/mfm_eval traj --rec "$rec" --traj "$out/pdr_T05r02.csv"
    figure traj --rec "$rec" --traj "$out/pdr_T05r02.csv" --map "$out/ipin_floor0_map.json" --plot-dir "$out/pdr_plots"
  else
    say "real data not found at $logs (set MFM_DATA_DIR): skipping the real-data part"
  fi
  echo
  echo "Wrote $out/sim (recordings, truth_map.json), $out/truth_map.png (north, east, vertical, magnitude)"
  echo "and $out/sim_map.png (the map built from the simulated survey);"
  echo "$out/locate_plots_{pdr,amfm-pdr}/ (a test walk located by PDR alone and by AMFM/PDR, over its truth)."
  if [ -f "$out/ipin_floor0_map.png" ]; then echo "Wrote $out/ipin_floor0_map.png (the map of real floor 0)."; fi
  if [ -d "$out/pdr_plots" ]; then echo "Wrote $out/pdr_T05r02.csv and $out/pdr_plots/ (the PDR track over the walk's landmarks)."; fi
}

cmd=${1:-test}
case "$cmd" in
  deps) deps "${FUZZ_PACKAGES[@]}" "${EMBEDDED_PACKAGES[@]}" "${AARCH64_PACKAGES[@]}"; py_deps ;;
  build) deps; configure_main ;;
  test) deps; configure_main; run_tests build ;;
  sanitize)
    # clang (Debian's clang 14, the fuzz stage's compiler): it builds this tree under ASan in two
    # thirds of GCC's CPU time (docs/results.md, 6/6).
    deps "${FUZZ_PACKAGES[@]}"
    CC=clang CXX=clang++ configure_and_build build-asan -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-O1 -g1" -DMFM_SANITIZE=ON -DMFM_BUILD_BENCH=OFF \
      -DMFM_TEST_ONE_SCALAR=ON
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 run_tests build-asan -E "$SANITIZE_EXCLUDE" ;;
  tsan)
    deps
    cmake -S "$ROOT" -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=Release -DMFM_TSAN=ON -DMFM_BUILD_BENCH=OFF \
      -DMFM_BUILD_APPS=OFF -DMFM_PRECOMPILED_HEADERS=OFF -DMFM_DATA_DIR="$DATA_DIR" >/dev/null
    cmake --build build-tsan -j "$JOBS" --target mfm_tsan_tests
    TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" build-tsan/tests/mfm_tsan_tests ;;
  fuzz)
    deps "${FUZZ_PACKAGES[@]}"
    CC=clang CXX=clang++ cmake -S "$ROOT" -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-O1 -DMFM_FUZZ=ON \
      -DMFM_BUILD_LIBRARY=OFF -DMFM_BUILD_APPS=OFF -DMFM_BUILD_TESTS=OFF -DMFM_BUILD_BENCH=OFF -DMFM_INSTALL=OFF \
      -DMFM_PRECOMPILED_HEADERS=OFF >/dev/null
    cmake --build build-fuzz -j "$JOBS"
    python3 tools/fuzz_seeds.py build-fuzz/seeds "$DATA_DIR"
    mkdir -p build-fuzz/artifacts
    for t in getsensordata recording map locator; do
      mkdir -p "build-fuzz/corpus/$t"
      len=(); [ "$t" = locator ] && len=(-max_len=8192)  # about 4 s of samples
      say "fuzzing $t for ${FUZZ_SECONDS:-15} s"
      rc=0
      build-fuzz/fuzz/mfm_fuzz_$t -max_total_time="${FUZZ_SECONDS:-15}" -timeout=30 -rss_limit_mb=2048 "${len[@]}" \
        -print_final_stats=1 -artifact_prefix="build-fuzz/artifacts/$t-" "build-fuzz/corpus/$t" "build-fuzz/seeds/$t" \
        > "build-fuzz/fuzz_$t.log" 2>&1 || rc=$?
      grep -E '^stat::(number_of_executed_units|peak_rss_mb)|ERROR|SUMMARY|deadly signal|Timeout' "build-fuzz/fuzz_$t.log" >&2 || true
      [ "$rc" = 0 ] || { say "fuzzer $t failed (exit $rc): build-fuzz/fuzz_$t.log, build-fuzz/artifacts/"; exit 1; }
    done ;;
  embedded)
    deps "${EMBEDDED_PACKAGES[@]}"
    embedded/size_check.sh build-embedded ;;
  aarch64)
    deps "${AARCH64_PACKAGES[@]}"
    cmake -S "$ROOT" -B build-aarch64 -G Ninja -DCMAKE_TOOLCHAIN_FILE="$ROOT/cmake/aarch64-linux-gnu.cmake" \
      -DCMAKE_BUILD_TYPE=Release -DMFM_BUILD_LIBRARY=OFF -DMFM_BUILD_APPS=OFF -DMFM_BUILD_BENCH=OFF -DMFM_INSTALL=OFF \
      -DMFM_GTEST_SOURCE_DIR=/usr/src/googletest >/dev/null
    cmake --build build-aarch64 -j "$JOBS"
    run_tests build-aarch64 ;;
  bench)
    deps; configure_main
    for b in build/bench/mfm_bench_io build/bench/mfm_bench_matching; do "$b" --benchmark_counters_tabular=true; done
    say "the replay of recorded searches: DUMP_SEARCHES=1 tools/regress_trajectories.sh build/apps build/regress/replay," \
        "then build/bench/mfm_bench_replay build/regress/replay/searches/ipin_*.json (docs/results.md, 2/6)" ;;
  import-ipin)
    deps; configure_main
    logs=("$DATA_DIR"/ipin2023_track3/logs/*.txt.gz)
    [ -e "${logs[0]}" ] || { say "no IPIN logs in $DATA_DIR/ipin2023_track3/logs"; exit 1; }
    rm -rf build/ipin && mkdir -p build/ipin
    start=$(date +%s%N)
    for f in "${logs[@]}"; do
      name=$(basename "$f" .txt.gz)
      build/apps/mfm_import getsensordata --origin 49.46115181,11.11114911 "$f" "build/ipin/$name"
    done
    end=$(date +%s%N)
    ms=$(( (end - start) / 1000000 ))
    printf 'imported %d logs in %d.%03d s\n' "${#logs[@]}" $((ms / 1000)) $((ms % 1000)) ;;
  demo)
    deps; configure_main
    demo ;;
  *) sed -n '2,23p' "$0"; exit 2 ;;
esac
