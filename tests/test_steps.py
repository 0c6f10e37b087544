"""Step detection and step length: synthetic walks with known steps, then the real logs."""
import numpy as np
import pytest

from walktraj import datasets, steps
from walktraj.walk import G0, GPS, Accelerometer, Metadata, Walk


def synthetic_walk(fs, cadence_hz, bouts=((5.0, 45.0),), duration_s=None, seed=0, tilt_deg=30.0,
                   amp_mps2=2.0, noise_mps2=0.05, handling_at_s=(), jitter=0.1, first_step_gain=1.0):
    """A phone held at a tilt, walking in ``bouts`` at ``cadence_hz``, still in between.

    The vertical acceleration of a bout is ``A sin(2 pi phi)`` plus a heel-strike harmonic and a
    stride sway, with the phase ``phi`` advancing one per step; a step is where ``phi`` crosses
    k + 1/4 (the fundamental's crest). Cadence drifts by +-5 % during a bout. Returns the walk and
    the true step times (s). ``first_step_gain`` scales each bout's first step (a soft step off
    a standstill).
    """
    rng = np.random.default_rng(seed)
    duration_s = duration_s or bouts[-1][1] + 5.0
    n = int(duration_s * fs)
    # Timestamps jitter by a fraction of the interval, as phone logs do.
    t = np.arange(n) / fs + rng.uniform(-jitter, jitter, n) / fs
    t = np.sort(t - t[0])
    a_v = np.zeros(n)
    truth = []
    for b0, b1 in bouts:
        inside = (t >= b0) & (t < b1)
        tt = t[inside] - b0
        f = cadence_hz * (1 + 0.05 * np.sin(2 * np.pi * tt / 17.0))
        phi = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(tt))])
        # A bout is whole steps: it stops where the phase last passes an integer.
        whole = phi <= np.floor(phi[-1])
        a_v[inside] = whole * amp_mps2 * (np.sin(2 * np.pi * phi) + 0.3 * np.sin(4 * np.pi * phi + 0.5)
                                          + 0.2 * np.sin(np.pi * phi)) * np.where(phi < 1.0, first_step_gain, 1.0)
        k = np.arange(0, np.floor(phi[-1]))
        truth.append(b0 + np.interp(k + 0.25, phi, tt))
    for th in handling_at_s:  # picking the phone up: a big, single, non-periodic jolt
        a_v += 4.0 * np.exp(-0.5 * ((t - th) / 0.3) ** 2)
    tilt = np.radians(tilt_deg)
    up = np.array([0.0, np.sin(tilt), np.cos(tilt)])  # gravity's direction in the device frame
    xyz = (G0 + a_v)[:, None] * up + rng.normal(0, noise_mps2, (n, 3))
    walk = Walk(source="synthetic", meta=Metadata(format="synthetic"), accel=Accelerometer(t=t, xyz=xyz))
    return walk, np.concatenate(truth)


@pytest.mark.parametrize("fs,cadence", [(15, 1.6), (17.2, 2.0), (50, 1.8), (100, 2.2), (400, 1.5)])
def test_default_count_exact_at_every_rate(fs, cadence):
    walk, truth = synthetic_walk(fs, cadence, seed=int(fs))
    r = steps.detect_steps(walk)
    assert r.count == len(truth)


@pytest.mark.parametrize("fs,cadence", [(15, 1.6), (17.2, 2.0), (100, 2.2), (400, 1.5)])
def test_default_step_times_within_a_tenth_of_a_step(fs, cadence):
    walk, truth = synthetic_walk(fs, cadence, seed=int(fs) + 1)
    r = steps.detect_steps(walk)
    assert r.count == len(truth)
    assert np.allclose(r.times_s, truth, atol=0.1 / cadence)


@pytest.mark.parametrize("fs,cadence", [(17.2, 1.8), (50, 2.0), (100, 1.6)])
def test_soft_first_step_of_each_bout_is_counted(fs, cadence):
    # each bout's first step at 35 % of the swing (the simulator's floor), below the walking test
    walk, truth = synthetic_walk(fs, cadence, bouts=((8.0, 30.0), (40.0, 60.0)), duration_s=70.0,
                                 seed=7, first_step_gain=0.35)
    r = steps.detect_steps(walk)
    assert r.count == len(truth)
    first = truth[np.r_[True, np.diff(truth) > 2.0]]
    assert np.abs(r.times_s[:, None] - first[None, :]).min(axis=0).max() < 0.1 / cadence


@pytest.mark.parametrize("fs", [15, 100])
def test_stillness_and_handling_count_no_steps(fs):
    walk, truth = synthetic_walk(fs, 1.8, bouts=((10.0, 30.0), (50.0, 70.0)), duration_s=90.0,
                                 handling_at_s=(40.0, 80.0), seed=3)
    r = steps.detect_steps(walk)
    assert r.count == len(truth)
    still = ((r.times_s > 32) & (r.times_s < 48)) | (r.times_s > 72)
    assert not still.any()


def test_walking_segments_cover_the_bouts():
    walk, _ = synthetic_walk(50, 1.8, bouts=((10.0, 30.0), (50.0, 70.0)), duration_s=80.0, seed=4)
    r = steps.detect_steps(walk)
    assert len(r.walking) == 2
    assert np.allclose(np.array(r.walking), [[10, 30], [50, 70]], atol=2.5)
    assert np.isclose(r.walking_time_s, 40.0, atol=5.0)


@pytest.mark.parametrize("cadence", [1.2, 1.8, 2.6])
def test_cadence_is_measured(cadence):
    walk, truth = synthetic_walk(100, cadence, seed=5)
    r = steps.detect_steps(walk)
    assert np.isclose(r.cadence_hz, cadence, rtol=0.03)


def test_default_is_independent_of_tilt():
    counts = {steps.detect_steps(synthetic_walk(50, 1.9, tilt_deg=d, seed=6)[0]).count for d in (0, 45, 80)}
    truth = len(synthetic_walk(50, 1.9, seed=6)[1])
    assert counts == {truth}


def test_dominant_frequency_of_a_sinusoid():
    fs = 40.0
    t = np.arange(0, 30, 1 / fs)
    assert np.isclose(steps.spectral_cadence(np.sin(2 * np.pi * 1.73 * t), fs), 1.73, atol=0.01)


def thesis_synthetic(fs=17.2, cadence=2.0, duration_s=30.0, roll_amp_deg=6.0):
    """A level phone whose roll (ay tilt) swings ``roll_amp_deg`` once per step; iOS sign flipped."""
    t = np.arange(0, duration_s, 1 / fs)
    roll = np.radians(roll_amp_deg) * np.sin(2 * np.pi * cadence * t)
    ios = np.column_stack([np.zeros_like(t), np.sin(roll), -np.cos(roll)])
    walk = Walk(source="synthetic", meta=Metadata(format="synthetic"), accel=Accelerometer(t=t, xyz=-ios * G0))
    n_crests = int(np.sum(np.diff(np.floor(cadence * t - 0.25)) > 0))
    return walk, n_crests


def test_thesis_counts_roll_crests():
    walk, n = thesis_synthetic()
    r = steps.detect_steps(walk, method="thesis")
    assert abs(r.count - n) <= 1
    assert np.isclose(r.time_per_step_s, 0.5, atol=1 / 17.2)


def test_thesis_misses_steps_below_its_prominence():
    walk, _ = thesis_synthetic(roll_amp_deg=1.0)  # 2 degrees peak to trough < 3 degrees
    assert steps.detect_steps(walk, method="thesis").count == 0


def test_thesis_gaps_capped():
    walk, _ = thesis_synthetic(cadence=1.0)  # 1 s between steps
    r = steps.detect_steps(walk, method="thesis")
    assert np.all(r.intervals_s <= steps.THESIS_MAX_GAP_S + 1e-12)


def test_unknown_method_raises():
    walk, _ = thesis_synthetic()
    with pytest.raises(ValueError, match="method"):
        steps.detect_steps(walk, method="magic")


# ---------------------------------------------------------------- step length

def test_weinberg_formula():
    assert np.allclose(steps.weinberg(np.array([16.0, 81.0]), k=0.5), [1.0, 1.5])


def test_fixed_models():
    walk, _ = synthetic_walk(50, 1.8, seed=7)
    r = steps.detect_steps(walk)
    assert np.allclose(steps.step_lengths(walk, r, "thesis-text"), 0.65)
    assert np.allclose(steps.step_lengths(walk, r, "thesis-program"), 0.7)
    assert np.allclose(steps.step_lengths(walk, r, "fixed", length_m=0.8), 0.8)


def test_step_speed_is_length_over_interval():
    walk, _ = synthetic_walk(50, 2.0, seed=8)
    r = steps.detect_steps(walk)
    v = steps.step_speed(r, 0.7)
    assert np.isclose(np.median(v), 0.7 * 2.0, rtol=0.05)


def with_gps(walk, speed_mps, acc_m=5.0, start_lat=-33.888, start_lon=151.19):
    """Add a 1 Hz GPS stream walking due north at ``speed_mps``."""
    t = np.arange(0, walk.duration_s, 1.0)
    north = speed_mps * t
    lat = start_lat + np.degrees(north / 6_356_752.0)
    nan = np.full(len(t), np.nan)
    walk.gps = GPS(t=t, lat=lat, lon=np.full(len(t), start_lon), alt_m=nan, speed_mps=np.full(len(t), speed_mps),
                   course_deg=np.zeros(len(t)), h_acc_m=np.full(len(t), acc_m), v_acc_m=nan)
    return walk


def test_gps_calibration_recovers_k():
    walk, _ = synthetic_walk(50, 2.0, bouts=((0.0, 60.0),), duration_s=60.0, seed=9)
    walk = with_gps(walk, speed_mps=1.4)
    r = steps.detect_steps(walk)
    fit = steps.calibrate_weinberg(walk, r, source="path")
    gd = steps.gps_distance(walk)
    (a, b), = gd.stretches
    inside = (r.times_s >= a) & (r.times_s <= b)
    expected = gd.distance_m / np.sum(r.amplitude_mps2[inside] ** 0.25)
    assert np.isclose(fit.k, expected, rtol=1e-9)
    # and the calibrated lengths add up to the GPS distance over the stretch
    assert np.isclose(steps.step_lengths(walk, r, "gps").sum(), gd.distance_m, rtol=0.03)


def test_speed_calibration_ignores_correlated_position_error():
    # 1 Hz fixes whose position error is a slow drift (+6 m over the minute, as Gauss-Markov GPS
    # error does), with an unbiased speed: the path length is 10 % long, the speed fit is not.
    walk, _ = synthetic_walk(50, 2.0, bouts=((0.0, 60.0),), duration_s=60.0, seed=9)
    walk = with_gps(walk, speed_mps=1.0)
    drift = 0.1 * walk.gps.t
    walk.gps.lat = walk.gps.lat + np.degrees(drift / 6_356_752.0)
    r = steps.detect_steps(walk)
    speed, path = steps.calibrate_weinberg(walk, r, "speed"), steps.calibrate_weinberg(walk, r, "path")
    assert speed.source == "speed" and path.source == "path"
    walked = 1.0 * (r.times_s[-1] - r.times_s[0] + 1.0 / r.cadence_hz)
    assert np.isclose(np.sum(speed.k * r.amplitude_mps2 ** 0.25), walked, rtol=0.03)
    assert path.k > 1.07 * speed.k


def test_gps_distance_of_straight_line():
    walk, _ = synthetic_walk(20, 2.0, bouts=((0.0, 60.0),), duration_s=61.0, seed=10)
    gd = steps.gps_distance(with_gps(walk, speed_mps=1.5))
    assert np.isclose(gd.distance_m, 1.5 * 60.0, rtol=0.02)


def test_bad_gps_is_not_used():
    walk, _ = synthetic_walk(20, 2.0, bouts=((0.0, 60.0),), duration_s=61.0, seed=11)
    walk = with_gps(walk, speed_mps=1.5, acc_m=35.0)
    r = steps.detect_steps(walk)
    assert steps.calibrate_weinberg(walk, r) is None
    with pytest.raises(ValueError, match="GPS"):
        steps.step_lengths(walk, r, "gps")


def test_gps_displacement_over_speed_is_one_when_they_agree_and_shows_a_low_speed():
    walk, _ = synthetic_walk(20, 2.0, bouts=((0.0, 60.0),), duration_s=61.0, seed=10)
    walk = with_gps(walk, speed_mps=1.5)
    agree = steps.gps_displacement_over_speed(walk, (10.0, 30.0))
    assert np.allclose(list(agree.values()), 1.0, rtol=0.01)
    walk.gps.speed_mps = 0.9 * walk.gps.speed_mps  # a receiver whose speed reads 10 % low
    low = steps.gps_displacement_over_speed(walk, (10.0,))
    assert np.isclose(low[10.0], 1 / 0.9, rtol=0.01)
    # windows longer than the fixes span, and bad fixes, give NaN rather than a number
    assert np.isnan(steps.gps_displacement_over_speed(walk, (120.0,))[120.0])
    assert np.isnan(steps.gps_displacement_over_speed(with_gps(walk, 1.5, acc_m=35.0), (10.0,))[10.0])


def test_white_noise_displacement_ratio_predicts_the_ratio_white_noise_makes():
    walk, _ = synthetic_walk(20, 2.0, bouts=((0.0, 200.0),), duration_s=201.0, seed=11)
    walk = with_gps(walk, speed_mps=1.0)
    assert np.allclose(list(steps.white_noise_displacement_ratio(walk, 0.0, (5.0, 10.0)).values()), 1.0)
    sigma = 1.0
    rng = np.random.default_rng(3)
    lat0 = float(walk.gps.lat[0])
    walk.gps.lat = walk.gps.lat + np.degrees(rng.normal(0, sigma, len(walk.gps.t)) / 6_356_752.0)
    walk.gps.lon = walk.gps.lon + np.degrees(rng.normal(0, sigma, len(walk.gps.t))
                                             / (6_378_137.0 * np.cos(np.radians(lat0))))
    seen = steps.gps_displacement_over_speed(walk, (5.0, 10.0))
    expected = steps.white_noise_displacement_ratio(walk, sigma, (5.0, 10.0))
    assert expected[5.0] > expected[10.0] > 1.0
    for w in (5.0, 10.0):
        assert np.isclose(seen[w], expected[w], rtol=0.03)


def test_one_step_matching_tolerance_for_every_chapter():
    import inspect

    from walktraj import accuracy

    assert accuracy.STEP_MATCH_S is steps.STEP_MATCH_S
    assert inspect.signature(steps.match_steps).parameters["tol_s"].default == steps.STEP_MATCH_S
    # a detection just inside the tolerance matches, one just outside does not
    hits, *_ = steps.match_steps(np.array([1.0 + 0.99 * steps.STEP_MATCH_S]), np.array([1.0]))
    misses = steps.match_steps(np.array([1.0 + 1.01 * steps.STEP_MATCH_S]), np.array([1.0]))[1]
    assert hits == 1 and misses == 1


def test_errors_figure_draws_the_target_it_is_given():
    import matplotlib

    matplotlib.use("Agg")
    import pandas as pd

    from walktraj.plots import steps as plots

    table = pd.DataFrame({"ours": [0.3, -0.5]}, index=["a", "b"])
    fig = plots.errors_figure(table, "t", target_pct=steps.STEP_COUNT_TARGET_PCT)
    levels = sorted(line.get_ydata()[0] for line in fig.axes[0].lines if line.get_linestyle() == ":")
    assert levels == [-steps.STEP_COUNT_TARGET_PCT, steps.STEP_COUNT_TARGET_PCT]
    assert not [line for line in plots.errors_figure(table, "t").axes[0].lines if line.get_linestyle() == ":"]


# ---------------------------------------------------------------- real logs

@pytest.fixture(scope="module")
def thesis_walk():
    return datasets.load("thesis-2015")


def test_default_weinberg_k_is_the_thesis_walk_fit(thesis_walk):
    fit = steps.calibrate_weinberg(thesis_walk, steps.detect_steps(thesis_walk), source="path")
    assert np.isclose(fit.k, steps.WEINBERG_K_DEFAULT, rtol=0.05)


def test_thesis_walk_count_agrees_with_spectral_cadence(thesis_walk):
    r = steps.detect_steps(thesis_walk)
    assert np.isclose(r.count, r.cadence_hz * r.walking_time_s, rtol=0.03)


def test_sensorlog_v5_within_2_percent_of_pedometer():
    walk = datasets.load("sensorlog-v5-iphone")
    r = steps.detect_steps(walk)
    assert abs(r.count - walk.pedometer.count) <= 0.02 * walk.pedometer.count


def test_turning_the_phone_over_while_standing_counts_no_steps():
    # Standing, the phone is turned from face up to upright in 1 s and back 5 s later: gravity
    # sweeps across the axes faster than the gravity estimate follows, but not periodically.
    fs = 50.0
    rng = np.random.default_rng(12)
    t = np.arange(0, 40, 1 / fs)
    tilt = np.radians(80) * (np.clip(t - 15, 0, 1) - np.clip(t - 21, 0, 1))
    xyz = G0 * np.column_stack([np.zeros_like(t), np.sin(tilt), np.cos(tilt)]) + rng.normal(0, 0.05, (len(t), 3))
    walk = Walk(source="synthetic", meta=Metadata(format="synthetic"), accel=Accelerometer(t=t, xyz=xyz))
    assert steps.detect_steps(walk).count == 0


def test_cli_json_has_the_promised_keys(capsys):
    import json

    from walktraj.cli import main

    path = str(datasets.path("phyphox-android-loop"))
    assert main(["steps", path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("count", "cadence_hz", "walking_time_s", "distance_m", "step_length_m", "step_times_s"):
        assert key in out
    r = steps.detect_steps(datasets.load("phyphox-android-loop"))
    assert out["count"] == r.count == len(out["step_times_s"])


def test_cli_gps_model_without_gps_is_a_user_error(capsys):
    from walktraj.cli import main

    assert main(["steps", str(datasets.path("phyphox-android-loop")), "--length", "gps"]) == 2
    assert "GPS" in capsys.readouterr().err


def test_nonfinite_rows_are_bridged_and_reported():
    walk, truth = synthetic_walk(50, 1.8, seed=13)
    walk.accel.xyz[1000:1010] = np.nan  # half a second in the middle of the bout
    r = steps.detect_steps(walk)
    assert r.params["nonfinite_bridged"] == 10
    assert abs(r.count - len(truth)) <= 1


@pytest.mark.parametrize("rate", [15.0, 50.0])
def test_foot_pad_walk_resampled_meets_the_step_count_target(rate):
    walk = datasets.load("oxford-user1-hand")
    r = steps.detect_steps(steps.resample_walk(walk, rate))
    target = steps.STEP_COUNT_TARGET_PCT / 100
    assert abs(r.count - walk.reference_steps.count) <= target * walk.reference_steps.count


def test_resample_walk_rate_and_rotation():
    walk, _ = synthetic_walk(100, 1.8, seed=14)
    rot = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    v = steps.resample_walk(walk, 20.0, rot)
    assert np.isclose(v.accel.rate_hz, 20.0, rtol=1e-6)
    # the rotation keeps the magnitude and maps (x, y, z) to (x, -z, y)
    assert np.allclose(np.median(v.accel.norm), np.median(walk.accel.norm), rtol=0.01)
    assert np.isclose(np.median(v.accel.y), -np.median(walk.accel.z), rtol=0.02)
    assert np.isclose(np.median(v.accel.z), np.median(walk.accel.y), rtol=0.02)


def test_a_log_of_a_dozen_samples_has_no_steps_and_does_not_fail():
    walk, _ = synthetic_walk(17.2, 2.0, bouts=((0.0, 0.7),), duration_s=0.7, seed=15)
    assert len(walk.accel) == 12
    r = steps.detect_steps(walk)
    assert r.count == 0 and r.walking == []


def test_walking_windows_in_batches_equal_all_at_once():
    walk, _ = synthetic_walk(50, 1.8, bouts=((5.0, 40.0),), duration_s=50.0, seed=12)
    tu, a_v, fs = steps.vertical_acceleration(walk)
    whole = steps.walking_windows(a_v, fs, batch=10 ** 6)
    for batch in (1, 7, 64):
        part = steps.walking_windows(a_v, fs, batch=batch)
        assert all(np.allclose(x, y, atol=1e-12) for x, y in zip(whole, part))


# ---------------------------------------------------------------- resolve_step_lengths (--step-length)

def test_resolve_step_lengths_fixed_metres_gives_that_length_to_every_step():
    walk, truth = synthetic_walk(60, 1.8, seed=21)
    r = steps.detect_steps(walk)
    sl = steps.resolve_step_lengths(walk, r, 0.8)
    assert sl.model == "fixed" and len(sl.lengths_m) == r.count and np.all(sl.lengths_m == 0.8)


def test_resolve_step_lengths_auto_without_gps_falls_back_to_the_default_constant():
    walk, _ = synthetic_walk(60, 1.8, seed=22)  # no GPS stream
    r = steps.detect_steps(walk)
    sl = steps.resolve_step_lengths(walk, r, "auto")
    assert sl.model == "weinberg" and sl.k == steps.WEINBERG_K_DEFAULT
    assert np.allclose(sl.lengths_m, steps.weinberg(r.amplitude_mps2, steps.WEINBERG_K_DEFAULT))


def test_resolve_step_lengths_gps_without_gps_names_the_log():
    walk, _ = synthetic_walk(60, 1.8, seed=23)  # no GPS stream at all
    r = steps.detect_steps(walk)
    with pytest.raises(ValueError, match=f"{walk.source}: no GPS fix \\(none in the log"):
        steps.resolve_step_lengths(walk, r, "gps")


def test_resolve_step_lengths_thesis_text_is_the_thesis_written_length():
    walk, _ = synthetic_walk(60, 1.8, seed=24)
    r = steps.detect_steps(walk)
    sl = steps.resolve_step_lengths(walk, r, "thesis-text")
    assert np.all(sl.lengths_m == steps.THESIS_STEP_TEXT_M) and sl.k is None


def test_cli_step_length_metres_sets_the_distance(capsys):
    import json

    from walktraj.cli import main

    path = str(datasets.path("phyphox-android-loop"))
    assert main(["steps", path, "--step-length", "0.8", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["step_length_model"] == "fixed" and np.isclose(out["distance_m"], 0.8 * out["count"], atol=0.01)


def test_cli_steps_still_takes_its_old_length_option(capsys):
    import json

    from walktraj.cli import main

    path = str(datasets.path("phyphox-android-loop"))
    assert main(["steps", path, "--length", "thesis-program", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["step_length_model"] == "thesis-program" and np.isclose(out["step_length_m"], 0.7)
