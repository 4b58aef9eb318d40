#!/usr/bin/env python3
"""Convergence of located walks at their landmarks (3/6's Measured 3-5); a simulated walk (no
landmarks.csv) is scored at its truth once a second.

For each walk (a recording folder with landmarks.csv and a track CSV from mfm_locate), the track is
interpolated at the landmarks' times. The walk has converged at the first landmark from which on
every landmark is within --radius (3 m); the distance to it is the path along the landmarks from
the first one (straight lines between landmarks: at most the walked distance). Reported per walk:
RMS over all landmarks, the distance to convergence, the RMS from convergence on, and the bank's
own claim (the track's `converged` column): where it first said converged, and whether it was
wrong there (the landmark at or after that time more than --radius off).

  tools/convergence.py [--radius 3] [--within 30] REC TRAJ [REC TRAJ ...]
  tools/convergence.py --folds REG/ipin REG/folds/NAME   # the 36 walks of tools/locate_folds.sh
"""
import argparse
import bisect
import csv
import math
import os
import sys


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def walk(rec, traj, radius):
    if os.path.exists(os.path.join(rec, "landmarks.csv")):
        lm = read_rows(os.path.join(rec, "landmarks.csv"))
    else:  # a simulated walk: its truth once a second
        lm, last = [], None
        for r in read_rows(os.path.join(rec, "truth.csv")):
            if last is None or float(r["t_s"]) >= last + 1.0:
                last = float(r["t_s"])
                lm.append(r)
    tr = read_rows(traj)
    ts = [float(r["t_s"]) for r in tr]
    pts = []  # (t, error, path length from the first landmark, claimed converged at the epoch)
    path = 0.0
    prev = None
    for r in lm:
        t, x, y = float(r["t_s"]), float(r["x_m"]), float(r["y_m"])
        if prev is not None:
            path += math.hypot(x - prev[0], y - prev[1])
        prev = (x, y)
        i = bisect.bisect_left(ts, t)
        if i <= 0 or i >= len(ts):
            continue
        a, b = tr[i - 1], tr[i]
        w = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        px = float(a["x_m"]) * (1 - w) + float(b["x_m"]) * w
        py = float(a["y_m"]) * (1 - w) + float(b["y_m"]) * w
        pts.append((t, math.hypot(px - x, py - y), path))
    if not pts:
        raise SystemExit(f"{traj}: no landmark of {rec} within the track")
    rms = math.sqrt(sum(e * e for _, e, _ in pts) / len(pts))
    conv = None
    for k in range(len(pts)):
        if all(e <= radius for _, e, _ in pts[k:]):
            conv = k
            break
    after = pts[conv:] if conv is not None else []
    claim_t = None
    if tr and "converged" in tr[0]:
        for r in tr:
            if r["converged"] == "1":
                claim_t = float(r["t_s"])
                break
    claim_wrong = None
    if claim_t is not None:
        later = [p for p in pts if p[0] >= claim_t]
        claim_wrong = bool(later) and later[0][1] > radius
        claim_err = later[0][1] if later else float("nan")
    return {
        "rms": rms,
        "n": len(pts),
        "conv_m": pts[conv][2] if conv is not None else None,
        "after": after,
        "claim_t": claim_t,
        "claim_wrong": claim_wrong,
        "claim_err": claim_err if claim_t is not None else None,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--radius", type=float, default=3.0, help="converged: within this of every later landmark [m]")
    ap.add_argument("--within", type=float, action="append", help="report the share converged within this [m]")
    ap.add_argument("--folds", nargs=2, metavar=("IPIN", "FOLD_DIR"), help="the 36 walks of tools/locate_folds.sh")
    ap.add_argument("pairs", nargs="*", help="REC TRAJ ...")
    a = ap.parse_args()
    pairs = []
    if a.folds:
        for t in ["01", "02", "03", "04", "05", "21", "22", "23", "24", "25", "26", "27"]:
            for rep in ["01", "02", "03"]:
                name = f"T{t}_r{rep}"
                pairs.append((name, os.path.join(a.folds[0], name), os.path.join(a.folds[1], name + ".csv")))
    if len(a.pairs) % 2:
        ap.error("give REC TRAJ pairs")
    for i in range(0, len(a.pairs), 2):
        pairs.append((os.path.basename(a.pairs[i].rstrip("/")), a.pairs[i], a.pairs[i + 1]))
    within = a.within or [30.0, 60.0]
    print(f"{'walk':10} {'n':>3} {'rms_m':>7} {'conv_after_m':>12} {'rms_after_m':>11} {'claimed_s':>9} {'claim':>6}")
    res = []
    for name, rec, traj in pairs:
        r = walk(rec, traj, a.radius)
        r["name"] = name
        res.append(r)
        ra = math.sqrt(sum(e * e for _, e, _ in r["after"]) / len(r["after"])) if r["after"] else float("nan")
        cm = f"{r['conv_m']:.1f}" if r["conv_m"] is not None else "never"
        ct = f"{r['claim_t']:.1f}" if r["claim_t"] is not None else "-"
        cw = "-" if r["claim_wrong"] is None else ("WRONG" if r["claim_wrong"] else "ok")
        print(f"{name:10} {r['n']:3d} {r['rms']:7.3f} {cm:>12} {ra:11.3f} {ct:>9} {cw:>6}")
    n = len(res)
    all_e = [e for r in res for _, e, _ in r["after"]]
    pooled = math.sqrt(sum(r["rms"] ** 2 * r["n"] for r in res) / max(1, sum(r["n"] for r in res)))
    print(f"walks {n}; pooled RMS {pooled:.3f} m")
    for w in within:
        k = sum(1 for r in res if r["conv_m"] is not None and r["conv_m"] <= w)
        print(f"converged within {w:g} m: {k}/{n} ({100.0 * k / n:.0f} %)")
    dists = sorted(r["conv_m"] for r in res if r["conv_m"] is not None)
    if dists:
        q = lambda f: dists[min(len(dists) - 1, int(f * len(dists)))]
        print(f"distance to convergence of the {len(dists)} converged: median {q(0.5):.1f} m, 75 % {q(0.75):.1f} m, "
              f"max {dists[-1]:.1f} m; never: {n - len(dists)}")
    if all_e:
        print(f"pooled RMS after convergence: {math.sqrt(sum(e * e for e in all_e) / len(all_e)):.3f} m ({len(all_e)} landmarks)")
    wrong = [r for r in res if r["claim_wrong"]]
    print(f"claimed convergence wrong: {len(wrong)}" + "".join(
        f"; {r['name']} at {r['claim_t']:.1f} s ({r['claim_err']:.1f} m off)" for r in wrong))



if __name__ == "__main__":
    sys.exit(main())
