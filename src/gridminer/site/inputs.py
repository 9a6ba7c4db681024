"""The hourly input table of a site study, built from the store's long tables.

One row per UTC hour of the requested Central-time operating days (the calendar, not the
price rows, fixes the hours, so the hours of an offer day exist before its prices do).
Every *realised* column is what settles an hour; every ``*_known`` column is what a bidder
knows at the day-ahead offer deadline (10:00 CT on operating day d − 1):

=================================  ===============================================================
``<p>_usd_per_mw``                 DAM clearing price of product p [$/MW per hour]
``<p>_known_usd_per_mw``           mean of the same local hour over the ``window_days`` operating
                                   days ending d − 1 (d − 1 cleared on d − 2); NaN with fewer than
                                   ``min_days`` days; rounded to 1e-9 $/MW (ties by product order)
``lam_usd_per_mwh``                the contract's energy price [$/MWh]: flat, or index + adder
                                   (real-time at the point where the store has it and the contract
                                   says so, DAM otherwise)
``lam_known_usd_per_mwh``          flat, or the trailing same-hour mean of the index (DAM: days up
                                   to d − 1; real time: up to d − 2, the last complete day) + adder
``market_usd_per_mwh``             real-time price at the point where it exists, DAM otherwise:
                                   the sell-back price of a fixed-price block
``btc_usd``, ``btc_known_usd``     BTC close of the hour's UTC day; the close of UTC day d − 2
``difficulty``                     in force in the hour (:func:`gridminer.data.btc_difficulty_hourly`:
                                   stepped at the retarget time), or the UTC day's mean; ``difficulty_known``: UTC day d − 2's value
``subsidy_btc``                    block subsidy of the hour (halvings at their block times)
``fee_share``                      transaction fees / block reward: the fixed value, or the
                                   estimate from miners' revenue (see :func:`fee_share_daily`);
                                   ``fee_share_known``: that of UTC day d − 2
``local_date``, ``year``,          Central-time operating day, calendar year and month, hour
``month``, ``hour``                beginning 0..23
=================================  ===============================================================
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gridminer import mining
from gridminer.data.timestamps import ERCOT_TZ
from gridminer.site.schema import PRODUCTS, SiteConfig

__all__ = [
    "build_hourly",
    "calendar_hours",
    "day_hour_matrix",
    "fee_share_daily",
    "history_days",
    "load_frames",
    "local_keys",
    "required_spans",
    "same_hour_trailing_mean",
]

_DAY = pd.Timedelta(days=1)


def history_days(cfg: SiteConfig) -> int:
    """Operating days of history loaded before the period (trailing windows) [days]."""
    return cfg.strategy.window_days + 3


def _local_day(value, what: str) -> pd.Timestamp:
    try:
        ts = pd.Timestamp(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what}: expected a date YYYY-MM-DD, got {value!r}") from exc
    if ts.tz is not None:
        ts = ts.tz_convert(ERCOT_TZ).tz_localize(None)
    return ts.normalize()


def calendar_hours(start, end) -> pd.DatetimeIndex:
    """UTC hour starts of the Central-time operating days ``[start, end)``."""
    d0, d1 = _local_day(start, "start"), _local_day(end, "end")
    if d1 <= d0:
        raise ValueError(f"end: must be after start ({d0.date()} .. {d1.date()})")
    t0 = d0.tz_localize(ERCOT_TZ).tz_convert("UTC")
    t1 = d1.tz_localize(ERCOT_TZ).tz_convert("UTC")
    return pd.date_range(t0, t1, freq="h", inclusive="left", name="interval_start_utc")


def local_keys(index: pd.DatetimeIndex) -> pd.DataFrame:
    """``local_date`` (naive midnight), ``year``, ``month``, ``hour`` of UTC hour starts (Central time)."""
    local = index.tz_convert(ERCOT_TZ)
    return pd.DataFrame({"local_date": local.tz_localize(None).normalize(), "year": local.year.astype(np.int32),
                         "month": local.month.astype(np.int32), "hour": local.hour.astype(np.int32)}, index=index)


def load_frames(cfg: SiteConfig, start, end, store=None) -> dict:
    """The long tables a site study needs for ``[start, end)`` plus the trailing history.

    Returns
    -------
    dict
        Series name -> DataFrame as :func:`gridminer.data.load` returns it (absent optional
        series omitted).

    Raises
    ------
    ValueError
        ``contract.settlement_point`` not in the store (the stored points are listed), or a
        required series absent.
    """
    from gridminer import data

    calendar_hours(start, end)  # an empty or reversed span is refused with the user's own dates
    hours = calendar_hours(_local_day(start, "start") - history_days(cfg) * _DAY, end)
    t0, t1 = hours[0] - 2 * _DAY, hours[-1] + 2 * _DAY
    d0, d1 = t0.tz_localize(None).normalize() - 40 * _DAY, t1.tz_localize(None).normalize() + _DAY
    frames = {}

    def get(series, a, b, required):
        try:
            frames[series] = data.load(series, a, b, store=store)
        except LookupError as exc:
            if required:
                raise ValueError(str(exc)) from exc

    get("ercot_as_prices", t0, t1, True)
    get("btc_price", d0, d1, cfg.mining.btc_price_usd is None)
    get("btc_difficulty", d0 - 2 * _DAY, d1 + 2 * _DAY, True)
    if cfg.mining.difficulty == "hourly_retarget":
        frames["btc_difficulty_hourly"] = data.btc_difficulty_hourly(hours[0], hours[-1] + pd.Timedelta(hours=1), store=store)
    if cfg.mining.fee_share == "estimated":
        get("btc_miners_revenue", d0 - 400 * _DAY, d1, True)
        get("btc_hashrate", d0 - 400 * _DAY, d1, True)
    needs_point = cfg.contract.kind == "index" or cfg.contract.block_mw > 0
    if needs_point:
        get("ercot_dam_spp", t0, t1, True)
        get("ercot_rtm_spp", t0, t1, False)
        sp = cfg.contract.settlement_point
        points = set()
        for s in ("ercot_dam_spp", "ercot_rtm_spp"):
            if s in frames:
                points |= set(frames[s]["settlement_point"].astype(str).unique())
        stored = _stored_points(store) if sp not in points else []
        if sp not in points and sp not in stored:  # stored, but not near the period: the no-data error says so
            raise ValueError(f"contract.settlement_point: {sp!r} is not in the store (DAM/RT settlement points stored: "
                             f"{', '.join(stored) or 'none'})")
    return frames


def stored_days(series, store) -> str | None:
    """The store's span of one or several series together, as ``operating days A .. B`` (ERCOT
    series) or ``UTC days A .. B`` (Bitcoin series), from the manifest; ``None`` if none is stored."""
    from gridminer import data

    spans = [sp for sp in (data.stored_span(s, store) for s in series) if sp is not None]
    if not spans:
        return None
    utc = series[0].startswith("btc_")
    a, b = (t.tz_convert("UTC" if utc else ERCOT_TZ).strftime("%Y-%m-%d")
            for t in (min(s[0] for s in spans), max(s[1] for s in spans)))
    return f"{'UTC days' if utc else 'operating days'} {a} .. {b}"


def _stored_points(store) -> list[str]:
    from gridminer import data

    try:
        st = data.status(store=store)["series"]
    except Exception:  # noqa: BLE001 - only for the message
        return []
    pts = set()
    for s in ("ercot_dam_spp", "ercot_rtm_spp"):
        for g in (st.get(s) or {}).get("groups", []) or []:
            if g.get("id"):
                pts.add(g["id"])
    return sorted(pts)


def _hourly_point(frame: pd.DataFrame | None, point: str, idx: pd.DatetimeIndex) -> np.ndarray:
    if frame is None or not len(frame):
        return np.full(len(idx), np.nan)
    sel = frame[frame["settlement_point"].astype(str) == point]
    if sel.empty:
        return np.full(len(idx), np.nan)
    t = pd.to_datetime(sel["interval_start_utc"], utc=True).dt.floor("h")
    s = pd.Series(sel["price_usd_per_mwh"].astype(float).to_numpy(), index=t.to_numpy()).groupby(level=0).mean()
    s.index = pd.DatetimeIndex(s.index).tz_localize("UTC") if pd.DatetimeIndex(s.index).tz is None else s.index
    return s.reindex(idx).to_numpy()


def _known(daily: pd.Series, days: pd.DatetimeIndex, carry_days: int = 3) -> np.ndarray:
    """Last value known on each of ``days``: carried forward at most ``carry_days`` past the record."""
    if daily.empty:
        return np.full(len(days), np.nan)
    end = max(daily.index[-1], days.max())
    return daily.reindex(pd.date_range(daily.index[0], end, freq="D")).ffill(limit=None).where(
        lambda s: s.index <= daily.index[-1] + pd.Timedelta(days=carry_days)).reindex(days).to_numpy()


def _daily(frame: pd.DataFrame | None, value: str) -> pd.Series:
    if frame is None or not len(frame):
        return pd.Series(dtype=float)
    d = pd.to_datetime(frame["date"])
    if getattr(d.dt, "tz", None) is not None:
        d = d.dt.tz_convert("UTC").dt.tz_localize(None)
    s = pd.Series(frame[value].astype(float).to_numpy(), index=d.dt.normalize().to_numpy()).groupby(level=0).mean().sort_index()
    # gaps inside the record are carried forward; nothing past the last stored day
    return s.reindex(pd.date_range(s.index[0], s.index[-1], freq="D")).ffill()


def day_hour_matrix(days: np.ndarray, hours: np.ndarray, values) -> tuple[np.ndarray, np.ndarray]:
    """``values`` as operating day × local hour (n_days, 24) and each row's day index; a fall-back day's repeated hour averaged."""
    values = np.asarray(values, float)
    di = ((days - days.min()) / np.timedelta64(1, "D")).astype(np.int64)
    n_days = int(di.max()) + 1
    s = np.zeros((n_days, 24))
    n = np.zeros((n_days, 24))
    ok = ~np.isnan(values)
    np.add.at(s, (di[ok], hours[ok]), values[ok])
    np.add.at(n, (di[ok], hours[ok]), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, s / np.maximum(n, 1), np.nan), di


def same_hour_trailing_mean(days: np.ndarray, hours: np.ndarray, values: np.ndarray, *, window_days: int,
                            min_days: int, lag_days: int) -> np.ndarray:
    """Mean of ``values`` at the same local hour over ``window_days`` days ending ``lag_days`` before.

    The repeated hour of a fall-back day is averaged into one value of that day.
    """
    mat, di = day_hour_matrix(days, hours, values)
    n_days = mat.shape[0]
    # the mean depends only on the window's values (no running sum), so equal windows give equal means
    pad = np.vstack([np.full((window_days + lag_days - 1, 24), np.nan), mat])
    win = np.lib.stride_tricks.sliding_window_view(pad, window_days, axis=0)[:n_days]  # row r: days r-lag-window+1 .. r-lag
    cnt = np.sum(~np.isnan(win), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        trail = np.where(cnt >= min_days, np.nansum(win, axis=-1) / np.maximum(cnt, 1), np.nan)
    return trail[di, hours]


def fee_share_daily(revenue: pd.Series, hashrate: pd.Series, difficulty: pd.Series, price: pd.Series,
                    *, window_days: int = 28) -> pd.Series:
    """Transaction-fee share of the block reward per UTC day, estimated from miners' revenue [-].

    ``blocks/day = hashrate·86,400 / (D·2^32)``, subsidy revenue = blocks × subsidy × price,
    fee share = 1 − subsidy revenue / miners' revenue, averaged over ``window_days`` trailing
    days (a single day's block count is noisy) and clipped to [0, 0.9]. Days after the last
    revenue record carry the last estimate forward.
    """
    idx = revenue.index
    days = pd.DatetimeIndex(idx)
    blocks = hashrate.reindex(days).to_numpy() * 1e12 * 86_400.0 / (difficulty.reindex(days).to_numpy() * 2.0**32)
    sub = np.asarray(mining.block_subsidy_btc(days + pd.Timedelta(hours=12)), float)
    subsidy_usd = blocks * sub * price.reindex(days).to_numpy()
    with np.errstate(invalid="ignore", divide="ignore"):
        share = 1.0 - subsidy_usd / revenue.to_numpy()
    s = pd.Series(share, index=days).rolling(window_days, min_periods=7).mean().clip(0.0, 0.9)
    return s


def build_hourly(cfg: SiteConfig, frames: dict, start, end) -> pd.DataFrame:
    """The hourly table of ``[start − history, end)`` (see the module docstring).

    ``attrs['history_start']`` is the first operating day of the study period proper (rows
    before it only feed the trailing windows).
    """
    st = cfg.strategy
    start_day = _local_day(start, "start")
    idx = calendar_hours(start_day - history_days(cfg) * _DAY, end)
    out = pd.DataFrame(index=idx).join(local_keys(idx))
    days = out["local_date"].to_numpy("datetime64[D]")
    hrs = out["hour"].to_numpy(np.int64)

    asp = frames["ercot_as_prices"]
    t = pd.to_datetime(asp["interval_start_utc"], utc=True).dt.floor("h")
    piv = pd.DataFrame({"t": t, "p": asp["product"].astype(str).str.upper(), "v": asp["price_usd_per_mw"].astype(float)})
    piv = piv.pivot_table(index="t", columns="p", values="v", aggfunc="mean")
    for p in PRODUCTS:
        v = piv[p].reindex(idx).to_numpy() if p in piv.columns else np.full(len(idx), np.nan)
        out[f"{p.lower()}_usd_per_mw"] = v
        # rounded to 1e-9 $/MW: equal price histories summed in another order tie exactly (product order decides)
        out[f"{p.lower()}_known_usd_per_mw"] = np.round(same_hour_trailing_mean(days, hrs, v, window_days=st.window_days,
                                                                              min_days=st.min_days, lag_days=1), 9)

    c = cfg.contract
    dam = _hourly_point(frames.get("ercot_dam_spp"), c.settlement_point, idx)
    rtm = _hourly_point(frames.get("ercot_rtm_spp"), c.settlement_point, idx)
    market = np.where(np.isnan(rtm), dam, rtm)
    out["dam_usd_per_mwh"], out["rtm_usd_per_mwh"], out["market_usd_per_mwh"] = dam, rtm, market
    if c.kind == "flat":
        out["lam_usd_per_mwh"] = float(c.flat_usd_per_mwh)
        out["lam_known_usd_per_mwh"] = float(c.flat_usd_per_mwh)
    else:
        index = dam if c.index_market == "dam" else market
        dam_known = same_hour_trailing_mean(days, hrs, dam, window_days=st.window_days, min_days=1, lag_days=1)
        if c.index_market == "dam":
            known = dam_known
        else:  # real time: the last complete day at the offer is d - 2; DAM (d - 1) where no RT history
            rt_known = same_hour_trailing_mean(days, hrs, rtm, window_days=st.window_days, min_days=1, lag_days=2)
            known = np.where(np.isnan(rt_known), dam_known, rt_known)
        out["lam_usd_per_mwh"] = index + c.adder_usd_per_mwh
        out["lam_known_usd_per_mwh"] = known + c.adder_usd_per_mwh

    utc_day = pd.DatetimeIndex(idx.tz_localize(None).normalize())
    op_day_minus2 = pd.DatetimeIndex(out["local_date"]) - 2 * _DAY
    if cfg.mining.btc_price_usd is None:
        px = _daily(frames.get("btc_price"), "price_usd")
        out["btc_usd"] = px.reindex(utc_day).to_numpy()
        out["btc_known_usd"] = _known(px, op_day_minus2)
    else:
        px = None
        out["btc_usd"] = out["btc_known_usd"] = float(cfg.mining.btc_price_usd)
    diff_daily = _daily(frames.get("btc_difficulty"), "difficulty")
    out["difficulty_known"] = _known(diff_daily, op_day_minus2)
    if cfg.mining.difficulty == "daily_mean":
        out["difficulty"] = diff_daily.reindex(utc_day).to_numpy()
    else:
        if "btc_difficulty_hourly" not in frames:
            raise ValueError("btc_difficulty: the hourly difficulty (gridminer.data.btc_difficulty_hourly) is needed for "
                             "mining.difficulty = 'hourly_retarget'")
        dh = frames["btc_difficulty_hourly"]
        out["difficulty"] = pd.Series(dh["difficulty"].to_numpy(float),
                                      index=pd.DatetimeIndex(dh["interval_start_utc"])).reindex(idx).to_numpy()
    out["subsidy_btc"] = np.asarray(mining.block_subsidy_btc(idx), float)
    if cfg.mining.fee_share == "estimated":
        px_all = px if px is not None else pd.Series(float(cfg.mining.btc_price_usd), index=diff_daily.index)
        fs = fee_share_daily(_daily(frames.get("btc_miners_revenue"), "revenue_usd"),
                             _daily(frames.get("btc_hashrate"), "hashrate_th_per_s"), diff_daily, px_all)
        fs = fs.reindex(pd.date_range(fs.index[0], max(fs.index[-1], utc_day.max()), freq="D")).ffill()
        out["fee_share"] = fs.reindex(utc_day).to_numpy()
        out["fee_share_known"] = fs.reindex(op_day_minus2).to_numpy()
    else:
        out["fee_share"] = out["fee_share_known"] = float(cfg.mining.fee_share)
    out.attrs["history_start"] = start_day
    return out


def required_spans(cfg: SiteConfig, hourly: pd.DataFrame) -> dict:
    """First and last hour with data of each series the study needs (JSON-ready)."""
    cols = {p: f"{p.lower()}_usd_per_mw" for p in cfg.products.allowed}
    if cfg.mining.btc_price_usd is None:
        cols["btc_price"] = "btc_usd"
    cols["btc_difficulty"] = "difficulty"
    if cfg.contract.kind == "index":
        cols["energy_index"] = "lam_usd_per_mwh"
    if cfg.contract.block_mw > 0:
        cols["sell_back_price"] = "market_usd_per_mwh"
    if cfg.mining.fee_share == "estimated":
        cols["fee_share"] = "fee_share"
    out = {}
    for name, col in cols.items():
        s = hourly[col].dropna()
        out[name] = {"column": col, "first": s.index[0].isoformat() if len(s) else None,
                     "last": s.index[-1].isoformat() if len(s) else None}
    return out
