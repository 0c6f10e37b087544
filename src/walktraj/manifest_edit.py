"""Add a user's own walk to the local manifest ``data/local.toml`` (not committed).

:func:`walktraj.datasets.walks` reads that file after ``data/walks.toml``; a local walk's files have
absolute paths and no URL or checksum. The next book build then shows the walk in every chapter
and on the maps (every chapter runs on ``walks = "all"``).
"""
from __future__ import annotations

import os
import tempfile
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
        Replace an existing local walk of the same id instead of refusing; refused when there is
        none (a mistyped id would otherwise add a second walk beside the one meant).
    check : bool
        Load every file with :func:`walktraj.load` first, and check the calibration logs
        (:func:`walktraj.calibration.check_calibration`), so a bad file is refused now, not at
        build time.

    Returns
    -------
    Path
        The local manifest written.
    """
    from . import datasets
    from .calibration import check_calibration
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
            w = load(ap)  # raises LogFormatError naming the file and what is wrong
            if role != "log":
                check_calibration(w, role, p)  # e.g. a walk given as the "still" gyro log
        files.append({"role": role, "path": str(ap)})
    local = d / "local.toml"
    doc = _read_local(local)
    existing = [w for w in doc["walk"] if w.get("id") == walk_id]
    if existing and not replace:
        raise UnsafeInput(f"walk id {walk_id!r} is already in {local}; use --replace to update it")
    if replace and not existing:
        raise UnsafeInput(f"no local walk {walk_id!r} to replace in {local} ({_known(doc)}); "
                          "leave out --replace to add it")
    doc["walk"] = [w for w in doc["walk"] if w.get("id") != walk_id]
    entry = {"id": walk_id, "title": _clean_title(title) if title else walk_id, "files": files}
    doc["walk"].append(entry)
    _write_local(local, doc)
    return local


def _read_local(local: Path) -> dict:
    """``data/local.toml`` as a dict with a "walk" list (empty when there is no file)."""
    from .datasets import DataError, read_toml

    doc = read_toml(local) if local.is_file() else {}
    doc.setdefault("walk", [])
    if not isinstance(doc["walk"], list) or not all(isinstance(w, dict) for w in doc["walk"]):
        raise DataError(f"{local}: 'walk' must be a list of [[walk]] tables; fix it or delete the file")
    return doc


def _known(doc: dict) -> str:
    ids = [str(w.get("id")) for w in doc["walk"] if isinstance(w, dict)]
    return "local walks: " + ", ".join(ids) if ids else "it holds no walk"


def _write_local(local: Path, doc: dict) -> None:
    import tomli_w

    text = ("# Your own walks (walktraj add). Not committed: the paths are on this machine.\n"
            + tomli_w.dumps(doc))
    # Written to a temporary file and renamed, so an interrupted write never leaves half a manifest.
    fd, tmp = tempfile.mkstemp(dir=local.parent, prefix=".local.toml.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, local)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def remove_local_walk(walk_id: str, data_dir=None) -> Path:
    """Remove a walk from ``data/local.toml`` (its files are left alone).

    ``walk_id`` is matched as written in the file, without :func:`walktraj.safety.validate_id`,
    so that an entry whose id is no longer valid (``a--b``, accepted by older versions) can be
    removed too.

    Returns
    -------
    Path
        The local manifest written.

    Raises
    ------
    UnsafeInput
        When the id is one of the book's own walks, or not in the local manifest.
    """
    from . import datasets

    d = Path(data_dir) if data_dir is not None else datasets.data_dir()
    local = d / "local.toml"
    committed = {w.id for w in datasets._parse(d / "walks.toml", local=False)}
    doc = _read_local(local)
    # a local entry that repeats a book walk's id (a hand edit) may be removed; the book's may not
    if walk_id in committed and not any(w.get("id") == walk_id for w in doc["walk"]):
        raise UnsafeInput(f"walk {walk_id!r} is one of the book's own walks (data/walks.toml), not a local one")
    kept = [w for w in doc["walk"] if w.get("id") != walk_id]
    if len(kept) == len(doc["walk"]):
        raise UnsafeInput(f"no local walk {walk_id!r} in {local} ({_known(doc)})")
    doc["walk"] = kept
    _write_local(local, doc)
    return local
