"""Hourly series derived from the stored daily Bitcoin series (price, difficulty).

:func:`daily_on_hours` puts a daily series on hours (pure): :func:`btc_price_hourly` and the case
study's hourly table (:func:`gridminer.casestudy.market.assemble_hourly`) use it. Gaps are left as
NaN unless the caller asks for ``carry_gaps`` (the case study does, for one-day holes in the BTC
file such as 2025-04-08); the choice of day (UTC or operating day), lag and fill is the
caller's. The site engine's known-at-offer columns (:mod:`gridminer.site.inputs`) carry a value
at most three days past the end of its record instead, so an offer for tomorrow can use a series
that ends today.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gridminer.data.pipeline import _ts, load


def daily_on_hours(daily: pd.Series, hours_utc: pd.DatetimeIndex, *, day: str = "utc", lag_days: int = 0,
                   carry_gaps: bool = False) -> np.ndarray:
    """The value of a daily series on each hour.

    Parameters
    ----------
    daily : pandas.Series
        Values indexed by day: naive dates, or tz-aware midnights (converted to UTC dates; the
        Bitcoin series are UTC days), sorted, unique.
    hours_utc : DatetimeIndex
        Hour starts, tz-aware.
    day : {"utc", "operating"}
        Which day of an hour is looked up: its UTC day, or its ERCOT operating day
        (America/Chicago date).
    lag_days : int
        Look up that day minus ``lag_days`` (1 = yesterday's close). What is known at the
        day-ahead offer deadline of operating day d (10:00 CT on d − 1) is ``day="operating",
        lag_days=2``: the daily value of UTC day d − 2, complete at 18:00 CT on d − 2. With
        ``day="utc"`` a lag of 2 is *not* that: the evening hours (18:00-24:00 CT) of operating
        day d are already in UTC day d + 1, and would get UTC day d − 1.
    carry_gaps : bool
        Carry the last value forward over days missing *inside* the record; never past its
        last day and never before its first (those hours stay NaN).

    Returns
    -------
    numpy.ndarray
        float, one value per hour; NaN where the day has no value.
    """
    from gridminer._validation import check_choice
    from gridminer.data.timestamps import MARKET_TZ

    check_choice("day", day, ("utc", "operating"))
    hours = pd.DatetimeIndex(hours_utc)
    local = hours.tz_convert("UTC" if day == "utc" else MARKET_TZ)
    days = pd.DatetimeIndex(local.tz_localize(None).normalize()) - pd.Timedelta(days=int(lag_days))
    di = pd.DatetimeIndex(daily.index)
    if di.tz is not None:
        di = di.tz_convert("UTC").tz_localize(None)
    s = pd.Series(np.asarray(daily, dtype=float), index=di)
    if carry_gaps and len(s):
        s = s.reindex(pd.date_range(s.index[0], s.index[-1], freq="D")).ffill()
    return s.reindex(days).to_numpy(dtype=float)


def _hours(start, end) -> pd.DatetimeIndex:
    t0, t1 = _ts("start", start), _ts("end", end)
    if t0 is None or t1 is None or t1 <= t0:
        raise ValueError("start and end are required and end must be after start")
    return pd.date_range(t0.ceil("h"), t1, freq="h", inclusive="left").astype("datetime64[ns, UTC]")


def btc_price_hourly(start, end, method: str = "hold", store=None) -> pd.DataFrame:
    """Hourly BTC price [USD/BTC] from the stored daily closes.

    Parameters
    ----------
    start, end : date-like
        ``[start, end)``; naive values are ERCOT market time (a bare date = Central midnight,
        so whole operating days of hours), aware values as given.
    method : {"hold", "previous_close", "interpolate"}
        ``hold``: every hour of UTC day *D* gets the close of *D* (the value a daily-data
        study uses). **Look-ahead:** the close of *D* is set at the end of *D* (24:00 UTC),
        so hour *h* of *D* sees a price from the future; a day-ahead bidder deciding on *D-1*
        cannot know it. Use it for in-sample (realised) profit, not for decisions.
        ``previous_close``: every hour of day *D* gets the close of *D-1*, the last close
        known when *D* starts (no look-ahead; what an out-of-sample decision on *D* can use).
        ``interpolate``: linear in time between the close of *D-1* (taken at *D* 00:00 UTC,
        when it was set) and the close of *D* (at *D+1* 00:00), evaluated at each hour's
        midpoint; it also looks ahead (to the close of *D*).

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc``, ``price_usd``. Hours whose day (or,
        when interpolating, either neighbouring close) is missing are NaN: gaps are not
        filled. ``attrs['missing_hours']`` counts them.
    """
    from gridminer._validation import check_choice

    check_choice("method", method, ("hold", "previous_close", "interpolate"))
    hours = _hours(start, end)
    days = hours.floor("D")
    px = load("btc_price", days.min() - pd.Timedelta(days=1), days.max() + pd.Timedelta(days=1), store=store)
    close = pd.Series(px["price_usd"].to_numpy(), index=pd.DatetimeIndex(px["date"]))
    today = daily_on_hours(close, hours)
    yday = daily_on_hours(close, hours, lag_days=1)
    if method == "hold":
        price = today
    elif method == "previous_close":
        price = yday
    else:
        w = ((hours - days) / pd.Timedelta(hours=24)).to_numpy(dtype=float) + 0.5 / 24
        price = yday + (today - yday) * w
    out = pd.DataFrame({"interval_start_utc": hours, "interval_end_utc": hours + pd.Timedelta(hours=1), "price_usd": price})
    out.attrs.update(method=method, look_ahead=method != "previous_close", missing_hours=int(np.isnan(price).sum()))
    return out


def btc_difficulty_daily(start=None, end=None, store=None, *, rtol: float = 1e-9) -> pd.DataFrame:
    """Daily difficulty with retarget days resolved.

    blockchain.com's daily difficulty is the mean over that day's blocks, so a day on which
    a retarget happened shows a blend of the old and new values. A blend day is recognised as
    a value strictly between the previous and the next day's value (retargets are ~2 weeks
    apart, so both neighbours are pure). For it this function reports the difficulty in force
    at the start of the day (the previous day's value), at its end (the next day's), and the
    fraction of the day's blocks mined before the retarget,
    ``f = (end - published) / (end - start)`` (a block-count weighting, so also an estimate of
    the fraction of the day before the retarget).

    ``start``/``end`` select days ``[start, end)``; a naive date is a UTC day label (the
    series' own labels), an aware value an instant.

    Returns
    -------
    pandas.DataFrame
        ``date``, ``difficulty`` (as published), ``difficulty_start``, ``difficulty_end``
        [-], ``retarget`` (bool: a blend day), ``fraction_before_retarget`` (0..1; NaN on
        other days). On a day that is not a blend, start = end = published. First/last days
        of the span, or days next to a gap, are not classified (``retarget`` False).
    """
    t0, t1 = _ts("start", start, "btc_difficulty"), _ts("end", end, "btc_difficulty")
    lo = None if t0 is None else t0 - pd.Timedelta(days=1)
    hi = None if t1 is None else t1 + pd.Timedelta(days=1)
    df = load("btc_difficulty", lo, hi, store=store)
    d = df["date"]
    v = df["difficulty"].to_numpy(dtype=float)
    one = pd.Timedelta(days=1)
    prev = np.r_[np.nan, v[:-1]]
    nxt = np.r_[v[1:], np.nan]
    prev_ok = np.r_[False, (d.diff().iloc[1:] == one).to_numpy()]
    nxt_ok = np.r_[(d.diff().iloc[1:] == one).to_numpy(), False]
    with np.errstate(invalid="ignore"):
        lo_v, hi_v = np.minimum(prev, nxt), np.maximum(prev, nxt)
        between = (v > lo_v * (1 + rtol)) & (v < hi_v * (1 - rtol))
    blend = prev_ok & nxt_ok & between & ~np.isclose(prev, nxt, rtol=rtol)
    start_v = np.where(blend, prev, v)
    end_v = np.where(blend, nxt, v)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(blend, (nxt - v) / (nxt - prev), np.nan)
    out = pd.DataFrame({"date": d, "difficulty": v, "difficulty_start": start_v, "difficulty_end": end_v,
                        "retarget": blend, "fraction_before_retarget": frac})
    if t0 is not None:
        out = out[out["date"] >= t0]
    if t1 is not None:
        out = out[out["date"] < t1]
    return out.reset_index(drop=True)


def btc_difficulty_hourly(start, end, store=None) -> pd.DataFrame:
    """Difficulty in force in each UTC hour [-], stepping at the retarget time.

    ``[start, end)``: naive values are ERCOT market time (a bare date = Central midnight).

    Every hour gets the difficulty in force at its midpoint. Where the store holds the list
    of retargets (``btc_difficulty_retargets``: the exact time of each retarget block) the
    step is placed at that time. Elsewhere, on a retarget (blend) day found by
    :func:`btc_difficulty_daily`, it is placed at ``fraction_before_retarget x 24 h`` into
    the day (an estimate from blockchain.com's blended daily mean). An exact value is used
    only where the daily series agrees with it (to 1e-6 on ordinary days; one of the two
    values on a blend day), so a retarget list that ends before the daily data is never
    extrapolated. Days without daily data give NaN (not filled).

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc``, ``difficulty``, ``retarget_day`` (bool),
        ``retarget_exact`` (bool: the value comes from the retarget list).
        ``attrs['exact_hours']`` and ``attrs['estimated_retarget_days']`` count the sources.
    """
    hours = _hours(start, end)
    days = hours.floor("D")
    d = btc_difficulty_daily(days.min(), days.max() + pd.Timedelta(days=1), store=store).set_index("date")
    d = d.reindex(days)
    frac = ((hours - days) / pd.Timedelta(hours=24)).to_numpy(dtype=float) + 0.5 / 24
    rt = d["retarget"].eq(True).to_numpy(dtype=bool)  # NaN (no data that day) -> False
    before = frac < d["fraction_before_retarget"].to_numpy(dtype=float)
    d_start, d_end = d["difficulty_start"].to_numpy(dtype=float), d["difficulty_end"].to_numpy(dtype=float)
    diff = np.where(rt, np.where(before, d_start, d_end), d["difficulty"].to_numpy(dtype=float))
    exact = np.zeros(len(hours), dtype=bool)
    try:
        events = load("btc_difficulty_retargets", None, hours.max() + pd.Timedelta(hours=1), store=store)
    except LookupError:  # no retarget list stored: estimates only
        events = None
    if events is not None and len(events):
        mid = (hours + pd.Timedelta(minutes=30)).asi8
        at = np.searchsorted(pd.DatetimeIndex(events["retarget_utc"]).asi8, mid, side="right") - 1
        value = np.where(at >= 0, events["difficulty"].to_numpy(dtype=float)[np.maximum(at, 0)], np.nan)
        with np.errstate(invalid="ignore"):
            agrees = np.where(rt, np.isclose(value, d_start, rtol=1e-6) | np.isclose(value, d_end, rtol=1e-6),
                              np.isclose(value, diff, rtol=1e-6))
        exact = (at >= 0) & ~np.isnan(diff) & agrees
        diff = np.where(exact, value, diff)
    out = pd.DataFrame({"interval_start_utc": hours, "interval_end_utc": hours + pd.Timedelta(hours=1),
                        "difficulty": diff.astype(float), "retarget_day": rt, "retarget_exact": exact})
    out.attrs.update(exact_hours=int(exact.sum()),
                     estimated_retarget_days=int(len(np.unique(days[rt & ~exact].asi8))))
    return out
