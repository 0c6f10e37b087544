"""``walktraj info LOG [--json]``: what a log holds (any format :func:`walktraj.load` reads).

Prints the format, device, clock, each stream's count, rate, start, duration and gaps, the step
counts a log carries, every repair the reader made, and, for one file of a per-sensor export, that
the whole export was read (``read as:``). A log that cannot be read exits with
status 2 and one line naming the file, line or column (``walktraj.cli.main`` turns
:class:`walktraj.ingest.LogFormatError` into that).
"""
from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("info", help="summarise a log: streams, rates, durations, gaps, repairs")
    p.add_argument("log", help="log file, zip or folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..ingest import load

    walk = load(args.log)
    s = walk.summary()
    if args.json:
        print(json.dumps(s))
        return 0
    print(f"{s['source']}\n  format {s['format']} ({' '.join(x for x in (s['app'], s['app_version']) if x) or '?'}), device {s['device'] or '?'}, "
          f"platform {s['platform'] or '?'}")
    if s["read_as"]:
        print(f"  read as: {s['read_as']}")
    print(f"  start {s['start_utc'] or 'unknown (no absolute clock)'}, duration {s['duration_s']:.1f} s")
    if s["clock"]:
        print(f"  clock: {s['clock']}")
    # median rate: 1 / the median interval; mean rate: samples per second over the stream
    print(f"  {'stream':<16}{'count':>8}{'median Hz':>11}{'mean Hz':>9}{'start s':>10}{'duration s':>12}  gaps")
    for name, st in s["streams"].items():
        rate = f"{st['rate_hz']:.2f}" if st["rate_hz"] is not None else "-"
        mean = f"{st['mean_rate_hz']:.2f}" if st.get("mean_rate_hz") is not None else "-"
        gaps = st["gaps"]
        shown = ", ".join(f"{a:.1f}-{b:.1f} s" for a, b in gaps[:3]) + (" ..." if len(gaps) > 3 else "")
        print(f"  {name:<16}{st['count']:>8}{rate:>11}{mean:>9}{st['start_s']:>10.2f}{st['duration_s']:>12.1f}  "
              f"{len(gaps)}{' (' + shown + ')' if gaps else ''}")
    if walk.pedometer is not None:
        print(f"  pedometer count: {walk.pedometer.count} steps")
    if walk.reference_steps is not None:
        print(f"  reference steps: {walk.reference_steps.count} ({walk.reference_steps.source})")
    if s["repairs"]:
        print("  repairs:")
        for r in walk.repairs:
            print(f"    {r}")
    else:
        print("  repairs: none")
    return 0
