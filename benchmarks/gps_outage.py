"""GPS outages: error at the end of 30, 60 and 120 s outages for gyro dead reckoning, the thesis'
fusion (final run and own sensors) and the EKF.

Real walks with good GPS are scored against the withheld fix; synthetic walks (``walktraj.simulate``)
against the true position. Outages start every 10 s along each walk (``fusion.outage_windows``).
Against a withheld fix the EKF is scored twice: on the fix it predicts (its position plus its
estimate of the fix's correlated error) and on its position, as the thesis fusion is.

Target (Chapter 5, ``fusion.OUTAGE_RATIO_TARGET``): EKF median error at the end of 60 s outages at
most half that of the thesis fusion (its final run, the one the thesis shows).

Run: ``WALKTRAJ_DATA_MIRROR=../shared/data .venv/bin/python benchmarks/gps_outage.py [--sims N]``
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import pandas as pd

from walktraj import datasets, fusion, simulate

TARGET_RATIO = fusion.OUTAGE_RATIO_TARGET


def real_walks() -> tuple[pd.DataFrame, list[str]]:
    frames, skipped = [], []
    for wid in datasets.walk_ids():
        w = datasets.load(wid)
        if w.gyro is None or not fusion.good_gps(w):
            skipped.append(wid)
            continue
        src = fusion.prepare(w, datasets.load(wid, "gyro_calibration"), datasets.load(wid, "compass_calibration"))
        frames.append(fusion.outage_evaluation(src, walk_id=wid))
    return (pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()), skipped


def synthetic_walks(n: int, duration_s: float) -> pd.DataFrame:
    frames = []
    for cfg in simulate.suite(n=n, duration_s=duration_s):
        sim = simulate.simulate_walk(cfg)
        src = fusion.prepare(sim.walk(), simulate.simulate_calibration(cfg, "gyro_calibration").walk(),
                             simulate.simulate_calibration(cfg, "compass_calibration").walk())
        te, tn = src.plane.to_enu(sim.truth.lat, sim.truth.lon)
        truth = lambda t, te=te, tn=tn, tt=sim.truth.t: (np.interp(t, tt, te), np.interp(t, tt, tn))  # noqa: E731
        frames.append(fusion.outage_evaluation(src, walk_id=cfg.name, truth=truth))
    return pd.concat(frames, ignore_index=True)


def verdict(df: pd.DataFrame, name: str, ekf_label: str = "EKF") -> dict:
    med = df[df.duration_s == 60].groupby("method").error_m.median()
    ekf, th = float(med[ekf_label]), float(med[fusion.THESIS_FINAL.label])
    ratio = ekf / th
    ok = ratio <= TARGET_RATIO
    print(f"{name}: 60 s median {ekf_label} {ekf:.2f} m, thesis final run {th:.2f} m, ratio {ratio:.2f} "
          f"(target <= {TARGET_RATIO}): {'PASS' if ok else 'FAIL'}")
    return {"set": name, "ekf_scored_on": ekf_label, "ekf_60s_median_m": ekf, "thesis_60s_median_m": th,
            "ratio": ratio, "pass": ok}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sims", type=int, default=fusion.OUTAGE_SIM_WALKS,
                    help=f"number of synthetic walks (default {fusion.OUTAGE_SIM_WALKS}, as chapter 5)")
    ap.add_argument("--sim-duration", type=float, default=fusion.OUTAGE_SIM_WALK_S,
                    help=f"walking time of each (s; default {fusion.OUTAGE_SIM_WALK_S:g}, as chapter 5)")
    args = ap.parse_args()
    pd.set_option("display.width", 200)
    out = []
    t0 = time.perf_counter()
    real, skipped = real_walks()
    print(f"real walks with good GPS: {sorted(real.walk.unique()) if len(real) else 'none'}; "
          f"skipped (no gyro or no good GPS): {', '.join(skipped)}  [{time.perf_counter() - t0:.1f} s]")
    if len(real):
        print(fusion.outage_table(real).round(2).to_string())
        out.append(verdict(real, "real walks vs withheld fix"))
        out.append(verdict(real, "real walks vs withheld fix", fusion.EKF_POSITION))
    t0 = time.perf_counter()
    sims = synthetic_walks(args.sims, args.sim_duration)
    print(f"\nsynthetic walks: {', '.join(sims.walk.unique())}  [{time.perf_counter() - t0:.1f} s]")
    print(fusion.outage_table(sims).round(2).to_string())
    out.append(verdict(sims, "synthetic walks vs truth"))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
