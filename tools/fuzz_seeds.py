#!/usr/bin/env python3
"""Seed corpora for the libFuzzer targets in fuzz/ (./build.sh fuzz), written under OUT/<target>/:

  tools/fuzz_seeds.py OUT [DATA_DIR]

getsensordata: the first 300 lines of three IPIN 2023 logs of DATA_DIR (../shared/data by default;
without it a short synthetic log); recording: a small synthetic recording as a bundle of files
("#FILE <name>" lines, fuzz/fuzz_recording.cpp), and the same with a Wi-Fi stream and landmarks;
map: a small synthetic map of every layer kind and the Wi-Fi block; locator: a synthetic phone
stream (rest, then walking and turning) as the target's 10-byte records. Nothing here is
committed: the corpora are made in the build tree.
"""
import gzip
import json
import math
import os
import struct
import sys


def write(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def getsensordata_seeds(out, data_dir):
    logs = os.path.join(data_dir, "ipin2023_track3", "logs")
    names = sorted(n for n in os.listdir(logs) if n.endswith(".txt.gz"))[:3] if os.path.isdir(logs) else []
    for n in names:
        with gzip.open(os.path.join(logs, n), "rt", errors="replace") as f:
            lines = [next(f, "") for _ in range(300)]
        write(os.path.join(out, "getsensordata", n[:-7] + ".txt"), "".join(lines))
    if not names:
        rows = ["% synthetic", "ACCE;0.010;100.000;0.1;0.2;9.8;3", "GYRO;0.011;100.001;0.01;0.0;0.0;3",
                "MAGN;0.012;100.002;-2.1;-34.1;-45.4;3", "AHRS;0.013;100.003;1.0;2.0;3.0;0.1;0.2;0.3;3",
                "POSI;1.0;1;49.46115;11.11114;0;100"]
        write(os.path.join(out, "getsensordata", "synthetic.txt"), "\n".join(rows) + "\n")


def recording_bundle(with_wifi):
    n = 120
    acc = ["t_s,ax_mps2,ay_mps2,az_mps2"] + [f"{0.02 * i:.4f},{0.1 * math.sin(i):.5f},7.6,6.3" for i in range(n)]
    gyro = ["t_s,wx_radps,wy_radps,wz_radps"] + [f"{0.01 * i:.4f},0.001,-0.002,{0.05 * math.sin(0.1 * i):.5f}"
                                                 for i in range(2 * n)]
    mag = ["t_s,mx_uT,my_uT,mz_uT"] + [f"{0.02 * i + 0.001:.4f},-2.1,{-34.1 + 0.01 * i:.3f},-45.4" for i in range(n)]
    streams = {"acc": {"file": "acc.csv", "rate_hz": 50.0}, "gyro": {"file": "gyro.csv", "rate_hz": 100.0},
               "mag": {"file": "mag.csv", "rate_hz": 50.0}}
    files = {"acc.csv": acc, "gyro.csv": gyro, "mag.csv": mag}
    if with_wifi:
        files["wifi.csv"] = ["t_s,bssid,freq_MHz,rss_dBm", "0.5,20:23:00:00:00:01,2437,-60",
                             "0.5,20:23:00:00:00:15,2452,-63", "1.5,20:23:00:00:00:01,2437,-61"]
        files["landmarks.csv"] = ["t_s,x_m,y_m,floor", "0.2,-13.38,18.30,0", "2.2,-11.65,13.76,0"]
        streams["wifi"] = {"file": "wifi.csv", "rate_hz": 1.0}
        streams["landmarks"] = {"file": "landmarks.csv", "rate_hz": 0.5}
    meta = {"building": "100", "device": {"android_api": 26, "manufacturer": "samsung", "model": "SM-A520F"},
            "format": "mfm-recording", "format_version": 1,
            "frames": {"body": "android_device", "navigation": "ENU", "quaternion": "q_b_n"},
            "origin": {"height_m": 0.0, "lat_deg": 49.46115181, "lon_deg": 11.11114911},
            "provenance": {"source_format": "synthetic"}, "streams": streams}
    parts = ["#FILE meta.json\n" + json.dumps(meta, indent=1) + "\n"]
    parts += [f"#FILE {name}\n" + "\n".join(rows) + "\n" for name, rows in files.items()]
    return "".join(parts)


def map_seed():
    nx, ny = 6, 5
    bx, by, bz, count, spread = [], [], [], [], []
    for iy in range(ny):
        for ix in range(nx):
            if (ix, iy) in ((0, 0), (5, 4), (2, 3)):
                bx.append(None); by.append(None); bz.append(None); count.append(0); spread.append(None)
            elif (ix + iy) % 4 == 0:  # a filled cell: no samples
                bx.append(1.5 + ix); by.append(-30.0 + iy); bz.append(-40.25); count.append(0); spread.append(None)
            else:
                bx.append(2.0 + 0.5 * ix); by.append(-31.0 + iy); bz.append(-41.5); count.append(3 + ix); spread.append(0.4)
    return json.dumps({
        "format": "mfm-map", "format_version": 1, "frames": {"navigation": "ENU"}, "floor": 0,
        "origin": {"lat_deg": 49.46115181, "lon_deg": 11.11114911, "height_m": 0.0}, "building": "100",
        "grid": {"x0_m": -1.5, "y0_m": 0.3, "cell_m": 0.3, "nx": nx, "ny": ny},
        "creation": {"interpolation_radius_m": 1.0},
        "biases": [{"recording": "T01_r02", "bias_b_uT": [0.0, 1.5, -2.0]}],
        "provenance": {"bias": "zero", "recordings": ["T01_r02"]},
        "wifi": {"access_points": ["20:23:00:00:00:01", "20:23:00:00:00:15"],
                 "fingerprints": [{"x_m": -1.2, "y_m": 0.6, "rss_dBm": [[0, -61.0], [1, -63.0]]}]},
        "layers": {"bx_uT": bx, "by_uT": by, "bz_uT": bz, "count": count, "spread_uT": spread}}, indent=1)


def locator_seed(walk_s):
    """Records of fuzz_locator.cpp: kind, dt [0.1 ms] int16, v int16 x 3 (scaled), flags."""
    out = bytearray([0])  # first byte: double
    scales = (256.0, 4096.0, 128.0)
    base = ((0.0, 0.0, 9.81), (0.0, 0.0, 0.0), (5.0, 20.0, -40.0))
    t_prev = 0.0
    t = 0.0
    while t < walk_s:
        walking = t > 10.0
        for kind in (1, 0, 2) if int(t * 100) % 2 == 0 else (1,):
            if kind == 0:
                v = (0.3 * math.sin(11.3 * t), 0.3 * math.cos(11.3 * t), 9.81 + (1.5 * math.sin(11.3 * t) if walking else 0))
            elif kind == 1:
                v = (0.0, 0.0, 0.15 if walking else 0.0)
            else:
                a = 0.15 * t if walking else 0.0
                v = (5 + 20 * math.sin(a), 20 * math.cos(a), -40.0)
            dt = int(round((t - t_prev) * 1e4))
            t_prev += dt / 1e4
            q = [max(-32768, min(32767, int(round((v[c] - base[kind][c]) * scales[kind])))) for c in range(3)]
            out += struct.pack("<Bh3hB", kind, dt, *q, 0)
        t += 0.01
    return bytes(out)


def main():
    if len(sys.argv) < 2:
        print(__doc__)
        sys.exit(2)
    out = sys.argv[1]
    here = os.path.dirname(os.path.abspath(__file__))
    data_dir = sys.argv[2] if len(sys.argv) > 2 else os.path.join(here, "..", "..", "shared", "data")
    getsensordata_seeds(out, data_dir)
    write(os.path.join(out, "recording", "plain.bundle"), recording_bundle(False))
    write(os.path.join(out, "recording", "wifi_landmarks.bundle"), recording_bundle(True))
    write(os.path.join(out, "map", "small.json"), map_seed())
    write(os.path.join(out, "locator", "walk.bin"), locator_seed(40.0))
    write(os.path.join(out, "locator", "rest.bin"), locator_seed(12.0))


if __name__ == "__main__":
    main()
