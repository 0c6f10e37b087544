#!/usr/bin/env python3
"""Throughput of the pipeline on a synthetic one-hour 100 Hz SensorLog v5 log.

    .venv/bin/python benchmarks/throughput.py            # ~360,000 rows, written to a temp folder
    .venv/bin/python benchmarks/throughput.py --minutes 10 --repeat 1
    .venv/bin/python benchmarks/throughput.py --profile  # where walktraj.load spends its time
    .venv/bin/python benchmarks/throughput.py --book     # also time the full book build (slow)
    .venv/bin/python benchmarks/throughput.py --save benchmarks/results/throughput.json  # for the book

What it measures (wall time, best of ``--repeat`` runs, on a log made by
:mod:`walktraj.simulate` in a child process so its memory does not count):

* ``parse_s``: ``pandas.read_csv`` of the same file, nothing else: the floor any CSV reader pays;
* ``load``: ``walktraj.load`` (parse + clocks + streams + checks);
* each stage whose function exists (else "not available"): filters, attitude, compass, steps,
  track (EKF and the thesis' fusion), the map, and the whole pipeline
  (``walktraj.pipeline.process_log``, figures off);
* ``pipeline_s``: everything after the parse: ``process_log`` time minus ``parse_s`` (or, without
  ``process_log``, the load's overhead over the parse plus the stages). ``ratio`` = pipeline_s /
  parse_s; target <= 1.0. For the ratio the parse and ``process_log`` are timed alternately, best of
  ``--repeat`` each, so that a change in a shared machine's load hits both of its sides;
* memory: ``tracemalloc`` peak of Python allocations (numpy's included) of every stage on its own
  (``peak_mem_mb`` = that of ``process_log``), in a separate run (tracemalloc slows Python code, so not during timing), against
  the size of the decoded arrays (every ndarray of the loaded Walk); target peak <= 5 x decoded.
  Also the process's maximum resident set size (``resource.getrusage``, includes the interpreter and
  libraries, whose baseline is reported).

The last line printed is one JSON object (rows, parse_s, pipeline_s, ratio, peak_mem_mb, per-stage
seconds, the machine with its load average, the UTC date of the run, ...); ``--save PATH`` also
writes it to PATH (chapter 6 reads ``benchmarks/results/throughput.json``).
"""
from __future__ import annotations

import argparse
import cProfile
import gc
import importlib
import io
import json
import os
import platform
import pstats
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MB = 1024.0 * 1024.0


# ----------------------------------------------------------------------------- helpers

def machine() -> dict:
    """nproc, CPU model, memory, Python and numpy/pandas versions."""
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        model = platform.processor()
    mem_gb = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                mem_gb = round(int(line.split()[1]) / 1024 / 1024, 1)
    except OSError:
        pass
    import pandas as pd

    return {"nproc": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
            "cpu": model, "mem_gb": mem_gb, "python": platform.python_version(),
            "numpy": np.__version__, "pandas": pd.__version__,
            # 1, 5 and 15 min: other people's jobs on a shared machine slow every figure.
            "load_avg_1min": round(os.getloadavg()[0], 2),
            "load_avg": [round(x, 2) for x in os.getloadavg()]}


def git_commit() -> str:
    """The work tree's commit, with "+changes" if tracked files differ from it ("" outside git).

    The benchmark's own results (``benchmarks/results/``, which ``--save`` rewrites) do not count.
    """
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":(exclude)benchmarks/results"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        return head + ("+changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return ""


def rss_mb() -> float:
    """Current resident set size (MB), from /proc/self/status (0 where unavailable)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def max_rss_mb() -> float:
    """Maximum resident set size of this process so far (MB; Linux reports KiB)."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / MB


def walk_nbytes(walk) -> int:
    """Bytes of every ndarray held by the walk's streams (the decoded arrays)."""
    total = 0
    for s in walk.streams().values():
        for v in vars(s).values():
            if isinstance(v, np.ndarray):
                total += v.nbytes
    return total


def find(module: str, name: str):
    """``module.name`` if both exist, else None (stages land during development)."""
    try:
        mod = importlib.import_module(module)
    except ImportError:
        return None
    return getattr(mod, name, None)


def best_of(fn, repeat: int):
    """(best wall time in s, last result) of ``repeat`` calls."""
    best, out = float("inf"), None
    for _ in range(repeat):
        gc.collect()
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


# ----------------------------------------------------------------------------- the log

def generate(path: Path, minutes: float, rate_hz: float, seed: int) -> dict:
    """Write the synthetic v5 log (run in a child process)."""
    from walktraj import simulate as S

    t = time.perf_counter()
    cfg = S.suite(1, duration_s=minutes * 60.0 + 12.0, seed=seed)[0]
    cfg = cfg.with_(rate_hz=rate_hz, name=f"bench-{minutes:g}min-{rate_hz:g}hz")
    sim = S.simulate_walk(cfg)
    t_sim = time.perf_counter() - t
    t = time.perf_counter()
    S.write_sensorlog(sim, path, style="v5", truth=False)
    return {"rows": int(len(sim.t_acc)), "duration_s": sim.duration_s, "simulate_s": t_sim,
            "write_s": time.perf_counter() - t, "steps_truth": sim.truth.step_count,
            "distance_truth_m": sim.truth.distance_m}


# ----------------------------------------------------------------------------- stages

def stage_table(path: Path, out_dir: Path):
    """(name, function of the context dict) for every stage; None where the function is missing."""
    load = find("walktraj", "load")
    tpf = find("walktraj.filters", "thesis_program_filter")
    zpl = find("walktraj.filters", "zero_phase_lowpass")
    tilt = find("walktraj.attitude", "thesis_tilt")
    ahrs = find("walktraj.attitude", "ahrs")
    compass = find("walktraj.magnetometer", "compass_heading")
    steps = find("walktraj.steps", "detect_steps")
    run_track = find("walktraj.fusion", "run_track")
    walk_map = find("walktraj.maps", "walk_map")
    save_map = find("walktraj.maps", "save_map")
    process_log = find("walktraj.pipeline", "process_log")
    options = find("walktraj.pipeline", "ProcessOptions")

    def need(*fns):
        return all(f is not None for f in fns)

    def track_map(c):
        tr = c.get("track_ekf")
        tracks = {"EKF": (tr.lat, tr.lon)} if tr is not None and tr.lat is not None else {}
        m = walk_map("throughput benchmark (synthetic)", gps=c["walk"].gps, tracks=tracks)
        return save_map(m, out_dir / "map.html")

    return [
        ("load", (lambda c: load(path)) if need(load) else None),
        ("filters: thesis program filter (accel, 6 passes)",
         (lambda c: tpf(c["walk"].accel.ios_g(), 0.5, 6)) if need(tpf) else None),
        ("filters: zero-phase Butterworth low-pass (accel)",
         (lambda c: zpl(c["walk"].accel.xyz, c["walk"].accel.rate_hz, 3.0)) if need(zpl) else None),
        ("attitude: thesis tilt", (lambda c: tilt(c["walk"].accel.ios_g())) if need(tilt) else None),
        ("attitude: AHRS (imufusion)", (lambda c: ahrs(c["walk"])) if need(ahrs) else None),
        ("compass: magnetometer.compass_heading", (lambda c: compass(c["walk"])) if need(compass) else None),
        ("steps: steps.detect_steps", (lambda c: steps(c["walk"])) if need(steps) else None),
        ("track: fusion.run_track ekf", (lambda c: run_track(c["walk"], method="ekf")) if need(run_track) else None),
        ("track: fusion.run_track thesis",
         (lambda c: run_track(c["walk"], method="thesis")) if need(run_track) else None),
        ("map: maps.walk_map + save_map", track_map if need(walk_map, save_map) else None),
        ("pipeline: pipeline.process_log (ekf, no figures)",
         (lambda c: process_log(path, options(out_dir=out_dir / "process", method="ekf", figures=False)))
         if need(process_log, options) else None),
    ]


KEYS = {"load": "walk", "track: fusion.run_track ekf": "track_ekf"}


def run_stages(path: Path, out_dir: Path, repeat: int, rows: int) -> tuple[list[dict], dict]:
    out_dir.mkdir(parents=True, exist_ok=True)
    ctx: dict = {}
    results = []
    for name, fn in stage_table(path, out_dir):
        r = {"stage": name, "seconds": None, "samples_per_s": None, "status": "ok"}
        if fn is None:
            r["status"] = "not available"
        elif name != "load" and "walk" not in ctx:
            r["status"] = "skipped: load failed"
        else:
            try:
                s, out = best_of(lambda: fn(ctx), repeat)
                r["seconds"], r["samples_per_s"] = s, rows / s if s > 0 else None
                if name in KEYS:
                    ctx[KEYS[name]] = out
                if name.startswith("pipeline") and not getattr(out, "ok", True):
                    r["status"] = f"error: {out.error.splitlines()[0][:160]}"
            except Exception as e:  # report, keep timing the others
                r["status"] = f"error: {type(e).__name__}: {str(e).splitlines()[0][:160] if str(e) else ''}"
        results.append(r)
    return results, ctx


def memory(path: Path, out_dir: Path) -> dict:
    """tracemalloc peaks (MB) of every stage, each on its own (above what was allocated before it)."""
    from walktraj import load

    out = {"stage_peak_mb": {}}
    ctx: dict = {}
    for name, fn in stage_table(path, out_dir):
        if fn is None or (name != "load" and "walk" not in ctx):
            continue
        gc.collect()
        tracemalloc.start()
        try:
            res = fn(ctx)
        except Exception:  # reported by the timing pass
            tracemalloc.stop()
            continue
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        out["stage_peak_mb"][name] = round(peak / MB, 1)
        if name in KEYS:
            ctx[KEYS[name]] = res
        del res
    walk = ctx.get("walk") or load(path)
    out["load_peak_mb"] = out["stage_peak_mb"].get("load", float("nan"))
    out["decoded_mb"] = walk_nbytes(walk) / MB
    ctx.clear()
    del walk
    pipe = [v for k, v in out["stage_peak_mb"].items() if k.startswith("pipeline")]
    if pipe:
        out["pipeline_peak_mb"] = pipe[0]
    return out


def interleaved(path: Path, out_dir: Path, repeat: int) -> tuple[float, float]:
    """(best parse s, best process_log s), the two timed alternately ``repeat`` times each: a change
    in the machine's load then hits both sides of the ratio, not one."""
    import pandas as pd

    process_log = find("walktraj.pipeline", "process_log")
    options = find("walktraj.pipeline", "ProcessOptions")
    best_parse = best_run = float("inf")
    for _ in range(repeat):
        gc.collect()
        t = time.perf_counter()
        pd.read_csv(path)
        best_parse = min(best_parse, time.perf_counter() - t)
        gc.collect()
        t = time.perf_counter()
        process_log(path, options(out_dir=out_dir / "process", method="ekf", figures=False))
        best_run = min(best_run, time.perf_counter() - t)
    return best_parse, best_run


def profile_load(path: Path, top: int = 18) -> str:
    """cProfile of one walktraj.load, the top functions by cumulative time, as text."""
    from walktraj import load

    pr = cProfile.Profile()
    pr.enable()
    load(path)
    pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("cumulative").print_stats(top)
    return s.getvalue()


def build_book(out_dir: Path) -> dict:
    """Time the full book build (every notebook executed), into a temporary output folder."""
    jb = Path(sys.executable).with_name("jupyter-book")
    t = time.perf_counter()
    p = subprocess.run([str(jb), "build", ".", "--config", "book/_config.yml", "--toc", "book/_toc.yml",
                        "--path-output", str(out_dir / "book"), "-W", "-n", "--keep-going"],
                       cwd=ROOT, capture_output=True, text=True)
    return {"book_s": time.perf_counter() - t, "book_rc": p.returncode,
            "book_tail": p.stdout.strip().splitlines()[-1:] + p.stderr.strip().splitlines()[-2:]}


# ----------------------------------------------------------------------------- main

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="length of the synthetic walk (default 60)")
    ap.add_argument("--rate", type=float, default=100.0, help="IMU rate in Hz (default 100)")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs per timing (default 3)")
    ap.add_argument("--seed", type=int, default=2015)
    ap.add_argument("--log", type=Path, help="use this log instead of generating one")
    ap.add_argument("--keep", type=Path, help="write the log and outputs here instead of a temp folder")
    ap.add_argument("--profile", action="store_true", help="print where walktraj.load spends its time")
    ap.add_argument("--book", action="store_true", help="also time the full book build (slow)")
    ap.add_argument("--save", type=Path, metavar="PATH",
                    help="also write the final JSON object (the last line printed) to PATH")
    ap.add_argument("--generate", type=Path, help=argparse.SUPPRESS)  # child process: write the log
    a = ap.parse_args(argv)

    if a.generate:
        print(json.dumps(generate(a.generate, a.minutes, a.rate, a.seed)))
        return 0

    tmp = tempfile.TemporaryDirectory(prefix="walktraj-bench-") if a.keep is None else None
    work = Path(tmp.name) if tmp else a.keep
    work.mkdir(parents=True, exist_ok=True)
    started_utc = datetime.now(timezone.utc)
    commit = git_commit()  # at the start: the code being timed
    try:
        gen = {}
        if a.log:
            path = a.log
        else:
            path = work / "bench_v5.csv"
            print(f"writing a {a.minutes:g}-minute {a.rate:g} Hz SensorLog v5 log to {path} ...", flush=True)
            p = subprocess.run([sys.executable, __file__, "--generate", str(path), "--minutes", str(a.minutes),
                                "--rate", str(a.rate), "--seed", str(a.seed)], capture_output=True, text=True)
            if p.returncode != 0:
                print(p.stderr, file=sys.stderr)
                return 1
            gen = json.loads(p.stdout.strip().splitlines()[-1])
        size_mb = path.stat().st_size / MB

        import pandas as pd

        import walktraj  # noqa: F401  (imports counted in the baseline RSS)
        for mod in ("filters", "attitude", "magnetometer", "steps", "fusion", "maps", "pipeline"):
            find(f"walktraj.{mod}", "__name__")
        base_rss = rss_mb()
        parse_s, df = best_of(lambda: pd.read_csv(path), a.repeat)
        rows, cols = df.shape
        del df
        stages, ctx = run_stages(path, work / "out", a.repeat, rows)
        decoded_mb = walk_nbytes(ctx["walk"]) / MB if "walk" in ctx else None
        ctx.clear()
        gc.collect()
        max_rss = max_rss_mb()
        mem = memory(path, work / "out")
        by = {r["stage"]: r for r in stages}
        load_s = by["load"]["seconds"]
        proc = by["pipeline: pipeline.process_log (ekf, no figures)"]
        if proc["seconds"] is not None and proc["status"] == "ok":
            # the ratio's two sides timed alternately (the stage table keeps its own timings)
            parse_s, end_to_end = interleaved(path, work / "out", a.repeat)
            pipeline_s = end_to_end - parse_s
            pipeline_def = ("process_log (load + steps + track + map + outputs) minus the pandas parse, the two timed "
                            "alternately, best of each")
        else:
            parts = [by[k]["seconds"] for k in ("compass: magnetometer.compass_heading", "steps: steps.detect_steps",
                                                "track: fusion.run_track ekf", "map: maps.walk_map + save_map")
                     if by[k]["seconds"] is not None]
            end_to_end = (load_s or 0.0) + sum(parts)
            pipeline_s = end_to_end - parse_s
            pipeline_def = "load + available stages (compass, steps, EKF track, map) minus the pandas parse"
        peak = mem.get("pipeline_peak_mb", mem.get("load_peak_mb"))
        report = {
            "rows": int(rows), "columns": int(cols), "file_mb": round(size_mb, 1),
            "duration_s": gen.get("duration_s"), "parse_s": round(parse_s, 3),
            "load_s": round(load_s, 3) if load_s else None,
            "load_over_parse": round(load_s / parse_s, 3) if load_s else None,
            "pipeline_s": round(pipeline_s, 3), "end_to_end_s": round(end_to_end, 3),
            "ratio": round(pipeline_s / parse_s, 3), "ratio_target": 1.0,
            "end_to_end_over_parse": round(end_to_end / parse_s, 3),
            "pipeline_definition": pipeline_def,
            "peak_mem_mb": round(peak, 1) if peak is not None else None,
            "peak_mem_source": "tracemalloc peak during process_log (Python + numpy allocations)",
            "load_peak_mem_mb": round(mem["load_peak_mb"], 1),
            "stage_peak_mem_mb": mem["stage_peak_mb"],
            "decoded_mb": round(mem["decoded_mb"], 1),
            "peak_over_decoded": round(peak / mem["decoded_mb"], 2) if peak is not None else None,
            "peak_over_decoded_target": 5.0,
            "max_rss_mb": round(max_rss, 1), "baseline_rss_mb": round(base_rss, 1),
            "rss_source": "resource.getrusage ru_maxrss after the timing runs (whole process); baseline = "
                          "VmRSS after imports, before the first parse",
            "samples_per_s_pipeline": round(rows / end_to_end) if end_to_end else None,
            "stages": {r["stage"]: (round(r["seconds"], 3) if r["seconds"] is not None else r["status"])
                       for r in stages},
            "stage_status": {r["stage"]: r["status"] for r in stages if r["status"] != "ok"},
            "repeat": a.repeat, "generate": gen, "machine": machine(),
            "started_utc": started_utc.isoformat(timespec="seconds"),
            "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "commit": commit,
            "command": "benchmarks/throughput.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        }
        if a.book:
            report.update(build_book(work))

        m = report["machine"]
        print(f"\nmachine: {m['nproc']} cores ({m['cpu']}), {m['mem_gb']} GB, load average {m['load_avg_1min']}; "
              f"Python {m['python']}, numpy {m['numpy']}, pandas {m['pandas']}")
        print(f"log: {rows:,} rows x {cols} columns, {size_mb:.0f} MB, {report['duration_s'] or 0:.0f} s of walk; "
              f"best of {a.repeat}")
        print(f"{'stage':55s} {'seconds':>9s} {'samples/s':>12s} {'peak MB':>8s}")
        print(f"{'pandas.read_csv (parse only)':55s} {parse_s:9.3f} {rows / parse_s:12,.0f}")
        for r in stages:
            pk = mem["stage_peak_mb"].get(r["stage"])
            pk = f"{pk:8.0f}" if pk is not None else f"{'':8s}"
            if r["seconds"] is None:
                print(f"{r['stage']:55s} {r['status']}")
            else:
                extra = "" if r["status"] == "ok" else f"  ({r['status']})"
                print(f"{r['stage']:55s} {r['seconds']:9.3f} {r['samples_per_s']:12,.0f} {pk}{extra}")
        print(f"\npipeline after parsing: {pipeline_s:.3f} s ({pipeline_def}); "
              f"ratio to the parse {report['ratio']:.2f} (target <= 1.0: "
              f"{'met' if report['ratio'] <= 1.0 else 'NOT met'})")
        if peak is not None:
            print(f"memory: tracemalloc peak {peak:.0f} MB (load alone {mem['load_peak_mb']:.0f} MB) vs decoded arrays "
                  f"{mem['decoded_mb']:.0f} MB = {report['peak_over_decoded']:.2f}x (target <= 5x: "
                  f"{'met' if report['peak_over_decoded'] <= 5.0 else 'NOT met'}); max RSS {max_rss:.0f} MB "
                  f"(baseline {base_rss:.0f} MB)")
        if a.book:
            print(f"book build: {report['book_s']:.0f} s, exit status {report['book_rc']}")
        if a.profile:
            print("\nwhere walktraj.load spends its time (cProfile, cumulative):")
            print(profile_load(path))
        line = json.dumps(report, default=str)
        if a.save:
            a.save.parent.mkdir(parents=True, exist_ok=True)
            a.save.write_text(json.dumps(report, default=str, indent=1) + "\n")
            print(f"saved to {a.save}")
        print(line)
        return 0
    finally:
        if tmp:
            tmp.cleanup()


if __name__ == "__main__":
    sys.exit(main())
