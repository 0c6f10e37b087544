"""Heading accuracy per walk: our compass heading, the thesis' and the raw formula against the
phone's own magnetic heading (median and 95th percentile absolute difference, degrees).

Target (issue 4): on the thesis walk, median at most 2 degrees with no fitted constant.

Run: ``WALKTRAJ_DATA_MIRROR=../shared/data .venv/bin/python benchmarks/heading_accuracy.py``
"""
from __future__ import annotations

import time

import pandas as pd

from walktraj import datasets
from walktraj.magnetometer import heading_differences
from walktraj.plots.magnetometer import difference_table

TARGET_MEDIAN_DEG = 2.0


def main() -> None:
    rows, skipped = [], []
    t0 = time.perf_counter()
    for wid in datasets.walk_ids():
        walk = datasets.load(wid)
        if walk.mag is None:
            skipped.append(f"{wid}: no magnetometer")
            continue
        cal = datasets.load(wid, "compass_calibration") if datasets.entry(wid).has("compass_calibration") else None
        rows += heading_differences(walk, cal, wid)
        if walk.heading is None:
            skipped.append(f"{wid}: no phone heading to compare with (calibration and declination only)")
    elapsed = time.perf_counter() - t0
    pd.set_option("display.width", 200)
    print(difference_table(rows).to_string())
    print()
    for r in rows:
        if r["method"] == "default":
            print(f"{r['walk']}: calibration {r['calibration']}: {r['reason']}")
    print()
    for s in skipped:
        print("note:", s)
    ours = next(r for r in rows if r["walk"] == "thesis-2015" and r["method"] == "default")
    ok = ours["median_abs_diff_deg"] <= TARGET_MEDIAN_DEG
    print(f"\nthesis walk, ours: median {ours['median_abs_diff_deg']:.2f} deg, 95th percentile "
          f"{ours['p95_abs_diff_deg']:.2f} deg (target median <= {TARGET_MEDIAN_DEG}: {'met' if ok else 'NOT met'})")
    print(f"all walks, all methods: {elapsed:.2f} s")


if __name__ == "__main__":
    main()
