"""The market since the paper: 2023-01 to the end of the data, with the paper's own machinery and the site engine.

The paper's data ends in December 2022. This chapter re-runs its rule on what came after,
year by year: the Reg-Up / Reg-Down / ECRS mean clearing prices, the potential profit R*, and
the 10 MW figure of the in-sample month-hour rule plus the out-of-sample month-hour backtest,
each with the paper's fixed 150 MWh/BTC and with a machine's J/TH, the daily difficulty and the
block subsidy by date (so the April 2024 halving, 6.25 → 3.125 BTC per block on 2024-04-20,
doubles the energy per BTC). Electricity is the paper's flat $50/MWh (the DAM hub series of
the store ends before the data does). Deployment: the paper's Table I flat rates (no public
deployment data).

Every product a Load Resource can sell (:func:`site_since_paper`): the same 10 MW of the
machine as a :mod:`gridminer.site` site offering Reg-Up, Reg-Down, RRS, ECRS (from 2023-06-10)
and Non-Spin where their prices exist, settled hour by hour by the site engine with the
out-of-sample month-hour rule (offers from what is known at 10:00 CT on d − 1), the
perfect-foresight bound, and mining only; flat $50/MWh, no transaction fees and no pool fee
(as the paper's energy-per-BTC reading), PUE 1, the difficulty of the UTC day, the site
engine's default deployment rates (Reg-Up −0.16, Reg-Down +0.25 from Table I; RRS, ECRS,
Non-Spin 0: no public deployment record). Pure computation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from gridminer.data.timestamps import MARKET_TZ

__all__ = ["HALVING_2024", "SITE_STRATEGIES", "since_paper", "site_since_paper"]

#: Bitcoin's fourth halving (block 840,000), 2024-04-20 UTC: subsidy 6.25 -> 3.125 BTC.
HALVING_2024 = "2024-04-20"

#: Strategies of the site-engine reading (the rule, its bound, and the baseline without offers).
SITE_STRATEGIES = ("month_hour_out_of_sample", "perfect_foresight", "mine_only")


def since_paper(hourly_all: pd.DataFrame, econ, *, start: str = "2023-01-01", machine: tuple[str, float] = ("Antminer S19 XP", 21.5),
                window_days: int = 28, min_days: int = 7, frames: dict | None = None) -> dict | None:
    """Year-by-year headlines from ``start`` to the end of ``hourly_all`` (see module docstring).

    Returns
    -------
    dict or None
        ``span`` [first, last local day], ``mean_price_usd_per_mw`` (``{product: {year: mean}}``,
        2019 onwards for comparison), ``regup_mean_before_after_halving``, per energy reading
        (``fixed_150_mwh_per_btc``, ``machine``): ``annual_profit_10mw_usd_by_year``,
        ``oos_annual_profit_usd_per_mw_by_year``, ``mean_r_usd_per_mw_h_by_year``,
        ``share_hours_regup_by_year``; ``site_engine`` (:func:`site_since_paper` on ``frames``, or
        ``None`` without them); ``verdict``; ``None`` when no hour after ``start`` exists.
    """
    from gridminer.casestudy import paper
    from gridminer.casestudy.deployment import deployment_rates
    from gridminer.casestudy.strategies import backtest
    from gridminer.casestudy.sweeps import sweep

    day = pd.to_datetime(hourly_all["local_date"])
    m = np.asarray(day >= pd.Timestamp(start)) & hourly_all["btc_price_usd"].notna().to_numpy()
    if not m.any():
        return None
    h = hourly_all.loc[m]
    years = h["year"].to_numpy()
    out = {"span": [str(pd.Timestamp(day[m].min()).date()), str(pd.Timestamp(day[m].max()).date())],
           "machine_model": {"name": machine[0], "efficiency_j_per_th": machine[1]}, "halving": HALVING_2024,
           "electricity": f"flat ${econ.electricity_price_usd_per_mwh or 50:g}/MWh", "deployment": "paper Table I flat 16 % / 25 %"}
    prices = {}
    for prod in ("REGUP", "REGDN", "ECRS"):
        col = f"{prod.lower()}_usd_per_mw"
        if col in hourly_all:
            s = hourly_all[col].groupby(hourly_all["year"]).mean()
            prices[prod] = {str(y): float(v) for y, v in s.items() if np.isfinite(v)}
    out["mean_price_usd_per_mw"] = prices
    cut = pd.Timestamp(HALVING_2024)
    hv = day >= cut
    yr = np.asarray(day.dt.year == cut.year)
    out["regup_mean_2024_before_after_halving"] = {
        "before": float(hourly_all.loc[yr & ~hv.to_numpy(), "regup_usd_per_mw"].mean()),
        "after": float(hourly_all.loc[yr & hv.to_numpy(), "regup_usd_per_mw"].mean())}
    dep = deployment_rates(h, "paper_2022_flat")
    flat = dataclasses.replace(econ, btc_price_usd=None, electricity_price_usd_per_mwh=econ.electricity_price_usd_per_mwh or 50.0)
    readings = {"fixed_150_mwh_per_btc": dataclasses.replace(flat, energy_per_btc_mwh=150.0)}
    if h["difficulty"].notna().all():
        readings["machine"] = dataclasses.replace(flat, energy_per_btc_mwh=None, efficiency_j_per_th=float(machine[1]))
    for key, ec in readings.items():
        e, axis = (ec.energy_per_btc_mwh, "energy_per_btc_mwh") if ec.energy_per_btc_mwh is not None else (ec.efficiency_j_per_th, "efficiency_j_per_th")
        per_year = {}
        for y in np.unique(years):
            my = years == y
            s = sweep(h.loc[my], dep.subset(my), [np.nan], [e], [ec.electricity_price_usd_per_mwh], capacity_mw=10.0, energy_axis=axis)
            per_year[str(y)] = {"annual_profit_10mw_usd": float(s.annual_profit_usd().ravel()[0]),
                                "share_hours_regup": float(s.share_regup.ravel()[0])}
        pot = paper.potential_profit(h, ec, dep, HALVING_2024)
        r = pot["values"]["all"]
        bt = backtest(h, ec, dep, capacity_mw=1.0, window_days=window_days, min_days=min_days)
        oos = bt.total_per_mw_year()["month_hour_out_of_sample"]
        out[key] = {"annual_profit_10mw_usd_by_year": {y: v["annual_profit_10mw_usd"] for y, v in per_year.items()},
                    "share_hours_regup_by_year": {y: v["share_hours_regup"] for y, v in per_year.items()},
                    "mean_r_usd_per_mw_h_by_year": {str(y): float(r[years == y].mean()) for y in np.unique(years)},
                    "oos_annual_profit_usd_per_mw_by_year": {str(y): float(v) for y, v in oos.items()},
                    "energy": ec.describe()}
    best = readings.get("machine") and "machine" or "fixed_150_mwh_per_btc"
    yrs = out[best]["annual_profit_10mw_usd_by_year"]
    up = prices.get("REGUP", {})
    out["site_engine"] = site_since_paper(frames, start, machine=machine, window_days=window_days,
                                          min_days=min_days) if frames is not None else None
    se = out["site_engine"]
    every = ""
    if se:
        oos = se["annualised_participation_usd_by_year"]
        every = (" With every product a Load Resource can sell (the site engine: Reg-Up/Down, RRS, ECRS, Non-Spin; "
                 "out-of-sample rule), the same 10 MW would have added "
                 + ", ".join(f"${v / 1e6:,.2f}M in {y}" + (f" (annualised from data to {se['span']['used'][1]})"
                                                          if y in se["partial_years"] else "") for y, v in oos.items())
                 + f" over mining alone, {se['largest_product_share']:.0%} of it from {se['largest_product']}"
                 + (f"; the top 1 % of days carry {se['top_days']['top_1pct_share']:.0%} of it"
                    if np.isfinite(se["top_days"]["top_1pct_share"]) else "") + ".")
    out["verdict"] = (
        f"After the paper's data the case weakens: Reg-Up averaged ${up.get('2023', float('nan')):,.2f}/MW in 2023 and "
        f"${up.get('2024', float('nan')):,.2f}/MW in 2024 (2022: ${up.get('2022', float('nan')):,.2f}); the paper's month-hour rule "
        f"(in-sample, its best case) would have earned a 10 MW facility "
        + ", ".join(f"${v / 1e6:,.2f}M in {y}" for y, v in yrs.items())
        + f" (the last year to {out['span'][1]}, annualised)"
        + f" ({out[best]['energy']}), against the paper's 'over $6M/yr'. Regulation alone no longer pays a mining facility "
          "at the paper's scale." + every)
    return out


def site_since_paper(frames: dict, start: str = "2023-01-01", *, machine: tuple[str, float] = ("Antminer S19 XP", 21.5),
                     capacity_mw: float = 10.0, electricity_usd_per_mwh: float = 50.0, window_days: int = 28,
                     min_days: int = 7) -> dict | None:
    """Every product through the site engine, ``start`` to the end of the data (see the module docstring).

    Parameters
    ----------
    frames : dict
        Series name -> long table as :func:`gridminer.data.load` returns it (``ercot_as_prices``,
        ``btc_price``, ``btc_difficulty``).
    machine : (name, J/TH)
        The machine; a catalogue name is used as such, else its efficiency [J/TH].

    Returns
    -------
    dict or None
        ``site`` (its description), ``span`` (the site engine's span dict), ``products``,
        ``per_year`` (``{strategy: {year: {total_usd, mining_usd, participation_usd, <PRODUCT>_usd, hours}}}``,
        sums over the hours of data), ``annualised_participation_usd_by_year`` (the rule's
        participation P&L scaled to the year's hours) and ``partial_years`` (years with data for
        less than the whole year),
        ``top_days`` (share of the rule's participation P&L on the top 1 % of days),
        ``largest_product`` and its share, ``assumptions``; ``None`` when no operating day from
        ``start`` has the inputs.
    """
    from gridminer import mining
    from gridminer.site.backtest import backtest, top_days_share
    from gridminer.site.run import assumptions, study_table
    from gridminer.site.schema import SiteConfig

    asp = frames.get("ercot_as_prices")
    if asp is None or not len(asp) or "btc_price" not in frames or "btc_difficulty" not in frames:
        return None
    have = set(asp["product"].astype(str).unique())
    products = [p for p in ("REGUP", "REGDN", "RRS", "ECRS", "NSPIN") if p in have]
    if not {"REGUP", "REGDN"} <= set(products):
        return None
    name, eff = machine
    table = mining.machines()
    same = name in table.index and abs(float(table.loc[name, "efficiency_j_per_th"]) - float(eff)) < 1e-9
    cls = {"name": name} if same else {"efficiency_j_per_th": float(eff)}
    cfg = SiteConfig.model_validate({
        "name": f"{capacity_mw:g} MW of {name}", "pue": 1.0, "machines": [{**cls, "mw": float(capacity_mw)}],
        "contract": {"kind": "flat", "flat_usd_per_mwh": float(electricity_usd_per_mwh)},
        "mining": {"fee_share": 0.0, "pool_fee": 0.0, "difficulty": "daily_mean"},
        "response": {"agc_4s_following": True, "frequency_relay": True, "ramp_mw_per_s": float(capacity_mw),
                     "min_response_time_s": 0.2},
        "products": {"allowed": products},
        "strategy": {"window_days": int(window_days), "min_days": int(min_days)}})
    last = max(pd.to_datetime(asp["interval_start_utc"], utc=True).max(), pd.Timestamp(start, tz="UTC"))
    end = (last.tz_convert(MARKET_TZ).tz_localize(None).normalize() + pd.Timedelta(days=1)).date().isoformat()
    try:
        hourly, span = study_table(cfg, start, end, frames=frames)
    except ValueError:
        return None
    bt = backtest(cfg, hourly, list(SITE_STRATEGIES))
    py = bt.per_year()
    cols = ["total_usd", "mining_usd", "participation_usd"] + [f"{p}_usd" for p in bt.prepared.products]
    per_year = {s: {str(int(r["year"])): {**{c: float(r[c]) for c in cols}, "hours": int(r["hours"])} for _, r in g.iterrows()}
                for s, g in py.groupby("strategy", sort=False)}
    # a year with fewer hours of data than the year has (the last one) scaled to a full year
    full = {y: int((pd.Timestamp(f"{int(y) + 1}-01-01") - pd.Timestamp(f"{y}-01-01")) / pd.Timedelta(hours=1)) for y in
            per_year["month_hour_out_of_sample"]}
    annual = {y: v["participation_usd"] * full[y] / v["hours"] for y, v in per_year["month_hour_out_of_sample"].items()}
    partial = [y for y, v in per_year["month_hour_out_of_sample"].items() if v["hours"] < full[y] - 25]
    rule = "month_hour_out_of_sample"
    part = bt.participation[rule]
    by_product = {p: float(part[:, :, j].sum()) for j, p in enumerate(bt.prepared.products)}
    total = sum(by_product.values())
    top = max(by_product, key=by_product.get)
    return {"site": cfg.name, "span": span, "products": list(bt.prepared.products), "per_year": per_year,
            "annualised_participation_usd_by_year": annual, "partial_years": partial,
            "by_product_usd": by_product, "largest_product": top,
            "largest_product_share": by_product[top] / total if total > 0 else float("nan"),
            "top_days": top_days_share(hourly["local_date"].to_numpy(), part.sum(axis=(1, 2))),
            "assumptions": assumptions(cfg)}
