"""Dead reckoning: tracks of known shape from steps and from speed."""
import numpy as np

from walktraj import pdr


def test_steps_heading_north_go_north():
    tr = pdr.dead_reckon_steps(np.arange(1, 11) * 0.5, 0.7, np.array([0.0, 10.0]), np.array([0.0, 0.0]))
    assert np.isclose(tr.north_m[-1], 7.0) and np.isclose(tr.east_m[-1], 0.0, atol=1e-12)


def test_steps_heading_east_go_east():
    tr = pdr.dead_reckon_steps(np.arange(1, 11) * 0.5, 0.7, np.array([0.0, 10.0]), np.array([90.0, 90.0]))
    assert np.isclose(tr.east_m[-1], 7.0) and np.isclose(tr.north_m[-1], 0.0, atol=1e-12)


def test_thesis_xy_is_north_east():
    tr = pdr.dead_reckon_steps(np.array([1.0, 2.0]), 1.0, np.array([0.0, 3.0]), np.array([90.0, 90.0]))
    x, y = pdr.thesis_xy(tr)
    # eq. 5.2.3.1: X += L cos(h), Y += L sin(h)
    assert np.allclose(x[-1], 2 * np.cos(np.radians(90))) and np.allclose(y[-1], 2 * np.sin(np.radians(90)))


def test_square_closes():
    n = 40  # 10 steps per side, headings 0, 90, 180, 270
    times = np.arange(n) * 0.5 + 0.5
    heading = np.repeat([0.0, 90.0, 180.0, 270.0], 10)
    tr = pdr.dead_reckon_steps(times, 0.7, times, heading)
    assert np.isclose(pdr.closure_error_m(tr), 0.0, atol=1e-9)
    assert np.isclose(tr.distance_m, 28.0)


def test_heading_interpolated_across_north():
    # heading 350 -> 10 deg: halfway it is 0 (north), not 180
    tr = pdr.dead_reckon_steps(np.array([0.5]), 1.0, np.array([0.0, 1.0]), np.array([350.0, 10.0]))
    assert np.isclose(tr.north_m[-1], 1.0)


def test_samples_use_real_intervals():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.02, 0.1, 500))
    tr = pdr.dead_reckon_samples(t, np.full(500, 1.2), np.full(500, 45.0))
    assert np.isclose(tr.distance_m, 1.2 * (t[-1] - t[0]))
    assert np.isclose(tr.east_m[-1], tr.north_m[-1])


def test_samples_nan_speed_is_still():
    t = np.arange(10.0)
    v = np.array([1.0] * 5 + [np.nan] * 5)
    tr = pdr.dead_reckon_samples(t, v, np.zeros(10))
    assert np.isclose(tr.north_m[-1], 4.0)


def test_speed_held_until_next_step_and_zero_outside_walking():
    v = pdr.speed_at(np.array([0.5, 1.5, 2.5, 9.0]), np.array([1.0, 2.0]), np.array([1.0, 2.0]),
                     walking=[(0.9, 5.0)])
    assert np.allclose(v, [0.0, 1.0, 2.0, 0.0])


def rotating_walk(rate_deg_s=3.0, bias_rad_s=0.01, duration_s=200.0, fs=50.0, h0=30.0, seed=0):
    """A level phone turning clockwise at ``rate_deg_s`` with a z gyro bias, and a noisy compass."""
    from types import SimpleNamespace

    from walktraj.walk import G0, Accelerometer, Gyroscope, Metadata, Walk

    rng = np.random.default_rng(seed)
    t = np.arange(0, duration_s, 1 / fs)
    n = len(t)
    acc = np.tile([0.0, 0.0, G0], (n, 1)) + rng.normal(0, 0.02, (n, 3))
    gyro = np.zeros((n, 3))
    gyro[:, 2] = -np.radians(rate_deg_s) + bias_rad_s  # clockwise seen from above = negative z
    walk = Walk(source="synthetic", meta=Metadata(format="synthetic"), accel=Accelerometer(t=t, xyz=acc),
                gyro=Gyroscope(t=t, xyz=gyro))
    truth = np.mod(h0 + rate_deg_s * t, 360.0)
    tc = t[::10]
    compass = SimpleNamespace(t=tc, true_deg=np.mod(truth[::10] + rng.normal(0, 5.0, len(tc)), 360.0),
                              disturbed=np.zeros(len(tc), bool), calibration="synthetic")
    return walk, truth, compass


def test_blend_heading_follows_truth_despite_gyro_bias():
    from walktraj.angles import angdiff

    walk, truth, compass = rotating_walk()
    h = pdr.pdr_heading(walk, "blend", compass)
    err = angdiff(np.interp(walk.accel.t, h.t, np.unwrap(h.heading_deg, period=360)), truth)
    assert np.sqrt(np.mean(err[500:-500] ** 2)) < 3.0  # edges aside, within the compass noise / sqrt(n)


def test_gyro_heading_with_constant_offset_drifts_by_the_bias():
    from walktraj.angles import angdiff

    walk, truth, compass = rotating_walk()
    h = pdr.pdr_heading(walk, "gyro", compass)
    err = angdiff(np.interp(walk.accel.t, h.t, np.unwrap(h.heading_deg, period=360)), truth)
    drift = np.degrees(0.01) * 200.0  # bias x duration
    assert np.isclose(np.ptp(err), drift, rtol=0.1)


def test_heading_without_compass_is_relative():
    walk, _, _ = rotating_walk()
    h = pdr.pdr_heading(walk, "blend", None)
    assert not h.absolute and np.isclose(h.heading_deg[0] % 360, 0.0, atol=1.0)


def test_track_error_of_a_shifted_copy_is_zero_and_of_a_scaled_one_is_the_excess():
    from walktraj.track import Track

    t = np.arange(0, 101.0)
    ref = Track(t, 5.0 + t, np.full(len(t), -3.0))  # east at 1 m/s, offset start
    same = Track(t, t.copy(), np.zeros(len(t)))
    assert np.isclose(pdr.track_error(same, ref).end_m, 0.0, atol=1e-9)
    long = Track(t, 1.1 * t, np.zeros(len(t)))
    err = pdr.track_error(long, ref)
    assert np.isclose(err.end_m, 10.0) and np.isclose(err.max_m, 10.0)


def test_phyphox_loop_closes_within_5_percent():
    from walktraj import datasets, steps

    walk = datasets.load("phyphox-android-loop")
    stated = datasets.entry("phyphox-android-loop").truth["distance_m"]
    r = steps.detect_steps(walk)
    lengths = steps.step_lengths(walk, r, "weinberg")
    for method in ("blend", "gyro"):
        h = pdr.pdr_heading(walk, method)
        tr = pdr.dead_reckon_steps(r.times_s, lengths, h.t, h.heading_deg)
        assert pdr.closure_error_m(tr) <= 0.05 * stated, method
