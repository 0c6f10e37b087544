"""``walktraj info`` on every real log, and user errors as one line with exit status 2."""
import json
import subprocess
import sys

import numpy as np
import pytest

import walktraj.cli
from test_ingest_real import ALL_LOGS, DATA, OX_VAL, SLOGGER


@pytest.mark.parametrize("path", ALL_LOGS, ids=lambda p: str(p.relative_to(DATA)))
def test_info_on_every_real_log(path, capsys):
    assert walktraj.cli.main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "format " in out and "accel" in out and "repairs:" in out


@pytest.mark.parametrize("path", ALL_LOGS, ids=lambda p: str(p.relative_to(DATA)))
def test_info_json_on_every_real_log(path, capsys):
    assert walktraj.cli.main(["info", str(path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["streams"]["accel"]["count"] > 0 and isinstance(s["repairs"], list)


def test_info_prints_repairs_and_steps(capsys):
    walktraj.cli.main(["info", str(SLOGGER)])
    out = capsys.readouterr().out
    assert "origin-added x1" in out and "pedometer count: 180 steps" in out
    walktraj.cli.main(["info", str(OX_VAL)])
    out = capsys.readouterr().out
    assert "reference steps: 326" in out and "zero-placeholder x1" in out


def test_info_user_error_is_one_line(tmp_path, capsys):
    p = tmp_path / "x.csv"
    p.write_text("hello,world\n1,2\n")
    assert walktraj.cli.main(["info", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown log format" in err and str(p) in err


def test_info_user_error_subprocess_has_no_traceback(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("time_s,ax,ay,az\n0,1,2,3\n0.1,1,zz,3\n")
    r = subprocess.run([sys.executable, "-m", "walktraj", "info", str(p)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "line 3, column 'ay'" in r.stderr


def test_info_shows_median_and_mean_rate(tmp_path, capsys):
    """A clock that alternates 33/66 ms intervals: the median rate is not the samples per second."""
    t = np.cumsum(np.tile([0.033, 0.066], 100))
    p = tmp_path / "walk.csv"
    p.write_text("time_s,ax,ay,az\n" + "\n".join(f"{x:.6f},0.1,0.2,9.8" for x in t) + "\n")
    assert walktraj.cli.main(["info", str(p)]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.strip().startswith("accel"))
    median, mean = map(float, row.split()[2:4])
    assert abs(mean - 199 / (t[-1] - t[0])) < 0.01 and median != mean
