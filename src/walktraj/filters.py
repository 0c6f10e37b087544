"""Signal filters (thesis 4.1.1): the thesis' "complementary filter", two ways, and better ones.

The thesis' text describes a first-order recursive low-pass applied N times,
``y_k = a x_k + (1 - a) y_(k-1)``; its program instead averages each sample with its unfiltered
neighbour N times over (an FIR filter). Both are written here without per-sample loops.
"""
from __future__ import annotations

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
