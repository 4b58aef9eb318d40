#!/usr/bin/env python3
"""Writes a copy of a recording with one sensor fault injected, for the fault table of wave 2's 4/6
(docs/results.md). The fault starts at --at seconds (default: the time of the recording's middle
landmark); everything else is copied unchanged.

    tools/inject_faults.py IN_REC OUT_REC FAULT [--at T]

FAULT is one of
  mag-dropout   no magnetometer samples for 10 s
  imu-gap-1     no accelerometer and gyroscope samples for 1 s
  imu-gap-5     ... for 5 s
  magnet        a magnet near the phone for 5 s: +150 uT along the phone's x at its peak (sin^2)
  bias-jump     the magnetometer's hard iron changes by (15, -10, 8) uT from then on
  stop-2min     the walker stands still for 2 minutes, phone in hand: for 120 s the accelerometer
                reads gravity (the mean of its last second, scaled to 9.81 m/s^2), the gyroscope
                zero and the magnetometer the mean of its last second, each with a small
                deterministic jitter; everything after is shifted by 120 s
Writes OUT_REC (a new directory; an existing one is an error). Plain Python, no dependencies.
"""
import argparse
import csv
import json
import math
import os
import shutil
import sys

STREAMS = ["acc.csv", "gyro.csv", "mag.csv"]


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]


def write(path, header, rows):
    with open(path, "w", newline="") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(repr(v) for v in r) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("inp")
    ap.add_argument("out")
    ap.add_argument("fault", choices=["mag-dropout", "imu-gap-1", "imu-gap-5", "magnet", "bias-jump", "stop-2min"])
    ap.add_argument("--at", type=float)
    a = ap.parse_args()
    if os.path.exists(a.out):
        sys.exit(f"{a.out}: already exists")
    at = a.at
    if at is None:
        _, lm = read(os.path.join(a.inp, "landmarks.csv"))
        at = lm[len(lm) // 2][0]
    tmp = a.out + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(a.inp, tmp)
    data = {s: read(os.path.join(tmp, s)) for s in STREAMS}

    def window(rows, t0, t1):
        return [r for r in rows if not (t0 <= r[0] < t1)]

    f = a.fault
    if f == "mag-dropout":
        h, r = data["mag.csv"]
        data["mag.csv"] = (h, window(r, at, at + 10))
    elif f.startswith("imu-gap"):
        d = float(f.split("-")[-1])
        for s in ["acc.csv", "gyro.csv"]:
            h, r = data[s]
            data[s] = (h, window(r, at, at + d))
    elif f == "magnet":
        h, r = data["mag.csv"]
        for row in r:
            if at <= row[0] < at + 5:
                row[1] += 150.0 * math.sin(math.pi * (row[0] - at) / 5) ** 2
    elif f == "bias-jump":
        h, r = data["mag.csv"]
        for row in r:
            if row[0] >= at:
                row[1] += 15.0
                row[2] -= 10.0
                row[3] += 8.0
    elif f == "stop-2min":
        stop = 120.0
        for s in STREAMS:
            h, r = data[s]
            before = [x for x in r if x[0] < at]
            after = [x for x in r if x[0] >= at]
            if not before or not after:
                sys.exit(f"{a.inp}: --at {at} is not inside the {s} stream")
            dt = (before[-1][0] - before[0][0]) / max(1, len(before) - 1)
            last = [x for x in before if x[0] >= before[-1][0] - 1.0]
            mean = [sum(x[i] for x in last) / len(last) for i in range(1, 4)]
            if s == "acc.csv":
                norm = math.sqrt(sum(v * v for v in mean))
                mean = [9.81 * v / norm for v in mean]
                amp = 0.02
            elif s == "gyro.csv":
                mean = [0.0, 0.0, 0.0]
                amp = 0.002
            else:
                amp = 0.2
            ins = []
            n = int(stop / dt)
            t_last = before[-1][0]
            for k in range(1, n + 1):
                ins.append([t_last + k * dt] + [v + amp * math.sin(0.7 * k + 2.1 * i) for i, v in enumerate(mean)])
            shifted = [[x[0] + stop + dt] + x[1:] for x in after]
            data[s] = (h, before + ins + shifted)
        for extra in ["landmarks.csv", "wifi.csv", "orientation.csv"]:
            p = os.path.join(tmp, extra)
            if not os.path.exists(p):
                continue
            with open(p, newline="") as fh:
                rows = list(csv.reader(fh))
            out = [rows[0]]
            for r in rows[1:]:
                t = float(r[0])
                if t >= at:
                    r[0] = repr(t + stop)
                out.append(r)
            with open(p, "w", newline="") as fh:
                for r in out:
                    fh.write(",".join(r) + "\n")
    for s in STREAMS:
        write(os.path.join(tmp, s), *data[s])
    meta = os.path.join(tmp, "meta.json")
    with open(meta) as fh:
        m = json.load(fh)
    m.setdefault("provenance", {})["injected_fault"] = {"fault": f, "at_s": at}
    with open(meta, "w") as fh:
        json.dump(m, fh, indent=2)
        fh.write("\n")
    os.rename(tmp, a.out)


if __name__ == "__main__":
    main()
