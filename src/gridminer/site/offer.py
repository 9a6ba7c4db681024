"""Tomorrow's offer: hourly MW per product and machine class for one operating day.

The out-of-sample rule of :mod:`gridminer.site.engine` applied to operating day D (a naive
date is an ERCOT operating day, America/Chicago) with only what is known at the day-ahead
offer deadline, 10:00 CT on D − 1: clearing prices of operating days up to D − 1 (cleared on
D − 2), the BTC close, difficulty and fee estimate of UTC day D − 2. The hours of D are built
from the calendar, so no value dated D or later is read.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from gridminer.site import inputs
from gridminer.site.backtest import prepare
from gridminer.site.engine import offer_mw
from gridminer.site.schema import SiteConfig

__all__ = ["known_before", "offer"]

_DAY = pd.Timedelta(days=1)


def known_before(date) -> dict:
    """Cut-offs of the information set of operating day ``date``.

    Returns
    -------
    dict
        ``ercot_before_utc``: ERCOT intervals starting before it are known (operating day
        D − 1 and earlier); ``daily_before``: daily (UTC) values dated before it are known
        (UTC day D − 2 and earlier).
    """
    d = pd.Timestamp(date).normalize()
    return {"ercot_before_utc": d.tz_localize(inputs.ERCOT_TZ).tz_convert("UTC"), "daily_before": d - _DAY}


def _clip_frames(frames: dict, cut: dict) -> dict:
    out = {}
    for name, df in frames.items():
        if "interval_start_utc" in df.columns:
            t = pd.to_datetime(df["interval_start_utc"], utc=True)
            # ERCOT: operating days up to D - 1; hourly Bitcoin values: UTC days up to D - 2
            before = cut["daily_before"].tz_localize("UTC") if name.startswith("btc_") else cut["ercot_before_utc"]
            out[name] = df[(t < before).to_numpy()]
        else:
            d = pd.to_datetime(df["date"])
            d = d.dt.tz_convert("UTC").dt.tz_localize(None) if getattr(d.dt, "tz", None) is not None else d
            out[name] = df[(d < cut["daily_before"]).to_numpy()]
    return out


def offer(cfg: SiteConfig, date, store=None, frames=None, *, stale_days: int = 7) -> tuple[pd.DataFrame, dict]:
    """The out-of-sample rule's offer for operating day ``date``.

    Parameters
    ----------
    cfg : SiteConfig
    date : date-like
        Operating day D (Central time).
    store : path, optional
    frames : dict, optional
        Long tables (as :func:`gridminer.site.inputs.load_frames` returns); anything dated
        after the offer time is dropped before use.
    stale_days : int
        Warn when the newest ERCOT price is more than this many days before D − 1.

    Returns
    -------
    table : DataFrame
        One row per hour of D: ``interval_start_utc``, ``interval_start_central``, ``hour``,
        then ``<class>|<product>`` MW columns, ``expected_worth_usd`` (Σ w_hat c).
    info : dict
        ``date``, ``offer_time_central``, ``inputs_through`` and ``warnings``.

    Raises
    ------
    ValueError
        ``--date``: the inputs of D's decision (prices of the trailing window, BTC and
        difficulty of UTC day D − 2) are missing.
    """
    d = inputs._local_day(date, "--date")
    cut = known_before(d)
    from_store = frames is None
    if frames is None:
        frames = inputs.load_frames(cfg, d, d + _DAY, store)
    frames = _clip_frames(frames, cut)
    hourly_all = inputs.build_hourly(cfg, frames, d, d + _DAY)
    hourly = hourly_all[hourly_all["local_date"] == d]
    notes = []
    asp = frames["ercot_as_prices"]
    last = pd.to_datetime(asp["interval_start_utc"], utc=True).max() if len(asp) else None
    need = {"BTC close of UTC day D-2": "btc_known_usd", "difficulty of UTC day D-2": "difficulty_known"}
    missing = [k for k, c in need.items() if hourly[c].isna().all()]
    prod_known = [f"{p.lower()}_known_usd_per_mw" for p in cfg.products.allowed]
    if last is None or hourly[prod_known].isna().all().all():
        missing.append(f"clearing prices of the {cfg.strategy.window_days} operating days before {d.date()} "
                       f"(at least {cfg.strategy.min_days}; {_last_prices(last, store if from_store else False)})")
    if missing:
        raise ValueError(f"--date {d.date()}: the offer's inputs are missing: " + "; ".join(missing))
    gap = (cut["ercot_before_utc"] - last) / _DAY
    if gap > stale_days:
        msg = (f"the store's prices end {last.tz_convert(inputs.ERCOT_TZ):%Y-%m-%d %H:%M %Z}, {gap:.0f} days before the "
               f"offer day {d.date()}: the trailing window is mostly stale")
        notes.append(msg)
        warnings.warn(msg, stacklevel=2)
    p = prepare(cfg, hourly)
    c = offer_mw("month_hour_out_of_sample", w_known=p.w_known, w_real=p.w_known, capacity_mw=p.capacity_mw,
                 cap_mw=p.cap_mw, tie_order=p.tie_order)
    table = pd.DataFrame({"interval_start_utc": hourly.index,
                          "interval_start_central": hourly.index.tz_convert(inputs.ERCOT_TZ).strftime("%Y-%m-%d %H:%M %Z"),
                          "hour": hourly["hour"].to_numpy()})
    for k, cls in enumerate(p.classes):
        for j, prod in enumerate(p.products):
            table[f"{cls['label']}|{prod}"] = c[:, k, j]
    for j, prod in enumerate(p.products):
        table[f"total|{prod}"] = c[:, :, j].sum(axis=1)
    table["expected_worth_usd"] = np.nansum(np.where(c > 0, c * p.w_known, 0.0), axis=(1, 2))
    info = {"date": str(d.date()), "offer_time_central": f"{(d - _DAY).date()} 10:00 {inputs.ERCOT_TZ}",
            "ercot_inputs_through_utc": last.isoformat(), "daily_inputs_through": str((cut["daily_before"] - _DAY).date()),
            "classes": p.classes, "products": list(p.products), "warnings": notes}
    return table, info


def _last_prices(last, store) -> str:
    """Where the AS prices known at the offer end, and the store's span of them (``store=False``:
    tables given by the caller, no store)."""
    known = ("no AS price is known at the offer time" if last is None else
             f"the last known at the offer time is {pd.Timestamp(last).tz_convert(inputs.ERCOT_TZ):%Y-%m-%d %H:%M %Z}")
    if store is False:
        return known
    days = inputs.stored_days(("ercot_as_prices",), store)
    return f"{known}; the store has no AS prices" if days is None else f"{known}; the store's ercot_as_prices span {days}"
