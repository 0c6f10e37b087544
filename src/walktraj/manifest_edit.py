"""Add a user's own walk to the local manifest ``data/local.toml`` (not committed).

:func:`walktraj.datasets.walks` reads that file after ``data/walks.toml``; a local walk's files have
absolute paths and no URL or checksum. The next book build then shows the walk in every chapter
and on the maps (every chapter runs on ``walks = "all"``).
"""
from __future__ import annotations

import os
import tempfile
import tomllib
from pathlib import Path

from .safety import UnsafeInput, validate_id

#: Longest title kept (characters); a title is text for a heading, not a document.
MAX_TITLE = 200


def _clean_title(title: str) -> str:
    # Control characters (newlines, NUL, escape sequences) have no place in a one-line title.
    t = "".join(ch if ch.isprintable() else " " for ch in str(title)).strip()
    return t[:MAX_TITLE]


def add_local_walk(walk_id: str, log, *, title: str | None = None, gyro_calibration=None,
                   compass_calibration=None, data_dir=None, replace: bool = False,
                   check: bool = True) -> Path:
    """Add (or with ``replace``, update) a walk in ``data/local.toml``.

    Parameters
    ----------
    walk_id : str
        New id (see :data:`walktraj.safety.ID_PATTERN`); must not be an id of ``data/walks.toml``.
    log, gyro_calibration, compass_calibration : path-like
        The walk's log (a file, zip, or folder of per-sensor CSVs) and optional calibration logs;
        stored as absolute paths, so the files stay where they are.
    title : str, optional
        Shown in the book (escaped there); control characters are replaced, at most 200 characters.
    data_dir : path-like, optional
        Folder holding ``walks.toml`` (default :func:`walktraj.datasets.data_dir`).
    replace : bool
        Replace an existing local walk of the same id instead of refusing.
    check : bool
        Load every file with :func:`walktraj.load` first, so a bad log is refused now, not at build time.

    Returns
    -------
    Path
        The local manifest written.
    """
    import tomli_w

    from . import datasets
    from .ingest import load

    validate_id(walk_id)
    d = Path(data_dir) if data_dir is not None else datasets.data_dir()
    committed = {w.id for w in datasets._parse(d / "walks.toml", local=False)}
    if walk_id in committed:
        raise UnsafeInput(f"walk id {walk_id!r} is one of the book's own walks (data/walks.toml); choose another")
    files = []
    for role, p in (("log", log), ("gyro_calibration", gyro_calibration), ("compass_calibration", compass_calibration)):
        if p is None:
            continue
        ap = Path(p).expanduser().resolve()
        if not ap.exists():
            raise FileNotFoundError(f"{p}: no such file or folder")
        if check:
            load(ap)  # raises LogFormatError naming the file and what is wrong
        files.append({"role": role, "path": str(ap)})
    local = d / "local.toml"
    doc = {"walk": []}
    if local.is_file():
        with open(local, "rb") as f:
            doc = tomllib.load(f)
        doc.setdefault("walk", [])
    existing = [w for w in doc["walk"] if w.get("id") == walk_id]
    if existing and not replace:
        raise UnsafeInput(f"walk id {walk_id!r} is already in {local}; use --replace to update it")
    doc["walk"] = [w for w in doc["walk"] if w.get("id") != walk_id]
    entry = {"id": walk_id, "title": _clean_title(title) if title else walk_id, "files": files}
    doc["walk"].append(entry)
    text = ("# Your own walks (walktraj add). Not committed: the paths are on this machine.\n"
            + tomli_w.dumps(doc))
    # Written to a temporary file and renamed, so an interrupted write never leaves half a manifest.
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".local.toml.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, local)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return local


def remove_local_walk(walk_id: str, data_dir=None) -> bool:
    """Remove a walk from ``data/local.toml``; returns whether it was there."""
    import tomli_w

    from . import datasets

    validate_id(walk_id)
    d = Path(data_dir) if data_dir is not None else datasets.data_dir()
    local = d / "local.toml"
    if not local.is_file():
        return False
    with open(local, "rb") as f:
        doc = tomllib.load(f)
    walks = doc.get("walk", [])
    kept = [w for w in walks if w.get("id") != walk_id]
    if len(kept) == len(walks):
        return False
    doc["walk"] = kept
    local.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return True
