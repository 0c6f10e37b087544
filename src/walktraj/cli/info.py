"""``walktraj info LOG [--json]``: what a log holds."""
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
    print(f"{s['source']}\n  format {s['format']} ({s['app']} {s['app_version']}), device {s['device'] or '?'}, "
          f"platform {s['platform'] or '?'}")
    print(f"  start {s['start_utc'] or 'unknown (no absolute clock)'}, duration {s['duration_s']:.1f} s")
    if s["clock"]:
        print(f"  clock: {s['clock']}")
    print(f"  {'stream':<16}{'count':>8}{'rate Hz':>10}{'start s':>10}{'duration s':>12}  gaps")
    for name, st in s["streams"].items():
        rate = f"{st['rate_hz']:.2f}" if st["rate_hz"] is not None else "-"
        print(f"  {name:<16}{st['count']:>8}{rate:>10}{st['start_s']:>10.2f}{st['duration_s']:>12.1f}  {len(st['gaps'])}")
    if s["repairs"]:
        print("  repairs:")
        for r in walk.repairs:
            print(f"    {r}")
    else:
        print("  repairs: none")
    return 0
