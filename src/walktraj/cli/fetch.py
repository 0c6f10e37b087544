"""``walktraj fetch [ID ...]``: fetch the manifest's walks (checksums verified)."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("fetch", help="fetch walks of the manifest into the cache (or check the mirror)")
    p.add_argument("ids", nargs="*", help="walk ids (default: all)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import datasets

    ids = args.ids or datasets.walk_ids()
    for i in ids:
        paths = datasets.fetch(i)
        print(f"{i}: " + ", ".join(f"{k}={v}" for k, v in paths.items() if v is not None))
    return 0
