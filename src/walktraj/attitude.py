"""Attitude (thesis 4.1.2 and 4.2): tilt from the accelerometer, gyro bias, yaw by integration."""
from __future__ import annotations

import numpy as np


def thesis_tilt(acc_ios_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (degrees) from the accelerometer, eq. 4.1.2.1 set 1, as the thesis computed them.

    Parameters
    ----------
    acc_ios_g : ndarray, shape (n, 3)
        Acceleration in the iOS convention, units of g (``Accelerometer.ios_g()``), which the
        thesis' formulas were written for.

    Returns
    -------
    roll_deg, pitch_deg : ndarray, shape (n,)
        ``roll = atan2(ay, sqrt(ax^2 + az^2))``, ``pitch = atan2(ax, sqrt(ay^2 + az^2))``.
    """
    ax, ay, az = np.asarray(acc_ios_g, dtype=float).T
    roll = np.degrees(np.arctan2(ay, np.hypot(ax, az)))
    pitch = np.degrees(np.arctan2(ax, np.hypot(ay, az)))
    return roll, pitch
