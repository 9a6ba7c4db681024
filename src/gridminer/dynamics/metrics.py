"""Frequency-response metrics of a trajectory: nadir, RoCoF, recovery times.

All functions are pure and take the time axis ``t_s`` [s] and frequency ``f_hz`` [Hz] as
arrays of equal length (increasing time).
"""

from __future__ import annotations

import numpy as np

from gridminer._validation import as_float_array

__all__ = ["nadir", "rocof", "recovery_time", "summary", "BANDS_HZ", "MIN_DWELL_S"]

BANDS_HZ = (0.036, 0.01)
"""Recovery bands [Hz]: ERCOT's governor deadband and a tight band."""


def _check(t_s, f_hz):
    t = as_float_array("t_s", t_s)
    f = as_float_array("f_hz", f_hz, positive=True)
    if t.ndim != 1 or t.shape != f.shape or t.size < 2:
        raise ValueError(f"t_s, f_hz: expected 1-D arrays of the same length >= 2, got {t.shape} and {f.shape}")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t_s: must be strictly increasing")
    return t, f


def nadir(t_s, f_hz, t_event_s: float = 0.0) -> tuple[float, float]:
    """Lowest frequency after ``t_event_s`` and when it occurs: ``(f_min [Hz], t [s])``."""
    t, f = _check(t_s, f_hz)
    sel = t >= t_event_s
    i = int(np.argmin(np.where(sel, f, np.inf)))
    return float(f[i]), float(t[i])


def rocof(t_s, f_hz, t_event_s: float, window_s: float = 0.5) -> float:
    """Average rate of change of frequency over ``[t_event, t_event + window]`` [Hz/s].

    ``(f(t_event + window) - f(t_event)) / window`` with linear interpolation; negative for a
    loss of generation. A short window tends to the initial RoCoF ``-dP f0 / (2 H S)``; 0.5 s
    is the usual measurement window (it smooths the network's inter-machine oscillations).
    """
    t, f = _check(t_s, f_hz)
    w = float(as_float_array("window_s", window_s, positive=True))
    if t_event_s < t[0] or t_event_s + w > t[-1]:
        raise ValueError(f"window_s: [{t_event_s}, {t_event_s + w}] s is outside the run [{t[0]}, {t[-1]}] s")
    f1, f2 = np.interp([t_event_s, t_event_s + w], t, f)
    return float((f2 - f1) / w)


MIN_DWELL_S = 10.0
"""Minimum time [s] the frequency must stay in the band before the end of the run for a
recovery to count (a trajectory that only enters the band at the last samples has not been
shown to stay there)."""


def recovery_time(t_s, f_hz, t_event_s: float, band_hz: float, f0_hz: float = 60.0,
                  min_dwell_s: float = MIN_DWELL_S) -> float | None:
    """Seconds after the event until ``|f - f0| <= band`` and stays so to the end of the run.

    Parameters
    ----------
    t_s, f_hz : array_like
        Time [s] (strictly increasing) and frequency [Hz].
    t_event_s : float
        Time of the event [s].
    band_hz : float
        Half-width of the band around ``f0_hz`` [Hz].
    f0_hz : float
        Nominal frequency [Hz].
    min_dwell_s : float
        The final in-band stretch must last at least this long [s] (default
        :data:`MIN_DWELL_S` = 10 s) up to the last sample, else the recovery is not
        established within the run and ``None`` is returned.

    Returns
    -------
    float or None
        ``0.0`` if the frequency never leaves the band after the event (and the run lasts
        ``min_dwell_s`` after it), ``None`` when it is outside the band at the last sample or
        entered it less than ``min_dwell_s`` before the end (not recovered within the run).
        The instant is the first sample of the final in-band stretch (resolution: the
        sample spacing).
    """
    t, f = _check(t_s, f_hz)
    band = float(as_float_array("band_hz", band_hz, positive=True))
    dwell = float(as_float_array("min_dwell_s", min_dwell_s, nonnegative=True))
    sel = t >= t_event_s
    out = (np.abs(f - f0_hz) > band) & sel
    if out[-1]:
        return None
    if not out.any():
        return 0.0 if t[-1] - t_event_s >= dwell else None
    first_in = int(np.flatnonzero(out)[-1]) + 1
    if t[-1] - t[first_in] < dwell:
        return None
    return float(t[first_in] - t_event_s)


def summary(t_s, f_hz, t_event_s: float, f0_hz: float = 60.0, rocof_window_s: float = 0.5) -> dict:
    """The standard metrics: ``nadir_hz``, ``nadir_time_s`` (after the event), ``rocof_hz_per_s``,
    ``recovery_s_0036``, ``recovery_s_001`` (``None`` if not in the band for the last
    :data:`MIN_DWELL_S` seconds of the run), ``final_hz``.
    When the run ends before ``t_event + rocof_window`` only ``nadir_hz`` (the minimum) and
    ``final_hz`` are given, the others are ``None``."""
    t = np.asarray(t_s, dtype=float)
    if t_event_s + rocof_window_s > t[-1]:  # the run ends before the event (and its window)
        f = np.asarray(f_hz, dtype=float)
        return {"nadir_hz": float(f.min()), "nadir_time_s": None, "rocof_hz_per_s": None,
                "recovery_s_0036": None, "recovery_s_001": None, "final_hz": float(f[-1])}
    f_min, t_min = nadir(t_s, f_hz, t_event_s)
    return {
        "nadir_hz": f_min,
        "nadir_time_s": t_min - t_event_s,
        "rocof_hz_per_s": rocof(t_s, f_hz, t_event_s, rocof_window_s),
        "recovery_s_0036": recovery_time(t_s, f_hz, t_event_s, 0.036, f0_hz),
        "recovery_s_001": recovery_time(t_s, f_hz, t_event_s, 0.01, f0_hz),
        "final_hz": float(np.asarray(f_hz)[-1]),
    }
