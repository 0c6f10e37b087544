"""Step-count errors of the thesis' detector and ours on every walk with an independent count.

Run: ``WALKTRAJ_DATA_MIRROR=../shared/data .venv/bin/python benchmarks/step_count.py``.
Targets (issue 5): within 2 % of the foot-pad / stated truth on every ground-truth log; closer to
the phone's pedometer than the thesis' detector on the others. Prints one line per walk and a
PASS/FAIL per target; exits 1 when a target is missed.
"""
from __future__ import annotations

import sys

import numpy as np
from scipy.spatial.transform import Rotation

from walktraj import datasets, simulate, steps

TRUTH_TOLERANCE_PCT = 2.0
#: Rates (Hz) the ground-truth walks are resampled to: the range phones and apps log at.
RATES_HZ = (15.0, 17.2, 25.0, 50.0, 100.0, 200.0, 400.0)
#: An arbitrary grip: rotation by 30, -50 and 120 degrees about x, y, z (scipy "xyz" Euler angles).
ROT_TILTED = Rotation.from_euler("xyz", [30, -50, 120], degrees=True).as_matrix()
#: The phone upright: 90 degrees about x, (x, y, z) -> (x, -z, y).
ROT_UPRIGHT = Rotation.from_euler("x", 90, degrees=True).as_matrix()


def main() -> int:
    ok = True
    print(f"{'walk':<24}{'rate Hz':>8}  {'reference':<10}{'ref':>6}{'thesis':>8}{'err %':>8}{'ours':>7}{'err %':>8}  target")
    for wid in datasets.walk_ids():
        walk = datasets.load(wid)
        row = steps.summary_row(walk, datasets.entry(wid).truth, wid)
        if row["reference"] == "none":
            print(f"{wid:<24}{row['rate_hz']:>8.1f}  {'none':<10}{'-':>6}{row['thesis_steps']:>8}{'-':>8}{row['our_steps']:>7}{'-':>8}  (no reference)")
            continue
        te, oe = row["thesis_error_pct"], row["our_error_pct"]
        if row["reference"] == "pedometer":
            passed = abs(oe) < abs(te)
            target = f"closer to pedometer than thesis: {'PASS' if passed else 'FAIL'}"
        else:
            passed = abs(oe) <= TRUTH_TOLERANCE_PCT
            target = f"|err| <= {TRUTH_TOLERANCE_PCT:g} %: {'PASS' if passed else 'FAIL'}"
        ok &= passed
        print(f"{wid:<24}{row['rate_hz']:>8.1f}  {row['reference']:<10}{row['reference_steps']:>6}"
              f"{row['thesis_steps']:>8}{te:>8.2f}{row['our_steps']:>7}{oe:>8.2f}  {target}")
        if walk.reference_steps is not None:
            for method in ("thesis", "default"):
                r = steps.detect_steps(walk, method)
                hits, miss, extra, off = steps.match_steps(r.times_s, walk.reference_steps.t)
                med = f"{1000 * float(np.median(off)):.0f} ms" if len(off) else "-"
                print(f"{'':<24}  per step ({method}): {hits} matched within 0.25 s, {miss} missed, "
                      f"{extra} extra; median offset {med}")
    print("\nthe ground-truth walks resampled to phone rates (anti-aliased) and turned into other device frames:")
    print(f"{'walk':<24}{'variant':<28}{'ref':>6}{'thesis':>8}{'err %':>8}{'ours':>7}{'err %':>8}  target")
    for wid in datasets.walk_ids():
        walk = datasets.load(wid)
        ref = steps.reference_count(walk, datasets.entry(wid).truth)
        if ref is None or not ref.is_truth:
            continue
        variants = {f"{r:g} Hz": steps.resample_walk(walk, r) for r in RATES_HZ if r <= walk.accel.rate_hz * 1.01}
        variants["17.2 Hz, upright"] = steps.resample_walk(walk, 17.2, ROT_UPRIGHT)
        variants["17.2 Hz, tilted"] = steps.resample_walk(walk, 17.2, ROT_TILTED)
        for name, v in variants.items():
            nt, nd = steps.detect_steps(v, "thesis").count, steps.detect_steps(v).count
            te, oe = 100 * (nt - ref.count) / ref.count, 100 * (nd - ref.count) / ref.count
            passed = abs(oe) <= TRUTH_TOLERANCE_PCT
            ok &= passed
            print(f"{wid:<24}{name:<28}{ref.count:>6}{nt:>8}{te:>8.2f}{nd:>7}{oe:>8.2f}  "
                  f"|err| <= {TRUTH_TOLERANCE_PCT:g} %: {'PASS' if passed else 'FAIL'}")
    print("\nsimulated walks (walktraj.simulate: phone level in the hand, the thesis' grip; turns and pauses;"
          " exact step times):")
    print(f"{'config':<24}{'rate Hz':>8}{'true':>7}{'thesis':>8}{'err %':>8}{'ours':>7}{'err %':>8}  per step (ours)")
    for k, cfg in enumerate(simulate.suite(6)):
        sim = simulate.simulate_walk(cfg)
        walk, truth = sim.walk(), simulate.truth_of(sim)
        n = truth.step_count
        rt, rd = steps.detect_steps(walk, "thesis"), steps.detect_steps(walk)
        hits, miss, extra, _ = steps.match_steps(rd.times_s, truth.step_times)
        print(f"{'suite(6)[' + str(k) + ']':<24}{walk.accel.rate_hz:>8.1f}{n:>7}{rt.count:>8}{100 * (rt.count - n) / n:>8.2f}"
              f"{rd.count:>7}{100 * (rd.count - n) / n:>8.2f}  {hits} matched, {miss} missed, {extra} extra")
    print("all targets met" if ok else "SOME TARGETS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
