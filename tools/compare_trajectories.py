#!/usr/bin/env python3
"""Compares two folders written by tools/regress_trajectories.sh (before / after a change).

For every trajectory of BEFORE (traj/MODE/NAME.csv) the same file of AFTER must exist with the same
epochs (t_s); prints per mode the number of walks, how many are byte-identical (trajectory and
match log), the largest horizontal position difference and the walk where it occurs, and lists
every walk above the tolerance. Match logs (NAME.matches.csv)
are compared on their decisions. Exit 1 if any walk differs by more than --tol metres or a file is
missing.

    tools/compare_trajectories.py BEFORE AFTER [--tol 0.01]
"""
import argparse
import csv
import math
import pathlib
import sys


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--tol", type=float, default=0.01)
    a = ap.parse_args()
    before, after = pathlib.Path(a.before) / "traj", pathlib.Path(a.after) / "traj"
    bad = 0
    for mode_dir in sorted(p for p in before.iterdir() if p.is_dir()):
        worst, worst_name, n, over, identical = 0.0, "", 0, [], 0
        for f in sorted(mode_dir.glob("*.csv")):
            if f.name.endswith(".matches.csv"):
                continue
            g = after / mode_dir.name / f.name
            if not g.exists():
                print(f"{mode_dir.name}/{f.name}: missing in {a.after}")
                bad += 1
                continue
            rb, ra = read(f), read(g)
            if len(rb) != len(ra) or any(x["t_s"] != y["t_s"] for x, y in zip(rb, ra)):
                print(f"{mode_dir.name}/{f.name}: epochs differ ({len(rb)} vs {len(ra)} rows)")
                bad += 1
                continue
            mb, ma = f.with_suffix(".matches.csv"), g.with_suffix(".matches.csv")
            same = f.read_bytes() == g.read_bytes() and (not mb.exists() or (ma.exists() and mb.read_bytes() == ma.read_bytes()))
            identical += same
            d = max((math.hypot(float(x["x_m"]) - float(y["x_m"]), float(x["y_m"]) - float(y["y_m"]))
                     for x, y in zip(rb, ra)), default=0.0)
            n += 1
            if d > worst:
                worst, worst_name = d, f.stem
            if d > a.tol:
                over.append((f.stem, d))
            if mb.exists():
                db = [(r["t_s"], r["status"], r["decision"]) for r in read(mb)]
                da = [(r["t_s"], r["status"], r["decision"]) for r in read(ma)] if ma.exists() else []
                if db != da:
                    over.append((f.stem + " (match log decisions)", d))
        print(f"{mode_dir.name:9s} {n:3d} walks ({identical} byte-identical, match log included)  "
              f"max position difference {worst:.3e} m ({worst_name})")
        for name, d in over:
            print(f"    above {a.tol} m or decisions differ: {name}: {d:.4f} m")
        bad += len(over)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
