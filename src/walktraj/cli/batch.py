"""``walktraj batch DIR --out DIR [--jobs N]``: every log in a folder, in parallel, with a report."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from . import UserError
from ._options import add_processing_options


def register(sub) -> None:
    p = sub.add_parser("batch", help="process every log in a folder (recursively) in parallel, with a report")
    p.add_argument("folder", type=Path, help="folder to search: files, zips and per-sensor folders")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder: one sub-folder per log, plus batch.csv and batch.json")
    p.add_argument("--jobs", type=int, default=0, metavar="N", help="worker processes (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_processing_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from ..pipeline import (batch_options, find_logs, not_a_log, process_many, result_dict, results_table,
                            short_error)
    from ._options import options_from

    if not args.folder.is_dir():
        raise UserError(f"{args.folder}: not a folder")
    if args.jobs < 0:
        raise UserError("--jobs must be >= 0 (0: all cores)")
    if args.out.exists() and not args.out.is_dir():
        raise UserError(f"--out {args.out}: a file of that name exists; give a folder")
    logs = find_logs(args.folder)
    if not logs:
        raise UserError(f"{args.folder}: no log found (looked for .csv, .txt, .tsv, .zip and per-sensor folders)")
    args.out.mkdir(parents=True, exist_ok=True)
    base = options_from(args, args.out)
    opts = batch_options(logs, args.folder, args.out, replace(base, title=None))
    jobs = args.jobs or os.cpu_count() or 1
    print(f"walktraj batch: {len(logs)} logs under {args.folder}, {min(jobs, len(logs))} worker(s)", flush=True)
    results = process_many(logs, opts, jobs=jobs, progress=not args.no_progress)
    print(results_table(results))
    # a file of no log format at all (notes.txt beside the logs) is listed, not a failure
    skipped = [r for r in results if not_a_log(r)]
    failed = [r for r in results if not r.ok and not not_a_log(r)]
    with open(args.out / "batch.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["walk_id", "ok", "source", "steps", "track_m", "elapsed_s", "error", "notes"])
        for r in results:
            tr = r.summary.get("track", {})
            dist = tr.get("distance_m", "")
            # the thesis method's track takes no step length: said where a --step-length was given
            said = [tr["step_length_note"]] if tr.get("step_length_note") else []
            w.writerow([r.walk_id, r.ok, r.source, r.summary.get("steps", {}).get("count", ""),
                        round(dist, 2) if isinstance(dist, float) else dist, round(r.elapsed_s, 2), r.error,
                        "; ".join([*r.notes, *said])])
    (args.out / "batch.json").write_text(json.dumps([result_dict(r) for r in results], indent=1))
    ok = len(results) - len(failed) - len(skipped)
    print(f"{ok} of {len(results) - len(skipped)} logs processed, {len(failed)} failed"
          f"{f', {len(skipped)} file{_s(len(skipped))} of no known log format skipped' if skipped else ''}; "
          f"report: {args.out / 'batch.csv'}")
    for r in failed:
        print(f"  FAILED {r.source}: {short_error(r)}")
    # Bad files are reported, not fatal: the exit status says whether any failed (1) or none (0).
    return 1 if failed else 0


def _s(n: int) -> str:
    return "" if n == 1 else "s"
