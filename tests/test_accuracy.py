"""The accuracy measures: zero where the estimate is the truth, and they see an error."""
import numpy as np
import pandas as pd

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
