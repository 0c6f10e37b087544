"""The accuracy measures: zero where the estimate is the truth, and they see an error."""
import numpy as np
import pandas as pd
import pytest

from walktraj import accuracy
from walktraj import simulate as S


def _evaluate(tmp_path, **kw):
    cfg = S.suite(2, duration_s=60.0, outage_s=20.0)[1].with_(**kw)
    it = S.write_suite(tmp_path, [cfg])[0]
    return accuracy.evaluate_synthetic(it["log"], it["truth"], it["gyro_calibration"],
                                       it["compass_calibration"], cfg.name)


def test_noise_free_gps_has_zero_track_error(tmp_path):
    res = _evaluate(tmp_path, gps_sigma_m=0.0)
    df = pd.DataFrame(res.rows)
    gps = df[(df.method == "raw GPS") & (df.metric == "track RMSE")].value.item()
    assert gps < 0.02  # metres: only the ms of clock offset between the streams remain
    noisy = pd.DataFrame(_evaluate(tmp_path / "noisy", gps_sigma_m=4.0).rows)
    assert noisy[(noisy.method == "raw GPS") & (noisy.metric == "track RMSE")].value.item() > 1.0


def test_every_metric_for_both_methods(tmp_path):
    df = pd.DataFrame(_evaluate(tmp_path).rows)
    for metric in ("step count error", "distance error", "track RMSE", "outage end error",
                   "heading median |error|"):
        assert {"thesis", "ours"} <= set(df[df.metric == metric].method)
    assert np.isfinite(df.value).all()
    table = accuracy.summary_table(df)
    assert (table["median |error|"] <= table["max"] + 1e-12).all()
    # how much of the walk the GPS distance saw: a share of the true distance
    cover = df[df.metric == "GPS distance coverage"]
    assert list(cover.method) == ["raw GPS"] and 0.0 <= cover.value.item() <= 100.0


def test_real_log_references_that_apply_and_only_those():
    from walktraj import datasets

    loop = pd.DataFrame(accuracy.evaluate_real(datasets.load("phyphox-android-loop"),
                                               datasets.entry("phyphox-android-loop").truth, "phyphox-android-loop"))
    assert set(loop[loop.metric == "step count error"].method) == {"thesis", "ours"}
    assert set(loop[loop.metric == "loop closure error"].method) == {"thesis", "ours", "gyro dead reckoning"}
    # A pedometer count is not ground truth: no step rows for the v5 walk.
    v5 = accuracy.evaluate_real(datasets.load("sensorlog-v5-iphone"), datasets.entry("sensorlog-v5-iphone").truth,
                                "sensorlog-v5-iphone")
    assert not [r for r in v5 if r["metric"] == "step count error"]


def _speed_json(tmp_path, **over):
    import json

    rep = {"rows": 1000, "parse_s": 2.0, "pipeline_s": 1.0, "ratio": 0.5, "peak_mem_mb": 60.0,
           "decoded_mb": 10.0, "stages": {"load": 2.5, "map": "not available"},
           "machine": {"nproc": 2, "cpu": "test cpu", "mem_gb": 4, "load_avg": [0.1, 0.2, 0.3],
                       "python": "3.11", "numpy": "2", "pandas": "3"},
           "date_utc": "2026-01-02T03:04:05+00:00", "commit": "abc"}
    rep.update(over)
    p = tmp_path / "throughput.json"
    p.write_text(json.dumps(rep))
    return p


def test_speed_figures_verdicts_follow_the_targets(tmp_path):
    from walktraj.accuracy import speed_figures

    f = speed_figures(_speed_json(tmp_path)).figures
    assert f["ratio_met"] is True and f["memory_met"] is False  # 60 / 10 = 6x > 5x
    assert np.isclose(f["peak_over_decoded"], 6.0) and f["date"] == "2026-01-02 03:04:05 UTC"
    f2 = speed_figures(_speed_json(tmp_path, ratio=1.5, peak_mem_mb=40.0)).figures
    assert f2["ratio_met"] is False and f2["memory_met"] is True


def test_speed_figures_stage_table_rates_and_unrun_stages(tmp_path):
    from walktraj.accuracy import speed_figures

    st = speed_figures(_speed_json(tmp_path)).stages
    assert st.stage.iloc[0].startswith("pandas.read_csv") and st["samples/s"].iloc[0] == 500
    assert st["samples/s"].iloc[1] == 400
    assert "not available" in st.stage.iloc[2] and np.isnan(st.seconds.iloc[2])


def test_speed_figures_missing_key_names_file_and_key(tmp_path):
    import pytest

    from walktraj.accuracy import speed_figures

    p = _speed_json(tmp_path, ratio=None)
    with pytest.raises(ValueError, match=r"throughput\.json.*ratio"):
        speed_figures(p)
    with pytest.raises(FileNotFoundError):
        speed_figures(tmp_path / "absent.json")


def test_missed_steps_sentence_wording_follows_counts():
    from walktraj.accuracy import missed_steps_sentence as s

    assert s(0, 0) == "our detector missed no true step"
    assert s(1, 1).endswith("1 true step, the first step of a walking bout")
    assert s(1, 0).endswith("1 true step, not the first step of a walking bout")
    assert "none of them" in s(5, 0) and "all of them" in s(5, 5) and "2 of them" in s(5, 2)


def test_gps_floor_of_independent_fixes_is_sigma_over_root_n():
    # correlation time far below the fix interval: n independent fixes, per-axis sigma 3 m
    t = np.arange(50.0)
    assert np.isclose(accuracy.gps_offset_floor(t, 3.0, 1e-3), 3.0 * np.sqrt(2 / 50), rtol=1e-5)


def test_gps_floor_of_one_persistent_error_is_that_error():
    # correlation time far above the walk: the fixes share one error, averaging removes nothing
    t = np.arange(50.0)
    assert np.isclose(accuracy.gps_offset_floor(t, 3.0, 1e9), 3.0 * np.sqrt(2), rtol=1e-4)


def test_gps_floor_matches_the_ar1_formula():
    # 1 Hz fixes of a Gauss-Markov error: 1' S^-1 1 = ((n - 2)(1 - phi) + 2) / ((1 + phi) sigma^2)
    n, sigma, tau = 120, 2.5, 30.0
    phi = np.exp(-1.0 / tau)
    info = ((n - 2) * (1 - phi) + 2) / ((1 + phi) * sigma ** 2)
    assert np.isclose(accuracy.gps_offset_floor(np.arange(float(n)), sigma, tau), np.sqrt(2 / info), rtol=1e-4)


def test_synthetic_walk_gets_gps_floor_rows_below_raw_gps(tmp_path):
    cfg = S.suite(2, duration_s=60.0, outage_s=20.0)[1]
    it = S.write_suite(tmp_path, [cfg])[0]
    df = pd.DataFrame(accuracy.evaluate_synthetic(it["log"], it["truth"], it["gyro_calibration"],
                                                  it["compass_calibration"], cfg.name, config=cfg).rows)
    floor = df[df.method == "GPS floor"].set_index("metric").value
    assert set(floor.index) == {"track RMSE", "track RMSE ratio", "outage end error"}
    assert 0.0 < floor["track RMSE ratio"] < 1.0 and floor["outage end error"] > 0.0 and floor["track RMSE"] > 0.0
    t = accuracy.targets_table(df)
    # the track's floor against the targets: its RMSE in metres over the walk's raw GPS RMSE
    raw = df[(df.method == "raw GPS") & (df.metric == "track RMSE")].value.item()
    assert np.isclose(t.loc[t.unit == "x raw GPS", "GPS floor (RMS over walks)"].item(), floor["track RMSE"] / raw)
    assert np.isnan(t.loc[t.unit == "%", "GPS floor (RMS over walks)"]).all()  # steps and distance: no floor
    assert (t["RMS over walks"] >= t["median"] - 1e-12).all()  # one walk: RMS = |value| = median


def test_speed_figures_say_whether_the_book_build_was_timed(tmp_path):
    from walktraj.accuracy import speed_figures

    assert "did not time" in speed_figures(_speed_json(tmp_path)).figures["book"]
    assert "took 73 s in that run" in speed_figures(_speed_json(tmp_path, book_s=73.2, book_rc=0)).figures["book"]
    assert "failed in that run (exit status 1" in speed_figures(_speed_json(tmp_path, book_s=9.0, book_rc=1)).figures["book"]


def test_withheld_blocks_score_each_method_against_fixes_it_did_not_see():
    from walktraj import datasets, fusion

    w = datasets.load("thesis-2015")
    rows = {(m, k): v for m, k, v in accuracy.withheld_track_errors(w, fusion.prepare(w))}
    assert {m for m, _ in rows} == {"ours", "thesis", "raw GPS"}
    for m in ("ours", "thesis", "raw GPS"):
        assert 0.0 < rows[(m, "track RMSE vs withheld fixes")] <= rows[(m, "track max error vs withheld fixes")]


def test_withheld_blocks_with_exact_fixes_measure_the_dead_reckoning(tmp_path):
    # GPS without error: a withheld fix is the true position, so the EKF's error across a 15 s
    # gap is its dead reckoning's (a metre or two), and raw GPS's straight line cuts the turns.
    # On three walks, so that no one draw decides: on each the straight line's worst error is
    # the larger; its RMSE is the larger on average (on a walk with few turns in its gaps a
    # straight line can do as well: the filter still weighs the fixes by the accuracy they
    # report, a few metres, not by their true error of zero).
    import walktraj
    from walktraj import fusion

    ratios = []
    for i, c in enumerate(S.suite(4, duration_s=150.0, outage_s=20.0)[1:]):
        cfg = c.with_(gps_sigma_m=0.0, gps_outages=())
        w = walktraj.load(S.write_suite(tmp_path / str(i), [cfg], calibration=False)[0]["log"])
        rows = {(m, k): v for m, k, v in accuracy.withheld_track_errors(w, fusion.prepare(w))}
        assert rows[("raw GPS", "track max error vs withheld fixes")] > rows[("ours", "track max error vs withheld fixes")]
        ratios.append(rows[("ours", "track RMSE vs withheld fixes")] / rows[("raw GPS", "track RMSE vs withheld fixes")])
    assert np.mean(ratios) < 0.9


def test_outage_drift_leaves_out_the_error_the_fixes_set(tmp_path):
    # A GPS offset of ~15 m that hardly changes (correlation time 1e6 s): the track starts the
    # outage that far off, so the end error is large, but the dead reckoning adds little to it.
    df = pd.DataFrame(_evaluate(tmp_path, gps_sigma_m=15.0, gps_tau_s=1e6).rows)
    for method in ("thesis", "ours"):
        end = df[(df.method == method) & (df.metric == "outage end error")].value.item()
        drift = df[(df.method == method) & (df.metric == "outage drift")].value.item()
        assert end > 20.0 and 0.0 <= drift < 10.0  # % of the distance walked in the outage


def _walk_with_fixes_moved_after(walk, t_s, east_m):
    """``walk`` with every fix from ``t_s`` on moved ``east_m`` east (the GPS the walk has after)."""
    from dataclasses import replace

    g = walk.gps
    moved = g.t >= t_s
    dlon = np.degrees(east_m / (6371000.0 * np.cos(np.radians(g.lat))))
    return replace(walk, gps=replace(g, lon=np.where(moved, g.lon + dlon, g.lon)))


def test_outage_fitted_before_it_does_not_see_the_fixes_after_its_start(tmp_path):
    # Fixes after the outage's start moved 30 m: the run that fits only on the fixes before it
    # ends the outage exactly where it did; the default causal filter, whose walk-level fits
    # (step length, GPS error model) use the later fixes too, does not.
    import walktraj
    from walktraj import fusion

    cfg = S.suite(2, duration_s=100.0, outage_s=40.0)[1]
    it = S.write_suite(tmp_path, [cfg])[0]
    w = walktraj.load(it["log"])
    a, b = it["truth"].gps_outages[0]
    t_end = w.gps.t[w.gps.t >= b][0]
    ends = {}
    for key, walk in (("as logged", w), ("moved", _walk_with_fixes_moved_after(w, a, 30.0))):
        src = fusion.prepare(walk)
        before = accuracy._fitted_before(walk, src, a)
        ends[key] = {m: np.array(tr.at(t_end - 1e-3)) for m, tr in before.items()}
        ends[key]["default"] = np.array(fusion.run_track(walk, "ekf", sources=src, smooth=False).track.at(t_end - 1e-3))
    for method in ("ours", "thesis"):
        assert np.allclose(ends["as logged"][method], ends["moved"][method], atol=1e-6)  # metres
    assert np.hypot(*(ends["as logged"]["default"] - ends["moved"]["default"])) > 0.01


def test_outage_fitted_before_rows_for_both_methods(tmp_path):
    df = pd.DataFrame(_evaluate(tmp_path).rows)
    for metric in accuracy.OUTAGE_FITTED_BEFORE:
        rows = df[df.metric == metric]
        assert set(rows.method) == {"thesis", "ours"} and set(rows.unit) == {"% of distance in outage"}
        assert np.isfinite(rows.value).all() and (rows.value >= 0).all()


def test_oracle_runs_first_run_is_ours_as_evaluated(tmp_path):
    cfg = S.suite(2, duration_s=60.0, outage_s=20.0)[1]
    it = S.write_suite(tmp_path, [cfg])[0]
    args = (it["log"], it["truth"], it["gyro_calibration"], it["compass_calibration"], cfg.name)
    ev = pd.DataFrame(accuracy.evaluate_synthetic(*args).rows)
    ratio = accuracy.rmse_ratio(ev)
    want = ratio[ratio.method == "ours"].value.item()
    oracle = pd.DataFrame(accuracy.oracle_runs(*args))
    got = oracle[(oracle.variant == "ours") & (oracle.metric == "track RMSE ratio")].value.item()
    assert np.isclose(got, want, rtol=1e-9)
    drift = ev[(ev.method == "ours") & (ev.metric == "outage drift")].value.item()
    assert np.isclose(oracle[(oracle.variant == "ours") & (oracle.metric == "outage drift")].value.item(), drift)


def _truth_line(n=200):
    """A straight walk east at 1.3 m/s, sampled at 10 Hz: (truth, east, north)."""
    from types import SimpleNamespace

    t = np.arange(n) / 10.0
    return SimpleNamespace(t=t), 1.3 * t, np.zeros(n)


def test_track_error_parts_of_a_shifted_truth_are_all_offset():
    from walktraj.track import Track

    truth, te, tn = _truth_line()
    off, shape = accuracy.track_error_parts(Track(truth.t, te + 3.0, tn - 4.0, "shifted"), truth, te, tn)
    assert np.isclose(off, 5.0, atol=1e-9) and shape < 1e-9


def test_track_error_parts_of_a_zero_mean_wiggle_are_all_shape():
    from walktraj.track import Track

    truth, te, tn = _truth_line()
    wiggle = 2.0 * np.sin(2 * np.pi * 4 * np.arange(len(te)) / len(te))  # four whole cycles: mean 0
    off, shape = accuracy.track_error_parts(Track(truth.t, te, tn + wiggle, "wiggle"), truth, te, tn)
    assert off < 1e-9 and np.isclose(shape, 2.0 / np.sqrt(2), rtol=1e-9)  # a sine's RMS: amplitude / sqrt 2


def test_track_error_parts_squared_add_up_to_the_rmse_squared():
    from walktraj.track import Track

    truth, te, tn = _truth_line()
    rng = np.random.default_rng(7)
    tr = Track(truth.t, te + 1.0 + rng.normal(0, 2, len(te)), tn - 0.5 + rng.normal(0, 1, len(te)), "noisy")
    off, shape = accuracy.track_error_parts(tr, truth, te, tn)
    assert off > 0.5 and shape > 1.0
    assert np.isclose(off ** 2 + shape ** 2, accuracy._track_rmse(tr, truth, te, tn) ** 2, rtol=1e-12)


def test_oracle_track_parts_make_up_each_runs_ratio(tmp_path):
    cfg = S.suite(2, duration_s=60.0, outage_s=20.0)[1]
    it = S.write_suite(tmp_path, [cfg])[0]
    o = pd.DataFrame(accuracy.oracle_runs(it["log"], it["truth"], it["gyro_calibration"], it["compass_calibration"]))
    wide = o[o.unit == "x raw GPS"].pivot(index="variant", columns="metric", values="value")
    assert list(wide.columns) == sorted(("track RMSE ratio",) + accuracy.TRACK_PARTS)
    parts = np.hypot(wide[accuracy.TRACK_PARTS[0]], wide[accuracy.TRACK_PARTS[1]])
    assert np.allclose(parts, wide["track RMSE ratio"], rtol=1e-9)
    assert (wide[accuracy.TRACK_PARTS[1]] > 0).all()


def test_noise_sensitivity_at_factor_one_is_ours_as_evaluated(tmp_path):
    cfg = S.suite(2, duration_s=60.0, outage_s=20.0)[1]
    it = S.write_suite(tmp_path, [cfg])[0]
    ev = pd.DataFrame(accuracy.evaluate_synthetic(it["log"], it["truth"], it["gyro_calibration"],
                                                  it["compass_calibration"], cfg.name).rows)
    ratio = accuracy.rmse_ratio(ev)
    want = ratio[ratio.method == "ours"].value.item()
    drift = ev[(ev.method == "ours") & (ev.metric == "outage drift")].value.item()
    ns = accuracy.noise_sensitivity([it], [0.5, 1.0, 2.0])
    assert set(ns.group) == set(accuracy.NOISE_GROUPS) and len(ns) == 3 * len(accuracy.NOISE_GROUPS)
    one = ns[ns.factor == 1.0]
    assert np.allclose(one["track RMSE ratio"], want, rtol=1e-9) and np.allclose(one["outage drift"], drift)
    every = ns[ns.group == "all of them"].set_index("factor")["track RMSE ratio"]
    assert abs(every[0.5] - every[1.0]) > 1e-4 and abs(every[2.0] - every[1.0]) > 1e-4  # the factor is applied


def test_noise_sensitivity_names_a_misspelt_noise_term():
    with pytest.raises(AttributeError, match="heading_rw"):
        accuracy.noise_sensitivity([], [1.0], {"typo": ("heading_rw",)})


def test_outage_noise_sensitivity_at_factor_one_is_the_outage_evaluation(tmp_path):
    from walktraj import fusion, load

    cfg = S.suite(2, duration_s=150.0, outage_s=30.0)[1]
    it = S.write_suite(tmp_path, [cfg])[0]
    src = fusion.prepare(load(it["log"]), load(it["gyro_calibration"]), load(it["compass_calibration"]))
    ev = fusion.outage_evaluation(src, durations=(30.0,), thesis_configs=())
    want = ev[ev.method == "EKF"].error_m
    assert len(want) >= 2
    ns = accuracy.outage_noise_sensitivity(src, [0.5, 1.0], {"steps": accuracy.NOISE_GROUPS["steps"]}, duration_s=30.0)
    got = ns.set_index("factor")
    assert got.loc[1.0, "outages"] == len(want) and np.isclose(got.loc[1.0, "outage end error"], want.median())
    assert got.loc[0.5, "outage end error"] != got.loc[1.0, "outage end error"]


def test_oracle_trusting_the_true_inputs_drifts_less_than_ours(tmp_path):
    # a 60 s outage, where the dead reckoning's drift dominates (over 20 s one walk's need not show it)
    cfg = S.suite(2, duration_s=120.0, outage_s=60.0)[1]
    it = S.write_suite(tmp_path, [cfg])[0]
    o = pd.DataFrame(accuracy.oracle_runs(it["log"], it["truth"], it["gyro_calibration"], it["compass_calibration"]))
    drift = o[o.metric == "outage drift"].set_index("variant").value
    assert set(drift.index) == set(accuracy.ORACLE_VARIANTS) - {"ideal: trusted, exact GPS error model"}  # no config
    assert drift["true direction and step lengths, trusted"] < drift["ours"]


def test_oracle_ideal_run_needs_the_config_and_drifts_less_than_ours(tmp_path):
    # a 60 s outage, where the dead reckoning's drift dominates (over 20 s one walk's need not show it)
    cfg = S.suite(2, duration_s=120.0, outage_s=60.0)[1]
    it = S.write_suite(tmp_path, [cfg])[0]
    o = pd.DataFrame(accuracy.oracle_runs(it["log"], it["truth"], it["gyro_calibration"], it["compass_calibration"],
                                          config=cfg))
    drift = o[o.metric == "outage drift"].set_index("variant").value
    assert set(drift.index) == set(accuracy.ORACLE_VARIANTS)
    assert drift["ideal: trusted, exact GPS error model"] < drift["ours"]


def test_track_ratio_rms_over_walks_is_a_ratio_of_rms_errors():
    # Two walks: ours 1 m over raw 1 m, and 2 m over raw 10 m. The RMS of the per-walk ratios
    # would be sqrt((1 + 0.04) / 2) = 0.72; the ratio of the RMS errors is sqrt(5 / 101) = 0.222.
    rows = [{"walk": w, "method": m, "metric": "track RMSE", "value": v, "unit": "m", "rate_hz": 50.0}
            for w, m, v in (("a", "ours", 1.0), ("a", "raw GPS", 1.0), ("b", "ours", 2.0), ("b", "raw GPS", 10.0))]
    t = accuracy.targets_table(pd.DataFrame(rows))
    row = t[t.unit == "x raw GPS"].iloc[0]
    assert np.isclose(row["RMS over walks"], np.sqrt(5.0 / 101.0)) and np.isclose(row["median"], 0.6)


def test_suite_figures_of_a_noise_free_gps_suite_have_zero_raw_gps_error(tmp_path):
    cfgs = [c.with_(gps_sigma_m=0.0) for c in S.suite(2, duration_s=60.0, outage_s=20.0)]
    suite = S.write_suite(tmp_path, cfgs)
    fig = accuracy.suite_figures(accuracy.evaluate_suite(suite), suite)
    assert list(fig) == list(accuracy.SUITE_FIGURES) and fig["walks"] == 2
    assert fig["raw GPS RMSE (median m)"] < 0.02  # metres: clock offsets between streams only
    assert np.isclose(fig["median outage start (s)"], np.median([it["truth"].gps_outages[0][0] for it in suite]))


def test_tau_sensitivity_has_one_row_per_walk_and_tau_and_depends_on_tau(tmp_path):
    suite = S.write_suite(tmp_path, S.suite(1, duration_s=60.0, outage_s=20.0))
    sens = accuracy.tau_sensitivity(suite, (5.0, 200.0))
    assert len(sens) == 2 and set(sens["tau (s)"]) == {5.0, 200.0}
    assert not np.isclose(*sens["track RMSE ratio"])
    # the walk's own correlation time, which the default run uses, is reported beside
    from walktraj import fusion, load

    it = suite[0]
    inp = fusion.ekf_inputs(fusion.prepare(load(it["log"]), load(it["gyro_calibration"]), load(it["compass_calibration"])))
    assert np.allclose(sens["measured tau (s)"], inp.gps_tau_s) and np.isfinite(inp.gps_tau_s)


def test_gps_floor_of_exact_fixes_is_zero():
    assert accuracy.gps_offset_floor(np.arange(10.0), 0.0, 30.0) == 0.0


def test_with_turns_replaces_only_the_gyro_heading_changes():
    from walktraj import fusion

    t = np.arange(0.0, 20.0, 0.5)
    inp = fusion.EKFInputs(t=t, d_m=np.full(len(t), 0.7), dh_rad=np.full(len(t), 0.01), gps_e=np.full(len(t), np.nan),
                           gps_n=np.full(len(t), np.nan), gps_sd=np.full(len(t), np.nan),
                           gps_withheld=np.zeros(len(t), bool), compass_rad=np.full(len(t), np.nan),
                           h0_rad=0.0, h0_sd_rad=0.1)
    heading_deg = (350.0 + 3.0 * np.arange(0.0, 20.0, 0.1)) % 360.0  # 3 deg/s clockwise, through north
    out = accuracy._with_turns(inp, np.arange(0.0, 20.0, 0.1), heading_deg)
    assert np.allclose(out.dh_rad[1:], np.radians(1.5)) and out.dh_rad[0] == 0.0
    assert np.array_equal(out.d_m, inp.d_m)


def test_median_interval_holds_the_median_and_narrows_with_more_walks():
    rng = np.random.default_rng(4)
    few, many = rng.normal(0.65, 0.15, 12), rng.normal(0.65, 0.15, 400)
    lo, hi = accuracy.median_interval(few)
    assert lo < np.median(few) < hi
    lo2, hi2 = accuracy.median_interval(many)
    assert lo2 < np.median(many) < hi2 and (hi2 - lo2) < 0.5 * (hi - lo)
    # seeded: the same figures from build to build
    assert accuracy.median_interval(few) == (lo, hi)


def test_median_interval_of_equal_values_and_of_too_few():
    assert accuracy.median_interval(np.zeros(12)) == (0.0, 0.0)
    assert all(np.isnan(accuracy.median_interval([0.7])))


def test_targets_table_bounds_each_median_by_its_interval(tmp_path):
    df = pd.DataFrame(_evaluate(tmp_path).rows + _evaluate(tmp_path / "b", seed=7, name="another").rows)
    t = accuracy.targets_table(df)
    assert list(t.metric) == list(accuracy.TARGETS)
    assert (t["median, 95 % low"] <= t["median"] + 1e-12).all() and (t["median"] <= t["median, 95 % high"] + 1e-12).all()


def test_accuracy_suite_benchmark_writes_what_the_chapter_reads(tmp_path, capsys):
    # the benchmark's saved JSON goes through large_suite_table; its figures are the targets
    # table's on the same walks
    import importlib.util
    import json
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "accuracy_suite", Path(__file__).resolve().parents[1] / "benchmarks" / "accuracy_suite.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = tmp_path / "suite.json"
    assert bench.main(["--walks", "2", "--duration", "40", "--outage", "15", "--jobs", "1", "--save", str(out)]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    table = accuracy.large_suite_table([out])
    assert table.walks.item() == 2 and np.isclose(table["track ratio (median)"].item(),
                                                  last["targets"]["track RMSE ratio"]["median"])
    assert table["track ratio, 95 % low"].item() <= table["track ratio (median)"].item() <= table["track ratio, 95 % high"].item()
    assert np.isclose(table["outage end, fits before it (median %)"].item(), last["outage_end_fitted_before_median"])
    # a file that is not the benchmark's says which and what is missing
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"walks": 2}))
    with pytest.raises(ValueError, match=r"bad\.json: no targets"):
        accuracy.large_suite_table([bad])


def test_interval_words_place_the_limit():
    assert accuracy.interval_words(0.5, 0.7, 0.6) == "lies inside the interval"
    assert accuracy.interval_words(0.4, 0.55, 0.6).startswith("lies above the interval: met")
    assert accuracy.interval_words(0.62, 0.7, 0.6).startswith("lies below the interval: missed")
