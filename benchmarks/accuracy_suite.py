"""The accuracy targets on a larger synthetic suite than the book's dozen walks.

Chapter 6 judges our method's targets (step count, distance, track ratio, end of a 60 s outage) on
12 walks, and the bootstrap interval of a median of 12 walks is wide: on the track ratio it
spans the 0.6 target. This script draws more walks of the same design (``simulate.suite``:
places, rates, walkers, hands and GPS from the same ranges), scores each as the chapter does
(``accuracy.evaluate_synthetic``) and prints the targets table with each median's bootstrap
interval (``accuracy.median_interval``), the pooled track ratio and the GPS floor.

Run::

    .venv/bin/python benchmarks/accuracy_suite.py                       # 96 walks of 100 s
    .venv/bin/python benchmarks/accuracy_suite.py --walks 48 --full-route
    .venv/bin/python benchmarks/accuracy_suite.py --save benchmarks/results/accuracy_suite.json

The last line of the output is one JSON object (the figures, the suite's design, the commit);
``--save PATH`` also writes it to PATH (chapter 6 glues the saved figures).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from walktraj import accuracy, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from throughput import git_commit  # noqa: E402  (the same commit stamp as the throughput figures)


def _score(item: dict) -> list[dict]:
    """One walk: write its logs, score it, return the rows (in a worker process)."""
    cfg, folder = item["config"], item["folder"]
    it = simulate.write_suite(folder, [cfg])[0]
    rows = accuracy.evaluate_synthetic(it["log"], it["truth"], it["gyro_calibration"], it["compass_calibration"],
                                       cfg.name, config=cfg).rows
    for p in Path(folder).glob(f"{cfg.name}*"):  # the logs are large; the rows are all we keep
        p.unlink()
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--walks", type=int, default=96, help="walks in the suite (default 96; the book has 12)")
    ap.add_argument("--duration", type=float, default=100.0, help="walking time of each walk (s; default 100, as the book)")
    ap.add_argument("--full-route", action="store_true", help="the simulator's full route (~270 s) instead")
    ap.add_argument("--outage", type=float, default=60.0, help="each walk's GPS outage (s; default 60)")
    ap.add_argument("--seed", type=int, default=2015, help="the suite's seed (default 2015, the book's)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2; 1: none)")
    ap.add_argument("--save", type=Path, help="also write the JSON figures here")
    args = ap.parse_args(argv)
    if args.walks < 2:
        ap.error("--walks must be at least 2")
    started = datetime.now(timezone.utc)
    commit = git_commit()
    duration = None if args.full_route else args.duration
    configs = simulate.suite(args.walks, duration_s=duration, seed=args.seed, outage_s=args.outage)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        items = [{"config": c, "folder": folder} for c in configs]
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as ex:
                rows = [r for rs in ex.map(_score, items) for r in rs]
        else:  # in this process (also where the script is imported, not run)
            rows = [r for it in items for r in _score(it)]
    elapsed = time.perf_counter() - t0
    df = pd.DataFrame(rows)
    targets = accuracy.targets_table(df)
    metres = df[df.metric == "track RMSE"].pivot(index="walk", columns="method", values="value")
    design = f"{args.walks} walks of " + ("the full route" if args.full_route else f"{args.duration:g} s") + \
        f", {args.outage:g} s outage, seed {args.seed}"
    print(f"{design}: scored in {elapsed:.0f} s")
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(targets.drop(columns=["metric", "unit"]).round(3).to_string())
    ratio = accuracy.rmse_ratio(df)
    thesis = float(ratio[(ratio.metric == "track RMSE ratio") & (ratio.method == "thesis")].value.median())
    tr = targets.set_index("metric")

    def ours_median(metric):
        return float(df[(df.metric == metric) & (df.method == "ours")].value.median())

    out = {
        "design": design, "walks": args.walks, "duration_s": duration, "outage_s": args.outage, "seed": args.seed,
        "targets": {m: {"limit": float(r["limit"]), "median": float(r["median"]),
                        "median_95_low": float(r["median, 95 % low"]), "median_95_high": float(r["median, 95 % high"]),
                        "worst_walk": float(r["worst walk"]), "rms_over_walks": float(r["RMS over walks"]),
                        "gps_floor_rms": float(r["GPS floor (RMS over walks)"]),
                        "median_meets_it": bool(r["median meets it"])} for m, r in tr.iterrows()},
        "track_ratio_thesis_median": thesis,
        "track_ratio_pooled": accuracy.pooled_ratio(metres["ours"], metres["raw GPS"]),
        "track_ratio_floor_pooled": accuracy.pooled_ratio(metres["GPS floor"], metres["raw GPS"]),
        # the outage scored with nothing fitted on the fixes from its start on (what a phone knows then)
        "outage_end_fitted_before_median": ours_median(accuracy.OUTAGE_FITTED_BEFORE[0]),
        "outage_drift_median": ours_median("outage drift"),
        "outage_drift_fitted_before_median": ours_median(accuracy.OUTAGE_FITTED_BEFORE[1]),
        "scored_s": elapsed, "commit": commit, "started_utc": started.isoformat(timespec="seconds"),
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": "benchmarks/accuracy_suite.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    t = out["targets"]["track RMSE ratio"]
    print(f"track ratio: median {t['median']:.3f} (95 % interval {t['median_95_low']:.3f}-{t['median_95_high']:.3f}), "
          f"pooled {out['track_ratio_pooled']:.3f} (GPS floor {out['track_ratio_floor_pooled']:.3f}), "
          f"thesis median {thesis:.3f}; target <= {t['limit']:g}: {'met' if t['median_meets_it'] else 'not met'}")
    o = out["targets"]["outage end error"]
    print(f"outage end: median {o['median']:.2f} % (95 % interval {o['median_95_low']:.2f}-{o['median_95_high']:.2f}), "
          f"target <= {o['limit']:g} %: {'met' if o['median_meets_it'] else 'not met'}; "
          f"fitted on the fixes before it only {out['outage_end_fitted_before_median']:.2f} %; drift "
          f"{out['outage_drift_median']:.2f} % ({out['outage_drift_fitted_before_median']:.2f} %)")
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        args.save.write_text(json.dumps(out, indent=1) + "\n")
        print(f"saved to {args.save}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
