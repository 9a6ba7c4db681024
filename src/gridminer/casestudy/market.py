"""Assemble the hourly market table that every case-study computation runs on.

The inputs are the long tables returned by :func:`gridminer.data.load` (or produced by
:mod:`gridminer.casestudy.demo` in exactly the same shape); the output is one row per
delivery hour, indexed by the tz-aware UTC start of the hour, with one column per quantity
and the local (America/Chicago) calendar keys the paper groups by.

Columns of the hourly table (``NaN`` where the series is absent):

==========================  ==========================================================
``regup_usd_per_mw``        DAM Reg-Up clearing price π_up [$/MW per hour]
``regdn_usd_per_mw``        DAM Reg-Down clearing price π_dn [$/MW per hour]
``rrs_usd_per_mw`` ...      RRS / NSPIN / ECRS clearing prices [$/MW per hour]
``dam_usd_per_mwh``         DAM settlement-point price λ at the chosen point [$/MWh]
``btc_price_usd``           BTC close of the UTC day of the hour [$/BTC]
``btc_price_known_usd``     last BTC close known at the day-ahead offer deadline (10:00 CT on
                            the day before the operating day): the close of UTC day
                            operating day − 2 [$/BTC]
``difficulty``              network difficulty of the UTC day (daily mean) [-]
``difficulty_known``        last difficulty known at the offer deadline: that of UTC day
                            operating day − 2, as for the BTC price [-]
``procured_regup_mw`` ...   procured Reg-Up / Reg-Down capacity [MW]
``deployed_regup_mw`` ...   deployed Reg-Up / Reg-Down power, hourly mean, ≥ 0 [MW]
``local_date``              operating day (America/Chicago) [datetime64 day]
``year``, ``month``         local calendar year and month
``hour``                    local hour beginning, 0..23 (the paper's h)
==========================  ==========================================================
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gridminer.data.derived import daily_on_hours
from gridminer.data.timestamps import MARKET_TZ

__all__ = ["LOCAL_TZ", "PRODUCTS", "assemble_hourly", "day_hour_matrix", "local_keys", "select_period", "span_of"]

LOCAL_TZ = MARKET_TZ
PRODUCTS = ("REGUP", "REGDN", "RRS", "NSPIN", "ECRS")
# daily series -> column of the value known at the day-ahead offer deadline
_KNOWN = {"btc_price_usd": "btc_price_known_usd", "difficulty": "difficulty_known"}


def local_keys(index: pd.DatetimeIndex) -> pd.DataFrame:
    """Local calendar keys of tz-aware UTC hour starts.

    Parameters
    ----------
    index : pandas.DatetimeIndex
        tz-aware start of each hour.

    Returns
    -------
    pandas.DataFrame
        ``local_date`` (naive midnight of the Central-time operating day), ``year``,
        ``month`` and ``hour`` (local hour beginning 0..23), indexed like ``index``.
    """
    if not isinstance(index, pd.DatetimeIndex) or index.tz is None:
        raise ValueError("index: expected a tz-aware pandas.DatetimeIndex (UTC hour starts)")
    local = index.tz_convert(LOCAL_TZ)
    return pd.DataFrame(
        {
            "local_date": local.tz_localize(None).normalize(),
            "year": local.year.astype(np.int32),
            "month": local.month.astype(np.int32),
            "hour": local.hour.astype(np.int32),
        },
        index=index,
    )


def _require(frame: pd.DataFrame, name: str, columns: tuple[str, ...]) -> None:
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ValueError(f"{name}: missing column(s) {missing}; has {list(frame.columns)}")


def _hourly_by_product(frame: pd.DataFrame, name: str, value: str, products) -> pd.DataFrame:
    _require(frame, name, ("interval_start_utc", "product", value))
    t = pd.to_datetime(frame["interval_start_utc"], utc=True).dt.floor("h")
    df = pd.DataFrame({"t": t, "product": frame["product"].astype(str).str.upper(), "v": frame[value].astype(float)})
    df = df[df["product"].isin(products)]
    return df.pivot_table(index="t", columns="product", values="v", aggfunc="mean")


def _daily(frame: pd.DataFrame, name: str, value: str) -> pd.Series:
    _require(frame, name, ("date", value))
    d = pd.to_datetime(frame["date"])
    if getattr(d.dt, "tz", None) is not None:
        d = d.dt.tz_convert("UTC").dt.tz_localize(None)
    s = pd.Series(frame[value].astype(float).to_numpy(), index=d.dt.normalize().to_numpy(), name=value)
    return s.groupby(level=0).mean().sort_index()


def assemble_hourly(
    as_prices: pd.DataFrame,
    *,
    btc_price: pd.DataFrame | None = None,
    btc_difficulty: pd.DataFrame | None = None,
    dam_spp: pd.DataFrame | None = None,
    as_procured: pd.DataFrame | None = None,
    regulation_deployed: pd.DataFrame | None = None,
    settlement_point: str = "HB_HUBAVG",
) -> pd.DataFrame:
    """Join the long input tables into the hourly case-study table.

    Parameters
    ----------
    as_prices : DataFrame
        ``ercot_as_prices``: ``interval_start_utc``, ``product``, ``price_usd_per_mw``.
        Only hours with both a Reg-Up and a Reg-Down price are kept.
    btc_price : DataFrame, optional
        ``btc_price``: ``date``, ``price_usd`` (daily, UTC days). Missing days are carried
        forward from the last known close (never past the last stored day).
    btc_difficulty : DataFrame, optional
        ``btc_difficulty``: ``date``, ``difficulty`` (daily); carried forward.
    dam_spp : DataFrame, optional
        ``ercot_dam_spp``: ``interval_start_utc``, ``settlement_point``, ``price_usd_per_mwh``.
    as_procured : DataFrame, optional
        ``ercot_as_procured`` or ``ercot_as_plan``: ``interval_start_utc``, ``product``,
        ``quantity_mw``.
    regulation_deployed : DataFrame, optional
        ``ercot_regulation_deployed``: ``interval_start_utc``, ``product`` (REGUP/REGDN),
        ``deployed_mw`` (≥ 0); finer-than-hourly rows are averaged over the hour.
    settlement_point : str
        Settlement point of ``dam_spp`` used as the electricity price λ.

    Returns
    -------
    pandas.DataFrame
        See the module docstring for the columns.

    Raises
    ------
    ValueError
        If a table lacks a required column, or there is no hour with both regulation prices.
    """
    prices = _hourly_by_product(as_prices, "ercot_as_prices", "price_usd_per_mw", PRODUCTS)
    for p in ("REGUP", "REGDN"):
        if p not in prices.columns:
            raise ValueError(f"ercot_as_prices: no {p} rows; the case study needs Reg-Up and Reg-Down prices")
    prices = prices.dropna(subset=["REGUP", "REGDN"]).sort_index()
    if prices.empty:
        raise ValueError("ercot_as_prices: no hour has both a Reg-Up and a Reg-Down price")
    idx = pd.DatetimeIndex(prices.index, name="interval_start_utc")
    out = pd.DataFrame(index=idx)
    for p in PRODUCTS:
        out[f"{p.lower()}_usd_per_mw"] = prices[p].to_numpy() if p in prices.columns else np.nan

    if dam_spp is not None and len(dam_spp):
        _require(dam_spp, "ercot_dam_spp", ("interval_start_utc", "settlement_point", "price_usd_per_mwh"))
        sel = dam_spp[dam_spp["settlement_point"].astype(str) == settlement_point]
        if sel.empty:
            points = sorted(dam_spp["settlement_point"].astype(str).unique())[:20]
            raise ValueError(f"ercot_dam_spp: settlement point {settlement_point!r} not found; available: {points}")
        t = pd.to_datetime(sel["interval_start_utc"], utc=True)
        lam = pd.Series(sel["price_usd_per_mwh"].astype(float).to_numpy(), index=t).groupby(level=0).mean()
        out["dam_usd_per_mwh"] = lam.reindex(idx).to_numpy()
    else:
        out["dam_usd_per_mwh"] = np.nan

    for frame, name, value, col in (
        (btc_price, "btc_price", "price_usd", "btc_price_usd"),
        (btc_difficulty, "btc_difficulty", "difficulty", "difficulty"),
    ):
        if frame is not None and len(frame):
            daily = _daily(frame, name, value)
            # gaps inside the record are carried forward (e.g. 2025-04-08 of the BTC file); nothing
            # is extrapolated past the last stored day
            out[col] = daily_on_hours(daily, idx, carry_gaps=True)
            # known at the day-ahead offer (10:00 CT on d - 1): the value of UTC day d - 2
            out[_KNOWN[col]] = daily_on_hours(daily, idx, day="operating", lag_days=2, carry_gaps=True)
        else:
            out[col] = np.nan
            out[_KNOWN[col]] = np.nan

    for frame, name, value, prefix in (
        (as_procured, "ercot_as_procured", "quantity_mw", "procured"),
        (regulation_deployed, "ercot_regulation_deployed", "deployed_mw", "deployed"),
    ):
        piv = _hourly_by_product(frame, name, value, ("REGUP", "REGDN")) if frame is not None and len(frame) else None
        for p in ("REGUP", "REGDN"):
            col = f"{prefix}_{p.lower()}_mw"
            out[col] = piv[p].reindex(idx).to_numpy() if piv is not None and p in piv.columns else np.nan

    return out.join(local_keys(idx))


def select_period(hourly: pd.DataFrame, start: str | None = None, end: str | None = None) -> pd.DataFrame:
    """Rows whose local operating day lies in ``[start, end)`` (ISO dates, Central time)."""
    mask = np.ones(len(hourly), dtype=bool)
    if start is not None:
        mask &= hourly["local_date"].to_numpy() >= np.datetime64(pd.Timestamp(start).date())
    if end is not None:
        mask &= hourly["local_date"].to_numpy() < np.datetime64(pd.Timestamp(end).date())
    return hourly.loc[mask]


def span_of(hourly: pd.DataFrame, column: str) -> dict:
    """First/last UTC hour and count of non-missing values of ``column`` (JSON-ready)."""
    s = hourly[column].dropna() if column in hourly.columns else pd.Series(dtype=float)
    if s.empty:
        return {"available": False, "first": None, "last": None, "hours": 0}
    return {"available": True, "first": s.index[0].isoformat(), "last": s.index[-1].isoformat(), "hours": int(s.size)}


def day_hour_matrix(hourly: pd.DataFrame, values) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """Values laid out as operating day × local hour (days since the first day, hours 0..23).

    Parameters
    ----------
    hourly : DataFrame
        Provides ``local_date`` and ``hour``.
    values : array_like
        One value per row of ``hourly`` (NaN = missing).

    Returns
    -------
    mat : DataFrame
        (n_days, 24) means; the repeated hour of a fall-back day is averaged; NaN = no value.
    day_index, hours : ndarray of int64
        Row and column of each row of ``hourly`` in ``mat``.
    """
    values = np.asarray(values, float)
    days = hourly["local_date"].to_numpy("datetime64[D]")
    hours = hourly["hour"].to_numpy(np.int64)
    d0 = days.min()
    di = (days - d0).astype(np.int64)
    n_days = int(di.max()) + 1
    s = np.zeros((n_days, 24))
    n = np.zeros((n_days, 24))
    ok = ~np.isnan(values)
    np.add.at(s, (di[ok], hours[ok]), values[ok])  # fall-back day: the repeated hour is averaged
    np.add.at(n, (di[ok], hours[ok]), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mat = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    return pd.DataFrame(mat), di, hours
