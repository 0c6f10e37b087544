"""``walktraj remove ID``: remove a walk you added from the local manifest ``data/local.toml``."""
from __future__ import annotations

from . import UserError


def register(sub) -> None:
    p = sub.add_parser("remove", help="remove a walk you added (walktraj add) from data/local.toml; "
                                      "its files are left where they are")
    p.add_argument("walk_id", metavar="ID", help="id of the local walk")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..manifest_edit import remove_local_walk
    from ..safety import UnsafeInput

    try:
        path = remove_local_walk(args.walk_id)
    except UnsafeInput as e:
        raise UserError(str(e)) from None
    print(f"removed {args.walk_id} from {path} (its files are untouched)")
    return 0
