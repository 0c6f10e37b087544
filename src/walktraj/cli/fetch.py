"""``walktraj fetch [ID ...]``: fetch the manifest's walks (checksums verified)."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser("fetch", help="fetch walks of the manifest into the cache (or check the mirror)")
    p.add_argument("ids", nargs="*", help="walk ids (default: all)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import datasets

    # The manifest is read first: a damaged data/local.toml is one error about that file, not a
    # failure of each walk asked for.
    known = datasets.walk_ids()
    ids = args.ids or known
    failed = []
    for i in ids:
        # One walk that cannot be had (a moved local file, no network) must not stop the others.
        try:
            paths = datasets.fetch(i)
        except datasets.DataError as e:
            print(f"{i}: error: {e}", file=sys.stderr)
            failed.append(i)
            continue
        print(f"{i}: " + ", ".join(f"{k}={v}" for k, v in paths.items() if v is not None))
    if failed:
        print(f"{len(ids) - len(failed)} of {len(ids)} walks fetched; failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0
