"""Filters (thesis 4.1.1): delay and frequency response against analytic values, synthetic signals."""
import numpy as np
import pytest
from scipy import signal

from walktraj import filters as F

FS = 17.174  # the thesis walk's real accelerometer rate (Hz)


def test_text_filter_matches_explicit_recursion():
    rng = np.random.default_rng(1)
    x = rng.normal(size=200)
    y = x.copy()
    for _ in range(3):  # the recursion written out, with steady-state start y_0 = x_0
        z = np.empty_like(y)
        z[0] = y[0]
        for k in range(1, len(y)):
            z[k] = 0.3 * y[k] + 0.7 * z[k - 1]
        y = z
    assert np.allclose(F.thesis_text_filter(x, 0.3, 3), y, atol=1e-12)


def test_program_filter_is_binomial_fir():
    rng = np.random.default_rng(2)
    x = rng.normal(size=300)
    b = np.array([1, 6, 15, 20, 15, 6, 1]) / 64.0  # (1 + z^-1)^6 / 2^6
    y = F.thesis_program_filter(x, 0.5, 6)
    assert np.allclose(y[6:], np.convolve(x, b)[6:300], atol=1e-12)


def test_program_filter_wraps_circularly_at_start():
    x = np.zeros(50)
    x[-1] = 1.0
    y = F.thesis_program_filter(x, 0.5, 1)
    assert y[0] == pytest.approx(0.5)


def test_text_filter_dc_group_delay_is_n_times_one_minus_alpha_over_alpha():
    b, a = F.thesis_filter_ba(0.3, 15, "text")
    gd = F.group_delay_s(b, a, 1e-6, FS)[0]
    assert gd == pytest.approx(15 * 0.7 / 0.3 / FS, rel=1e-4)


def test_program_filter_group_delay_is_half_n_samples_at_every_frequency():
    b, a = F.thesis_filter_ba(0.5, 6, "program")
    gd = F.group_delay_s(b, a, np.array([0.1, 1.0, 2.0, 4.0]), FS)
    assert np.allclose(gd, 3 / FS, rtol=1e-6)


def test_text_filter_group_delay_at_frequency_matches_single_pole_formula():
    p, w = 0.5, 2 * np.pi * 2.0 / FS
    one = (p * np.cos(w) - p * p) / (1 - 2 * p * np.cos(w) + p * p)  # samples, one pass
    b, a = F.thesis_filter_ba(0.5, 4, "text")
    assert F.group_delay_s(b, a, 2.0, FS)[0] == pytest.approx(4 * one / FS, rel=1e-4)


def test_text_filter_gain_matches_analytic():
    alpha, n = 0.5, 4
    b, a = F.thesis_filter_ba(alpha, n, "text")
    f, g = F.frequency_response(b, a, FS, 64)
    z = np.exp(-2j * np.pi * f / FS)
    assert np.allclose(g, np.abs(alpha / (1 - (1 - alpha) * z)) ** n, atol=1e-10)


def test_program_filter_gain_is_cos_power():
    b, a = F.thesis_filter_ba(0.5, 4, "program")
    f, g = F.frequency_response(b, a, FS, 64)
    assert np.allclose(g, np.abs(np.cos(np.pi * f / FS)) ** 4, atol=1e-10)


def test_xcorr_lag_recovers_a_known_shift():
    rng = np.random.default_rng(3)
    x = signal.lfilter([1.0], [1, -0.9], rng.normal(size=2000))
    y = np.roll(x, 7)
    assert F.xcorr_lag_s(x[20:], y[20:], FS) == pytest.approx(7 / FS, abs=0.1 / FS)


def test_xcorr_lag_of_a_filtered_sine_is_its_phase_delay():
    # For a single sine the lag is the phase delay -phase/omega (searched within half a period).
    f0, alpha, n = 1.9, 0.5, 4
    t = np.arange(0, 120, 1 / FS)
    x = np.sin(2 * np.pi * f0 * t)
    y = F.thesis_text_filter(x, alpha, n)
    b, a = F.thesis_filter_ba(alpha, n, "text")
    _, H = signal.freqz(b, a, worN=[f0], fs=FS)
    phase_delay = -np.angle(H[0]) / (2 * np.pi * f0)
    assert F.xcorr_lag_s(x, y, FS, max_lag_s=0.5 / f0) == pytest.approx(phase_delay, abs=0.1 / FS)


def test_zero_phase_lowpass_has_no_delay():
    t = np.arange(0, 60, 1 / FS)
    x = np.sin(2 * np.pi * 1.5 * t)
    y = F.zero_phase_lowpass(x, FS, 4.0)
    assert abs(F.xcorr_lag_s(x, y, FS)) < 0.01 / FS


def test_zero_phase_lowpass_gain_is_half_at_cutoff():
    t = np.arange(0, 200, 1 / FS)
    fc = 3.0
    x = np.sin(2 * np.pi * fc * t)
    y = F.zero_phase_lowpass(x, FS, fc)
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    assert np.std(y[mid]) / np.std(x[mid]) == pytest.approx(0.5, abs=0.01)


def test_zero_phase_lowpass_filters_columns_independently():
    rng = np.random.default_rng(4)
    x = rng.normal(size=(500, 3))
    y = F.zero_phase_lowpass(x, FS, 2.0)
    assert np.allclose(y[:, 1], F.zero_phase_lowpass(x[:, 1], FS, 2.0))


def test_zero_phase_lowpass_rejects_cutoff_above_nyquist():
    with pytest.raises(ValueError, match="Nyquist"):
        F.zero_phase_lowpass(np.zeros(100), FS, 9.0)


def test_zero_phase_lowpass_rejects_nan():
    x = np.zeros(100)
    x[5] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        F.zero_phase_lowpass(x, FS, 2.0)


def test_dominant_frequency_finds_a_noisy_step_frequency():
    rng = np.random.default_rng(5)
    t = np.arange(0, 300, 1 / FS)
    x = 9.8 + 2 * np.sin(2 * np.pi * 1.87 * t) + np.sin(2 * np.pi * 0.93 * t) * 0.5 + rng.normal(0, 1, len(t))
    assert F.dominant_frequency(x, FS) == pytest.approx(1.87, abs=0.02)


def test_dominant_frequency_respects_band():
    t = np.arange(0, 300, 1 / FS)
    x = 3 * np.sin(2 * np.pi * 0.3 * t) + np.sin(2 * np.pi * 2.2 * t)
    assert F.dominant_frequency(x, FS, band=(0.5, 3.5)) == pytest.approx(2.2, abs=0.02)


def test_delay_table_has_thesis_printed_values_beside_measured():
    t = np.arange(0, 120, 1 / FS)
    x = np.sin(2 * np.pi * 2.0 * t)
    df = F.delay_table(x, FS)
    assert list(df["thesis printed (s)"]) == [3.58, 0.12, 0.18]
    # alpha = 0.5 makes the program filter symmetric (linear phase): N/2 samples at every frequency
    assert np.allclose(df["program: group delay at step f (s)"][1:], [2 / FS, 3 / FS], rtol=1e-4)
    assert df["text: group delay at 0 Hz (s)"][0] == pytest.approx(35 / FS, rel=1e-4)


def test_thesis_walk_step_frequency_is_in_walking_range():
    from walktraj import datasets

    w = datasets.load("thesis-2015")
    f = F.dominant_frequency(w.accel.norm, w.accel.rate_hz)
    assert 1.5 < f < 2.5
