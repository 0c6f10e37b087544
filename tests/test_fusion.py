"""Fusion: the thesis' equations against a plain loop, heading wrap-around, the EKF on a synthetic
walk with known truth (a known path, noisy GPS, a gyro with bias)."""
from dataclasses import dataclass, replace

import numpy as np
import pytest

from walktraj import fusion
from walktraj.angles import angdiff, wrap360
from walktraj.geo import LocalPlane, inverse_geodesic


# ------------------------------------------------------------------ a synthetic walk with truth

@dataclass
class _Steps:
    times_s: np.ndarray
    intervals_s: np.ndarray

    @property
    def count(self):
        return len(self.times_s)


def synthetic_walk(seed=0, duration_s=300.0, true_step_m=0.8, model_step_m=0.7, bias=0.01,
                   gps_sd_m=3.0, compass_sd_deg=5.0, h0_deg=30.0):
    """A walk with known truth: 1.8 steps/s, four right-angle turns, 50 Hz gyro with a bias
    (clockwise-rate terms, rad/s), 1 Hz compass and GPS with white noise."""
    rng = np.random.default_rng(seed)
    fs = 50.0
    tg = np.arange(0.0, duration_s, 1 / fs)
    # heading: 90-degree right turns lasting 3 s at 60, 120, 180, 240 s, and a left turn at 270 s
    rate = np.zeros_like(tg)
    for t0, sign in [(60, 1), (120, 1), (180, 1), (240, 1), (270, -1)]:
        rate[(tg >= t0) & (tg < t0 + 3)] = sign * np.radians(30.0)
    true_h = np.radians(h0_deg) + np.cumsum(rate) / fs
    meas_rate = rate + bias + rng.normal(0, 0.01, len(tg))
    ts = np.arange(0.5, duration_s - 0.5, 1 / 1.8)
    iv = np.full(len(ts), 1 / 1.8)
    # truth: each step's length accrues over the step along the heading at that time
    t_fine = tg
    d_fine = fusion.step_distance_at(t_fine, ts, np.full(len(ts), true_step_m), iv)
    dd = np.r_[0.0, np.diff(d_fine)]
    te = np.cumsum(dd * np.sin(true_h))
    tn = np.cumsum(dd * np.cos(true_h))
    gt = np.arange(1.0, duration_s - 1.0, 1.0)
    ge = np.interp(gt, tg, te) + rng.normal(0, gps_sd_m, len(gt))
    gn = np.interp(gt, tg, tn) + rng.normal(0, gps_sd_m, len(gt))
    ct = np.arange(0.0, duration_s, 0.05)
    comp = wrap360(np.degrees(np.interp(ct, tg, true_h)) + rng.normal(0, compass_sd_deg, len(ct)))
    return dict(tg=tg, rate=meas_rate, true_h=true_h, te=te, tn=tn, ts=ts, iv=iv, gt=gt, ge=ge, gn=gn,
                gacc=np.full(len(gt), gps_sd_m * fusion.ACC68_PER_SIGMA), ct=ct, comp=comp,
                model_step_m=model_step_m, h0_deg=h0_deg)


@dataclass
class _Compass:
    t: np.ndarray
    true_deg: np.ndarray
    disturbed: np.ndarray


def sources(s, h0_err_deg=0.0):
    return fusion.WalkSources(
        walk=None, plane=LocalPlane(-33.889, 151.193), gps_t=s["gt"], gps_e=s["ge"], gps_n=s["gn"],
        gps_acc=s["gacc"], steps=_Steps(s["ts"], s["iv"]), step_lengths_m=np.full(len(s["ts"]), s["model_step_m"]),
        thesis_steps=None, t_gyro=s["tg"], rate=s["rate"], cum_h=fusion.cumulative_heading(s["tg"], s["rate"]),
        bias_xyz=np.zeros(3), bias_source="none", compass=_Compass(s["ct"], s["comp"], np.zeros(len(s["ct"]), bool)),
        thesis_compass=None, h0_deg=s["h0_deg"] + h0_err_deg, h0_sd_deg=20.0, h0_source="test")


@pytest.fixture(scope="module")
def walk():
    return synthetic_walk()


@pytest.fixture(scope="module")
def ekf_run(walk):
    src = sources(walk, h0_err_deg=10.0)
    inp = fusion.ekf_inputs(src)
    return src, inp, fusion.ekf(inp, keep_cov=True)


def _truth_at(walk, t):
    return np.interp(t, walk["tg"], walk["te"]), np.interp(t, walk["tg"], walk["tn"])


# ------------------------------------------------------------------ the EKF on the synthetic walk

def test_ekf_track_beats_the_raw_gps(ekf_run, walk):
    _, _, r = ekf_run
    e, n = _truth_at(walk, r.t)
    sel = r.t > 20
    rms = np.sqrt(np.mean((r.x[sel, 0] - e[sel]) ** 2 + (r.x[sel, 1] - n[sel]) ** 2))
    gps_rms = np.sqrt(np.mean((walk["ge"] - _truth_at(walk, walk["gt"])[0]) ** 2
                              + (walk["gn"] - _truth_at(walk, walk["gt"])[1]) ** 2))
    assert rms < 0.6 * gps_rms  # GPS alone: about 3 * sqrt(2) = 4.2 m


def test_ekf_estimates_the_gyro_bias(ekf_run):
    _, _, r = ekf_run
    assert np.isclose(r.x[-1, 3], 0.01, atol=0.002)  # rad/s


def test_ekf_estimates_the_step_scale(ekf_run):
    _, _, r = ekf_run
    assert np.isclose(r.x[-1, 4], 0.8 / 0.7, atol=0.04)


def test_ekf_heading_converges_from_a_wrong_start(ekf_run, walk):
    _, _, r = ekf_run
    true = np.degrees(np.interp(r.t, walk["tg"], walk["true_h"]))
    err = np.abs(angdiff(r.heading_deg, true))
    assert np.median(err[r.t > 30]) < 3.0


def test_ekf_outage_error_is_far_below_gyro_only_dead_reckoning(ekf_run, walk):
    src, inp, full = ekf_run
    a, b = 150.0, 210.0  # 60 s outage including a turn
    is_fix = np.isfinite(inp.gps_e)
    wh = is_fix & (inp.t > a) & (inp.t <= b)
    ia = int(np.searchsorted(inp.t, a, side="right") - 1)
    ie = int(np.flatnonzero(is_fix & (inp.t <= b))[-1])
    r = fusion.ekf(replace(inp, gps_withheld=wh), i_start=ia + 1, i_stop=ie + 1, x0=full.x[ia], P0=full.P_all[ia],
                   gps_var0=full.gps_var_m2[ia])
    te, tn = _truth_at(walk, inp.t[ie])
    ekf_err = np.hypot(r.x[-1, 0] - te, r.x[-1, 1] - tn)
    # gyro-only DR with the uncorrected bias, anchored at the truth at the outage start
    dr = fusion.pdr_track(src)
    e0, n0 = _truth_at(walk, inp.t[ia])
    de, dn = np.subtract(dr.at(inp.t[ie]), dr.at(inp.t[ia]))
    dr_err = np.hypot(e0 + de - te, n0 + dn - tn)
    assert ekf_err < 6.0
    assert ekf_err < 0.3 * dr_err


def test_rts_smoother_of_a_constant_is_the_mean_of_all_measurements():
    # x_k = x (F = 1, no process noise), z_k = x + white noise: the filter's k-th state is the mean
    # of the first k measurements, the smoothed one at every k the mean of all of them
    rng = np.random.default_rng(3)
    z = 2.0 + rng.normal(0, 1.0, 50)
    n = np.arange(1, 51)
    x_f = (np.cumsum(z) / n)[:, None]
    P_f = (1.0 / n)[:, None, None]
    x_p = np.r_[0.0, x_f[:-1, 0]][:, None]
    P_p = np.r_[1e12, 1.0 / n[:-1]][:, None, None]
    F = np.ones((50, 1, 1))
    xs, Ps = fusion.rts_smooth(x_f, P_f, x_p, P_p, F)
    assert np.allclose(xs[:, 0], z.mean(), atol=1e-9)
    assert np.allclose(Ps[:, 0, 0], 1.0 / 50, rtol=1e-9)


def test_rts_smoother_equals_the_batch_least_squares_posterior():
    # a linear Gaussian chain with time-varying F and Q (3 states, 1 of 3 measured per step): the
    # RTS states and variances equal the posterior of all states at once (weighted least squares)
    rng = np.random.default_rng(11)
    T, n = 40, 3
    F = np.eye(n) + 0.1 * rng.normal(size=(T, n, n))
    Qs = [(lambda a: a @ a.T + 0.01 * np.eye(n))(0.2 * rng.normal(size=(n, n))) for _ in range(T)]
    H, R = np.array([[1.0, 0.5, 0.0]]), np.array([[0.3]])
    m0, P0 = np.zeros(n), np.eye(n)
    y = rng.normal(size=(T, 1))
    x_p, P_p, x_f, P_f = (np.empty((T, n)), np.empty((T, n, n)), np.empty((T, n)), np.empty((T, n, n)))
    x, P = m0, P0
    for k in range(T):
        if k:
            x, P = F[k] @ x, F[k] @ P @ F[k].T + Qs[k]
        x_p[k], P_p[k] = x, P
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        x, P = x + K @ (y[k] - H @ x), (np.eye(n) - K @ H) @ P
        x_f[k], P_f[k] = x, P
    xs, Ps = fusion.rts_smooth(x_f, P_f, x_p, P_p, F)
    # batch: residuals x_0 - m0, x_k - F_k x_{k-1}, y_k - H x_k, each whitened by its covariance
    rows, rhs = [], []

    def add(block_cols, cov, target):
        W = np.linalg.cholesky(np.linalg.inv(cov)).T
        A = np.zeros((len(target), T * n))
        for j, B in block_cols:
            A[:, j * n:(j + 1) * n] = B
        rows.append(W @ A)
        rhs.append(W @ target)

    add([(0, np.eye(n))], P0, m0)
    for k in range(1, T):
        add([(k, np.eye(n)), (k - 1, -F[k])], Qs[k], np.zeros(n))
    for k in range(T):
        add([(k, H)], R, y[k])
    A, b = np.vstack(rows), np.concatenate(rhs)
    cov = np.linalg.inv(A.T @ A)
    mean = cov @ A.T @ b
    assert np.allclose(xs.ravel(), mean, atol=1e-9)
    assert np.allclose(np.diagonal(Ps, axis1=1, axis2=2).ravel(), np.diag(cov), atol=1e-9)


def test_smoothed_ekf_beats_gauss_markov_gps(walk):
    # GPS whose error is first-order Gauss-Markov (tau 30 s, 4 m per axis), as a real receiver's
    # drifts: the smoothed track's RMSE is well under the fixes', and under the forward filter's
    from scipy.signal import lfilter

    w = dict(walk)
    rng = np.random.default_rng(11)
    a = np.exp(-1.0 / 30.0)
    gm = lfilter([np.sqrt(1 - a ** 2) * 4.0], [1.0, -a], rng.standard_normal((2, len(w["gt"]))), axis=1)
    te, tn = _truth_at(walk, w["gt"])
    w["ge"], w["gn"] = te + gm[0], tn + gm[1]
    w["gacc"] = np.full(len(w["gt"]), 4.0 * fusion.ACC68_PER_SIGMA)
    inp = fusion.ekf_inputs(sources(w))
    sm, fw = fusion.ekf(inp, smooth=True), fusion.ekf(inp)
    e, n = _truth_at(walk, sm.t)
    rms = lambda x: float(np.sqrt(np.mean((x[:, 0] - e) ** 2 + (x[:, 1] - n) ** 2)))  # noqa: E731
    gps_rms = float(np.sqrt(np.mean(gm[0] ** 2 + gm[1] ** 2)))
    assert np.allclose(sm.x_filtered, fw.x)
    assert rms(sm.x) < 0.6 * gps_rms
    assert rms(sm.x) < rms(fw.x)


@pytest.mark.parametrize("h0", [30.0, 200.0])
def test_initial_heading_from_gps_recovers_the_start(h0):
    # the dead-reckoned track (started at heading 0) rotated onto the first 40 m of fixes
    w = synthetic_walk(seed=5, bias=0.0, h0_deg=h0)
    src = sources(w)
    h = fusion.initial_heading_from_gps(src.t_gyro, src.cum_h, src.steps.times_s, src.step_lengths_m,
                                        w["gt"], w["ge"], w["gn"], w["gacc"])
    assert h is not None
    assert abs(angdiff(h[0], h0)) < 5.0
    assert h[1] < 20.0


def test_ekf_uses_the_gps_after_a_compass_start_120_degrees_off(walk):
    # a compass-only start 120 degrees off (as on a log without a compass calibration) with a
    # 20-degree stated spread: with the GPS-rotated start the filter rejects no fix
    src = sources(walk, h0_err_deg=120.0)
    bad = fusion.ekf(fusion.ekf_inputs(src))
    h = fusion.initial_heading_from_gps(src.t_gyro, src.cum_h, src.steps.times_s, src.step_lengths_m,
                                        walk["gt"], walk["ge"], walk["gn"], walk["gacc"])
    good = fusion.ekf(fusion.ekf_inputs(replace(src, h0_deg=h[0], h0_sd_deg=h[1])))
    assert bad.gps_rejected > good.gps_rejected == 0


def test_ekf_learns_a_constant_compass_offset(walk):
    # the phone's top 8 degrees right of the walking direction: the GPS track tells the two apart
    w = dict(walk)
    w["comp"] = wrap360(walk["comp"] + 8.0)
    r = fusion.ekf(fusion.ekf_inputs(sources(w)))
    assert np.isclose(np.degrees(r.x[-1, 7]), 8.0, atol=2.0)
    true = np.degrees(np.interp(r.t, walk["tg"], walk["true_h"]))
    assert np.median(np.abs(angdiff(r.heading_deg, true))[r.t > 60]) < 3.0


def test_resumed_ekf_equals_the_full_run(ekf_run):
    _, inp, full = ekf_run
    k = len(inp.t) // 2
    r = fusion.ekf(inp, i_start=k + 1, x0=full.x[k], P0=full.P_all[k], gps_var0=full.gps_var_m2[k])
    assert np.allclose(r.x, full.x[k + 1:], atol=1e-9)


def test_ekf_heading_is_right_when_walking_due_north():
    # heading 0 with the compass noise straddling 0/360: the innovation must be wrapped
    w = synthetic_walk(seed=7, h0_deg=0.0, bias=0.0)
    w["rate"] = w["rate"] - np.where(np.abs(w["rate"]) > 0.2, w["rate"], 0.0)  # no turns: due north throughout
    w["comp"] = wrap360(np.random.default_rng(8).normal(0, 5.0, len(w["ct"])))
    s = sources(w)
    s.compass = _Compass(w["ct"], w["comp"], np.zeros(len(w["ct"]), bool))
    r = fusion.ekf(fusion.ekf_inputs(s))
    assert np.max(np.abs(angdiff(r.heading_deg, 0.0))[r.t > 5]) < 10.0
    assert r.compass_rejected == 0


def test_disturbed_compass_seconds_are_not_used(walk):
    s = sources(walk)
    dist = (walk["ct"] > 100) & (walk["ct"] < 150)
    s.compass = _Compass(walk["ct"], walk["comp"], dist)
    inp = fusion.ekf_inputs(s)
    used = np.isfinite(inp.compass_rad)
    assert not np.any(used & (inp.t > 100) & (inp.t <= 150))
    assert np.sum(used) > 200


def test_gps_outliers_are_rejected(walk):
    w = dict(walk)
    ge = w["ge"].copy()
    ge[100] += 200.0  # a 200 m jump
    w["ge"] = ge
    r = fusion.ekf(fusion.ekf_inputs(sources(w)))
    assert r.gps_rejected >= 1
    e, _ = _truth_at(walk, r.t)
    assert np.max(np.abs(r.x[r.t > 20, 0] - e[r.t > 20])) < 15.0


# ------------------------------------------------------------------ the thesis' fusion

def _loop_reference(t, g, v, c, gt, ge, gn, at, ap, he, pe):
    """Eq. 6.2.1, 6.2.2, 6.2.4 as a plain per-sample loop (raw degrees), for comparison only."""
    n = len(t)
    dt = t[1] - t[0]
    h = np.empty(n)
    e = np.empty(n)
    nn = np.empty(n)
    h[0], e[0], nn[0] = g[0], 0.0, 0.0
    for k in range(1, n):
        e[k] = e[k - 1] + dt * v[k] * np.sin(np.radians(h[k - 1]))
        nn[k] = nn[k - 1] + dt * v[k] * np.cos(np.radians(h[k - 1]))
        h[k] = h[k - 1] + (g[k] - g[k - 1])
        if k % he == 0 and np.isfinite(c[k]):
            h[k] = (1 - at) * h[k] + at * c[k]
        if k % pe == 0:
            i = np.searchsorted(gt, t[k], side="right") - 1
            if i >= 0 and t[k] - gt[i] <= fusion.MAX_FIX_AGE_S:
                e[k] = (1 - ap) * e[k] + ap * ge[i]
                nn[k] = (1 - ap) * nn[k] + ap * gn[i]
    return h, e, nn


def test_thesis_fusion_equals_the_per_sample_equations():
    rng = np.random.default_rng(5)
    n = 2000
    t = np.arange(n) / 17.0
    g = 100 + np.cumsum(rng.normal(0, 0.5, n))
    v = np.abs(1.3 + rng.normal(0, 0.2, n))
    c = g + 20 + rng.normal(0, 3, n)
    gt = np.arange(0.0, t[-1], 1.0)
    ge, gn = rng.normal(0, 20, (2, len(gt)))
    r = fusion.thesis_fusion(t, g, v, c, gt, ge, gn, alpha_theta=0.7, alpha_p=0.6, heading_every=2,
                             position_every=100, wrap=False)
    h, e, nn = _loop_reference(t, g, v, c, gt, ge, gn, 0.7, 0.6, 2, 100)
    assert np.allclose(r.heading_deg, h, atol=1e-9)
    assert np.allclose(r.east_m, e, atol=1e-8) and np.allclose(r.north_m, nn, atol=1e-8)


def test_alpha_p_one_puts_the_track_on_the_gps_at_updates():
    t = np.arange(1000) / 17.0
    gt = np.arange(0.0, 60.0, 1.0)
    ge, gn = 3.0 * gt, -2.0 * gt
    r = fusion.thesis_fusion(t, np.zeros(1000), np.ones(1000), np.full(1000, np.nan), gt, ge, gn, alpha_p=1.0)
    i = r.position_updates
    fe, _ = fusion.hold(t[i], gt, ge)
    assert len(i) > 5 and np.allclose(r.east_m[i], fe)


def _north_walk(seed=3, n=3000):
    """Walking due north: the true heading is 0; the compass jitters across 0/360."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 17.0
    gyro = wrap360(np.cumsum(rng.normal(0, 0.05, n)))  # a wrapped gyro heading near 0
    comp = wrap360(rng.normal(0, 3.0, n))
    return t, gyro, comp


def test_heading_fusion_handles_wrap_around():
    t, gyro, comp = _north_walk()
    r = fusion.thesis_fusion(t, gyro, np.ones(len(t)), comp, wrap=True)
    assert np.max(np.abs(angdiff(r.heading_deg, 0.0))[10:]) < 15.0


def test_raw_degree_average_fails_at_north():
    t, gyro, comp = _north_walk()
    r = fusion.thesis_fusion(t, gyro, np.ones(len(t)), comp, wrap=False)
    err = np.abs(angdiff(r.heading_deg, 0.0))
    assert np.max(err) > 90.0  # the thesis' average of 359 and 1 is 180-ish, not 0
    assert np.mean(err > 15.0) > 0.05


def test_raw_degree_average_equals_handled_away_from_north():
    rng = np.random.default_rng(4)
    n = 1000
    t = np.arange(n) / 17.0
    g = 200 + np.cumsum(rng.normal(0, 0.05, n))
    c = 205 + rng.normal(0, 3, n)
    a = fusion.thesis_fusion(t, g, np.ones(n), c, wrap=True)
    b = fusion.thesis_fusion(t, g, np.ones(n), c, wrap=False)
    assert np.allclose(a.heading_deg, b.heading_deg, atol=1e-9)


def test_smoothing_pulls_the_track_seventy_percent_onto_the_gps():
    t = np.arange(500) / 10.0
    gt = t.copy()
    ge = np.full(500, 10.0)
    e, n = fusion.thesis_smoothing(np.zeros(500), np.zeros(500), t, gt, ge, ge, passes=0)
    assert np.allclose(e[1:], 7.0)


# ------------------------------------------------------------------ helpers

def test_hold_takes_the_last_value_and_its_age():
    v, age = fusion.hold([0.5, 1.0, 2.5, -1.0], [0.0, 1.0, 2.0], [10.0, 11.0, 12.0])
    assert np.allclose(v[:3], [10.0, 11.0, 12.0]) and np.isnan(v[3])
    assert np.allclose(age[:3], [0.5, 0.0, 0.5])


def test_gps_mask_withholds_half_open_spans():
    keep = fusion.gps_mask(np.arange(10.0), [(2.0, 5.0)])
    assert list(np.flatnonzero(~keep)) == [3, 4, 5]


def test_step_distance_accrues_within_steps_only():
    d = fusion.step_distance_at([0.0, 0.75, 1.0, 5.0, 10.0, 10.25, 10.5], [1.0, 10.5], [0.7, 0.7], [0.5, 0.5])
    assert np.allclose(d, [0.0, 0.35, 0.7, 0.7, 0.7, 0.7 + 0.35, 1.4])


def test_thesis_sphere_and_exact_conversions_differ_by_under_half_a_percent():
    p = LocalPlane(-33.889, 151.193)
    e = np.array([100.0, -300.0, 500.0])
    n = np.array([50.0, 400.0, -200.0])
    la, lo = fusion.to_latlon_thesis(p, e, n)
    lb, lb2 = fusion.to_latlon_exact(p, e, n)
    d, _ = inverse_geodesic(la, lo, lb, lb2)
    assert np.all(d < 0.005 * np.hypot(e, n))
    assert np.all(d > 0.0)


def test_outage_windows_lie_inside_the_gps():
    w = fusion.outage_windows(np.arange(0.0, 200.0), 60.0, spacing_s=10.0)
    assert w[0] == (20.0, 80.0) and w[-1][1] <= 199.0


# ------------------------------------------------------------------ the real thesis walk and the CLI

@pytest.fixture(scope="module")
def thesis_src():
    from walktraj import datasets

    return fusion.prepare(datasets.load("thesis-2015"), datasets.load("thesis-2015", "gyro_calibration"),
                          datasets.load("thesis-2015", "compass_calibration"))


def test_ekf_on_the_thesis_walk_stays_near_the_gps(thesis_src):
    r = fusion.run_track(thesis_src.walk, "ekf", sources=thesis_src)
    e, n = r.track.at(thesis_src.gps_t)
    err = np.hypot(e - thesis_src.gps_e, n - thesis_src.gps_n)
    assert np.median(err) < 5.0  # the fixes' reported accuracy is 5 m
    assert r.details["gps_used"] > 400


def test_gps_outage_option_withholds_fixes(thesis_src):
    r = fusion.run_track(thesis_src.walk, "ekf", sources=thesis_src, gps_outages=[(100.0, 160.0)])
    assert r.details["gps_withheld"] == int(np.sum((thesis_src.gps_t > 100) & (thesis_src.gps_t <= 160)))
    assert r.details["gps_used"] <= len(thesis_src.gps_t) - r.details["gps_withheld"]


def test_alpha_sweep_equals_running_the_fusion(thesis_src):
    tab = fusion.alpha_sweep(thesis_src, fusion.THESIS_FINAL, alphas=(0.3,))
    errs = []
    for a, b in fusion.outage_windows(thesis_src.gps_t, 60.0):
        keep = fusion.gps_mask(thesis_src.gps_t, [(a, b)])
        j = np.flatnonzero(~keep)[-1]
        r = fusion.run_thesis(thesis_src, fusion.THESIS_FINAL, keep, alpha_theta=0.3, alpha_p=0.3)
        e, n = r.track().at(thesis_src.gps_t[j])
        errs.append(np.hypot(e - thesis_src.gps_e[j], n - thesis_src.gps_n[j]))
    assert np.isclose(tab.loc[0.3, 0.3], np.median(errs), rtol=1e-9)


def _cli(argv, capsys):
    from walktraj.cli import main

    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def _thesis_paths():
    from walktraj import datasets

    return [str(datasets.path("thesis-2015", r)) for r in ("log", "gyro_calibration", "compass_calibration")]


def test_cli_track_json(capsys):
    import json

    log, g, c = _thesis_paths()
    rc, out, _ = _cli(["track", log, "--method", "pdr", "--gyro-calibration", g, "--compass-calibration", c, "--json"],
                      capsys)
    assert rc == 0
    d = json.loads(out)
    assert d["method"] == "pdr" and d["distance_m"] > 100
    t, lat, lon = np.array(d["track"]).T
    assert np.all(np.diff(t) > 0) and np.all(np.abs(lat + 33.889) < 0.01) and np.all(np.abs(lon - 151.19) < 0.01)


def test_cli_track_writes_map_and_exports_with_an_escaped_title(tmp_path, capsys):
    from walktraj import export

    log, _, _ = _thesis_paths()
    m, gj, gx = tmp_path / "m.html", tmp_path / "t.geojson", tmp_path / "t.gpx"
    rc, _, _ = _cli(["track", log, "--method", "thesis", "--map", str(m), "--geojson", str(gj), "--gpx", str(gx),
                     "--title", "<script>alert(1)</script>", "--gps-outage", "100:160"], capsys)
    assert rc == 0
    s = m.read_text()
    assert "<script>alert(1)" not in s and "&lt;script&gt;alert(1)" in s
    lat, lon, t = next(iter(export.read_geojson(gj).values()))
    glat, glon, _ = next(iter(export.read_gpx(gx).values()))
    assert len(lat) > 1000 and np.allclose(glat, lat, atol=1e-7) and np.allclose(glon, lon, atol=1e-7)


def test_cli_track_without_gps_refuses_a_map(tmp_path, capsys):
    from walktraj import datasets

    rc, _, err = _cli(["track", str(datasets.path("thesis-qt-app", "log")), "--map", str(tmp_path / "m.html")], capsys)
    assert rc == 2 and "no GPS fix" in err


def test_cli_track_rejects_a_bad_outage(capsys):
    log, _, _ = _thesis_paths()
    with pytest.raises(SystemExit) as e:
        _cli(["track", log, "--gps-outage", "60-120"], capsys)
    assert e.value.code == 2


def test_run_track_on_a_simulated_log_against_its_truth():
    """The whole chain (steps, compass, gyro, GPS from a simulated phone) against the simulator's truth."""
    from walktraj import simulate

    cfg = simulate.suite(n=1, duration_s=150)[0]
    sim = simulate.simulate_walk(cfg)
    walk = sim.walk()
    gcal = simulate.simulate_calibration(cfg, "gyro_calibration").walk()
    src = fusion.prepare(walk, gcal, simulate.simulate_calibration(cfg, "compass_calibration").walk())
    te, tn = src.plane.to_enu(sim.truth.lat, sim.truth.lon)
    err = {}
    for m in fusion.METHODS:
        r = fusion.run_track(walk, m, sources=src)
        e, n = r.track.at(sim.truth.t)
        err[m] = np.median(np.hypot(e - te, n - tn))
    assert err["ekf"] < 5.0
    assert err["ekf"] < err["pdr"]


def test_prepare_without_the_thesis_sources_gives_the_same_ekf_track():
    from walktraj import simulate

    cfg = simulate.suite(n=2, duration_s=80)[1]
    sim = simulate.simulate_walk(cfg)
    walk = sim.walk()
    gcal = simulate.simulate_calibration(cfg, "gyro_calibration").walk()
    ccal = simulate.simulate_calibration(cfg, "compass_calibration").walk()
    full, lean = fusion.prepare(walk, gcal, ccal), fusion.prepare(walk, gcal, ccal, thesis=False)
    assert full.thesis_compass is not None and lean.thesis_compass is None and lean.thesis_steps is None
    a = fusion.run_track(walk, "ekf", sources=full).track
    b = fusion.run_track(walk, "ekf", sources=lean).track
    assert np.allclose(a.east_m, b.east_m) and np.allclose(a.north_m, b.north_m)


def test_withholding_fixes_refits_the_step_length_without_them():
    from dataclasses import replace

    from walktraj import datasets, steps

    w = datasets.load("thesis-2015")
    src = fusion.prepare(w, thesis=False)
    window = [(100.0, 160.0)]
    sw = fusion.withhold_fixes(src, window)
    kept = replace(w, gps=w.gps.select(fusion.gps_mask(w.gps.t, window)))
    fit = steps.calibrate_weinberg(kept, src.steps)
    assert np.allclose(sw.step_lengths_m, steps.weinberg(src.steps.amplitude_mps2, fit.k), rtol=1e-12)
    assert not np.allclose(sw.step_lengths_m, src.step_lengths_m, rtol=1e-4)  # those fixes did count
    assert fusion.withhold_fixes(src, []) is src


def test_a_gap_in_the_recording_turns_no_heading_and_the_filter_recovers_after_it():
    """Every stream shifted 600 s on from t = 100 s (the log paused): nothing is integrated across
    the gap (a trapezoid would turn the heading by the rate at its ends times 600 s), and the EKF
    takes every fix after it (its motion there is unknown, not assumed)."""
    import dataclasses

    from walktraj import simulate

    cfg = simulate.suite(1, duration_s=200.0, outage_s=1.0)[0].with_(gps_outages=())
    sim = simulate.simulate_walk(cfg)
    w = sim.walk()

    def shift(s):
        if s is None:
            return None
        t = s.t.copy()
        t[t > 100.0] += 600.0
        return dataclasses.replace(s, t=t)

    wg = dataclasses.replace(w, **{n: shift(getattr(w, n)) for n in ("accel", "gyro", "mag", "heading", "gps", "pedometer", "attitude")})
    gc = simulate.simulate_calibration(cfg, "gyro_calibration").walk()
    src = fusion.prepare(wg, gc, thesis=False)
    i = np.searchsorted(src.t_gyro, 100.0, side="right")
    assert abs(src.cum_h[i] - src.cum_h[i - 1]) < 0.05  # no turn across the gap
    assert any("did not record over 100" in n for n in src.notes)
    r = fusion.run_ekf(src)
    inside = (src.gps_t >= src.t_gyro[0]) & (src.gps_t <= src.t_gyro[-1])
    assert r.gps_rejected == 0 and r.gps_used == inside.sum()
    after = np.flatnonzero(src.gps_t > 710.0)
    e, n = r.track().at(src.gps_t[after])
    assert np.median(np.hypot(e - src.gps_e[after], n - src.gps_n[after])) < 8.0  # at the GPS's own scatter


def test_a_withheld_first_fix_does_not_place_the_track(tmp_path):
    # The plane's origin is the first fix. Withheld, moving it 50 m must not move the track.
    from dataclasses import replace

    from walktraj import geo
    from walktraj import simulate as S

    cfg = S.suite(1, duration_s=40)[0].with_(gps_outages=())
    walk = S.simulate_walk(cfg).walk()
    g = walk.gps
    outage = [(float(g.t[0]) - 1.0, float(g.t[0]) + 10.0)]  # (start, end]: the first fix is in it
    ends = {}
    for shift in (0.0, 50.0):
        lat, lon = g.lat.copy(), g.lon.copy()
        plane = geo.LocalPlane(float(g.lat[0]), float(g.lon[0]))
        e, n = plane.to_enu(g.lat[:1], g.lon[:1])
        lat[:1], lon[:1] = plane.to_latlon(e + shift, n)
        w = replace(walk, gps=replace(g, lat=lat, lon=lon))
        for method in ("ekf", "pdr"):
            r = fusion.run_track(w, method, gps_outages=outage)
            ends[(shift, method)] = np.array([r.lat[-1], r.lon[-1]])
    for method in ("ekf", "pdr"):
        d = float(inverse_geodesic(*ends[(0.0, method)], *ends[(50.0, method)])[0])
        assert d < 2.0, (method, d)  # metres: what the 50 m move of a withheld fix may shift


def _fixes_only_inputs(sd_m, seed=3):
    """A walker going straight north at 1.4 m/s, one fix per second with per-axis sigma sd_m."""
    n = len(sd_m)
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    return fusion.EKFInputs(t=t, d_m=np.r_[0.0, np.full(n - 1, 1.4)], dh_rad=np.zeros(n),
                            gps_e=rng.normal(0, 1.0, n), gps_n=1.4 * t + rng.normal(0, 1.0, n),
                            gps_sd=np.asarray(sd_m, float), gps_withheld=np.zeros(n, bool),
                            compass_rad=np.full(n, np.nan), h0_rad=0.0, h0_sd_rad=0.1, gps_white_sd=0.5)


def test_ekf_accuracy_jitter_does_not_ratchet_the_gps_error_variance():
    # A reported accuracy alternating between 3.0 and 3.6 m must leave the filter no less sure of
    # the GPS error than a steady 3.6 m: raising the variance at every rise (and never lowering
    # it at a fall) would make it ever less sure.
    jitter = fusion.ekf(_fixes_only_inputs(np.tile([3.0, 3.6], 60)))
    steady = fusion.ekf(_fixes_only_inputs(np.full(120, 3.6)))
    assert np.all(jitter.P_diag[:, 5] <= steady.P_diag[:, 5] * (1 + 1e-9))
    assert np.all(jitter.gps_var_m2 <= 3.6 ** 2 - 0.5 ** 2 + 1e-9)


def test_ekf_gps_error_model_variance_jumps_with_the_accuracy_and_decays_back():
    # one fix at 2.5 x the accuracy (a re-acquisition), then the usual accuracy again
    sd = np.r_[np.full(60, 3.0), [7.5], np.full(60, 3.0)]
    inp = _fixes_only_inputs(sd)
    r = fusion.ekf(inp)
    lo, hi = 3.0 ** 2 - 0.5 ** 2, 7.5 ** 2 - 0.5 ** 2  # the correlated parts' variances (white 0.5 m)
    assert np.isclose(r.gps_var_m2[60], hi)
    # the next prediction still uses the worse fix's sigma; from then on the variance decays
    # towards the usual one like the square of a Gauss-Markov error, exp(-2 dt / tau)
    tau = fusion.gps_tau_used(inp)
    assert np.isclose(r.gps_var_m2[120], lo + (hi - lo) * np.exp(-2.0 * 59 / tau), rtol=1e-9)


def test_resumed_ekf_equals_the_full_run_with_a_changing_accuracy():
    # the correlated error's size and its model variance carry over to a resumed run
    sd = np.r_[np.full(40, 3.0), np.full(20, 7.5), np.tile([3.0, 3.6], 30)]
    inp = _fixes_only_inputs(sd)
    full = fusion.ekf(inp, keep_cov=True)
    for k in (59, 70):  # 59: the last worse fix, the next one better
        r = fusion.ekf(inp, i_start=k + 1, x0=full.x[k], P0=full.P_all[k], gps_var0=full.gps_var_m2[k])
        assert np.allclose(r.x, full.x[k + 1:], atol=1e-9) and np.allclose(r.P_diag, full.P_diag[k + 1:], atol=1e-9)


def _gm_fixes(tau_s, sigma_m, white_m, n=1800, seed=11, dt_s=1.0):
    """A walker going east at 1.3 m/s, fixes every dt_s with Gauss-Markov (tau_s, sigma_m) plus
    white (white_m) error per axis; returns (t, gps_e, gps_n, dr_e, dr_n, per-axis sd)."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt_s
    a = np.exp(-dt_s / tau_s)
    w = rng.standard_normal((2, n))
    w[:, 0] /= np.sqrt(1 - a * a)  # stationary start
    g = lfilter([np.sqrt(1 - a * a) * sigma_m], [1.0, -a], w, axis=1) + white_m * rng.standard_normal((2, n))
    dr_e = 1.3 * t
    total = np.hypot(sigma_m, white_m)
    return t, dr_e + g[0], g[1], dr_e, np.zeros(n), np.full(n, total)


@pytest.mark.parametrize("tau_s", [15.0, 40.0, 120.0])
def test_gps_error_model_recovers_the_correlation_time(tau_s):
    # 30 min of 1 Hz fixes: the maximum-likelihood tau is within 35 % of the true one
    m = fusion.gps_error_model(*_gm_fixes(tau_s, 4.0, 0.5))
    assert m is not None and m.n_fixes == 1800
    assert abs(np.log(m.tau_s / tau_s)) < np.log(1.35), m


def test_gps_error_model_separates_the_white_part_from_the_gauss_markov_steps():
    # tau 20 s, sigma 4 m: the correlated error alone moves ~1.3 m per fix, which the jumps-only
    # estimate counts as white; the model finds the true 0.5 m white part
    t, ge, gn, de, dn, sd = _gm_fixes(20.0, 4.0, 0.5)
    m = fusion.gps_error_model(t, ge, gn, de, dn, sd)
    assert abs(m.white_sd_m - 0.5) < 0.2, m
    assert fusion.gps_white_sd(t, ge, gn, de, dn) > 0.8  # the jumps-only estimate, biased by them


def test_gps_error_model_ignores_the_dead_reckonings_scale_and_rotation():
    # a dead reckoning 8 % long and turned 5 degrees, off by 20 m at the start, gives the same model
    t, ge, gn, de, dn, sd = _gm_fixes(40.0, 4.0, 0.5)
    z = (de + 1j * dn) * 1.08 * np.exp(1j * np.radians(5.0)) + 20.0
    a = fusion.gps_error_model(t, ge, gn, de, dn, sd)
    b = fusion.gps_error_model(t, ge, gn, z.real, z.imag, sd)
    assert np.isclose(a.tau_s, b.tau_s, rtol=1e-6) and np.isclose(a.white_sd_m, b.white_sd_m, rtol=1e-6)


def test_gps_error_model_needs_enough_fixes():
    t, ge, gn, de, dn, sd = _gm_fixes(40.0, 4.0, 0.5, n=fusion.GPS_MODEL_MIN_FIXES - 1)
    assert fusion.gps_error_model(t, ge, gn, de, dn, sd) is None
    # fixes without a reported accuracy say nothing about the model's size
    assert fusion.gps_error_model(*_gm_fixes(40.0, 4.0, 0.5)[:5], np.full(1800, np.nan)) is None


def test_ekf_takes_the_walks_correlation_time_unless_the_noise_model_sets_one():
    inp = _fixes_only_inputs(np.full(60, 3.0))
    assert fusion.gps_tau_used(inp) == fusion.GPS_TAU_FALLBACK_S  # not measured: the fallback
    measured = replace(inp, gps_tau_s=12.0)
    assert fusion.gps_tau_used(measured) == 12.0
    assert fusion.gps_tau_used(measured, fusion.EKFNoise(gps_tau_s=90.0)) == 90.0
    # and the filter uses it: its GPS error model variance decays with exp(-2 dt / 12 s)
    sd = np.r_[np.full(30, 3.0), [7.5], np.full(29, 3.0)]
    r = fusion.ekf(replace(_fixes_only_inputs(sd), gps_tau_s=12.0))
    lo, hi = 3.0 ** 2 - 0.5 ** 2, 7.5 ** 2 - 0.5 ** 2
    assert np.isclose(r.gps_var_m2[59], lo + (hi - lo) * np.exp(-2.0 * 28 / 12.0), rtol=1e-9)  # (as above)


def test_ekf_inputs_measure_the_gps_error_model_on_the_kept_fixes(tmp_path):
    import walktraj
    from walktraj import simulate as S

    cfg = S.suite(2, duration_s=150.0, outage_s=20.0)[0]
    w = walktraj.load(S.write_suite(tmp_path, [cfg], calibration=False)[0]["log"])
    src = fusion.prepare(w)
    inp = fusion.ekf_inputs(src)
    assert fusion.GPS_TAU_BOUNDS_S[0] <= inp.gps_tau_s <= fusion.GPS_TAU_BOUNDS_S[1]
    few = np.zeros(len(src.gps_t), bool)
    few[:fusion.GPS_MODEL_MIN_FIXES - 1] = True  # too few kept fixes: not measured
    assert np.isnan(fusion.ekf_inputs(src, gps_keep=few).gps_tau_s)


def _walk_inputs(tmp_path, seed_walk=0):
    import walktraj
    from walktraj import simulate as S

    it = S.write_suite(tmp_path, [S.suite(2, duration_s=150.0, outage_s=20.0)[seed_walk]])[0]
    w = walktraj.load(it["log"])
    return fusion.ekf_inputs(fusion.prepare(w, walktraj.load(it["gyro_calibration"]), thesis=False))


def test_residual_gyro_bias_recovers_a_bias_added_to_the_gyro(tmp_path):
    # 0.01 rad/s more in every heading change (the calibration missed it): the fit finds that
    # much more bias, to within 5e-4 rad/s, than on the walk as logged
    inp = _walk_inputs(tmp_path)
    extra = 0.01
    biased = replace(inp, dh_rad=inp.dh_rad + extra * fusion._gyro_dt(inp))
    assert abs(fusion.residual_gyro_bias(biased) - fusion.residual_gyro_bias(inp) - extra) < 5e-4


def test_gps_error_model_of_a_walk_ignores_a_bias_the_calibration_missed(tmp_path):
    # The same walk with 0.01 rad/s of uncalibrated gyro bias (its dead reckoning turns by ~80
    # degrees over 150 s): the kept fixes' dead reckoning has it removed, so the white part and
    # the correlation time stay near the walk's own; without the removal the dead reckoning is
    # tens of metres off and the white part carries its turning.
    inp = _walk_inputs(tmp_path)
    biased = replace(inp, dh_rad=inp.dh_rad + 0.01 * fusion._gyro_dt(inp))
    a, b = fusion._kept_fixes(inp), fusion._kept_fixes(biased)
    assert np.allclose(a[3], b[3], atol=0.5) and np.allclose(a[4], b[4], atol=0.5)  # metres
    assert abs(fusion.gps_white_sd(*b[:5]) - fusion.gps_white_sd(*a[:5])) < 0.05
    ma, mb = fusion.gps_error_model(*a), fusion.gps_error_model(*b)
    assert abs(np.log(mb.tau_s / ma.tau_s)) < np.log(1.1)
    kept = np.isfinite(biased.gps_e) & ~biased.gps_withheld
    raw = fusion._dead_reckon_events(biased.d_m, biased.dh_rad, biased.h0_rad, kept)
    assert np.hypot(raw[0] - b[3], raw[1] - b[4]).max() > 20.0  # metres: what was removed
    assert fusion.gps_white_sd(*b[:3], *raw) > fusion.gps_white_sd(*b[:5])


def test_residual_gyro_bias_needs_as_many_fixes_as_the_gps_error_model():
    # a walker turning at 0.02 rad/s (clockwise) whose gyro reads nothing: the fit finds that
    # turn as a bias of -0.02 rad/s once there are enough fixes, and assumes none below
    n = fusion.GPS_MODEL_MIN_FIXES
    t = np.arange(n, dtype=float)
    h = 0.02 * t
    e, nn = np.cumsum(1.4 * np.sin(h)), np.cumsum(1.4 * np.cos(h))
    inp = fusion.EKFInputs(t=t, d_m=np.r_[0.0, np.full(n - 1, 1.4)], dh_rad=np.zeros(n), gps_e=e, gps_n=nn,
                           gps_sd=np.full(n, 3.0), gps_withheld=np.zeros(n, bool), compass_rad=np.full(n, np.nan),
                           h0_rad=0.0, h0_sd_rad=0.1)
    assert abs(fusion.residual_gyro_bias(inp) + 0.02) < 1e-3
    few = replace(inp, gps_withheld=np.r_[np.zeros(n - 1, bool), True])
    assert fusion.residual_gyro_bias(few) == 0.0


def test_cli_track_reports_the_gps_correlation_time_and_where_it_came_from(capsys):
    import json

    log, g, c = _thesis_paths()
    rc, out, _ = _cli(["track", log, "--gyro-calibration", g, "--compass-calibration", c], capsys)
    assert rc == 0 and "GPS error correlation time:" in out and "measured on this walk's kept fixes" in out
    # every fix but the first 20 withheld: too few left to measure it, so the default, said so
    rc, out, _ = _cli(["track", log, "--gps-outage", "20:10000", "--json"], capsys)
    d = json.loads(out)["details"]
    assert d["gps_tau_source"] == "fallback" and d["gps_tau_s"] == fusion.GPS_TAU_FALLBACK_S


def test_ekf_result_records_the_correlation_time_it_used():
    inp = replace(_fixes_only_inputs(np.full(40, 3.0)), gps_tau_s=25.0)
    assert (fusion.ekf(inp).gps_tau_s, fusion.ekf(inp).gps_tau_source) == (25.0, "measured")
    r = fusion.ekf(inp, fusion.EKFNoise(gps_tau_s=80.0))
    assert (r.gps_tau_s, r.gps_tau_source) == (80.0, "given")
    assert fusion.ekf(_fixes_only_inputs(np.full(40, 3.0))).gps_tau_source == "fallback"


def test_gm_white_likelihood_is_the_gaussian_one():
    # the scalar Kalman filter's likelihood equals the dense multivariate normal's: covariance
    # sigma^2 exp(-|dt| / tau) + white^2 I on each axis, irregular times included
    from scipy.stats import multivariate_normal

    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.5, 3.0, 40))
    re, rn = rng.normal(0, 3, 40), rng.normal(0, 3, 40)
    var, taus, fracs = 16.0, np.array([8.0, 40.0]), np.array([0.05, 0.3])
    got = fusion._gm_white_nll(t, re, rn, var, taus, fracs)
    for i in range(2):
        C = var * (1 - fracs[i]) * np.exp(-np.abs(t[:, None] - t[None, :]) / taus[i]) + var * fracs[i] * np.eye(40)
        ll = multivariate_normal(np.zeros(40), C).logpdf(re) + multivariate_normal(np.zeros(40), C).logpdf(rn)
        # the filter leaves out the constant 2 * n / 2 * log(2 pi)
        assert np.isclose(got[i], -ll - 40 * np.log(2 * np.pi), rtol=1e-10), (got[i], -ll)
