"""Checks of the calibration logs a user gives (the thesis' sets 1 and 2) before they are used.

A gyro calibration log is the phone lying still: its mean gyro reading is taken as the bias, so a
log of anything else (a walk, a log with no gyroscope) would give a wrong bias or none, silently.
:func:`load_calibration` refuses such a log with a message that says why. Whether a compass
calibration log covers enough orientations is judged later, by Chapter 3's calibration choice
(:func:`walktraj.magnetometer.choose_calibration`), which reports its reason; here it only has to
hold a magnetometer stream.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Largest gyro standard deviation (rad/s, worst axis) of a log taken as "lying still". A phone
#: on a table shows about 0.005 rad/s (0.016 rad/s in the thesis' set 1), one carried on a walk
#: about 0.3-0.5 rad/s: the limit sits a factor 3 above the one and 6 below the other.
GYRO_STILL_MAX_SD_RAD_S = 0.05
#: Fewest samples of the stream a calibration log is for (as the compass needs 10 samples).
MIN_CALIBRATION_SAMPLES = 10

ROLES = {"gyro_calibration": ("gyro", "gyroscope", "gyro calibration"),
         "compass_calibration": ("mag", "magnetometer", "compass calibration")}


class CalibrationError(ValueError):
    """A calibration log that cannot serve its purpose; the message names the file and why."""


@dataclass
class CheckedCalibration:
    """A calibration log that passed :func:`check_calibration`.

    Attributes
    ----------
    walk : Walk
    role : str
        "gyro_calibration" or "compass_calibration".
    path : str
    samples : int
        Samples of the stream it is for.
    gyro_sd_rad_s : float or None
        Gyro standard deviation (worst axis, rad/s) of a gyro calibration log.
    """

    walk: object
    role: str
    path: str
    samples: int
    gyro_sd_rad_s: float | None = None

    def summary(self) -> dict:
        d = {"path": self.path, "samples": self.samples}
        if self.gyro_sd_rad_s is not None:
            d["gyro_sd_rad_s"] = round(self.gyro_sd_rad_s, 5)
        return d


def check_calibration(walk, role: str, path) -> CheckedCalibration:
    """Check that ``walk`` (loaded from ``path``) can serve as a ``role`` calibration log.

    Parameters
    ----------
    walk : Walk
    role : {"gyro_calibration", "compass_calibration"}
    path : path-like
        Named in the error.

    Returns
    -------
    CheckedCalibration

    Raises
    ------
    CalibrationError
        The log has no stream for that role, too few samples, or (gyro) the phone was not still.
    """
    if role not in ROLES:
        raise ValueError(f"role must be one of {tuple(ROLES)}, not {role!r}")
    attr, stream, what = ROLES[role]
    s = getattr(walk, attr)
    n = 0 if s is None else int(np.isfinite(s.xyz).all(axis=1).sum())
    if s is None or not len(s):
        raise CalibrationError(f"{path}: the {what} log has no {stream} stream")
    if n < MIN_CALIBRATION_SAMPLES:
        raise CalibrationError(f"{path}: the {what} log has {n} finite {stream} samples; "
                               f"it needs at least {MIN_CALIBRATION_SAMPLES}")
    sd = None
    if role == "gyro_calibration":
        sd = float(np.max(np.nanstd(s.xyz, axis=0)))
        if sd > GYRO_STILL_MAX_SD_RAD_S:
            raise CalibrationError(
                f"{path}: not a log of the phone lying still: its gyro varies by {sd:.3f} rad/s "
                f"(standard deviation, worst axis), a still phone by less than {GYRO_STILL_MAX_SD_RAD_S} rad/s; "
                "record the phone lying on a table, or leave out the gyro calibration")
    return CheckedCalibration(walk, role, str(path), n, sd)


def load_calibration(path, role: str) -> CheckedCalibration | None:
    """:func:`walktraj.load` a calibration log and :func:`check_calibration` it (None for no path)."""
    from .ingest import load

    if path is None:
        return None
    return check_calibration(load(path), role, path)
