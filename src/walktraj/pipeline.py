"""One walk from log to outputs, and many walks in parallel.

:func:`process_log` takes a path and options and returns a :class:`ProcessResult`; it shares no
state with other calls and never raises for a bad log (the error is in the result), so it can be
mapped over a folder with :class:`concurrent.futures.ProcessPoolExecutor` (:func:`process_many`)
or, unchanged, on a cluster engine. What it writes, into ``options.out_dir``:

* ``map.html``: the walk's map (GPS and estimated tracks), ``track.geojson`` and ``track.gpx``;
* ``steps.csv``: one row per detected step (time, length);
* ``summary.json``: what the log holds, the steps, the distance, what was skipped and why;
* ``figures/*.png``: the chapter figures for this walk.

Outputs of an earlier run in that folder that this run does not write again are removed (and
listed in ``summary.json`` and the result), so the folder never mixes two walks; a log that fails
leaves none of its outputs.

Privacy: :func:`trim_track` hides the first and last stretch of every geo-referenced layer, as
fitness apps do to keep a home address off a shared map.
"""
from __future__ import annotations

import json
import os
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .safety import child_dir, slugify, validate_id

#: Suffixes of files that may be logs; anything else in a folder is not tried.
LOG_SUFFIXES = (".csv", ".txt", ".tsv", ".zip")
#: Files beside logs that are documentation, not logs (lower-cased name starts with / contains).
NOT_LOG_PREFIXES = ("readme", "copying", "notice")
NOT_LOG_WORDS = ("licence", "license")
METHODS = ("thesis", "ekf", "pdr")


@dataclass(frozen=True)
class ProcessOptions:
    """How to process one walk.

    Attributes
    ----------
    out_dir : Path
        Folder the outputs go to (created; an earlier run's outputs in it are overwritten, or
        removed when this run does not write them again; other files are left alone).
    walk_id : str or None
        Id used in titles and file metadata; default: made from the log's file name.
    title : str or None
        Title shown on the map (any text: it is escaped where shown).
    gyro_calibration, compass_calibration : Path or None
        Calibration logs (phone still; figure-eight), as the thesis' sets 1 and 2.
    step_length : str or float
        Step length (m), or a model of :data:`walktraj.steps.STEP_LENGTH_CHOICES` ("auto":
        Weinberg's model, fitted on the walk's GPS when it can be); see
        :func:`walktraj.steps.resolve_step_lengths`.
    method : "ekf", "pdr" or "thesis"
        Track method (see :func:`walktraj.fusion.run_track`); also picks the step detector
        (chapter 4's default one for "ekf" and "pdr", the thesis' roll peaks for "thesis").
    trim_start_m, trim_end_m : float
        Path length (m) hidden at the start / end of every track on the map and in the exports.
    figures : bool
        Write the chapter figures as PNG.
    """

    out_dir: Path
    walk_id: str | None = None
    title: str | None = None
    gyro_calibration: Path | None = None
    compass_calibration: Path | None = None
    step_length: str | float = "auto"
    method: str = "ekf"
    trim_start_m: float = 0.0
    trim_end_m: float = 0.0
    figures: bool = True


@dataclass
class ProcessResult:
    """What :func:`process_log` did for one log.

    Attributes
    ----------
    source : str
        The log's path.
    walk_id : str
    ok : bool
        False when the log could not be processed; ``error`` says why.
    error : str
        One line: the file, and what was wrong ("" when ok).
    out_dir : str
    files : dict of str to str
        Output name -> path of every file written.
    summary : dict
        The contents of ``summary.json``.
    notes : list of str
        Stages skipped for this walk and why (e.g. "map: the log has no GPS").
    removed : list of str
        Outputs of an earlier run in ``out_dir`` that this run does not write again, removed so
        that the folder holds one walk's outputs only (names relative to ``out_dir``).
    elapsed_s : float
        Wall time (s).
    """

    source: str
    walk_id: str
    ok: bool
    error: str = ""
    out_dir: str = ""
    files: dict[str, str] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0


@dataclass
class TrimmedTrack:
    """A track with its first and last stretch hidden (see :func:`trim_track`).

    Attributes
    ----------
    lat, lon : ndarray, shape (m,)
        The points kept (degrees).
    t : ndarray, shape (m,)
        Their times (s).
    keep : ndarray of bool, shape (n,)
        Which input points were kept.
    hidden_start_m, hidden_end_m : float
        Path length (m) actually hidden at each end.
    length_m : float
        Path length (m) of the whole input track.
    """

    lat: np.ndarray
    lon: np.ndarray
    t: np.ndarray
    keep: np.ndarray
    hidden_start_m: float
    hidden_end_m: float
    length_m: float


def trim_track(lat, lon, t, start_m: float = 0.0, end_m: float = 0.0) -> TrimmedTrack:
    """Hide the first ``start_m`` and last ``end_m`` metres of path length of a track.

    Parameters
    ----------
    lat, lon : array_like, shape (n,)
        Track points (degrees); NaN points are dropped (they cannot be shown anyway).
    t : array_like, shape (n,)
        Their times (s).
    start_m, end_m : float
        Path length (m) to hide at the start and at the end (>= 0).

    Returns
    -------
    TrimmedTrack
        A point is kept when at least ``start_m`` of path lies before it and ``end_m`` after it;
        when the track is shorter than ``start_m + end_m`` nothing is kept.
    """
    if start_m < 0 or end_m < 0 or not np.isfinite(start_m) or not np.isfinite(end_m):
        raise ValueError(f"trim distances must be finite and >= 0 (got {start_m}, {end_m})")
    lat = np.asarray(lat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    t = np.asarray(t, dtype=float)
    if not (lat.shape == lon.shape == t.shape):
        raise ValueError(f"lat, lon, t must have one shape (got {lat.shape}, {lon.shape}, {t.shape})")
    ok = np.isfinite(lat) & np.isfinite(lon)
    keep = np.zeros(lat.shape, dtype=bool)
    if not ok.any():
        return TrimmedTrack(lat[keep], lon[keep], t[keep], keep, 0.0, 0.0, 0.0)
    from .geo import LocalPlane

    # A tangent plane at the first point: metres at walking scale, vectorised (geo.LocalPlane).
    e, n = LocalPlane.at_first_valid(lat, lon).to_enu(lat[ok], lon[ok])
    along = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(e), np.diff(n)))])
    total = float(along[-1])
    kept = (along >= start_m) & (total - along >= end_m)
    keep[np.flatnonzero(ok)[kept]] = True
    if kept.any():
        hs, he = float(along[kept][0]), float(total - along[kept][-1])
    else:
        hs, he = total, 0.0
    return TrimmedTrack(lat[keep], lon[keep], t[keep], keep, hs, he, total)


#: A folder holding a CSV whose name starts so is one log of per-sensor files (one failure if a
#: file is missing, not one per file).
SENSOR_FILE_STEMS = ("accelerometer", "gyroscope", "magnetometer")


def _is_sensor_folder(d: Path) -> bool:
    """A folder of per-sensor CSVs (phyphox, Sensor Logger unzipped, Oxford): one log."""
    return any(p.is_file() and p.suffix.lower() == ".csv" and p.stem.lower().startswith(SENSOR_FILE_STEMS)
               for p in d.iterdir())


def _maybe_log(p: Path) -> bool:
    name = p.name.lower()
    return (p.suffix.lower() in LOG_SUFFIXES and not name.startswith(NOT_LOG_PREFIXES)
            and not any(w in name for w in NOT_LOG_WORDS) and not name.startswith("."))


def find_logs(root) -> list[Path]:
    """Every log under ``root``, recursively: files, zips, and folders of per-sensor CSVs.

    A folder holding an ``Accelerometer*.csv``, ``Gyroscope*.csv`` or ``Magnetometer*.csv`` is one
    log (its files are not listed separately).
    Links to folders are not followed (one could point anywhere on the machine, or at a parent);
    a link to a file is a log like any other file.
    """
    root = Path(root)
    if root.is_file():
        return [root]
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such folder")
    out: list[Path] = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        dirnames.sort()
        if _is_sensor_folder(d):
            out.append(d)
            dirnames[:] = []  # its sub-folders belong to it
            continue
        for f in sorted(filenames):
            p = d / f
            if _maybe_log(p) and p.is_file():
                out.append(p)
    return out


def unique_ids(paths: Iterable[Path], root) -> list[str]:
    """A distinct valid walk id per path, made from its path relative to ``root``."""
    root = Path(root)
    ids: list[str] = []
    seen: set[str] = set()
    for p in paths:
        try:
            rel = p.relative_to(root)
        except ValueError:
            rel = Path(p.name)
        if str(rel) in ("", "."):  # the folder searched is itself one log (a per-sensor export)
            rel = Path(p.resolve().name)
        base = slugify(str(rel.with_suffix("")) if p.is_file() else str(rel), fallback="walk")[:56].strip("-") or "walk"
        wid, k = base, 2
        while wid in seen:
            wid, k = f"{base}-{k}", k + 1
        seen.add(wid)
        ids.append(wid)
    return ids


# --------------------------------------------------------------------------- one walk

#: Every file :func:`process_log` may write, relative to the output folder. Only these are ever
#: removed from an output folder (an earlier run's), never any other file in it.
OUTPUT_FILES = ("map.html", "track.geojson", "track.gpx", "steps.csv", "summary.json")
#: The figures :func:`walktraj._pipeline_stages.stage_figures` may write into ``figures/``.
FIGURE_FILES = ("01_raw_streams.png", "01_accel_intervals.png", "03_compass_vs_phone.png", "03_field.png",
                "04_steps.png", "05_track.png")


class OutputError(ValueError):
    """The output folder cannot be used (a file of that name exists, no permission)."""


def os_error_line(e: OSError, path=None) -> str:
    """One line for a file-system error: the path (``e``'s own, else ``path``) and the system's
    words, no exception name."""
    what = e.strerror or str(e)
    what = what[:1].lower() + what[1:]
    where = e.filename if e.filename is not None else path
    return f"{where}: {what}" if where is not None else what


def _error_line(e: BaseException, path) -> str:
    """One line for a log that failed: what was wrong, naming the file, without exception names."""
    msg = str(e).replace("\n", " ").strip()
    if type(e).__name__ in ("LogFormatError", "DataError", "UnsafeInput", "OutputError", "CalibrationError"):
        return msg[:500]
    if isinstance(e, ValueError):  # the library's own checks: a sentence about the input
        return (msg if str(path) in msg else f"{path}: {msg}")[:500]
    if isinstance(e, OSError):
        return os_error_line(e, path)[:500]
    # A bug: still one line, with the kind of error and the file, so a batch can go on.
    return f"{path}: internal error ({type(e).__name__}: {msg[:400]}); WALKTRAJ_DEBUG=1 shows the traceback"


def _output_dir(out: Path) -> bool:
    """Create the output folder if needed; returns whether it was created. Refuses a file."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"output folder {out}: a file of that name exists; give another --out")
    try:
        out.mkdir(parents=True, exist_ok=False)
        return True
    except FileExistsError:
        return False
    except OSError as e:
        raise OutputError(f"output folder {out}: cannot create it ({e.strerror or e})") from None


def _refuse_foreign_outputs(out: Path) -> None:
    """Refuse a folder holding files with our outputs' names that no run of ours wrote.

    Every run writes ``summary.json``; without it, a ``map.html`` there is someone else's, and this
    run would overwrite it.
    """
    if not out.is_dir() or (out / "summary.json").is_file():
        return
    theirs = [n for n in (*OUTPUT_FILES, *(f"figures/{f}" for f in FIGURE_FILES)) if (out / n).exists()]
    if theirs:
        raise OutputError(f"output folder {out} holds {', '.join(theirs[:4])}{' ...' if len(theirs) > 4 else ''}, "
                          "not written by walktraj (no summary.json): give an empty or new --out")


def _remove_outputs(out: Path, names) -> list[str]:
    """Remove the files ``names`` (relative to ``out``) that exist; returns those removed."""
    removed = []
    for name in names:
        p = out / name
        if p.is_file() or p.is_symlink():
            p.unlink()
            removed.append(name)
    figs = out / "figures"
    if figs.is_dir() and not any(figs.iterdir()):
        figs.rmdir()
    return removed


def process_log(path, options: ProcessOptions) -> ProcessResult:
    """Process one log into maps, exports, a steps table, a summary and figures.

    The output folder ends up holding this walk's outputs only: files an earlier run wrote there
    (:data:`OUTPUT_FILES`, :data:`FIGURE_FILES`) and this one does not are removed and listed in
    ``removed``; other files are left alone. A log that fails leaves none of its outputs, and no
    folder if it made one.

    Parameters
    ----------
    path : path-like
        A log file, zip, or folder of per-sensor CSVs.
    options : ProcessOptions

    Returns
    -------
    ProcessResult
        ``ok`` False (with ``error``) when the log cannot be read; never raises for bad input.
    """
    t0 = time.monotonic()
    path = Path(path)
    wid = options.walk_id or slugify(path.stem if path.is_file() else path.name)
    res = ProcessResult(source=str(path), walk_id=wid, ok=False)
    out = Path(options.out_dir)
    made: list[Path] = []  # the output folder, once this run created it
    try:
        validate_id(wid)
        if options.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, not {options.method!r}")
        if out.exists() and not out.is_dir():  # checked before the (slow) load
            raise OutputError(f"output folder {out}: a file of that name exists; give another --out")
        _refuse_foreign_outputs(out)
        _run(path, wid, options, out, res, made)
        res.ok = True
    except Exception as e:  # a bad log must not stop a batch: report which and why
        res.error = _error_line(e, path)
        if os.environ.get("WALKTRAJ_DEBUG"):
            res.error += "\n" + traceback.format_exc()
        # No half set of outputs: without summary.json they would look like a finished run.
        written = [f for k, v in res.files.items() for f in (v if k == "figures" else [v])]
        for f in written:
            Path(f).unlink(missing_ok=True)
        res.files = {}
        if out.is_dir():
            _remove_outputs(out, ())
            if made and not any(out.iterdir()):
                out.rmdir()
        res.out_dir = ""
    res.elapsed_s = round(time.monotonic() - t0, 3)
    return res


def _run(path: Path, wid: str, o: ProcessOptions, out: Path, res: ProcessResult, made: list) -> None:
    from .calibration import load_calibration
    from .fusion import check_long_enough
    from .ingest import load

    walk = load(path)
    check_long_enough(walk)
    title = o.title if o.title is not None else wid
    gyro = load_calibration(o.gyro_calibration, "gyro_calibration")
    compass = load_calibration(o.compass_calibration, "compass_calibration")
    gyro_cal = gyro.walk if gyro is not None else None
    compass_cal = compass.walk if compass is not None else None
    # Only now, with the inputs read, is the folder made (a log that cannot be read leaves none).
    if _output_dir(out):
        made.append(out)
    res.out_dir = str(out.resolve())
    summary: dict[str, Any] = {"walk_id": wid, "title": title, "method": o.method,
                               "step_length": o.step_length, "log": walk.summary(),
                               "calibration": {"gyro": gyro.summary() if gyro else None,
                                               "compass": compass.summary() if compass else None}}
    stages = _stages()
    geo_layers: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for name, fn in stages:
        try:
            info = fn(walk=walk, options=o, out=out, files=res.files, layers=geo_layers,
                      gyro_cal=gyro_cal, compass_cal=compass_cal, title=title)
        except _Skip as s:
            res.notes.append(f"{s.what or name}: {s}")
            if f"_{name}_info" in geo_layers:  # what the stage measured before it stopped
                summary[name] = geo_layers[f"_{name}_info"]
            continue
        if info:
            summary[name] = info
    summary["notes"] = res.notes
    # Names relative to the output folder, so the folder can be moved or shared as it is.
    summary["files"] = {k: (Path(v).name if k != "figures" else [f"figures/{Path(f).name}" for f in v])
                        for k, v in res.files.items()}
    p = out / "summary.json"
    written = {"summary.json", *(summary["files"][k] for k in summary["files"] if k != "figures"),
               *summary["files"].get("figures", [])}
    # An earlier run's outputs this run did not write (its map, when this walk has no GPS) would
    # pass for this walk's: removed, and said.
    res.removed = _remove_outputs(out, [n for n in (*OUTPUT_FILES, *(f"figures/{f}" for f in FIGURE_FILES))
                                        if n not in written])
    summary["removed"] = res.removed
    p.write_text(json.dumps(_jsonable(summary), indent=2, allow_nan=False))
    res.files["summary"] = str(p)
    res.summary = summary


class _Skip(Exception):
    """A stage that does not apply to this walk (a stream is missing); the reason is reported.

    ``what`` names what was skipped when that is not the whole stage (default: the stage's name).
    """

    def __init__(self, reason: str, what: str | None = None):
        super().__init__(reason)
        self.what = what


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    return x


def _stages() -> list[tuple[str, Callable[..., dict | None]]]:
    from . import _pipeline_stages as st

    return [("steps", st.stage_steps), ("track", st.stage_track), ("map", st.stage_map),
            ("figures", st.stage_figures)]


# --------------------------------------------------------------------------- many walks

def process_many(paths: list[Path], options: list[ProcessOptions], jobs: int | None = None,
                 progress: bool = True) -> list[ProcessResult]:
    """Run :func:`process_log` over ``paths`` in a process pool (one process per core by default).

    Results come back in the order of ``paths``. A worker that dies (out of memory on a hostile
    file) is reported as that log's error; the other logs still finish.
    """
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    from tqdm import tqdm

    jobs = jobs or os.cpu_count() or 1
    results: list[ProcessResult | None] = [None] * len(paths)
    bar = tqdm(total=len(paths), unit="log", disable=not progress, dynamic_ncols=True)
    try:
        if jobs == 1:
            for i, (p, o) in enumerate(zip(paths, options)):
                results[i] = process_log(p, o)
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                futs = {pool.submit(process_log, p, o): i for i, (p, o) in enumerate(zip(paths, options))}
                for f in as_completed(futs):
                    i = futs[f]
                    try:
                        results[i] = f.result()
                    except BrokenProcessPool:
                        results[i] = ProcessResult(str(paths[i]), options[i].walk_id or "", False,
                                                   error=f"{paths[i]}: {_DIED}")
                    bar.update()
    finally:
        bar.close()
    # A dead worker breaks the pool and fails every pending log with it: run each of those again
    # alone in a fresh process, so only the culprit is reported.
    for i, r in enumerate(results):
        if r is not None and not r.ok and r.error.endswith(_DIED):
            results[i] = _isolated(paths[i], options[i])
    return [r for r in results if r is not None]


_DIED = "(worker process died)"


def _isolated(path, options: ProcessOptions) -> ProcessResult:
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    with ProcessPoolExecutor(max_workers=1) as pool:
        try:
            return pool.submit(process_log, path, options).result()
        except BrokenProcessPool:
            return ProcessResult(str(path), options.walk_id or "", False,
                                 error=f"{path}: the worker process died reading it (out of memory?) {_DIED}")


def not_a_log(r: ProcessResult) -> bool:
    """Whether a failed result is a file of no log format at all (a note beside the logs, say)."""
    return not r.ok and "unknown log format" in (r.error or "")


def short_error(r: ProcessResult) -> str:
    """A failed result's error without its file name (shown beside it) or the list of formats."""
    e = r.error or ""
    for prefix in (f"{r.source}: ", f"{r.source},"):
        if e.startswith(prefix):
            e = e[len(prefix):].lstrip()
    return e.split("; supported formats:")[0]


def results_table(results: list[ProcessResult]) -> str:
    """A plain-text table: one row per log (id, status, steps, distance, time, source / error)."""
    rows = [("walk", "status", "steps", "track m", "time s", "source / error")]
    for r in results:
        steps = r.summary.get("steps", {}).get("count", "-") if r.ok else "-"
        dist = r.summary.get("track", {}).get("distance_m") if r.ok else None
        status = "ok" if r.ok else "not a log" if not_a_log(r) else "FAILED"
        rows.append((r.walk_id, status, str(steps),
                     f"{dist:.0f}" if isinstance(dist, (int, float)) else "-",
                     f"{r.elapsed_s:.1f}", r.source if r.ok else f"{r.source}: {short_error(r)}"))
    w = [max(len(row[i]) for row in rows) for i in range(5)]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(row[:5])) + "  " + row[5] for row in rows]
    return "\n".join(lines)


def batch_options(paths: list[Path], root, out_root, base: ProcessOptions) -> list[ProcessOptions]:
    """Per-log options for a batch: one sub-folder of ``out_root`` per log, named by a safe id."""
    from dataclasses import replace

    ids = unique_ids(paths, root)
    return [replace(base, walk_id=i, out_dir=child_dir(out_root, i)) for i in ids]


def result_dict(r: ProcessResult) -> dict:
    return _jsonable(asdict(r))
