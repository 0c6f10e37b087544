"""Signal filters (thesis 4.1.1): the thesis' "complementary filter", two ways, and better ones.

The thesis' text describes a first-order recursive low-pass applied N times,
``y_k = a x_k + (1 - a) y_(k-1)``; its program instead averages each sample with its unfiltered
neighbour N times over (an FIR filter). Both are written here without per-sample loops.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal


def thesis_text_filter(x: np.ndarray, alpha: float = 0.5, passes: int = 4) -> np.ndarray:
    """The thesis' eq. 4.1.1.1 as the text describes it: a first-order recursive low-pass, N passes.

    Parameters
    ----------
    x : ndarray, shape (n,) or (n, k)
        Samples (any unit), filtered along axis 0.
    alpha : float
        Weight of the new sample, 0 < alpha <= 1.
    passes : int
        How many times the filter is applied in a row (the thesis' "number of loops" N).

    Returns
    -------
    ndarray, same shape and unit as ``x``
        Each pass starts from the first sample (steady state ``y_0 = x_0``), so no start-up step.
    """
    y = np.asarray(x, dtype=float)
    b, a = [alpha], [1.0, -(1.0 - alpha)]
    for _ in range(passes):
        zi = signal.lfilter_zi(b, a)
        zi = zi * y[:1] if y.ndim == 1 else np.outer(zi, y[0])
        y, _ = signal.lfilter(b, a, y, axis=0, zi=zi)
    return y


def thesis_program_filter(x: np.ndarray, alpha: float = 0.5, passes: int = 6) -> np.ndarray:
    """The thesis' filter as its MATLAB program does it: each pass mixes every sample with its
    *unfiltered* predecessor (a circular shift of the previous pass), ``alpha`` on the sample.

    With alpha = 0.5 each pass is the two-point average ``(x_k + x_(k-1)) / 2``; N passes make a
    binomial FIR filter of length N + 1 (delay N/2 samples). The circular shift means the first
    sample is mixed with the last one, as in the program.

    Parameters
    ----------
    x : ndarray, shape (n,) or (n, k)
        Samples, filtered along axis 0.
    alpha : float
        Weight of the current sample.
    passes : int
        Number of passes N (the program uses 6).

    Returns
    -------
    ndarray, same shape as ``x``
    """
    y = np.asarray(x, dtype=float)
    for _ in range(passes):
        y = alpha * y + (1.0 - alpha) * np.roll(y, 1, axis=0)
    return y


# --------------------------------------------------------------------------------------------
# Transfer functions of the thesis' filters (for delay and frequency response)
# --------------------------------------------------------------------------------------------

#: Table 4.4.1.1 of the thesis as printed: (alpha, passes) -> delay (s). Typed from the thesis so
#: the book can set the measured delays beside them; nothing else here is typed.
THESIS_TABLE_4_4_1_1 = {(0.3, 15): 3.58, (0.5, 4): 0.12, (0.5, 6): 0.18}


def thesis_filter_ba(alpha: float, passes: int, kind: str = "text") -> tuple[np.ndarray, np.ndarray]:
    """Transfer function ``(b, a)`` (in z^-1) of N passes of the thesis' filter.

    Parameters
    ----------
    alpha : float
        Weight of the current sample.
    passes : int
        Number of passes N.
    kind : {"text", "program"}
        "text": N cascaded first-order recursions, ``H(z) = (alpha / (1 - (1 - alpha) z^-1))^N``.
        "program": N cascaded two-tap FIR averages, ``H(z) = (alpha + (1 - alpha) z^-1)^N``
        (ignoring the circular wrap at the first sample).

    Returns
    -------
    b, a : ndarray
        Numerator and denominator polynomial coefficients.
    """
    if kind not in ("text", "program"):
        raise ValueError(f"kind must be 'text' or 'program', got {kind!r}")
    b, a = np.array([1.0]), np.array([1.0])
    for _ in range(int(passes)):
        if kind == "text":
            b, a = np.convolve(b, [alpha]), np.convolve(a, [1.0, -(1.0 - alpha)])
        else:
            b = np.convolve(b, [alpha, 1.0 - alpha])
    return b, a


def group_delay_s(b: np.ndarray, a: np.ndarray, f_hz, fs_hz: float) -> np.ndarray:
    """Group delay (s) of the filter ``(b, a)`` at frequencies ``f_hz`` (Hz), sample rate ``fs_hz`` (Hz).

    Evaluated from the unwrapped phase, ``-d(phase)/d(omega)``, by a central difference with a step
    of 1e-4 of the sample rate (scipy's ``group_delay`` is singular-prone for long cascades).
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    h = 1e-4 * fs_hz
    fr = np.concatenate([f - h, f + h])
    _, H = signal.freqz(b, a, worN=fr, fs=fs_hz)
    ph = np.unwrap(np.angle(H).reshape(2, -1), axis=0)
    dphi = ph[1] - ph[0]
    return -dphi / (2 * np.pi * 2 * h)


def frequency_response(b: np.ndarray, a: np.ndarray, fs_hz: float, n: int = 512, zero_phase: bool = False):
    """Gain ``|H(f)|`` of ``(b, a)`` on ``n`` frequencies from 0 to Nyquist.

    Parameters
    ----------
    fs_hz : float
        Sample rate (Hz).
    zero_phase : bool
        When True the filter is run forward and backward (filtfilt): the gain is ``|H|^2``.

    Returns
    -------
    f_hz, gain : ndarray, shape (n,)
    """
    f, H = signal.freqz(b, a, worN=n, fs=fs_hz)
    g = np.abs(H)
    return f, g ** 2 if zero_phase else g


def xcorr_lag_s(x: np.ndarray, y: np.ndarray, fs_hz: float, max_lag_s: float = 5.0) -> float:
    """Lag (s) by which ``y`` trails ``x``: the peak of their cross-correlation.

    Both signals are demeaned; the peak is refined by a parabola through the three samples around it
    (sub-sample lag). Positive means ``y`` is delayed.

    Parameters
    ----------
    x, y : ndarray, shape (n,)
        Equal-length signals sampled at ``fs_hz`` (Hz).
    max_lag_s : float
        Largest lag searched (s), either way.
    """
    x = np.asarray(x, dtype=float) - np.nanmean(x)
    y = np.asarray(y, dtype=float) - np.nanmean(y)
    c = signal.correlate(y, x, mode="full", method="fft")
    lags = signal.correlation_lags(len(y), len(x), mode="full")
    m = int(round(max_lag_s * fs_hz))
    keep = np.abs(lags) <= m
    c, lags = c[keep], lags[keep]
    i = int(np.argmax(c))
    frac = 0.0
    if 0 < i < len(c) - 1:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        frac = 0.5 * (c[i - 1] - c[i + 1]) / den if den != 0 else 0.0
    return float((lags[i] + frac) / fs_hz)


@dataclass
class FilterDelay:
    """Delay of one thesis filter setting, measured two ways.

    Attributes
    ----------
    kind : str
        "text" (recursive) or "program" (FIR neighbour average).
    alpha : float
    passes : int
    f_hz : float
        Frequency the group delay is evaluated at (Hz), the walk's dominant step frequency.
    group_delay_s : float
        Group delay at ``f_hz`` (s).
    dc_delay_s : float
        Group delay at 0 Hz (s): ``N (1 - alpha) / alpha`` samples for "text", ``N (1 - alpha)`` for
        "program".
    xcorr_lag_s : float
        Lag of the cross-correlation peak between the raw and filtered signal (s).
    """

    kind: str
    alpha: float
    passes: int
    f_hz: float
    group_delay_s: float
    dc_delay_s: float
    xcorr_lag_s: float


def thesis_filter_delay(x: np.ndarray, fs_hz: float, alpha: float, passes: int, kind: str = "text",
                        f_hz: float | None = None) -> FilterDelay:
    """Delay of the thesis' filter on a real signal: group delay at the step frequency and
    cross-correlation lag.

    Parameters
    ----------
    x : ndarray, shape (n,)
        A walk signal (e.g. the accelerometer magnitude, m/s^2) sampled at ``fs_hz``.
    fs_hz : float
        The log's real sample rate (Hz), e.g. ``1 / median(diff(t))``.
    alpha, passes : float, int
        The filter setting.
    kind : {"text", "program"}
        Which form of the filter (see :func:`thesis_filter_ba`).
    f_hz : float, optional
        Frequency for the group delay (Hz); default :func:`dominant_frequency` of ``x``.

    Returns
    -------
    FilterDelay
    """
    x = np.asarray(x, dtype=float)
    if f_hz is None:
        f_hz = dominant_frequency(x, fs_hz)
    b, a = thesis_filter_ba(alpha, passes, kind)
    gd = float(group_delay_s(b, a, f_hz, fs_hz)[0])
    dc = float(group_delay_s(b, a, 1e-6 * fs_hz, fs_hz)[0])
    y = thesis_text_filter(x, alpha, passes) if kind == "text" else thesis_program_filter(x, alpha, passes)
    # Drop the program filter's circular wrap-around at the start before correlating.
    k = int(passes) + 1
    lag = xcorr_lag_s(x[k:], y[k:], fs_hz)
    return FilterDelay(kind, float(alpha), int(passes), float(f_hz), gd, dc, lag)


def delay_table(x: np.ndarray, fs_hz: float, f_hz: float | None = None,
                settings=tuple(THESIS_TABLE_4_4_1_1)):
    """Table 4.4.1.1 regenerated: per (alpha, N) the thesis' printed delay beside the measured ones.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The walk signal (sampled at ``fs_hz`` Hz).
    fs_hz : float
        Real sample rate (Hz).
    f_hz : float, optional
        Step frequency (Hz) for the group delay; default measured from ``x``.

    Returns
    -------
    pandas.DataFrame
        One row per setting: printed delay, text-form and program-form group delay at the step
        frequency and at 0 Hz, and cross-correlation lag (all s).
    """
    import pandas as pd

    if f_hz is None:
        f_hz = dominant_frequency(x, fs_hz)
    rows = []
    for alpha, n in settings:
        t = thesis_filter_delay(x, fs_hz, alpha, n, "text", f_hz)
        p = thesis_filter_delay(x, fs_hz, alpha, n, "program", f_hz)
        rows.append({"alpha": alpha, "N": n,
                     "thesis printed (s)": THESIS_TABLE_4_4_1_1.get((alpha, n), np.nan),
                     "text: group delay at step f (s)": t.group_delay_s,
                     "text: group delay at 0 Hz (s)": t.dc_delay_s, "text: xcorr lag (s)": t.xcorr_lag_s,
                     "program: group delay at step f (s)": p.group_delay_s,
                     "program: group delay at 0 Hz (s)": p.dc_delay_s, "program: xcorr lag (s)": p.xcorr_lag_s})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# Better: zero-phase low-pass and the walk's step frequency
# --------------------------------------------------------------------------------------------

def zero_phase_lowpass(x: np.ndarray, fs_hz: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Butterworth low-pass run forward and backward (``sosfiltfilt``): zero phase, zero delay.

    The forward-backward run squares the gain: the result is down 6 dB (gain 0.5) at ``cutoff_hz``
    and rolls off at ``2 * order`` x 20 dB/decade. Samples are assumed evenly spaced at ``fs_hz``.

    Parameters
    ----------
    x : ndarray, shape (n,) or (n, k)
        Samples (any unit), filtered along axis 0. Must be finite.
    fs_hz : float
        Sample rate (Hz).
    cutoff_hz : float
        Cut-off (Hz), ``0 < cutoff_hz < fs_hz / 2``.
    order : int
        Butterworth order of one pass.

    Returns
    -------
    ndarray, same shape and unit as ``x``
    """
    x = np.asarray(x, dtype=float)
    if not 0 < cutoff_hz < fs_hz / 2:
        raise ValueError(f"cutoff_hz={cutoff_hz} must lie between 0 and Nyquist ({fs_hz / 2} Hz)")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"zero_phase_lowpass: {int(np.sum(~np.isfinite(x)))} non-finite samples; "
                         "fill or cut them first")
    sos = signal.butter(order, cutoff_hz, btype="low", fs=fs_hz, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), x.shape[0] - 1)
    return signal.sosfiltfilt(sos, x, axis=0, padlen=padlen)


def butter_ba(fs_hz: float, cutoff_hz: float, order: int = 4):
    """``(b, a)`` of the Butterworth low-pass used by :func:`zero_phase_lowpass` (one pass)."""
    return signal.butter(order, cutoff_hz, btype="low", fs=fs_hz)


def dominant_frequency(x: np.ndarray, fs_hz: float, band: tuple[float, float] = (0.5, 3.5),
                       segment_s: float = 20.0) -> float:
    """The strongest frequency (Hz) of ``x`` inside ``band``: the walk's step frequency.

    Welch power spectrum (Hann segments of ``segment_s`` seconds, 50 % overlap, mean removed per
    segment); the peak bin is refined by a parabola through the log power of its neighbours.

    Parameters
    ----------
    x : ndarray, shape (n,) or (n, k)
        Signal (e.g. accelerometer magnitude, m/s^2) at ``fs_hz``; for (n, k) the k spectra are summed.
        Rows holding NaN are left out (the rest joined), which only blurs the spectrum slightly.
    fs_hz : float
        Sample rate (Hz).
    band : (float, float)
        Search band (Hz); default 0.5-3.5 Hz, where walking cadences lie.

    Returns
    -------
    float
        Frequency (Hz).
    """
    f, p = welch_psd(x, fs_hz, segment_s)
    inb = np.flatnonzero((f >= band[0]) & (f <= band[1]))
    if len(inb) == 0:
        raise ValueError(f"band {band} Hz holds no spectral bin at fs={fs_hz} Hz")
    i = inb[np.argmax(p[inb])]
    if 0 < i < len(p) - 1 and np.all(p[i - 1:i + 2] > 0):
        lp = np.log(p[i - 1:i + 2])
        den = lp[0] - 2 * lp[1] + lp[2]
        frac = 0.5 * (lp[0] - lp[2]) / den if den != 0 else 0.0
        return float(f[i] + frac * (f[1] - f[0]))
    return float(f[i])


def welch_psd(x: np.ndarray, fs_hz: float, segment_s: float = 20.0):
    """Welch power spectral density (``x`` unit^2/Hz) summed over columns; returns ``(f_hz, psd)``."""
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    x = x[np.all(np.isfinite(x), axis=1)]
    nper = int(min(x.shape[0], round(segment_s * fs_hz)))
    f, p = signal.welch(x, fs=fs_hz, nperseg=nper, axis=0, detrend="constant")
    return f, p.sum(axis=1)


def step_band_cutoff(f_step_hz: float, harmonics: float = 2.0) -> float:
    """Cut-off (Hz) for the zero-phase low-pass: ``harmonics`` x the walk's step frequency.

    The rule: keep the step fundamental whole and remove what lies above its second harmonic
    (twice the step frequency, which shapes each step's peak). The forward-backward run squares
    the gain, so at the cut-off itself it is 0.5: with the default 2, a 4th-order filtfilt
    Butterworth passes the fundamental with gain > 0.99 and the second harmonic at half its
    amplitude.
    """
    return float(harmonics * f_step_hz)
