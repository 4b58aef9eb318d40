#!/usr/bin/env python3
"""mfm's DTW kernels against dtaidistance's C loop on the same pairs, in one run of this script.

    bench/dtw_dtaidistance.py BENCH_REPLAY DUMP.json...

BENCH_REPLAY is build/bench/mfm_bench_replay; the dumps come from `mfm_locate --dump-searches`
(DUMP_SEARCHES=1 tools/regress_trajectories.sh). The bench writes the searches' own DTW pairs
(per search the first 8 candidates with every point on the map: the differential observed profile
against the candidate's differential reference profile, 3-D, the matcher's band), this script
times dtaidistance (`dtw_ndim.distance_matrix_fast`, C, one call per search's block of pairs, the
window band + 1 so that the same cells |i - j| <= band are computed), then runs the bench's
BM_DtwPairs (mfm's dtw_full and dtw_lanes on the same pairs) and prints both per cell.

Needs dtaidistance from PyPI (`python3 -m pip install dtaidistance`; measured with 2.5.1).

dtaidistance computes the accumulated cost only (sqrt of D(n, n)); mfm's kernels also carry the
path lengths and their tie-break (the normalised score). Each pair's D(n, n) is checked to agree.
"""
import math
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
from dtaidistance import dtw_ndim


def read_pairs(path):
    pairs = []
    with open(path) as f:
        lines = f.read().split("\n")
    i = 0
    while i < len(lines) and lines[i].strip():
        n, band, total = lines[i].split()
        n, band, total = int(n), int(band), float(total)
        a = np.array([[float(x) for x in lines[i + 1 + k].split()] for k in range(n)], dtype=np.double)
        b = np.array([[float(x) for x in lines[i + 1 + n + k].split()] for k in range(n)], dtype=np.double)
        pairs.append((a, b, band, total))
        i += 1 + 2 * n
    return pairs


def cells(n, band):
    return sum(min(n, i + band) - max(1, i - band) + 1 for i in range(1, n + 1))


def main():
    if len(sys.argv) < 3:
        sys.exit("usage: dtw_dtaidistance.py BENCH_REPLAY DUMP.json...")
    bench, dumps = sys.argv[1], sys.argv[2:]
    with tempfile.NamedTemporaryFile(suffix=".txt") as tmp:
        subprocess.run([bench, "--write-pairs", tmp.name] + dumps, check=True)
        pairs = read_pairs(tmp.name)
    # Groups of pairs with one observed sequence and one band: one C call each.
    groups = []
    for a, b, band, total in pairs:
        if groups and groups[-1][0] is not None and np.array_equal(groups[-1][0], a) and groups[-1][1] == band:
            groups[-1][2].append((b, total))
        else:
            groups.append((a, band, [(b, total)]))
    n_cells = sum(cells(len(a), band) for a, b, band, _ in pairs)
    worst = 0.0
    for a, band, bs in groups:  # the same cells give the same accumulated cost
        series = [a] + [b for b, _ in bs]
        d = dtw_ndim.distance_matrix_fast(series, window=band + 1, block=((0, 1), (1, len(series))), compact=True,
                                          parallel=False)
        for dist, (_, total) in zip(d, bs):
            worst = max(worst, abs(dist * dist - total) / max(total, 1e-300))
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for a, band, bs in groups:
            series = [a] + [b for b, _ in bs]
            dtw_ndim.distance_matrix_fast(series, window=band + 1, block=((0, 1), (1, len(series))), compact=True,
                                          parallel=False)
        best = min(best, time.perf_counter() - t0)
    out = subprocess.run([bench, "--no-check", "--benchmark_filter=BM_DtwPairs", "--benchmark_repetitions=5",
                          "--benchmark_report_aggregates_only=true"] + dumps, check=True, capture_output=True,
                         text=True).stdout
    ours = {}
    for line in out.splitlines():
        m = re.match(r"BM_DtwPairs/kernel:(\d)/real_time_median.*s_per_cell=([0-9.]+)(ns|us)", line)
        if m:
            ours[int(m.group(1))] = float(m.group(2)) * (1000.0 if m.group(3) == "us" else 1.0)
    dtai = best / n_cells * 1e9
    print(f"{len(pairs)} pairs in {len(groups)} searches, {n_cells / len(pairs):.0f} cells per pair; "
          f"D(n, n) of dtaidistance and mfm agree to {worst:.1e} relative")
    print(f"dtaidistance {dtw_ndim.__name__} distance_matrix_fast (C, best of 5): {dtai:.2f} ns per cell")
    for k, name in ((0, "mfm dtw_full (one pair at a time)"), (2, "mfm dtw_lanes (8 pairs at once)")):
        if k in ours:
            print(f"{name}: {ours[k]:.2f} ns per cell, {dtai / ours[k]:.2f}x dtaidistance")


if __name__ == "__main__":
    main()
