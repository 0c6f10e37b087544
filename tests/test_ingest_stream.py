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
    with pytest.raises(LogFormatError, match="line 101: 83 fields, expected 82 like the header"):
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


def _random_csv(rng, nfields, padded):
    """Lines of 1..nfields+1 fields, some empty, some (when ``padded``) starting with a space or tab."""
    cells = ["", "1", "2.5", "abc"] + ([" 7", "\tx"] if padded else [])
    lines = []
    for _ in range(int(rng.integers(1, 40))):
        k = int(rng.choice([nfields] * 5 + [max(1, nfields - 1), nfields + 1, 1]))
        lines.append(",".join(str(rng.choice(cells)) for _ in range(k)))
    return "\n".join(lines) + str(rng.choice(["", "\n"]))


@pytest.mark.parametrize("block", [1, 2, 3, 7, 64, 4096])
def test_field_scan_matches_counting_line_by_line(tmp_path, block):
    # seeded random files; every block size so that lines and "sep + space" pairs straddle blocks
    rng = np.random.default_rng(block)
    p = tmp_path / "f.csv"
    seen = set()
    for trial in range(150):
        nf = int(rng.integers(1, 7))
        text = _random_csv(rng, nf, padded=trial % 3 == 0)
        p.write_text(text)
        lines = text.split("\n")
        too_many = any(line.count(",") > nf - 1 for line in lines)
        padded = any(f[:1] in (" ", "\t") for line in lines for f in line.split(","))
        got = common.scan_fields(p, ",", nf, block_bytes=block)
        assert (got.quoted, got.too_many, got.padded) == (False, too_many, padded)
        seen.add((too_many, padded))
    assert len(seen) == 4  # every combination occurred


def test_field_scan_reports_quotes(tmp_path):
    p = tmp_path / "q.csv"
    p.write_text('a,b\n1,"2,3"\n')
    assert common.scan_fields(p, ",", 2).quoted


def _edit_rows(p, column, value, rows):
    lines = p.read_text().split("\n")
    i = lines[0].split(",").index(column)
    for r in rows:
        cells = lines[r].split(",")
        cells[i] = value(cells[i])
        lines[r] = ",".join(cells)
    p.write_text("\n".join(lines))


@pytest.mark.parametrize("edit", ["padded", "quoted"])
def test_padded_or_quoted_fields_give_the_whole_file_walk(tmp_path, monkeypatch, edit):
    # the fast path parses without skipinitialspace and counts separators; a space after a
    # separator or a quoted field makes it parse again the careful way, with the same result
    p = short_log(tmp_path, "v5", 5.0)
    if edit == "padded":
        _edit_rows(p, "accelerometerAccelerationX(G)", lambda v: " " + v, range(5, 60))
        _edit_rows(p, "deviceID(txt)", lambda v: "  " + v, range(1, 30))
    else:
        _edit_rows(p, "deviceID(txt)", lambda v: f'"{v}"', range(1, 30))
    scan = common.scan_fields(p, ",", 82)
    assert (scan.padded, scan.quoted) == (edit == "padded", edit == "quoted")
    whole, chunked = load_both(monkeypatch, p, chunk_rows=16)
    a, b = walk_arrays(whole), walk_arrays(chunked)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    assert whole.meta == chunked.meta and whole.meta.device == "walktraj_sim"


@pytest.mark.parametrize("variant", ["crlf", "bom", "bom+crlf", "blank lines at the end"])
def test_fast_path_takes_crlf_bom_and_blank_lines(tmp_path, monkeypatch, variant):
    # the separator scan and the usecols parse (not a fallback) give the whole-file reader's walk
    raw = short_log(tmp_path, "v5", 5.0).read_bytes()
    if "crlf" in variant:
        raw = raw.replace(b"\n", b"\r\n")
    if "bom" in variant:
        raw = b"\xef\xbb\xbf" + raw
    if "blank" in variant:
        raw += b"\n\n"
    p = tmp_path / "variant.csv"
    p.write_bytes(raw)
    got = common.read_csv_streamed(p, lambda c: c.split("(")[0] in COLUMNS, chunk_rows=16)
    assert got is not None and got[1][0] == "loggingTime(txt)" and "loggingTime(txt)" in got[0]
    whole, chunked = load_both(monkeypatch, p, chunk_rows=16)
    a, b = walk_arrays(whole), walk_arrays(chunked)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    assert whole.meta == chunked.meta and whole.repairs == chunked.repairs


def test_row_with_too_few_fields_fails_naming_its_line(tmp_path, monkeypatch):
    """usecols would fill a short row's missing kept cells with NaN, silently: the scan sees it."""
    p = short_log(tmp_path, "v5", 5.0)
    lines = p.read_text().split("\n")
    lines[100] = lines[100].rsplit(",", 3)[0]  # file line 101, three fields short
    p.write_text("\n".join(lines))
    monkeypatch.setattr(common, "STREAM_MIN_BYTES", 0)
    monkeypatch.setattr(common, "STREAM_CHUNK_ROWS", 16)
    with pytest.raises(LogFormatError, match="line 101: 79 fields, expected 82 like the header"):
        walktraj.load(p)


@pytest.mark.parametrize("block", [7, 64, 4096])
def test_scan_sees_a_short_line_but_not_a_blank_one(tmp_path, block):
    p = tmp_path / "x.csv"
    p.write_bytes(b"a,b,c\r\n1,2,3\r\n\r\n\n4,5,6\r\n")
    assert not common.scan_fields(p, ",", 3, block_bytes=block).too_few
    p.write_bytes(b"a,b,c\n1,2,3\n4,5\n6,7,8\n")
    assert common.scan_fields(p, ",", 3, block_bytes=block).too_few
