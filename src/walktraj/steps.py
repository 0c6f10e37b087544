"""Steps, step length and speed (thesis chapter 5): the thesis' detector and one for any phone.

Two detectors share one result type, :class:`StepResult`:

``method="thesis"``
    What the thesis' program did (``THESIS_METHOD.md``, chapter 5): the accelerometer in iOS g-units,
    the program's filter (a = 0.5, N = 6 passes), the roll angle of eq. 4.1.2.1, and every peak of
    that roll with a prominence of at least 3 degrees (MATLAB ``findpeaks(..., 'MinPeakProminence', 3)``,
    which :func:`scipy.signal.find_peaks` computes the same way). Gaps between peaks are capped at
    0.6 s; the median gap is the "time per step".

``method="default"``
    Works for a phone held in any orientation, at any rate from 15 to 500 Hz, for any reader:

    1. *Vertical acceleration.* The accelerometer is put on a uniform time grid at its own median
       rate, gravity is its zero-phase low-pass below :data:`GRAVITY_CUTOFF_HZ`, and the signal is
       the specific force along gravity minus gravity's magnitude (m/s^2). Projecting on gravity
       makes it independent of how the phone is held; the roll angle the thesis used only works for
       a level phone with its top pointing forward.
    2. *Walking or not.* Sliding windows of :data:`WINDOW_S` seconds (hop :data:`HOP_S`). A window is
       walking when the signal moves (standard deviation above :data:`MIN_STD_MPS2`) *and* repeats
       itself (normalised autocorrelation above :data:`MIN_AUTOCORR` at some lag of one or two steps
       for cadences in :data:`CADENCE_RANGE_HZ`, past the autocorrelation's first zero crossing so a
       single smooth jolt does not count). These are the idle and walking tests of Rai et al.'s
       Zee (MobiCom 2012) with its published thresholds (0.01 g, 0.7), not values tuned on our
       logs. Standing still fails the first test, picking the phone up or turning it in the hand
       fails the second, so neither counts steps. A passing window marks its whole span; bouts
       less than :data:`MERGE_GAP_S` apart are merged (a turn), shorter ones than
       :data:`MIN_SEGMENT_S` dropped, and each segment is finally trimmed to half a step before its
       first and after its last step (the walking time).
    3. *Cadence.* For each walking segment, the largest peak of the periodogram of the vertical
       acceleration inside :data:`CADENCE_RANGE_HZ` (human step frequency from slow walking to
       running), refined to the power-weighted mean frequency within 25 % of it (:func:`spectral_cadence`).
    4. *Steps.* The segment is band-passed around its own cadence ``f_c`` (zero-phase Butterworth,
       ``BAND_LOW * f_c`` to ``BAND_HIGH * f_c``: wide enough for the cadence to drift by a third,
       narrow enough to drop the stride sway at ``f_c / 2`` and the heel-strike harmonic at
       ``2 f_c``), so one step is one cycle. Each peak is one step when it is at least
       :data:`MIN_INTERVAL_FRACTION` of a step period after the previous one and its prominence is at
       least :data:`MIN_PROMINENCE_FRACTION` of the segment's typical peak-to-trough swing
       (``2 sqrt 2`` times its RMS, the swing of a sinusoid). Both thresholds scale with the walk
       itself, so no unit or phone-specific constant enters. Peak times are refined by fitting a
       parabola through the three samples around each peak, so a 15 Hz log still times steps to a
       few milliseconds. The soft first step of a bout, off a standstill, is also counted when it
       moves more than standing does (:func:`_step_peaks`).

Step length models (:func:`step_lengths`): the thesis' fixed 0.65 m (text) / 0.7 m (program),
Weinberg's ``K * (a_max - a_min) ** (1/4)`` per step (Analog Devices AN-602, 2002), and the same
model with ``K`` calibrated on the walk's own GPS where the fixes are good (:func:`calibrate_weinberg`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import fft as scipy_fft
from scipy import ndimage, signal

from . import attitude, filters
from ._rows import finite_rows, norm_rows
from .geo import LocalPlane
from .walk import G0, Walk

#: Thesis step detector: minimum roll-peak prominence (degrees), MATLAB ``MinPeakProminence``.
THESIS_MIN_PROMINENCE_DEG = 3.0
#: Thesis: gaps between steps are capped at this (s).
THESIS_MAX_GAP_S = 0.6
#: Thesis step size, as its text states (m).
THESIS_STEP_TEXT_M = 0.65
#: Thesis step size, as its program uses (m).
THESIS_STEP_PROGRAM_M = 0.7
#: Thesis filter (program): weight and number of passes.
THESIS_FILTER = (0.5, 6)

#: Gravity = the accelerometer below this (Hz): a quarter of the slowest cadence, so steps do not
#: leak into it, fast enough to follow the hand tilting the phone within about 2 s.
GRAVITY_CUTOFF_HZ = 0.25
#: The vertical acceleration is low-passed at this (Hz) before segmentation and step amplitude:
#: above twice the fastest cadence, below the Nyquist frequency of a 15 Hz log (7.5 Hz).
SIGNAL_CUTOFF_HZ = 5.0
#: Human step frequency from slow walking to running (Hz).
CADENCE_RANGE_HZ = (1.0, 3.5)
#: Segmentation window (s): at least four steps at the slowest cadence.
WINDOW_S = 4.0
#: Segmentation hop (s).
HOP_S = 0.25
#: Idle test: standard deviation below this is standing still (m/s^2); Zee's 0.01 g.
MIN_STD_MPS2 = 0.01 * G0
#: Walking test: normalised autocorrelation above this at a step or stride lag; Zee's 0.7.
MIN_AUTOCORR = 0.7
#: Walking segments closer than this (s) are merged: an interruption shorter than one window (a
#: turn, a stumble) breaks the rhythm of every window across it, so the window test cannot tell it
#: from a stop; inside the merged segment the step test (prominence against the walking swing)
#: decides alone, and standing still gives no peaks that pass it. Measured on the Oxford Pixel
#: walk: a turn there splits the walk for 2.0 s and hides 3 foot-pad steps otherwise.
MERGE_GAP_S = 4.0
#: Walking segments shorter than this (s) are dropped (fewer than two steps at a slow cadence).
MIN_SEGMENT_S = 2.0
#: Band-pass edges as fractions of the segment cadence.
BAND_LOW, BAND_HIGH = 0.6, 1.6
#: A step comes at least this fraction of a step period after the previous one.
MIN_INTERVAL_FRACTION = 0.6
#: A step's peak prominence is at least this fraction of the segment's typical swing.
MIN_PROMINENCE_FRACTION = 0.25
#: A bout's soft first step comes at most this many step periods before the next step.
EDGE_GAP_PERIODS = 1.5

#: Target of our detector on real logs with ground truth (foot-pad steps, or a count stated by the
#: log's author): the count within this (%) of the truth on every such log (the chapter-4 issue).
#: The synthetic suite's target is a separate one, ``accuracy.TARGETS["step count error"]``.
STEP_COUNT_TARGET_PCT = 2.0
#: Target for dead reckoning around the stated closed loop (phyphox, 116 m): the gap between the
#: track's first and last points at most this (% of the stated length), from the same issue.
LOOP_CLOSURE_TARGET_PCT = 5.0
#: A detection within this (s) of a reference step can be that step (:func:`match_steps`), in
#: every chapter. Measured offsets (median per walk): our detector 0.12 to 0.15 s after the heel
#: strike on the synthetic walks, 0.01 to 0.05 s before the foot-pad step on the Oxford logs; the
#: thesis' roll peaks 0.03 to 0.06 s after it. 0.3 s leaves room for those and the scatter around
#: them, and the one-to-one, nearest-first matching keeps a tolerance above half a step from
#: pairing a step twice.
STEP_MATCH_S = 0.3

#: Weinberg constant K (m per (m/s^2)^(1/4)) used when a walk has no good GPS to calibrate it.
#: It is the value :func:`calibrate_weinberg` fits on the thesis walk's GPS path length
#: (``source="path"``; ``tests/test_steps.py`` checks that it still does, within 5%), so it is
#: measured, not chosen; on another person or phone it is only a first guess.
WEINBERG_K_DEFAULT = 0.45
#: A GPS fix is good for calibration when its horizontal accuracy is at most this (m).
GOOD_GPS_ACC_M = 10.0
#: Calibration stretches: consecutive good fixes spanning at least this long (s).
MIN_GPS_STRETCH_S = 20.0
#: GPS positions are smoothed by a centred straight-line fit over this long (s) before their path
#: length is summed: 1 Hz fixes wander by metres, and summing the zig-zag inflates the distance.
GPS_SMOOTH_S = 5.0


@dataclass
class StepResult:
    """Detected steps of one walk.

    Attributes
    ----------
    times_s : ndarray, shape (n,)
        Time of each step (s from the walk's origin).
    count : int
        Number of steps.
    cadence_hz : float
        Step frequency (Hz): for "default" the spectral cadence of the walking segments weighted by
        their duration; for "thesis" one over the median gap.
    walking_time_s : float
        Time spent walking (s): the walking segments' total duration ("thesis": the whole log).
    walking : list of (start_s, end_s)
        Walking segments.
    method : str
        "thesis" or "default".
    intervals_s : ndarray, shape (n,)
        Time per step (s): the gap to the previous step ("thesis": capped at 0.6 s; the first step
        and a step opening a segment get the median gap).
    amplitude_mps2 : ndarray, shape (n,)
        Peak-to-trough vertical acceleration (m/s^2) over the step, for Weinberg's model.
    signal_t : ndarray, shape (m,)
        Times (s) of the detection signal.
    signal : ndarray, shape (m,)
        The detection signal: filtered roll (degrees) for "thesis", band-passed vertical
        acceleration (m/s^2) for "default".
    segment_cadence_hz : ndarray, shape (k,)
        Cadence of each walking segment (Hz).
    params : dict
        The parameters used, by name.
    """

    times_s: np.ndarray
    count: int
    cadence_hz: float
    walking_time_s: float
    walking: list[tuple[float, float]]
    method: str
    intervals_s: np.ndarray
    amplitude_mps2: np.ndarray
    signal_t: np.ndarray
    signal: np.ndarray
    segment_cadence_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    params: dict = field(default_factory=dict)

    @property
    def time_per_step_s(self) -> float:
        """Median time per step (s), the thesis' "time per step"."""
        return float(np.median(self.intervals_s)) if self.count else float("nan")


# ---------------------------------------------------------------- small signal helpers

def _lowpass(x: np.ndarray, fs: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0 (cutoff clipped below Nyquist)."""
    wn = min(cutoff_hz / (fs / 2.0), 0.95)
    sos = signal.butter(order, wn, btype="low", output="sos")
    return signal.sosfiltfilt(sos, x, axis=0, padtype="even", padlen=min(3 * (2 * len(sos) + 1), len(x) - 1))


def _bandpass(x: np.ndarray, fs: float, lo_hz: float, hi_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth band-pass (edges clipped below Nyquist)."""
    hi = min(hi_hz / (fs / 2.0), 0.95)
    lo = min(lo_hz / (fs / 2.0), hi * 0.9)
    sos = signal.butter(order, [lo, hi], btype="band", output="sos")
    return signal.sosfiltfilt(sos, x, padtype="even", padlen=min(3 * (2 * len(sos) + 1), len(x) - 1))


def _uniform(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Resample ``x`` (n, k) at times ``t`` (s) on a uniform grid at the median rate."""
    dt = np.diff(t)
    fs = 1.0 / float(np.median(dt[dt > 0]))
    tu = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * fs)) + 1) / fs
    xu = np.column_stack([np.interp(tu, t, x[:, j]) for j in range(x.shape[1])])
    return tu, xu, fs


def vertical_acceleration(walk: Walk) -> tuple[np.ndarray, np.ndarray, float]:
    """Specific force along gravity, gravity removed, on a uniform grid.

    Parameters
    ----------
    walk : Walk

    Returns
    -------
    t_s : ndarray, shape (m,)
        Uniform times (s) at the accelerometer's median rate.
    a_v : ndarray, shape (m,)
        Vertical acceleration (m/s^2), positive up, low-passed at :data:`SIGNAL_CUTOFF_HZ`.
    fs : float
        The grid's rate (Hz).
    """
    acc = np.asarray(walk.accel.xyz, dtype=float)
    # Non-finite rows are bridged by the interpolation onto the uniform grid; detect_steps reports
    # how many (StepResult.params["nonfinite_bridged"]).
    ok = np.all(np.isfinite(acc), axis=1)
    if ok.sum() < 10:
        raise ValueError(f"{walk.source}: fewer than 10 finite accelerometer samples")
    tu, xu, fs = _uniform(walk.accel.t[ok], acc[ok])
    g = _lowpass(xu, fs, GRAVITY_CUTOFF_HZ, order=2)
    gn = norm_rows(g)
    # Specific force points up when still, so its component along the gravity estimate minus the
    # estimate's length is the upward acceleration of the phone.
    a_v = np.einsum("ij,ij->i", xu, g) / np.maximum(gn, 1e-9) - gn
    return tu, _lowpass(a_v, fs, SIGNAL_CUTOFF_HZ), fs


def _parabolic(y: np.ndarray, i: np.ndarray) -> np.ndarray:
    """Sub-sample offset (samples, in [-0.5, 0.5]) of the maxima at indices ``i`` of ``y``."""
    i = np.clip(i, 1, len(y) - 2)
    a, b, c = y[i - 1], y[i], y[i + 1]
    den = a - 2 * b + c
    off = np.where(np.abs(den) > 1e-12, 0.5 * (a - c) / np.where(den == 0, 1, den), 0.0)
    return np.clip(off, -0.5, 0.5)


def spectral_cadence(x: np.ndarray, fs: float, band_hz: tuple[float, float] = CADENCE_RANGE_HZ) -> float:
    """Dominant frequency (Hz) of ``x`` inside ``band_hz``.

    The largest peak of the Hann-windowed periodogram (zero-padded to 0.005 Hz bins) inside the band,
    refined to the power-weighted mean frequency within +-25 % of it.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Samples (any unit) at rate ``fs``.
    fs : float
        Sample rate (Hz).
    band_hz : (float, float)
        Search band (Hz).
    """
    x = np.asarray(x, dtype=float) - np.mean(x)
    nfft = max(int(2 ** np.ceil(np.log2(max(len(x), fs / 0.005)))), 16)
    p = np.abs(np.fft.rfft(x * np.hanning(len(x)), nfft)) ** 2
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    inband = np.flatnonzero((f >= band_hz[0]) & (f <= band_hz[1]))
    if len(inband) == 0:
        return float("nan")
    k = inband[np.argmax(p[inband])]
    # Power-weighted mean frequency within +-25 % of the peak: for a cadence that drifts (a
    # frequency-modulated signal) the peak bin can be a sideband, while the first moment of the
    # power spectrum is the mean instantaneous frequency.
    near = (f >= 0.75 * f[k]) & (f <= 1.25 * f[k])
    return float(np.sum(f[near] * p[near]) / np.sum(p[near]))


# ---------------------------------------------------------------- walking segmentation

#: Windows per FFT batch in :func:`walking_windows`: the spectra of every window of an hour-long
#: 100 Hz log at once would take hundreds of MB; batches keep it to a few MB.
WINDOW_BATCH = 512


def walking_windows(a_v: np.ndarray, fs: float, batch: int = WINDOW_BATCH) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zee's idle and walking tests on sliding windows.

    Parameters
    ----------
    a_v : ndarray, shape (m,)
        Vertical acceleration (m/s^2) on a uniform grid at ``fs`` (Hz).
    fs : float
    batch : int
        Windows whose autocorrelations are computed at once (memory, not results).

    Returns
    -------
    centre_idx : ndarray of int, shape (w,)
        Sample index of each window's centre.
    std_mps2 : ndarray, shape (w,)
        Standard deviation of each window (m/s^2).
    autocorr : ndarray, shape (w,)
        Largest normalised autocorrelation at lags of one or two steps for cadences in
        :data:`CADENCE_RANGE_HZ`.
    """
    n_win = int(round(WINDOW_S * fs))
    hop = max(int(round(HOP_S * fs)), 1)
    if len(a_v) < n_win:
        n_win = len(a_v)
    view = np.lib.stride_tricks.sliding_window_view(a_v, n_win)[::hop]
    lo = int(np.floor(fs / CADENCE_RANGE_HZ[1]))
    hi = min(int(np.ceil(2 * fs / CADENCE_RANGE_HZ[0])), n_win // 2)
    # Only lags up to ``hi`` can count (a first zero crossing past it leaves none), and a circular
    # correlation of length n_win + hi holds the linear one exactly up to lag hi.
    nfft = scipy_fft.next_fast_len(n_win + hi + 1, real=True)
    lags = np.arange(hi + 1)
    std = np.empty(len(view))
    acmax = np.zeros(len(view))
    for b0 in range(0, len(view), max(int(batch), 1)):  # batches of windows, not samples
        win = view[b0:b0 + batch]
        win = win - win.mean(axis=1, keepdims=True)
        std[b0:b0 + len(win)] = np.sqrt(np.einsum("ij,ij->i", win, win) / win.shape[1])  # already centred
        if hi <= lo:
            continue
        spec = np.fft.rfft(win, nfft, axis=1)
        ac = np.fft.irfft(spec.real ** 2 + spec.imag ** 2, nfft, axis=1)[:, :hi + 1]
        # Unbiased estimate, normalised by the zero-lag value: 1 for a perfectly periodic window.
        ac = ac / np.maximum(ac[:, :1], 1e-12) * n_win / np.maximum(n_win - lags, 1)
        # Only lags past the first zero crossing count: a single smooth jolt (the phone picked up) is
        # strongly correlated with itself at small lags without being periodic.
        below = ac < 0
        first_zero = np.where(below.any(axis=1), below.argmax(axis=1), hi + 1)
        valid = (lags >= lo) & (lags <= hi) & (lags[None, :] >= first_zero[:, None])
        m = np.where(valid, ac, -np.inf).max(axis=1)
        acmax[b0:b0 + len(win)] = np.where(np.isfinite(m), m, 0.0)
    centre = np.arange(len(view)) * hop + n_win // 2
    return centre, std, acmax


def _segments(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """(start_s, end_s) of runs of True in ``mask`` on times ``t``."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends)]


def walking_segments(t: np.ndarray, a_v: np.ndarray, fs: float,
                     merge_gap_s: float = MERGE_GAP_S) -> list[tuple[float, float]]:
    """Walking segments (s): every window passing both tests covers its whole span; segments
    closer than :data:`MERGE_GAP_S` are merged and ones shorter than :data:`MIN_SEGMENT_S` dropped.

    Parameters
    ----------
    t : ndarray, shape (m,)
        Uniform times (s).
    a_v : ndarray, shape (m,)
        Vertical acceleration (m/s^2).
    fs : float
        Rate (Hz) of ``t``.
    merge_gap_s : float
        Segments closer than this (s) are merged (0: none, to see where the window test fails).
    """
    centre, std, ac = walking_windows(a_v, fs)
    ok = (std > MIN_STD_MPS2) & (ac > MIN_AUTOCORR)
    # A window that passes shows walking over its whole span; mark the span, not just the centre,
    # so the first and last steps of a bout are inside the segment. Spans are unioned via a
    # difference array (vectorised).
    half = int(round(WINDOW_S * fs)) // 2
    cover = np.zeros(len(t) + 1, dtype=int)
    np.add.at(cover, np.clip(centre[ok] - half, 0, len(t)), 1)
    np.add.at(cover, np.clip(centre[ok] + half, 0, len(t)), -1)
    mask = np.cumsum(cover[:-1]) > 0
    segs = _segments(mask, t)
    merged: list[tuple[float, float]] = []
    for s in segs:  # a few segments per walk, not samples
        if merged and s[0] - merged[-1][1] < merge_gap_s:
            merged[-1] = (merged[-1][0], s[1])
        else:
            merged.append(s)
    return [s for s in merged if s[1] - s[0] >= MIN_SEGMENT_S]


# ---------------------------------------------------------------- detectors

def _amplitude(t_u: np.ndarray, a_v: np.ndarray, fs: float, steps_s: np.ndarray, period_s: np.ndarray) -> np.ndarray:
    """Peak-to-trough vertical acceleration (m/s^2) within one step period centred on each step."""
    if len(steps_s) == 0:
        return np.zeros(0)
    idx = np.clip(np.round((steps_s - t_u[0]) * fs).astype(int), 0, len(a_v) - 1)
    out = np.empty(len(steps_s))
    # One max/min filter per distinct (rounded) period: a handful per walk.
    size = np.maximum(np.round(period_s * fs).astype(int), 3)
    for s in np.unique(size):
        sel = size == s
        mx = ndimage.maximum_filter1d(a_v, s, mode="nearest")
        mn = ndimage.minimum_filter1d(a_v, s, mode="nearest")
        out[sel] = mx[idx[sel]] - mn[idx[sel]]
    return out


def _detect_thesis(walk: Walk) -> StepResult:
    t = walk.accel.t
    acc = filters.thesis_program_filter(walk.accel.ios_g(), *THESIS_FILTER)
    roll, _ = attitude.thesis_tilt(acc)
    pk, _ = signal.find_peaks(roll, prominence=THESIS_MIN_PROMINENCE_DEG)
    times = t[pk]
    gaps = np.minimum(np.diff(times), THESIS_MAX_GAP_S)
    med = float(np.median(gaps)) if len(gaps) else float("nan")
    intervals = np.concatenate([[med], gaps]) if len(times) else np.zeros(0)
    tu, a_v, fs = vertical_acceleration(walk)
    amp = _amplitude(tu, a_v, fs, times, np.full(len(times), med if np.isfinite(med) else 0.5))
    return StepResult(
        times_s=times, count=len(times), cadence_hz=1.0 / med if len(gaps) else float("nan"),
        walking_time_s=float(t[-1] - t[0]), walking=[(float(t[0]), float(t[-1]))], method="thesis",
        intervals_s=intervals, amplitude_mps2=amp, signal_t=t, signal=roll,
        params={"filter_alpha": THESIS_FILTER[0], "filter_passes": THESIS_FILTER[1],
                "min_prominence_deg": THESIS_MIN_PROMINENCE_DEG, "max_gap_s": THESIS_MAX_GAP_S},
    )


def _step_peaks(x: np.ndarray, fs: float, f_c: float, min_prominence: float, lead: int = 0) -> np.ndarray:
    """Indices of the step peaks of a band-passed walking segment ``x`` (m/s^2) at cadence ``f_c``
    (Hz), sampled at ``fs`` (Hz); the band-pass ran from ``lead`` samples before ``x``.

    A peak is a step when its prominence reaches ``min_prominence`` (a fraction of the walking
    swing). The first step of a bout, off a standstill, is short and soft (its peak a sixth to a
    fifth of the swing on the synthetic walks) and fails that test, so a weaker peak also counts
    where a bout starts: when it is the peak right before an accepted step with none within
    :data:`EDGE_GAP_PERIODS` periods before it, is itself that close to the step, and moves more
    than standing does (prominence above the idle test's swing, ``2 sqrt 2`` x
    :data:`MIN_STD_MPS2`). Not at a bout's end: the last step is a full one, and the weak peak
    after it is the band-pass ringing as the signal stops (measured: 17 extra steps on the
    synthetic suite when the end was allowed too).
    """
    idle_swing = 2.0 * np.sqrt(2.0) * MIN_STD_MPS2
    pk, pr = signal.find_peaks(x, distance=max(int(MIN_INTERVAL_FRACTION * fs / f_c), 1),
                               prominence=min(idle_swing, min_prominence))
    prom = pr["prominences"]
    strong = prom >= min_prominence
    weak = ~strong & (prom >= idle_swing)
    if not weak.any() or not strong.any():
        return pk[strong]
    # Bout starts: accepted steps with none in the EDGE_GAP_PERIODS before them. Each may take the
    # one weak peak right before it, if that is close enough and past the filter's start-up
    # transient (one period into the filtered stretch, which begins ``lead`` samples before x).
    near = EDGE_GAP_PERIODS * fs / f_c
    si = np.flatnonzero(strong)
    starts = si[np.r_[True, np.diff(pk[si]) > near]]
    prev = starts - 1
    ok = (prev >= 0) & (starts > 0)
    prev = prev[ok]
    cand = prev[weak[prev] & (pk[starts[ok]] - pk[prev] <= near) & (pk[prev] + lead >= fs / f_c)]
    keep = strong.copy()
    keep[cand] = True
    return pk[keep]


def _detect_default(walk: Walk) -> StepResult:
    tu, a_v, fs = vertical_acceleration(walk)
    segs = walking_segments(tu, a_v, fs)
    bp_all = np.full(len(tu), np.nan)
    times, intervals, periods, cads, walking, walk_cads = [], [], [], [], [], []
    pad = int(round(2.0 * fs))  # filter on a slightly longer stretch: no edge transient inside
    for s0, s1 in segs:  # one pass per walking segment
        i0, i1 = np.searchsorted(tu, [s0, s1])
        j0, j1 = max(i0 - pad, 0), min(i1 + pad + 1, len(tu))
        f_c = spectral_cadence(a_v[i0:i1 + 1], fs)
        cads.append(f_c)
        bp = _bandpass(a_v[j0:j1], fs, BAND_LOW * f_c, BAND_HIGH * f_c)
        core = bp[i0 - j0:i1 - j0 + 1]
        swing = 2.0 * np.sqrt(2.0) * np.sqrt(np.mean(core ** 2))
        period = 1.0 / f_c
        bp_all[i0:i1 + 1] = core
        pk = _step_peaks(core, fs, f_c, MIN_PROMINENCE_FRACTION * swing, i0 - j0)
        ts = tu[i0 + pk] + _parabolic(core, pk) / fs
        # Walking time runs from half a step before the first step to half a step after the last:
        # the windows that found the segment reach up to half a window beyond the walking.
        if len(ts):
            walking.append((float(ts[0] - period / 2), float(ts[-1] + period / 2)))
        gaps = np.diff(ts)
        times.append(ts)
        intervals.append(np.concatenate([[period], gaps]) if len(ts) else np.zeros(0))
        periods.append(np.full(len(ts), period))
    times_s = np.concatenate(times) if times else np.zeros(0)
    dur = np.array([b - a for a, b in walking])
    walk_cads = np.array([c for c, t in zip(cads, times) if len(t)])
    cad = float(np.sum(walk_cads * dur) / dur.sum()) if len(walking) else float("nan")
    per = np.concatenate(periods) if periods else np.zeros(0)
    amp = _amplitude(tu, a_v, fs, times_s, per)
    return StepResult(
        times_s=times_s, count=len(times_s), cadence_hz=cad, walking_time_s=float(dur.sum()),
        walking=walking, method="default",
        intervals_s=np.concatenate(intervals) if intervals else np.zeros(0),
        amplitude_mps2=amp, signal_t=tu, signal=bp_all, segment_cadence_hz=walk_cads,
        params={"gravity_cutoff_hz": GRAVITY_CUTOFF_HZ, "signal_cutoff_hz": SIGNAL_CUTOFF_HZ,
                "cadence_range_hz": CADENCE_RANGE_HZ, "window_s": WINDOW_S, "hop_s": HOP_S,
                "min_std_mps2": MIN_STD_MPS2, "min_autocorr": MIN_AUTOCORR,
                "merge_gap_s": MERGE_GAP_S, "min_segment_s": MIN_SEGMENT_S,
                "band": (BAND_LOW, BAND_HIGH), "min_interval_fraction": MIN_INTERVAL_FRACTION,
                "min_prominence_fraction": MIN_PROMINENCE_FRACTION, "edge_gap_periods": EDGE_GAP_PERIODS, "rate_hz": fs,
                "nonfinite_bridged": int(np.sum(~finite_rows(walk.accel.xyz)))},
    )


def detect_steps(walk: Walk, method: str = "default") -> StepResult:
    """Detect the steps of a walk.

    Parameters
    ----------
    walk : Walk
        Any loaded log (only the accelerometer is used).
    method : {"default", "thesis"}
        "thesis": peaks of the filtered roll angle as the thesis' program found them;
        "default": band-passed vertical acceleration inside walking segments (module docstring).

    Returns
    -------
    StepResult
    """
    if method == "thesis":
        return _detect_thesis(walk)
    if method == "default":
        return _detect_default(walk)
    raise ValueError(f"method must be 'default' or 'thesis', not {method!r}")


# ---------------------------------------------------------------- step length

def step_speed(result: StepResult, step_lengths_m) -> np.ndarray:
    """Speed per step (m/s), eq. 5.2.2.1: step length over time per step.

    Parameters
    ----------
    result : StepResult
    step_lengths_m : float or ndarray, shape (n,)
        Step length(s) (m).
    """
    return np.asarray(step_lengths_m, dtype=float) / result.intervals_s


def weinberg(amplitude_mps2: np.ndarray, k: float = WEINBERG_K_DEFAULT) -> np.ndarray:
    """Weinberg's step length ``K * (a_max - a_min) ** 0.25`` (m).

    Parameters
    ----------
    amplitude_mps2 : ndarray, shape (n,)
        Peak-to-trough vertical acceleration per step (m/s^2).
    k : float
        Constant (m per (m/s^2)^(1/4)).
    """
    return k * np.power(np.maximum(np.asarray(amplitude_mps2, dtype=float), 0.0), 0.25)


@dataclass
class GpsDistance:
    """Path length of the GPS track.

    Attributes
    ----------
    distance_m : float
        Length (m) of the smoothed track over the good fixes.
    t_s, east_m, north_m : ndarray
        The smoothed good fixes (s, m, m) on a local tangent plane at the first one.
    good : ndarray of bool
        Which of the walk's fixes were good (finite, horizontal accuracy <= ``max_acc_m``).
    stretches : list of (start_s, end_s)
        Runs of good fixes without gaps longer than 3 s, at least :data:`MIN_GPS_STRETCH_S` long.
    stretch_distance_m : ndarray
        Smoothed path length (m) of each stretch.
    """

    distance_m: float
    t_s: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    good: np.ndarray
    stretches: list[tuple[float, float]]
    stretch_distance_m: np.ndarray


def gps_distance(walk: Walk, max_acc_m: float = GOOD_GPS_ACC_M, smooth_s: float = GPS_SMOOTH_S) -> GpsDistance | None:
    """Distance walked according to GPS: good fixes, smoothed, path length summed.

    Parameters
    ----------
    walk : Walk
    max_acc_m : float
        Fixes with a horizontal accuracy worse than this (m) are not used.
    smooth_s : float
        Width (s) of the centred straight-line fit (Savitzky-Golay, order 1) applied to east and
        north, per stretch of fixes without a gap over 3 s.

    Returns
    -------
    GpsDistance or None
        None when the walk has fewer than three good fixes.
    """
    g = walk.gps
    if g is None or len(g) < 3:
        return None
    acc = g.h_acc_m
    # A fix without a stated accuracy is not trusted (SensorLog's invalid -1 is NaN here).
    good = np.isfinite(g.lat) & np.isfinite(g.lon) & np.isfinite(acc) & (acc <= max_acc_m)
    if good.sum() < 3:
        return None
    t, lat, lon = g.t[good], g.lat[good], g.lon[good]
    e, n = LocalPlane(float(lat[0]), float(lon[0])).to_enu(lat, lon)
    brk = np.flatnonzero(np.diff(t) > 3.0) + 1
    es, ns, stretches, dists = [], [], [], []
    for idx in np.split(np.arange(len(t)), brk):  # a few stretches per walk
        dt = np.median(np.diff(t[idx])) if len(idx) > 1 else 1.0
        w = int(round(smooth_s / dt)) // 2 * 2 + 1  # odd, >= 1
        if len(idx) > w and w >= 3:
            # Local straight-line fit (Savitzky-Golay, order 1): a centred average that keeps
            # straight stretches and the track's ends where they are.
            se = signal.savgol_filter(e[idx], w, 1, mode="interp")
            sn = signal.savgol_filter(n[idx], w, 1, mode="interp")
        else:
            se, sn = e[idx], n[idx]
        es.append(se)
        ns.append(sn)
        if t[idx[-1]] - t[idx[0]] >= MIN_GPS_STRETCH_S:
            stretches.append((float(t[idx[0]]), float(t[idx[-1]])))
            dists.append(float(np.sum(np.hypot(np.diff(se), np.diff(sn)))))
    return GpsDistance(distance_m=float(np.sum(dists)), t_s=t, east_m=np.concatenate(es),
                       north_m=np.concatenate(ns), good=good, stretches=stretches,
                       stretch_distance_m=np.array(dists))


@dataclass
class StepLengthFit:
    """Weinberg's constant fitted on a walk's good GPS.

    Attributes
    ----------
    k : float
        Fitted constant (m per (m/s^2)^(1/4)).
    mean_step_m : float
        Mean fitted step length over the calibration stretches (m).
    gps_distance_m : float
        GPS distance (m) the steps were fitted to: the integral of the GPS speed ("speed") or the
        smoothed path length ("path") over the stretches.
    n_steps : int
        Steps inside the stretches.
    stretches : list of (start_s, end_s)
    source : str
        "speed" or "path".
    """

    k: float
    mean_step_m: float
    gps_distance_m: float
    n_steps: int
    stretches: list[tuple[float, float]]
    source: str = "path"


#: Two GPS speeds at most this far apart (s) bound one calibration interval.
MAX_SPEED_GAP_S = 1.5


def calibrate_weinberg(walk: Walk, result: StepResult, source: str = "auto", **gps_kw) -> StepLengthFit | None:
    """Fit Weinberg's K so the steps inside good-GPS stretches add up to the GPS distance there.

    The least-squares K for ``sum(K * amp_i ** 0.25) = D`` is simply ``D / sum(amp_i ** 0.25)``.

    ``source="speed"`` takes ``D`` from the GPS speed (the receiver's Doppler measurement),
    integrated over the intervals between consecutive good fixes (at most
    :data:`MAX_SPEED_GAP_S` apart) in which the steps say the walker moved, against the steps'
    distance accrued over the same intervals. The position error of GPS is slowly correlated
    (tens of seconds), so a path length over a stretch of a minute or less carries metres of it;
    the speed's error is independent from fix to fix and averages out. ``source="path"`` takes the
    smoothed path length of the good stretches (:func:`gps_distance`). ``"auto"``: speed where
    the log has it, else path.

    Parameters
    ----------
    walk : Walk
    result : StepResult
    source : {"auto", "speed", "path"}
    **gps_kw
        Passed to :func:`gps_distance` (``max_acc_m`` also selects the fixes for "speed").

    Returns
    -------
    StepLengthFit or None
        None when the walk has no good GPS stretch with steps in it.
    """
    if source not in ("auto", "speed", "path"):
        raise ValueError(f"source must be 'auto', 'speed' or 'path', not {source!r}")
    g = walk.gps
    has_speed = g is not None and len(g) >= 3 and np.isfinite(g.speed_mps).sum() >= 3
    if source == "speed" or (source == "auto" and has_speed):
        return _calibrate_on_speed(walk, result, gps_kw.get("max_acc_m", GOOD_GPS_ACC_M)) if has_speed else None
    gd = gps_distance(walk, **gps_kw)
    if gd is None or not gd.stretches:
        return None
    inside = np.zeros(result.count, dtype=bool)
    for a, b in gd.stretches:
        inside |= (result.times_s >= a) & (result.times_s <= b)
    if inside.sum() < 10:
        return None
    root = np.power(result.amplitude_mps2[inside], 0.25)
    k = gd.distance_m / float(np.sum(root))
    return StepLengthFit(k=k, mean_step_m=gd.distance_m / int(inside.sum()), gps_distance_m=gd.distance_m,
                         n_steps=int(inside.sum()), stretches=gd.stretches, source="path")


def _calibrate_on_speed(walk: Walk, result: StepResult, max_acc_m: float) -> StepLengthFit | None:
    """:func:`calibrate_weinberg` with ``source="speed"``."""
    from .fusion import step_distance_at

    g = walk.gps
    spd, acc = np.asarray(g.speed_mps, dtype=float), np.asarray(g.h_acc_m, dtype=float)
    ok = np.isfinite(spd) & (spd >= 0) & np.isfinite(acc) & (acc <= max_acc_m)
    t, v = np.asarray(g.t, dtype=float)[ok], spd[ok]
    if len(t) < 3 or result.count < 10:
        return None
    root = np.power(np.maximum(result.amplitude_mps2, 0.0), 0.25)
    unit = np.diff(step_distance_at(t, result.times_s, root, result.intervals_s))  # K = 1
    dt = np.diff(t)
    use = (dt <= MAX_SPEED_GAP_S) & (unit > 0)
    # at least ten steps' worth and MIN_GPS_STRETCH_S of walking under good fixes
    if use.sum() == 0 or dt[use].sum() < MIN_GPS_STRETCH_S or unit[use].sum() < 10 * np.median(root):
        return None
    dist = float(np.sum(0.5 * (v[1:] + v[:-1])[use] * dt[use]))
    k = dist / float(unit[use].sum())
    # the calibration stretches: runs of used intervals
    d = np.diff(np.r_[0, use.astype(int), 0])
    runs = [(float(t[a]), float(t[b])) for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))]
    n = int(sum(((result.times_s > a) & (result.times_s <= b)).sum() for a, b in runs))
    return StepLengthFit(k=k, mean_step_m=dist / max(n, 1), gps_distance_m=dist, n_steps=n, stretches=runs,
                         source="speed")


def gps_displacement_over_speed(walk: Walk, windows_s=(10.0, 30.0, 60.0),
                                max_acc_m: float = GOOD_GPS_ACC_M) -> dict[float, float]:
    """How far the GPS fixes move, against how far the GPS speed says the walker went.

    The two GPS measurements of distance should agree: the fixes' positions and the receiver's
    speed (``locationSpeed``, a Doppler measurement). From every good fix (finite position and
    speed, stated horizontal accuracy at most ``max_acc_m``) to the first good fix at least ``W``
    seconds later, with no gap over :data:`MAX_SPEED_GAP_S` between them, the straight-line
    distance (displacement) is summed, and so is the speed integrated over the same fixes
    (trapezoids). A straight line is never longer than the path walked between its ends, so a
    ratio above 1 says the speed integrates to less than the positions move: one of the two is
    off, or the fixes' own error lengthens the lines (its white part does, by
    :func:`white_noise_displacement_ratio`; its slow part hardly changes over a short window).
    Over longer windows turns shorten the displacement, so the ratio falls with ``W``.

    Parameters
    ----------
    walk : Walk
    windows_s : sequence of float
        Window lengths ``W`` (s).
    max_acc_m : float
        Largest stated horizontal accuracy (m) of a fix used.

    Returns
    -------
    dict of float to float
        ``W`` -> summed displacement / summed integrated speed; NaN when no window fits (or the
        walk has no GPS speed).
    """
    out = {}
    for w, (disp, along) in _gps_window_pairs(walk, windows_s, max_acc_m).items():
        out[w] = float(np.sum(disp) / np.sum(along)) if np.sum(along) > 0 else float("nan")
    return out


def _gps_window_pairs(walk: Walk, windows_s, max_acc_m: float) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    """``W`` -> (displacement, integrated speed) of every pair of good fixes ``W`` s apart (m)."""
    empty = (np.zeros(0), np.zeros(0))
    out = {float(w): empty for w in windows_s}
    g = walk.gps
    if g is None or len(g) < 3:
        return out
    spd, acc = np.asarray(g.speed_mps, dtype=float), np.asarray(g.h_acc_m, dtype=float)
    ok = (np.isfinite(g.lat) & np.isfinite(g.lon) & np.isfinite(spd) & (spd >= 0)
          & np.isfinite(acc) & (acc <= max_acc_m))
    if ok.sum() < 3:
        return out
    t, v = np.asarray(g.t, dtype=float)[ok], spd[ok]
    e, n = LocalPlane(float(g.lat[ok][0]), float(g.lon[ok][0])).to_enu(g.lat[ok], g.lon[ok])
    runs = np.split(np.arange(len(t)), np.flatnonzero(np.diff(t) > MAX_SPEED_GAP_S) + 1)
    for w in out:
        disp, along = [], []
        for idx in runs:  # a few runs of fixes per walk
            tt = t[idx]
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (v[idx][1:] + v[idx][:-1]) * np.diff(tt))])
            j = np.searchsorted(tt, tt + w - 1e-6)  # the first fix at least w after each one
            i = np.flatnonzero(j < len(tt))
            j = j[i]
            disp.append(np.hypot(e[idx][j] - e[idx][i], n[idx][j] - n[idx][i]))
            along.append(cum[j] - cum[i])
        out[w] = (np.concatenate(disp), np.concatenate(along))
    return out


def _rice_mean(nu, sd):
    """Mean length of a 2-D vector of length ``nu`` plus Gaussian noise of per-axis sigma ``sd``."""
    from scipy.special import i0e, i1e

    nu = np.asarray(nu, dtype=float)
    if sd <= 0:
        return nu
    q = nu ** 2 / (4.0 * sd ** 2)  # half of nu^2 / (2 sd^2)
    return sd * np.sqrt(np.pi / 2.0) * ((1.0 + 2.0 * q) * i0e(q) + 2.0 * q * i1e(q))


def white_noise_displacement_ratio(walk: Walk, white_sd_m: float, windows_s=(10.0, 30.0, 60.0),
                                   max_acc_m: float = GOOD_GPS_ACC_M) -> dict[float, float]:
    """The ratio :func:`gps_displacement_over_speed` would show from white GPS noise alone.

    Two fixes' independent errors of per-axis sigma ``white_sd_m`` add a 2-D Gaussian of per-axis
    sigma ``sqrt(2) sigma`` to their displacement: ``4 sigma^2`` to its mean square, and to its
    mean length (a Rice distribution's mean) about ``sigma^2 / s`` for a true length ``s`` well
    above sigma. If the speed were right and every window straight, a pair whose speed integrates
    to ``s`` would show a mean displacement of that Rice mean; summed over the same pairs as
    :func:`gps_displacement_over_speed` and divided by the summed ``s``, that is the ratio white
    noise alone explains (1 for no noise; NaN where no window fits).

    Parameters
    ----------
    walk : Walk
    white_sd_m : float
        Per-axis sigma (m) of the white part of the GPS error (e.g. ``fusion.gps_white_sd``).
    windows_s : sequence of float
        Window lengths ``W`` (s).
    max_acc_m : float
        Largest stated horizontal accuracy (m) of a fix used.
    """
    out = {}
    for w, (_, along) in _gps_window_pairs(walk, windows_s, max_acc_m).items():
        tot = float(np.sum(along))
        out[w] = float(np.sum(_rice_mean(along, np.sqrt(2.0) * white_sd_m)) / tot) if tot > 0 else float("nan")
    return out


STEP_MODELS = ("thesis-program", "thesis-text", "fixed", "weinberg", "gps")


def step_lengths(walk: Walk, result: StepResult, model: str = "weinberg", k: float | None = None,
                 length_m: float = THESIS_STEP_PROGRAM_M) -> np.ndarray:
    """Length of every step (m).

    Parameters
    ----------
    walk : Walk
    result : StepResult
    model : {"fixed", "thesis-program", "thesis-text", "weinberg", "gps"}
        "fixed": ``length_m`` for every step (default the program's 0.7 m); "thesis-program": 0.7 m;
        "thesis-text": 0.65 m; "weinberg": Weinberg's model with ``k`` (default
        :data:`WEINBERG_K_DEFAULT`); "gps": Weinberg's model with K fitted on this walk's good
        GPS (:func:`calibrate_weinberg`, which also returns the constant).
    k : float, optional
        Weinberg constant for "weinberg".
    length_m : float
        Step length for "fixed" (m).

    Returns
    -------
    ndarray, shape (n,)
        Metres per step.

    Raises
    ------
    ValueError
        Unknown model, or "gps" on a walk without a good GPS stretch.
    """
    n = result.count
    if model == "fixed":
        return np.full(n, float(length_m))
    if model == "thesis-program":
        return np.full(n, THESIS_STEP_PROGRAM_M)
    if model == "thesis-text":
        return np.full(n, THESIS_STEP_TEXT_M)
    if model == "weinberg":
        return weinberg(result.amplitude_mps2, WEINBERG_K_DEFAULT if k is None else k)
    if model == "gps":
        fit = calibrate_weinberg(walk, result)
        if fit is None:
            raise ValueError(f"{walk.source}: no GPS stretch with horizontal accuracy <= {GOOD_GPS_ACC_M} m "
                             f"lasting {MIN_GPS_STRETCH_S} s to calibrate the step length on")
        return weinberg(result.amplitude_mps2, fit.k)
    raise ValueError(f"model must be one of {STEP_MODELS}, not {model!r}")


#: What a user may ask for as a step length (``--step-length``): a model of :data:`STEP_MODELS`
#: but "fixed" (a length in metres says that), or "auto".
STEP_LENGTH_CHOICES = ("auto", "thesis-program", "thesis-text", "weinberg", "gps")


@dataclass
class StepLengths:
    """The step lengths a ``--step-length`` choice gives on a walk.

    Attributes
    ----------
    lengths_m : ndarray, shape (n,)
        Metres per step.
    model : str
        The model used: "gps" (Weinberg, K fitted on the walk's GPS), "weinberg" (default K),
        "thesis-program", "thesis-text" or "fixed".
    k : float or None
        Weinberg's constant, for "gps" and "weinberg".
    label : str
        The model in words, for reports.
    """

    lengths_m: np.ndarray
    model: str
    k: float | None
    label: str


def resolve_step_lengths(walk: Walk, result: StepResult, choice="auto") -> StepLengths:
    """Step lengths for a user's choice: "auto", a name of :data:`STEP_LENGTH_CHOICES`, or metres.

    "auto" is Weinberg's model with K fitted on the walk's good GPS when it has some, else with
    :data:`WEINBERG_K_DEFAULT`; "gps" insists on the fit.

    Parameters
    ----------
    walk : Walk
    result : StepResult
    choice : str or float
        "auto", "thesis-program", "thesis-text", "weinberg", "gps", or a step length (m).

    Returns
    -------
    StepLengths

    Raises
    ------
    ValueError
        "gps" on a walk without a good GPS stretch (the message names the log), or an unknown
        choice.
    """
    if not isinstance(choice, str):
        v = float(choice)
        return StepLengths(step_lengths(walk, result, "fixed", length_m=v), "fixed", None, f"fixed {v:.2f} m")
    if choice not in STEP_LENGTH_CHOICES:
        raise ValueError(f"step length must be one of {STEP_LENGTH_CHOICES} or metres, not {choice!r}")
    if choice in ("auto", "gps"):
        fit = calibrate_weinberg(walk, result) if result.count else None
        if fit is not None:
            return StepLengths(weinberg(result.amplitude_mps2, fit.k), "gps", fit.k,
                               "Weinberg, K fitted on this walk's GPS")
        if choice == "gps":
            if walk.gps is None or not len(walk.gps):
                raise ValueError(f"{walk.source}: no GPS fix (none in the log, or all withheld) to calibrate "
                                 "the step length on")
            raise ValueError(f"{walk.source}: no GPS stretch good enough to calibrate the step length on "
                             f"(horizontal accuracy <= {GOOD_GPS_ACC_M:g} m for {MIN_GPS_STRETCH_S:g} s)")
        return StepLengths(step_lengths(walk, result, "weinberg"), "weinberg", WEINBERG_K_DEFAULT,
                           "Weinberg, default K (no good GPS)")
    if choice == "weinberg":
        return StepLengths(step_lengths(walk, result, "weinberg"), "weinberg", WEINBERG_K_DEFAULT,
                           "Weinberg, default K")
    m = THESIS_STEP_PROGRAM_M if choice == "thesis-program" else THESIS_STEP_TEXT_M
    return StepLengths(step_lengths(walk, result, choice), choice, None, f"{choice} {m:.2f} m")


# ---------------------------------------------------------------- references to compare against

#: A pedometer update this close before the log's first sample (s) still opens the comparison
#: window: less than a step, so no step of the log can fall before it unseen.
PEDOMETER_START_TOLERANCE_S = 0.5


@dataclass
class ReferenceCount:
    """An independent step count of a walk, and the time window it covers.

    Attributes
    ----------
    kind : str
        "foot pads" (per-step times from pressure pads), "stated" (a count stated by the log's
        author), or "pedometer" (the phone's own step counter, a reference, not ground truth).
    count : int
        Steps.
    window_s : (float, float) or None
        Only our steps inside this window (s) are compared; None = the whole log.
    distance_m : float
        The reference's distance over the window (m), NaN when it has none.
    source : str
        Where it comes from.
    """

    kind: str
    count: int
    window_s: tuple[float, float] | None
    distance_m: float
    source: str

    @property
    def is_truth(self) -> bool:
        """True for ground truth (foot pads or stated by the author), False for a phone pedometer."""
        return self.kind != "pedometer"


def reference_count(walk: Walk, truth: dict | None = None) -> ReferenceCount | None:
    """The best independent step count of a walk: foot pads, else a stated count, else the pedometer.

    The pedometer is compared over the span of its own updates inside the log (its first update at
    or after the log's start, within :data:`PEDOMETER_START_TOLERANCE_S`, to its last update), since
    phone pedometers report in batches and their first value may count steps from before the log.

    Parameters
    ----------
    walk : Walk
    truth : dict, optional
        The manifest's truth of the walk (``datasets.entry(id).truth``); its "reference_steps" and
        "distance_m" are used when the log itself holds no reference steps.

    Returns
    -------
    ReferenceCount or None
    """
    truth = truth or {}
    if walk.reference_steps is not None and len(walk.reference_steps):
        return ReferenceCount("foot pads", walk.reference_steps.count, None, float("nan"),
                              walk.reference_steps.source)
    if "reference_steps" in truth:
        return ReferenceCount("stated", int(truth["reference_steps"]), None,
                              float(truth.get("distance_m", np.nan)), "the log's author (data/walks.toml)")
    p = walk.pedometer
    if p is not None and len(p) >= 2:
        k = np.flatnonzero(p.t >= walk.accel.t[0] - PEDOMETER_START_TOLERANCE_S)
        if len(k) >= 2:
            i0, i1 = k[0], k[-1]
            dist = float(p.distance_m[i1] - p.distance_m[i0])
            return ReferenceCount("pedometer", int(p.steps[i1] - p.steps[i0]), (float(p.t[i0]), float(p.t[i1])),
                                  dist, "the phone's step counter, between its first and last update in the log")
    return None


def count_in(result: StepResult, window_s: tuple[float, float] | None) -> int:
    """Number of steps of ``result`` inside ``window_s`` (s; None = all)."""
    if window_s is None:
        return result.count
    return int(np.sum((result.times_s > window_s[0]) & (result.times_s <= window_s[1])))


def match_steps(times_s: np.ndarray, truth_s: np.ndarray, tol_s: float = STEP_MATCH_S) -> tuple[int, int, int, np.ndarray]:
    """One-to-one matching of detected to reference step times, nearest first.

    Parameters
    ----------
    times_s, truth_s : ndarray
        Detected and reference step times (s).
    tol_s : float
        Largest time difference (s) of a match (default :data:`STEP_MATCH_S`).

    Returns
    -------
    hits, misses, extras : int
        Matched pairs, reference steps without a detection, detections without a reference step.
    offsets_s : ndarray
        Detected minus reference time of each match (s).
    """
    times_s, truth_s = np.sort(times_s), np.sort(truth_s)
    if len(times_s) == 0 or len(truth_s) == 0:
        return 0, len(truth_s), len(times_s), np.zeros(0)
    d = np.abs(times_s[:, None] - truth_s[None, :]) if len(times_s) * len(truth_s) < 4e7 else None
    if d is None:
        raise ValueError("too many steps to match at once")
    pairs = np.argwhere(d <= tol_s)
    order = np.argsort(d[pairs[:, 0], pairs[:, 1]])
    used_d, used_t, offs = set(), set(), []
    for i, j in pairs[order]:  # at step rate, candidates within tol only
        if i not in used_d and j not in used_t:
            used_d.add(i)
            used_t.add(j)
            offs.append(times_s[i] - truth_s[j])
    hits = len(offs)
    return hits, len(truth_s) - hits, len(times_s) - hits, np.array(offs)


def summary_row(walk: Walk, truth: dict | None = None, walk_id: str = "") -> dict:
    """One walk's line of the chapter's comparison table: counts by both detectors, the reference,
    errors, and the distance by every step-length model.

    Counts and distances are taken over the reference's window (the pedometer's update span) when
    it has one, else over the whole log.

    Parameters
    ----------
    walk : Walk
    truth : dict, optional
        The manifest's truth of the walk.
    walk_id : str

    Returns
    -------
    dict
        Keys: walk, rate_hz, reference, reference_steps, thesis_steps, thesis_error_pct,
        our_steps, our_error_pct, cadence_hz, walking_time_s, cadence_x_time, and distances (m):
        thesis_0.7m (thesis count x 0.7 m), fixed_0.65m, fixed_0.7m, weinberg, weinberg_gps (our
        steps), gps_m (smoothed good GPS), reference_m (pedometer or stated). NaN where unknown.
    """
    ref = reference_count(walk, truth)
    win = ref.window_s if ref is not None else None
    rt, rd = detect_steps(walk, "thesis"), detect_steps(walk, "default")
    nt, nd = count_in(rt, win), count_in(rd, win)
    inside = np.ones(rd.count, bool) if win is None else (rd.times_s > win[0]) & (rd.times_s <= win[1])
    nan = float("nan")
    err = (lambda n: 100.0 * (n - ref.count) / ref.count) if ref is not None and ref.count else (lambda n: nan)
    fit = calibrate_weinberg(walk, rd)
    gd = gps_distance(walk)
    return {
        "walk": walk_id or walk.source,
        "rate_hz": float(walk.accel.rate_hz),
        "reference": ref.kind if ref is not None else "none",
        "reference_steps": ref.count if ref is not None else nan,
        "thesis_steps": nt,
        "thesis_error_pct": err(nt),
        "our_steps": nd,
        "our_error_pct": err(nd),
        "cadence_hz": rd.cadence_hz,
        "walking_time_s": rd.walking_time_s,
        "cadence_x_time": rd.cadence_hz * rd.walking_time_s,
        "thesis_0.7m": nt * THESIS_STEP_PROGRAM_M,
        "fixed_0.65m": nd * THESIS_STEP_TEXT_M,
        "fixed_0.7m": nd * THESIS_STEP_PROGRAM_M,
        "weinberg": float(weinberg(rd.amplitude_mps2[inside]).sum()),
        "weinberg_gps": float(weinberg(rd.amplitude_mps2[inside], fit.k).sum()) if fit is not None else nan,
        "gps_m": gd.distance_m if gd is not None and gd.stretches else nan,
        "reference_m": ref.distance_m if ref is not None else nan,
    }


def gps_track(walk: Walk, **gps_kw):
    """The smoothed good GPS fixes of :func:`gps_distance` as a :class:`walktraj.track.Track`
    (east/north m on the plane at the first good fix), or None without good GPS."""
    from .track import Track

    gd = gps_distance(walk, **gps_kw)
    if gd is None:
        return None
    return Track(gd.t_s, gd.east_m, gd.north_m, label="GPS (smoothed)")


#: :func:`resample_walk` low-passes at this fraction of the new rate (below its Nyquist 0.5).
ANTI_ALIAS_FRACTION = 0.4


def resample_walk(walk: Walk, rate_hz: float, rotation: np.ndarray | None = None) -> Walk:
    """The walk's accelerometer as a phone at ``rate_hz`` would have logged it, for robustness checks.

    The specific force is low-passed (zero phase) at :data:`ANTI_ALIAS_FRACTION` x ``rate_hz`` (an anti-alias filter, as a
    phone's sensor applies before sampling) and interpolated at the new uniform times; optionally
    rotated into another device frame (the phone held differently). Only the accelerometer and the
    reference steps are kept.

    Parameters
    ----------
    walk : Walk
    rate_hz : float
        New rate (Hz), at most the original.
    rotation : ndarray, shape (3, 3), optional
        Rotation matrix applied to every sample (new = R @ old).

    Returns
    -------
    Walk
    """
    from .walk import Accelerometer, Metadata

    t, xyz = walk.accel.t, np.asarray(walk.accel.xyz, dtype=float)
    ok = np.all(np.isfinite(xyz), axis=1)
    tu, xu, fs = _uniform(t[ok], xyz[ok])
    if rate_hz < fs:
        xu = filters.zero_phase_lowpass(xu, fs, ANTI_ALIAS_FRACTION * rate_hz, order=4)
    tn = np.arange(tu[0], tu[-1], 1.0 / rate_hz)
    xn = np.column_stack([np.interp(tn, tu, xu[:, j]) for j in range(3)])
    if rotation is not None:
        xn = xn @ np.asarray(rotation, dtype=float).T
    meta = Metadata(format=walk.meta.format, app=walk.meta.app, device=walk.meta.device,
                    platform=walk.meta.platform, extra={"resampled_from": walk.source, "rate_hz": rate_hz})
    return Walk(source=f"{walk.source} (resampled to {rate_hz:g} Hz)", meta=meta,
                accel=Accelerometer(t=tn, xyz=xn, source=walk.accel.source), reference_steps=walk.reference_steps)
