"""``walktraj process LOG [options] [--out DIR]``: one log to a map, exports, steps, summary, figures."""
from __future__ import annotations

from pathlib import Path

from . import UserError
from ._options import add_processing_options, options_from
from ..fusion import COVERAGE_NOTE_STARTS


def register(sub) -> None:
    p = sub.add_parser("process", help="process one log: map (HTML), GeoJSON, GPX, steps CSV, summary JSON, figures")
    p.add_argument("log", type=Path, help="log file, zip, or folder of per-sensor CSVs")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="output folder (default out/ID in the current folder)")
    p.add_argument("--id", dest="walk_id", metavar="ID",
                   help="walk id (default: from the file or folder name; for one file of a per-sensor export, "
                        "its folder's)")
    p.add_argument("--title", help="title on the map (default: the id)")
    add_processing_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..pipeline import process_log
    from ..safety import UnsafeInput, child_dir, slugify, validate_id

    if not args.log.exists():
        raise UserError(f"{args.log}: no such file or folder")
    from ..ingest import export_folder

    # one file of a per-sensor export is read as the whole export: the walk is named after it
    named = export_folder(args.log) or args.log
    wid = args.walk_id or slugify(named.stem if named.is_file() else named.resolve().name)
    try:
        validate_id(wid)
        out = args.out if args.out is not None else child_dir(Path("out"), wid)
    except UnsafeInput as e:
        raise UserError(str(e)) from None
    res = process_log(args.log, options_from(args, out, wid, args.title))
    if not res.ok:
        raise UserError(res.error)
    print(summary_text(res))
    return 0


def summary_text(res) -> str:
    from . import repairs_line

    s = res.summary
    log = s.get("log", {})
    lines = [f"{res.walk_id}: {res.source}",
             f"  format {log.get('format')}, {log.get('duration_s', 0):.1f} s, streams: {', '.join(log.get('streams', {}))}",
             f"  {repairs_line(log.get('repairs', []))}"]
    if log.get("read_as"):
        lines.append(f"  read as: {log['read_as']}")
    for role, c in (s.get("calibration") or {}).items():
        if c:
            sd = f", gyro spread {c['gyro_sd_rad_s']:.4f} rad/s" if c.get("gyro_sd_rad_s") is not None else ""
            lines.append(f"  {role} calibration: {c['path']} ({c['samples']} samples{sd})")
    st = s.get("steps")
    if st:
        mean = f", mean length {st['mean_length_m']:.2f} m ({st['length_model']})" if st["count"] else ""
        lines.append(f"  steps: {st['count']} ({st['method']}){mean}")
    tr = s.get("track")
    if tr:
        d = tr.get("details", {})
        head = f"  track ({tr['method']}): {tr['distance_m']:.0f} m from {tr['points']} points"
        if d.get("steps_method") and st and d.get("steps_method") != st.get("method"):
            head += f" (its steps: {d['steps_method']})"
        if not tr.get("georeferenced", True):
            lines.append(f"{head}, on a local east/north frame")
        else:
            lines.append(f"{head}; shown {tr['shown_points']} (trimmed {tr['trim_start_m']:.0f} m / "
                         f"{tr['trim_end_m']:.0f} m)")
        if tr.get("step_length_note"):
            lines.append(f"  note: {tr['step_length_note']}")
        if tr.get("trim_note"):
            lines.append(f"  note: {tr['trim_note']}")
        # where the recording has gaps or the GPS stops (fusion.coverage_notes)
        for n in d.get("notes", []):
            if n.startswith(COVERAGE_NOTE_STARTS):
                lines.append(f"  note: {n}")
    for n in res.notes:
        lines.append(f"  skipped {n}")
    if res.removed:
        lines.append(f"  removed {len(res.removed)} outputs of an earlier run: {', '.join(res.removed)}")
    lines.append(f"  wrote {len(res.files)} outputs to {res.out_dir} in {res.elapsed_s:.1f} s:")
    for k, v in res.files.items():
        if k == "figures":
            lines.append(f"    figures: {len(v)} PNG in {Path(res.out_dir) / 'figures'}")
        else:
            lines.append(f"    {k}: {Path(v).name}")
    return "\n".join(lines)
