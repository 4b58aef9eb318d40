#!/usr/bin/env python3
"""Per walk, a fold run of tools/locate_folds.sh against reference runs, and its sigma's coverage.

    tools/fold_walks.py REG RUN [REF ...]

RUN, REF: names under REG/folds/ (their score.txt, from mfm_eval traj, gives each walk's RMS at the
landmarks). For each REF: the three walks where RUN is most worse than REF, how many are more than
0.5 m worse (3/6's Measured 1-2), and how many walks of RUN are above 3 m. Then the share of RUN's
landmarks within 2.45 sigma (the 95 % circle of a 2-D Gaussian) and within 1 sigma of the track's
`sigma_m`, each landmark compared with the epoch nearest its time.
"""
import bisect
import csv
import glob
import math
import os
import sys


def walk_rms(reg, name):
    d = {}
    for line in open(os.path.join(reg, "folds", name, "score.txt")):
        f = line.split()
        if f and f[0].startswith("T") and "_r" in f[0]:
            d[f[0]] = float(f[2])
    return d


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    reg, run, refs = sys.argv[1], sys.argv[2], sys.argv[3:]
    a = walk_rms(reg, run)
    for ref in refs:
        b = walk_rms(reg, ref)
        diffs = sorted(((a[k] - b[k], k) for k in a if k in b), reverse=True)
        worst = ", ".join(f"{k} {d:+.2f} ({a[k]:.2f} against {b[k]:.2f})" for d, k in diffs[:3])
        print(f"{run} against {ref}: most worse {worst}; more than 0.5 m worse: "
              f"{sum(1 for d, _ in diffs if d > 0.5)}; walks above 3 m: {sum(1 for v in a.values() if v > 3)}")
    n = in95 = in1 = 0
    for path in sorted(glob.glob(os.path.join(reg, "folds", run, "T*_r*.csv"))):
        walk = os.path.basename(path)[:-4]
        rows = list(csv.DictReader(open(path)))
        ts = [float(r["t_s"]) for r in rows]
        with open(os.path.join(reg, "ipin", walk, "landmarks.csv")) as f:
            marks = list(csv.reader(f))[1:]
        for m in marks:
            t, x, y = float(m[0]), float(m[1]), float(m[2])
            i = bisect.bisect_left(ts, t)
            if i >= len(ts):
                continue
            if i > 0 and abs(ts[i - 1] - t) < abs(ts[i] - t):
                i -= 1
            e = math.hypot(float(rows[i]["x_m"]) - x, float(rows[i]["y_m"]) - y)
            s = float(rows[i]["sigma_m"])
            n += 1
            in95 += e <= 2.45 * s
            in1 += e <= s
    if n:
        print(f"{run}: {n} landmarks, {100 * in95 / n:.1f} % within 2.45 sigma, {100 * in1 / n:.1f} % within 1 sigma")


if __name__ == "__main__":
    main()
