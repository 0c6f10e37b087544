#!/usr/bin/env python3
"""Load time of every real log of the offline mirror, per reader (best of ``--repeat``).

    WALKTRAJ_DATA_MIRROR=../shared/data .venv/bin/python benchmarks/ingest_load.py

Target: the SensorLog v5 zip (11.6k rows x 82 columns) in about 0.15 s, every reader vectorised
(time grows with rows, no per-row Python). Prints one line per log and a JSON object last.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import walktraj

LOGS = ["thesis-2015/2015-05-21_13-11-03.csv", "thesis-2015/2015-05-21_13-10-33.csv",
        "thesis-2015/2015-05-21_13-10-50.csv", "thesis-2015/SensorSendFile_SampleDataQt.txt",
        "sensorlog-v5-iphone/SensorLogFiles_my_iOS_device_250311_14-55-58.zip",
        "sensorlogger-iphone13/SensorLogger-2025-04-28_22-04-35.zip", "phyphox-android-loop",
        "oxford-stepcounter/validation/user1_hand_1506421989895.csv",
        "oxford-stepcounter/optimisation/Pixel_Jamie_Hard_InHand_1"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    root = Path(os.environ.get("WALKTRAJ_DATA_MIRROR", Path(__file__).resolve().parents[2] / "shared" / "data"))
    out = {}
    for rel in LOGS:
        p = root / rel
        best, w = float("inf"), None
        for _ in range(args.repeat):
            t = time.perf_counter()
            w = walktraj.load(p)
            best = min(best, time.perf_counter() - t)
        rows = sum(len(s) for s in w.streams().values())
        out[rel] = {"format": w.meta.format, "load_s": round(best, 4), "samples": rows,
                    "us_per_sample": round(1e6 * best / rows, 2)}
        print(f"{rel:<72} {w.meta.format:<15} {best:8.3f} s  {rows:>7} samples  {1e6 * best / rows:6.2f} µs/sample")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
