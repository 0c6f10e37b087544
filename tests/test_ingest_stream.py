"""Large SensorLog files are parsed in chunks keeping only the used columns: same walk, same errors.

The size threshold is lowered so that small synthetic logs take the chunked path, in chunks of a
few rows so that every chunk boundary case occurs.
"""
import numpy as np
import pytest

import walktraj
import walktraj.ingest._common as common
from walktraj import simulate as S
from walktraj.ingest import LogFormatError
from walktraj.ingest.sensorlog import COLUMNS


def short_log(tmp_path, style, seconds=20.0):
    cfg = S.suite(1, duration_s=seconds, seed=7)[0].with_(rate_hz=50.0)
    return S.write_sensorlog(S.simulate_walk(cfg), tmp_path / f"{style}.csv", style=style)


def walk_arrays(w):
    return {(k, a): v for k, s in w.streams().items() for a, v in vars(s).items() if isinstance(v, np.ndarray)}


def load_both(monkeypatch, p, chunk_rows=7):
    whole = walktraj.load(p)
    monkeypatch.setattr(common, "STREAM_MIN_BYTES", 0)
    monkeypatch.setattr(common, "STREAM_CHUNK_ROWS", chunk_rows)
    return whole, walktraj.load(p)


@pytest.mark.parametrize("style", ["2015", "v5"])
def test_chunked_parse_gives_the_same_walk(tmp_path, monkeypatch, style):
    whole, chunked = load_both(monkeypatch, short_log(tmp_path, style))
    a, b = walk_arrays(whole), walk_arrays(chunked)
    assert a.keys() == b.keys() and len(a) > 10
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    assert whole.meta == chunked.meta and whole.repairs == chunked.repairs


def test_chunked_parse_keeps_only_used_columns(tmp_path):
    p = short_log(tmp_path, "v5", 5.0)
    got = common.read_csv_streamed(p, lambda c: c.split("(")[0] in COLUMNS, chunk_rows=50)
    df, names = got
    assert len(names) == 82 and 30 < df.shape[1] < 45 and len(df) == len(p.read_text().splitlines()) - 1


def test_row_with_too_many_fields_still_fails_naming_its_line(tmp_path, monkeypatch):
    p = short_log(tmp_path, "v5", 5.0)
    lines = p.read_text().split("\n")
    lines[100] += ",1"  # file line 101
    p.write_text("\n".join(lines))
    monkeypatch.setattr(common, "STREAM_MIN_BYTES", 0)
    monkeypatch.setattr(common, "STREAM_CHUNK_ROWS", 16)
    with pytest.raises(LogFormatError, match="Expected 82 fields in line 101, saw 83"):
        walktraj.load(p)


def test_column_typed_differently_between_chunks_matches_whole_parse(tmp_path, monkeypatch):
    # deviceID empty in the first rows (float NaN in early chunks, text later); the pedometer's
    # step count integer in some chunks and a float in one
    p = short_log(tmp_path, "v5", 5.0)
    lines = p.read_text().split("\n")
    head = lines[0].split(",")
    dev, sample = head.index("deviceID(txt)"), head.index("pedometerNumberofSteps(N)")
    for i in range(1, 40):
        r = lines[i].split(",")
        r[dev] = ""
        lines[i] = ",".join(r)
    r = lines[60].split(",")
    r[sample] = "60.5"
    lines[60] = ",".join(r)
    p.write_text("\n".join(lines))
    df, _ = common.read_csv_streamed(p, lambda c: c.split("(")[0] in COLUMNS, chunk_rows=16)
    assert df["deviceID(txt)"].isna().sum() == 39 and df["pedometerNumberofSteps(N)"].dtype == float
    whole, chunked = load_both(monkeypatch, p, chunk_rows=16)
    assert whole.meta == chunked.meta and whole.meta.device == "walktraj_sim"
    assert np.array_equal(whole.pedometer.steps, chunked.pedometer.steps)


def test_file_without_final_newline_takes_the_whole_file_reader(tmp_path, monkeypatch):
    p = short_log(tmp_path, "2015", 5.0)
    text = p.read_text()
    p.write_text(text + text.rsplit("\n", 2)[-2][:40])
    assert common.read_csv_streamed(p, lambda c: True) is None
    whole, chunked = load_both(monkeypatch, p)
    assert [r.kind for r in chunked.repairs] == ["truncated-last-line"] and whole.repairs == chunked.repairs


@pytest.mark.parametrize("cut", [False, True])
def test_zip_member_streamed_gives_the_same_walk(tmp_path, monkeypatch, cut):
    import zipfile

    import walktraj.ingest.sensorlog as sl

    text = short_log(tmp_path, "v5", 5.0).read_text()
    if cut:  # no final newline: the member is read again whole and the cut line repaired
        text += text.rsplit("\n", 2)[-2][:300]
    z = tmp_path / "log.zip"
    with zipfile.ZipFile(z, "w", zipfile.ZIP_DEFLATED) as f:
        f.writestr("SensorLog.csv", text)
    whole = walktraj.load(z)
    streamed = []
    real = sl.read_csv_streamed

    def spy(*a, **k):
        streamed.append(real(*a, **k))
        return streamed[-1]

    monkeypatch.setattr(sl, "read_csv_streamed", spy)
    monkeypatch.setattr(common, "STREAM_MIN_BYTES", 0)
    monkeypatch.setattr(common, "STREAM_CHUNK_ROWS", 16)
    w = walktraj.load(z)
    assert len(streamed) == 1 and (streamed[0] is None) == cut
    a, b = walk_arrays(whole), walk_arrays(w)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    assert whole.meta == w.meta and whole.repairs == w.repairs and len(w.repairs) == cut


def test_types_mixed_inside_a_chunk_fall_back_to_the_whole_file_reader(tmp_path, monkeypatch):
    # pandas converts a chunk in sub-chunks of 8192 rows (82 columns): deviceID empty in the first
    # sub-chunk only makes the column objects inside the first chunk, which must not reach the walk
    cfg = S.suite(1, duration_s=180.0, seed=7)[0].with_(rate_hz=50.0)
    p = S.write_sensorlog(S.simulate_walk(cfg), tmp_path / "v5.csv", style="v5")
    lines = p.read_text().split("\n")
    dev = lines[0].split(",").index("deviceID(txt)")
    for i in range(1, 9000):
        r = lines[i].split(",")
        r[dev] = ""
        lines[i] = ",".join(r)
    p.write_text("\n".join(lines))
    with pytest.raises(Exception, match="mixed types"):
        common.read_csv_streamed(p, lambda c: c.split("(")[0] in COLUMNS, chunk_rows=32768)
    whole, chunked = load_both(monkeypatch, p, chunk_rows=32768)
    assert whole.meta == chunked.meta and whole.meta.device == "walktraj_sim"
