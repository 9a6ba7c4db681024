"""ERCOT delivery-date / hour-ending time stamps -> UTC intervals, handled in one place.

ERCOT labels each settlement interval by its *delivery date* and *hour ending* (``"01:00"`` ..
``"24:00"``, or integers 1..24) in Central Prevailing Time (America/Chicago). Hour ending *h*
covers local ``[h-1, h)``; ``"24:00"`` ends at midnight of the next day. On the spring-forward
day (e.g. 2022-03-13) HE03 does not exist (23 intervals); on the fall-back day (e.g.
2022-11-06) HE02 appears twice, the first with repeated-hour flag ``N`` (CDT, UTC-5) and the
second with ``Y`` (CST, UTC-6), giving 25 intervals.

:func:`ercot_interval_utc` is the one function every ERCOT reader uses. Internally all time
stamps are tz-aware UTC (``datetime64[ns, UTC]``); :func:`to_local` converts for presentation.

User-given times follow one convention, applied by :func:`market_time_utc` wherever gridminer
takes a date or time from a user (``data.load``/``fetch``, ``reproduce``, the CLI's
``--start``/``--end``/``--date``, trace readers):

- a **naive** value is ERCOT market time, :data:`MARKET_TZ` (America/Chicago); a bare date
  means the start of that operating day (Central midnight, never ambiguous: the clock changes
  at 02:00). So ``"2022-01-01"``..``"2023-01-01"`` is calendar 2022 as ERCOT reports it;
- an **aware** value (``"2022-01-01T00:00Z"``, ``"...-06:00"``, a tz-aware Timestamp) is
  honoured as given;
- a naive time in the repeated fall-back hour (``2022-11-06 01:30``) is ambiguous and raises,
  naming the field and asking for an offset (``-05:00`` = CDT, the first; ``-06:00`` = CST,
  the second); a naive time in the spring-forward gap (``2022-03-13 02:30``) does not exist
  and raises.

Daily Bitcoin series (``btc_price``, ``btc_difficulty``, ``btc_hashrate``,
``btc_miners_revenue``: a ``date`` column) are labelled by UTC days, as their publishers
(blockchain.com, the exchanges' daily closes) label them; for them a naive date is that day
label (:func:`day_label_utc`): ``load("btc_price", "2023-02-01", "2023-02-02")`` is the one
close labelled 2023-02-01. Aware values select days by their UTC start instant.

Presentation: :func:`format_market_time` (``"2022-01-01 00:00 CST"``) and :func:`to_local`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gridminer.data._common import (
    NS_UTC,
    DataFormatError,
    Where,
    check_years,
    csv_lines,
    label,
    parse_iso_strict,
    show,
)

__all__ = [
    "ERCOT_TZ",
    "MARKET_TZ",
    "day_label_utc",
    "ercot_hour_number_to_hour_ending",
    "ercot_interval_utc",
    "format_market_time",
    "local_start_to_ercot",
    "localize_naive",
    "market_time_utc",
    "to_local",
]

#: ERCOT's market clock (Central Prevailing Time): the zone of naive user times and of every
#: table and figure gridminer shows.
MARKET_TZ = "America/Chicago"
#: Same as :data:`MARKET_TZ`.
ERCOT_TZ = MARKET_TZ


def _parse_dates(name: str, values, where: Where) -> pd.DatetimeIndex:
    if isinstance(values, pd.DatetimeIndex) or (
        isinstance(values, pd.Series) and values.dtype.kind == "M"
    ):
        idx = pd.DatetimeIndex(values)
        return idx.tz_localize(None) if idx.tz is not None else idx
    s = pd.Series(np.asarray(values, dtype=object)).astype(str).str.strip()
    us = pd.to_datetime(s, format="%m/%d/%Y", errors="coerce")
    iso = pd.to_datetime(s.str.slice(0, 10), format="%Y-%m-%d", errors="coerce")
    out = us.fillna(iso)
    bad = out.isna().to_numpy()
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise DataFormatError(name, f"delivery date: expected MM/DD/YYYY or YYYY-MM-DD, got {show(s.iloc[i])}", row=where(i))
    check_years(name, out, s, "delivery date", where)
    return pd.DatetimeIndex(out)


def _parse_hour_ending(name: str, values, where: Where) -> np.ndarray:
    arr = np.asarray(values)
    if arr.dtype.kind in "iu":
        he = arr.astype(np.int64)
        text = None
    elif arr.dtype.kind == "f":
        he = np.where(np.isfinite(arr) & (arr == np.round(arr)), arr, -1).astype(np.int64)
        text = pd.Series(arr).astype(str)
    else:
        text = pd.Series(arr.astype(object)).astype(str).str.strip()
        hh = text.str.extract(r"^(\d{1,2})(?::00(?::00)?|\.0+)?$")[0]
        he = pd.to_numeric(hh, errors="coerce").fillna(-1).to_numpy(dtype=np.int64)
    bad = (he < 1) | (he > 24)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        got = arr[i] if text is None else text.iloc[i]
        raise DataFormatError(name, f"hour ending: expected 1..24 or '01:00'..'24:00', got {show(got)}", row=where(i))
    return he


def _parse_flag(name: str, values, n: int, where: Where) -> np.ndarray:
    """Repeated-hour flag -> bool array (True = the repeated, second, CST occurrence)."""
    if values is None:
        return np.zeros(n, dtype=bool)
    arr = np.asarray(values)
    if arr.dtype.kind == "b":
        return arr.astype(bool)
    s = pd.Series(arr.astype(object)).fillna("").astype(str).str.strip().str.upper()
    ok = s.isin(["Y", "N", "", "TRUE", "FALSE"])
    if not ok.all():
        i = int(np.flatnonzero(~ok.to_numpy())[0])
        raise DataFormatError(name, f"repeated-hour flag: expected Y or N, got {show(s.iloc[i])}", row=where(i))
    return s.isin(["Y", "TRUE"]).to_numpy()


def ercot_interval_utc(
    delivery_date,
    hour_ending,
    repeated_hour_flag=None,
    *,
    interval_number=None,
    interval_minutes: int = 60,
    source: str = "<input>",
    where: Where | None = None,
) -> tuple[pd.DatetimeIndex, pd.DatetimeIndex]:
    """Convert ERCOT delivery date + hour ending (+ repeated-hour flag) to UTC intervals.

    Parameters
    ----------
    delivery_date : array_like
        Delivery (operating) dates, ``"MM/DD/YYYY"`` (ERCOT) or ``"YYYY-MM-DD"`` strings, or
        datetimes (their time of day is ignored).
    hour_ending : array_like
        Hour ending in Central Prevailing Time: ``"01:00"``..``"24:00"`` or integers 1..24.
    repeated_hour_flag : array_like, optional
        ``"Y"`` marks the second (CST) occurrence of the repeated fall-back hour; ``"N"`` or
        empty the first (CDT) one and every ordinary hour. ERCOT's ``Repeated Hour Flag`` and
        ``DSTFlag`` columns both follow this convention. Omitted: all ``N``.
    interval_number : array_like, optional
        For sub-hourly data, the interval within the hour, 1-based (ERCOT's ``Delivery
        Interval``, 1..4 for 15 minutes). Omitted: one interval per hour.
    interval_minutes : int
        Interval length [min]; 60 for hourly, 15 for real-time settlement intervals.
    source : str
        File name used in error messages.
    where : callable, optional
        Maps a 0-based position to the row label used in error messages (default: CSV line
        ``i + 2``).

    Returns
    -------
    (interval_start_utc, interval_end_utc) : tuple of pandas.DatetimeIndex
        ``datetime64[ns, UTC]``; ``end = start + interval_minutes``.

    Raises
    ------
    DataFormatError
        Naming the file and row: an unparsable date or hour, an hour that does not exist
        (HE03 on the spring-forward day), a ``Y`` flag on an hour that is not repeated, or the
        same local interval twice without a repeated-hour flag to tell the two apart.
    """
    where = where or csv_lines()
    dates = _parse_dates(source, delivery_date, where)
    n = len(dates)
    he = _parse_hour_ending(source, hour_ending, where)
    if len(he) != n:
        raise DataFormatError(source, f"delivery_date and hour_ending must have the same length (got {n} and {len(he)})")
    flag = _parse_flag(source, repeated_hour_flag, n, where)
    step = pd.Timedelta(minutes=interval_minutes)
    offset = pd.to_timedelta(he - 1, unit="h")
    if interval_number is not None:
        k = np.asarray(pd.to_numeric(pd.Series(np.asarray(interval_number)), errors="coerce").fillna(-1), dtype=np.int64)
        per_hour = 60 // interval_minutes
        bad = (k < 1) | (k > per_hour)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DataFormatError(source, f"delivery interval: expected 1..{per_hour}, got {show(np.asarray(interval_number)[i])}", row=where(i))
        offset = offset + pd.to_timedelta((k - 1) * interval_minutes, unit="min")
    local = pd.DatetimeIndex(dates.normalize() + offset)

    # The same local interval twice: allowed only as an N/Y pair on the fall-back hour.
    key = pd.DataFrame({"t": local, "f": flag})
    dup = key.duplicated(keep="first").to_numpy()
    if dup.any():
        i = int(np.flatnonzero(dup)[0])
        j = int(np.flatnonzero((local == local[i]) & (flag == flag[i]))[0])
        how = "with the same repeated-hour flag" if repeated_hour_flag is not None else "and the file has no repeated-hour flag"
        raise DataFormatError(
            source,
            f"interval {dates[i]:%Y-%m-%d} HE{he[i]:02d} appears twice ({how}; first at {label(where(j))}); "
            "a repeated fall-back hour must be marked Y on its second occurrence",
            row=where(i),
        )

    # Nonexistent local times (spring forward) -> NaT; ambiguous resolved by the flag.
    is_dst = ~flag  # pandas: True = DST (CDT) for ambiguous wall times
    start_local = local.tz_localize(ERCOT_TZ, ambiguous=is_dst, nonexistent="NaT")
    gone = start_local.isna()
    if gone.any():
        i = int(np.flatnonzero(gone)[0])
        raise DataFormatError(
            source, f"{dates[i]:%Y-%m-%d} HE{he[i]:02d} does not exist in Central time (spring-forward day skips HE03)",
            row=where(i),
        )
    if flag.any():
        amb = local.tz_localize(ERCOT_TZ, ambiguous="NaT", nonexistent="shift_forward").isna()
        wrong = flag & ~np.asarray(amb)
        if wrong.any():
            i = int(np.flatnonzero(wrong)[0])
            raise DataFormatError(
                source, f"{dates[i]:%Y-%m-%d} HE{he[i]:02d} is flagged as a repeated hour but is not the fall-back hour",
                row=where(i),
            )
    start = start_local.tz_convert("UTC").astype(NS_UTC)
    return start, (start + step).astype(NS_UTC)


def local_start_to_ercot(local_start, *, interval_minutes: int = 60, source: str = "<input>", where: Where | None = None):
    """Split naive Central-time interval *starts* into ERCOT's (date, hour ending, interval).

    For vendor exports that label intervals by their local start (``2021-02-07 00:00`` = HE01).
    Such labels cannot tell the two fall-back hours apart, so a repeated one raises in
    :func:`ercot_interval_utc`.

    Returns
    -------
    (delivery_date, hour_ending, interval_number) : tuple of arrays
    """
    where = where or csv_lines()
    s, t = parse_iso_strict(source, local_start, "local time stamp", "YYYY-MM-DD HH:MM[:SS]", where)
    if t.tz is not None:
        t = t.tz_localize(None)
    he = t.hour.to_numpy() + 1
    k = t.minute.to_numpy() // interval_minutes + 1
    off = (t.minute.to_numpy() % interval_minutes != 0) | (t.second.to_numpy() != 0)
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise DataFormatError(source, f"local time stamp {show(s.iloc[i])} is not on a {interval_minutes}-minute boundary", row=where(i))
    return t.normalize(), he, k


def to_local(values, tz: str = ERCOT_TZ):
    """Convert UTC time stamps (Series, Index or DataFrame columns ``*_utc``) to Central time.

    Parameters
    ----------
    values : pandas.Series, pandas.DatetimeIndex or pandas.DataFrame
        Tz-aware (or naive = UTC) time stamps; for a DataFrame every ``*_utc`` column is
        converted into a ``*_local`` column added beside it.
    tz : str
        Target zone (default ``America/Chicago``, ERCOT's clock).
    """
    if isinstance(values, pd.DataFrame):
        out = values.copy()
        for c in [c for c in out.columns if str(c).endswith("_utc")]:
            out[c[: -len("_utc")] + "_local"] = to_local(out[c], tz)
        return out
    if isinstance(values, pd.Series):
        s = values if values.dt.tz is not None else values.dt.tz_localize("UTC")
        return s.dt.tz_convert(tz)
    idx = pd.DatetimeIndex(values)
    return (idx if idx.tz is not None else idx.tz_localize("UTC")).tz_convert(tz)


# ------------------------------------------------------------------------------------ user times
def _parse_user_time(value, name: str) -> pd.Timestamp:
    try:
        t = pd.Timestamp(value)
    except (ValueError, TypeError, OverflowError) as exc:
        raise ValueError(f"{name}: expected a date/time such as '2022-01-01' or '2022-01-01 14:00', "
                         f"got {value!r}") from exc
    if t is pd.NaT:
        raise ValueError(f"{name}: expected a date/time, got a missing value ({value!r})")
    return t


def market_time_utc(value, name: str = "time", *, tz: str = MARKET_TZ) -> pd.Timestamp | None:
    """A user's date/time as a tz-aware UTC Timestamp; naive values are ERCOT market time.

    Parameters
    ----------
    value : str, datetime.date, datetime.datetime, numpy.datetime64, pandas.Timestamp or None
        ``"2022-01-01"`` (the operating day's start: Central midnight), ``"2022-07-01 14:00"``
        (Central wall clock), ``"2022-07-01T19:00Z"`` / ``"...-05:00"`` or a tz-aware value
        (honoured as given). ``None`` passes through.
    name : str
        The field or option the value came from, used in error messages (``"start"``,
        ``"--end"``).
    tz : str
        Zone of naive values (default :data:`MARKET_TZ`).

    Returns
    -------
    pandas.Timestamp or None
        Tz-aware, UTC.

    Raises
    ------
    ValueError
        Unparsable value; a naive time in the repeated fall-back hour (ambiguous: give an
        offset); a naive time in the spring-forward gap (does not exist). The message names
        ``name``.

    Examples
    --------
    >>> market_time_utc("2022-01-01")
    Timestamp('2022-01-01 06:00:00+0000', tz='UTC')
    >>> market_time_utc("2022-07-01")  # CDT, UTC-5
    Timestamp('2022-07-01 05:00:00+0000', tz='UTC')
    >>> market_time_utc("2022-01-01T00:00Z")
    Timestamp('2022-01-01 00:00:00+0000', tz='UTC')
    """
    if value is None:
        return None
    t = _parse_user_time(value, name)
    if t.tzinfo is not None:
        return t.tz_convert("UTC")
    try:
        local = t.tz_localize(tz, ambiguous="raise", nonexistent="raise")
    except ValueError as exc:
        text = f"{t:%Y-%m-%d %H:%M}"
        if "nonexistent" in str(exc).lower():
            raise ValueError(f"{name}: {text} does not exist in {tz} (the clocks skip that hour when daylight "
                             "saving time starts); give a time outside the gap or with a UTC offset") from None
        raise ValueError(f"{name}: {text} is ambiguous in {tz} (the repeated hour when daylight saving time ends); "
                         f"give a UTC offset, e.g. '{t:%Y-%m-%dT%H:%M}-05:00' for the first (CDT) or "
                         f"'{t:%Y-%m-%dT%H:%M}-06:00' for the second (CST)") from None
    return local.tz_convert("UTC")


def day_label_utc(value, name: str = "date") -> pd.Timestamp | None:
    """A user's date for a daily (UTC-day) series as the UTC midnight that labels the day.

    Bitcoin series are published per UTC day; a naive ``"2023-02-01"`` means the day labelled
    2023-02-01 (a time of day, if given, is dropped: the day containing it). An aware value is
    converted to UTC and kept as an instant (it selects the days starting at or after it).

    Returns
    -------
    pandas.Timestamp or None
        Tz-aware UTC.
    """
    if value is None:
        return None
    t = _parse_user_time(value, name)
    if t.tzinfo is not None:
        return t.tz_convert("UTC")
    return t.normalize().tz_localize("UTC")


def localize_naive(values, tz: str = MARKET_TZ, *, name: str = "timestamp") -> pd.DatetimeIndex:
    """Naive wall-clock time stamps in ``tz`` -> UTC, for *increasing* series (traces).

    The repeated fall-back hour is resolved by order (pandas ``ambiguous="infer"``: in an
    increasing series the first pass through 01:00-02:00 is CDT, the second CST); a time
    stamp in the spring-forward gap raises. Aware input is converted to UTC.

    Raises
    ------
    ValueError
        Naming ``name``, when the fall-back hour cannot be inferred (the series does not pass
        through it twice in order) or a time stamp does not exist.
    """
    idx = pd.DatetimeIndex(values)
    if idx.tz is not None:
        return idx.tz_convert("UTC")
    try:
        return idx.tz_localize(tz, ambiguous="infer", nonexistent="raise").tz_convert("UTC")
    except ValueError as exc:
        raise ValueError(f"{name}: local time stamps in {tz} are ambiguous (repeated fall-back hour) or do not "
                         f"exist (spring-forward gap): {exc}; give UTC offsets or pass the right zone") from None


def format_market_time(ts, fmt: str = "%Y-%m-%d %H:%M %Z", tz: str = MARKET_TZ) -> str:
    """A time stamp as Central (market) wall-clock text with the zone named.

    Parameters
    ----------
    ts : datetime-like, ISO string or None
        Aware values are converted; naive values are taken as UTC (gridminer's stored
        convention).
    fmt : str
        ``strftime`` format; the default gives ``"2022-01-01 00:00 CST"`` (``CDT`` in summer).

    Returns
    -------
    str
        ``"-"`` for None/NaT.

    Examples
    --------
    >>> format_market_time("2022-01-01T06:00Z")
    '2022-01-01 00:00 CST'
    >>> format_market_time("2022-07-01T05:00:00+00:00")
    '2022-07-01 00:00 CDT'
    """
    if ts is None:
        return "-"
    t = pd.Timestamp(ts)
    if t is pd.NaT:
        return "-"
    t = t.tz_localize("UTC") if t.tzinfo is None else t
    return t.tz_convert(tz).strftime(fmt)


def ercot_hour_number_to_hour_ending(delivery_date, hour_number, *, source: str = "<input>", where: Where | None = None):
    """Map the *n-th hour of the operating day* (1..23/24/25) to ERCOT hour ending + flag.

    Some ERCOT reports (the 2-Day AS disclosures, NP3-911-ER) number the hours of a day
    consecutively and carry no repeated-hour flag: the fall-back day has hours 1..25 (hour 3
    is the repeated HE02, CST) and the spring-forward day 1..23 (hour 3 is HE04). A day's
    numbering is read as such *consecutive* numbers when it shows it (hour 25 on a 25-hour
    day; hour 3 without hour 24 on a 23-hour day); otherwise the numbers are ERCOT's usual
    hour ending. The result goes to :func:`ercot_interval_utc`.

    Parameters
    ----------
    delivery_date : array_like
        Delivery dates (as :func:`ercot_interval_utc` takes them).
    hour_number : array_like
        Hour numbers 1..25 (integers, ``"01"`` or ``"01:00"``).
    source, where
        For error messages, as in :func:`ercot_interval_utc`.

    Returns
    -------
    (hour_ending, repeated_hour_flag) : tuple of ndarrays
        ``int64`` hour ending 1..24 and ``"Y"``/``"N"`` flags.

    Raises
    ------
    DataFormatError
        An hour number beyond the day's length, or a fall-back day that has HE02 but neither
        hour 25 nor a repeated-hour flag (its two 01:00-02:00 hours cannot be told apart).
    """
    where = where or csv_lines()
    dates = _parse_dates(source, delivery_date, where)
    text = pd.Series(np.asarray(hour_number, dtype=object)).astype(str).str.strip()
    k = np.asarray(pd.to_numeric(text.str.extract(r"^(\d{1,2})(?::00(?::00)?|\.0+)?$")[0], errors="coerce")
                   .fillna(-1), dtype=np.int64)
    bad = (k < 1) | (k > 25)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise DataFormatError(source, f"hour ending: expected 1..25, got {np.asarray(hour_number)[i]!r}", row=where(i))
    day = dates.normalize()
    uniq = pd.DatetimeIndex(day.unique())
    length = ((uniq + pd.Timedelta(days=1)).tz_localize(ERCOT_TZ) - uniq.tz_localize(ERCOT_TZ)) / pd.Timedelta(hours=1)
    n_day = pd.Series(np.asarray(length, dtype=np.int64), index=uniq)
    seen = pd.DataFrame({"d": day, "k": k}).groupby("d")["k"].agg(lambda x: frozenset(x.tolist()))
    consec_day = pd.Series([(n_day[d] == 25 and 25 in seen[d]) or (n_day[d] == 23 and 3 in seen[d] and 24 not in seen[d])
                            for d in uniq], index=uniq, dtype=bool)
    n = n_day.reindex(day).to_numpy()
    consecutive = consec_day.reindex(day).to_numpy()
    he = k.copy()
    flag = np.full(k.size, "N", dtype=object)
    fb = consecutive & (n == 25)
    flag[fb & (k == 3)] = "Y"
    he[fb & (k == 3)] = 2
    he[fb & (k >= 4)] = k[fb & (k >= 4)] - 1
    sf = consecutive & (n == 23)
    he[sf & (k >= 3)] = k[sf & (k >= 3)] + 1
    over = (consecutive & (k > n)) | (~consecutive & (k > 24))
    if over.any():
        i = int(np.flatnonzero(over)[0])
        raise DataFormatError(source, f"{dates[i]:%Y-%m-%d} has {n[i]} hours; got hour {k[i]}", row=where(i))
    ambiguous = ~consecutive & (n == 25) & (k == 2)
    if ambiguous.any():
        i = int(np.flatnonzero(ambiguous)[0])
        raise DataFormatError(
            source, f"{dates[i]:%Y-%m-%d} is a fall-back day (25 hours) but the file has neither hour 25 nor a "
            "repeated-hour flag, so its HE02 rows cannot be told apart", row=where(i))
    return he, flag.astype(str)
