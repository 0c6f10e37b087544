"""Untrusted input: walk ids, output paths and text shown in pages.

A log, its file name and the title a user types end up in file names, in HTML maps and in book
pages. Everything here is what keeps a hostile one from escaping its folder or running script.
"""
from __future__ import annotations

import html
import re
from pathlib import Path

#: A walk id: 1-64 lower-case letters and digits in words joined by single dashes (``my-walk-2026``).
#: No dots or slashes, so an id is always one safe path component; no leading, trailing or doubled
#: dash, so an id is what :func:`slugify` makes of it (``a--b`` and ``abc-`` would not round-trip).
ID_PATTERN = r"^(?=.{1,64}$)[a-z0-9]+(?:-[a-z0-9]+)*$"
_ID_RE = re.compile(ID_PATTERN)


class UnsafeInput(ValueError):
    """An id or path that would leave its folder (or is not an id at all)."""


def validate_id(walk_id: str) -> str:
    """Return ``walk_id`` if it matches :data:`ID_PATTERN`, else raise :class:`UnsafeInput`."""
    if not isinstance(walk_id, str) or not _ID_RE.fullmatch(walk_id):
        shown = walk_id if isinstance(walk_id, str) else type(walk_id).__name__
        raise UnsafeInput(f"invalid walk id {shown[:80]!r}: use 1-64 lower-case letters and digits, words joined "
                          f"by single dashes, e.g. my-walk-2026")
    return walk_id


def slugify(name: str, fallback: str = "walk") -> str:
    """A valid walk id made from any text (a file name): lower-cased, other characters -> dashes."""
    s = re.sub(r"[^a-z0-9]+", "-", str(name).lower()).strip("-")[:64].strip("-")
    return s or fallback


def child_dir(root, walk_id: str) -> Path:
    """``root / walk_id`` after checking the id and that the result stays inside ``root``.

    Symlinks are resolved, so an existing link named like the id that points elsewhere is refused.
    """
    validate_id(walk_id)
    base = Path(root).resolve()
    target = (base / walk_id).resolve()
    if target.parent != base:
        raise UnsafeInput(f"output folder for {walk_id!r} would be {target}, outside {base}")
    return target


def escape(text) -> str:
    """Text made safe to put inside HTML (element content or a quoted attribute)."""
    return html.escape(str(text), quote=True)
