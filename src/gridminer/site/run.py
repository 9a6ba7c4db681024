"""Running a site study from a ``site.toml`` and the store: clipping, assumptions, outputs.

:func:`load_site` reads and validates the file (every error names the field);
:func:`study_table` loads the store's series and builds the hourly table of the period,
clipped to the span every required series covers (and says so); :func:`run_backtest` runs
the strategies and writes tables (CSV + Parquet), figures, ``report.html``, ``results.json``
and the resolved ``site.toml`` into the output folder. Nothing is written before every input
has been checked, and every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from gridminer.config import load_toml, save_toml
from gridminer.site import inputs
from gridminer.site.backtest import backtest, prepare
from gridminer.site.schema import DEPLOYMENT_SOURCE, SiteConfig, resolve_machines

__all__ = ["assumptions", "load_site", "price_impact_function", "run_backtest", "study_table"]


def load_site(path) -> SiteConfig:
    """Read and validate ``site.toml``; machines and products are checked too (ValueError naming the field)."""
    from gridminer import mining
    from gridminer.site.backtest import _deliverable

    cfg = load_toml(SiteConfig, path)
    try:
        classes = resolve_machines(cfg, mining.machines())
        _deliverable(cfg, sum(c["mw"] for c in classes))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
    return cfg


def _required_columns(cfg: SiteConfig) -> dict:
    cols = {}
    if cfg.mining.btc_price_usd is None:
        cols["btc_price"] = "btc_usd"
    cols["btc_difficulty"] = "difficulty"
    if cfg.contract.kind == "index":
        cols[f"energy price at {cfg.contract.settlement_point}"] = "lam_usd_per_mwh"
    if cfg.contract.block_mw > 0:
        cols["sell-back price"] = "market_usd_per_mwh"
    if cfg.mining.fee_share == "estimated":
        cols["fee share (btc_miners_revenue)"] = "fee_share"
    return cols


def _stored_series(cfg: SiteConfig, name: str) -> tuple[str, ...]:
    """The store series behind an input named as in :func:`study_table`'s ``series``."""
    if name in cfg.products.allowed:
        return ("ercot_as_prices",)
    if name.startswith("energy price at") and cfg.contract.index_market == "dam":
        return ("ercot_dam_spp",)
    if name.startswith("energy price at") or name == "sell-back price":  # real-time where it exists, else DAM
        return ("ercot_dam_spp", "ercot_rtm_spp")
    if name.startswith("fee share"):
        return ("btc_miners_revenue",)
    return (name,) if name in ("btc_price", "btc_difficulty") else ()


def _span_text(cfg: SiteConfig, name: str, v: dict, store) -> str:
    """What follows an input's name in the no-data error: `` first .. last`` (Central time) near the
    period, or, where it has none there, the store's own span of the series behind it (ERCOT series
    in operating days, Bitcoin series in UTC days; ``store=False``: the tables were given, no store)."""
    if v["first"] is not None:
        a, b = (pd.Timestamp(v[k]).tz_convert(inputs.ERCOT_TZ).strftime("%Y-%m-%d %H:%M %Z") for k in ("first", "last"))
        return f": {a} .. {b} (the period with its trailing history)"
    series = _stored_series(cfg, name)
    if store is False or not series:
        return ": none"
    label = " / ".join(series)
    days = inputs.stored_days(series, store)
    if days is None:
        return f": none ({label} not in the store)"
    whole = ", every product or point together" if series[0].startswith("ercot_") else ""
    return f": none (the store's {label} spans {days}{whole})"


def study_table(cfg: SiteConfig, start, end, store=None, frames=None) -> tuple[pd.DataFrame, dict]:
    """Hourly table of the operating days ``[start, end)`` clipped to the data, and what was clipped.

    Returns
    -------
    hourly : DataFrame
        Rows of the study period only (trailing estimates computed on earlier history).
    span : dict
        ``requested``, ``used`` (first/last operating day), ``clipped`` (bool), ``notes``
        (sentences for every output) and ``series`` (first/last hour of each input).

    Raises
    ------
    ValueError
        ``--start/--end: no data ...`` when no operating day of the period has every input.
    """
    frames_from_store = frames is None
    frames = frames if frames is not None else inputs.load_frames(cfg, start, end, store)
    full = inputs.build_hourly(cfg, frames, start, end)
    h0 = full.attrs["history_start"]
    period = full[full["local_date"] >= h0]
    req = _required_columns(cfg)
    prod_cols = [f"{p.lower()}_usd_per_mw" for p in cfg.products.allowed]
    day = period["local_date"]
    ok_day = period[prod_cols].notna().any(axis=1).groupby(day).any()
    for col in req.values():
        ok_day &= period[col].notna().groupby(day).all()
    good = ok_day[ok_day].index
    d_req = (pd.Timestamp(start).date().isoformat(), (pd.Timestamp(end) - pd.Timedelta(days=1)).date().isoformat())
    series = {}
    for name, col in {**{p: f"{p.lower()}_usd_per_mw" for p in cfg.products.allowed}, **req}.items():
        s = full[col].dropna()
        series[name] = {"first": s.index[0].isoformat() if len(s) else None, "last": s.index[-1].isoformat() if len(s) else None}
    if len(good) == 0:
        texts = {}  # inputs with the same story (e.g. every product of one series) in one clause
        for k, v in series.items():
            texts.setdefault(_span_text(cfg, k, v, store if frames_from_store else False), []).append(k)
        raise ValueError(f"--start/--end: no data for {d_req[0]} .. {d_req[1]} (operating days, Central time): "
                         + "; ".join(f"{', '.join(ks)}{t}" for t, ks in texts.items()))
    first, last = good.min(), good.max()
    inner = ok_day.loc[first:last]
    notes = []
    clipped = first.date().isoformat() != d_req[0] or last.date().isoformat() != d_req[1]
    if clipped:
        notes.append(f"period clipped to {first.date()} .. {last.date()} (requested {d_req[0]} .. {d_req[1]}): "
                     "the common span of the series the site needs")
    holes = int((~inner).sum())
    if holes:
        notes.append(f"{holes} operating days inside the span lack an input and are left out")
    keep = period["local_date"].isin(inner[inner].index)
    hourly = period[keep.to_numpy()]
    hourly.attrs.update(full.attrs)
    for p in cfg.products.allowed:
        n = int(hourly[f"{p.lower()}_usd_per_mw"].isna().sum())
        if n:
            notes.append(f"{p}: no price in {n} of {len(hourly)} hours (not offered then"
                         + ("; ECRS starts 2023-06-10" if p == "ECRS" else "") + ")")
    span = {"requested": list(d_req), "used": [first.date().isoformat(), last.date().isoformat()],
            "clipped": clipped, "hours": len(hourly), "notes": notes, "series": series}
    return hourly, span


def assumptions(cfg: SiteConfig) -> list[str]:
    """Sentences stating every assumption of a site result (printed on figures and pages)."""
    c, m = cfg.contract, cfg.mining
    if c.kind == "flat":
        lam = f"flat energy price ${c.flat_usd_per_mwh:g}/MWh"
    else:
        mk = "DAM" if c.index_market == "dam" else "real-time where the store has it, DAM otherwise"
        lam = f"energy at {c.settlement_point} ({mk}) + ${c.adder_usd_per_mwh:g}/MWh"
    out = [lam]
    if c.block_mw > 0:
        out.append(f"fixed-price block {c.block_mw:g} MW at ${c.block_usd_per_mwh:g}/MWh; unused block energy sold back at the "
                   "real-time price where it exists, DAM otherwise (consumption is priced at the contract price)")
    fee = ("fee share estimated from miners' revenue, hash rate, difficulty and BTC price known at the offer (UTC day d-2; "
           "28-day mean; carried forward after the revenue series ends)") if m.fee_share == "estimated" else f"fee share {m.fee_share:g}"
    btc = "historical daily BTC close" if m.btc_price_usd is None else f"BTC fixed at ${m.btc_price_usd:,.0f}"
    out.append(f"{btc}; difficulty {m.difficulty.replace('_', ' ')}; subsidy by block time (halvings 2020-05-11, 2024-04-20); "
               f"{fee}; pool fee {m.pool_fee:g}; PUE {cfg.pue:g}; hashes per block '{m.convention}'")
    out.append("deployment: " + ", ".join(f"{p} {cfg.products.rate(p):+g}" for p in cfg.products.allowed) + f" ({DEPLOYMENT_SOURCE})")
    out.append(f"offers from information at 10:00 CT on d-1: same-hour prices over {cfg.strategy.window_days} days to d-1 "
               f"(at least {cfg.strategy.min_days}), BTC close and difficulty of UTC day d-2; price-taker unless --price-impact")
    return out


def price_impact_function(spec: str | None):
    """``--price-impact`` option -> ``f(product, offered_mw, price) -> (price, cleared share)`` (None: price-taker).

    ``spec`` is ``"elasticity"`` or ``"elasticity:K"`` (inverse supply elasticity K of the other
    sellers, :func:`gridminer.clearing.price_with_site_offer`'s documented default without offer
    curves); the assumption text of :mod:`gridminer.clearing` is stated in every output.
    """
    if spec is None or spec == "none":
        return None, None
    try:
        from gridminer import clearing
    except ImportError as exc:
        raise ValueError("--price-impact: needs gridminer.clearing, which this installation lacks") from exc
    kind, _, val = spec.partition(":")
    if kind != "elasticity":
        raise ValueError(f"--price-impact: expected 'none', 'elasticity' or 'elasticity:K', got {spec!r}")
    kw = {}
    if val:
        try:
            kw["inverse_supply_elasticity"] = float(val)
        except ValueError as exc:
            raise ValueError(f"--price-impact: K must be a number, got {val!r}") from exc
    texts = []

    def f(product, offered_mw, price):
        """(clearing price with the site's offer [$/MW], share of the offer cleared [-]) per hour."""
        ok = ~np.isnan(price)
        paid = np.array(price, float)
        share = np.ones(len(paid))
        if ok.any():
            off = np.asarray(offered_mw, float)[ok]
            r = clearing.price_with_site_offer(off, product=product, observed_price_usd_per_mw=price[ok], **kw)
            paid[ok] = np.asarray(r.price_usd_per_mw, float)
            share[ok] = np.where(off > 0, np.asarray(r.site_cleared_mw, float) / np.maximum(off, 1e-300), 1.0)
            texts.append(getattr(r, "assumption", ""))
        return paid, share

    return f, texts


def emergency_notes(cfg: SiteConfig, bt) -> list[str]:
    """Sentences for every strategy that earned part of its participation P&L on a documented
    ERCOT Energy Emergency Alert day (:func:`gridminer.events.eea_days`) with RRS, ECRS or
    Non-Spin offered: Load Resources carrying these reserves may be deployed (curtailed) in an
    EEA, which flat deployment rates of these products do not model."""
    from gridminer.events import STRESS_EVENTS, eea_days

    p = bt.prepared
    reserves = [j for j, q in enumerate(p.products) if q in ("RRS", "ECRS", "NSPIN")]
    if not reserves:
        return []
    days = p.hourly["local_date"].to_numpy("datetime64[D]")
    on = np.isin(days, eea_days().to_numpy("datetime64[D]"))
    if not on.any():
        return []
    hit = sorted({f"{a}..{b} {k}" for a, b, k, _ in STRESS_EVENTS if str(k).startswith("EEA")
                  and np.isin(pd.date_range(a, b).to_numpy("datetime64[D]"), days).any()})
    rates = ", ".join(f"{p.products[j]} {cfg.products.rate(p.products[j]):+g}" for j in reserves)
    out = []
    for s in bt.strategies:
        part = bt.participation[s]
        res = part[:, :, reserves].sum(axis=(1, 2))
        total = float(part.sum())
        if total <= 0 or not (res[on] != 0).any():
            continue
        share = float(res[on].sum()) / total
        out.append(f"{s}: {share:.0%} of the participation P&L is RRS/ECRS/Non-Spin income on ERCOT EEA days "
                   f"({'; '.join(hit)}); Load Resources carrying these reserves may be deployed (curtailed) in an "
                   f"EEA, which the flat deployment rates ({rates}) do not model: that income is an upper bound")
    return out


def run_backtest(cfg: SiteConfig, start, end, out=None, *, strategies=None, store=None, frames=None,
                 price_impact: str | None = None, source: str | None = None) -> dict:
    """Backtest a site over ``[start, end)`` and (with ``out``) write every output.

    Returns
    -------
    dict
        JSON-ready results: ``span``, ``assumptions``, ``per_year``, ``per_class``,
        ``top_days``, ``strategies``; ``written`` lists the files.
    """
    hourly, span = study_table(cfg, start, end, store, frames)
    impact, impact_texts = price_impact_function(price_impact)
    prep = prepare(cfg, hourly)
    bt = backtest(cfg, hourly, strategies, prepared=prep, price_impact=impact)
    per_year, per_class, top = bt.per_year(), bt.per_class(), bt.top_days()
    notes = list(span["notes"])
    for _, r in top.iterrows():
        if r["strategy"] in ("month_hour_out_of_sample", "cvar", "perfect_foresight") and np.isfinite(r["best_day_share"]) \
                and r["top_1pct_share"] > 0.25:
            notes.append(f"{r['strategy']}: the top 1 % of days ({r['top_1pct_days']}) made {r['top_1pct_share']:.0%} of the "
                         f"participation profit, the best day ({r['best_day']}) {r['best_day_share']:.0%}: the result rests on a few "
                         "extreme days")
    notes += emergency_notes(cfg, bt)
    assume = assumptions(cfg)
    if impact is not None:  # one sentence per product (each names its product; the last strategy's hour counts)
        said = {t.split(":", 1)[0]: t for t in impact_texts if t}
        assume += list(said.values()) or [f"price impact: {price_impact}"]
    results = {"site": cfg.name, "span": span, "assumptions": assume, "notes": notes,
               "classes": prep.classes, "products": list(prep.products),
               "deliverable_mw": dict(zip(prep.products, prep.cap_mw.tolist())),
               "strategies": list(bt.strategies),
               "totals_usd": {s: float(bt.total_usd(s).sum()) for s in bt.strategies},
               "per_year": per_year.to_dict(orient="records"), "per_class": per_class.to_dict(orient="records"),
               "top_days": top.to_dict(orient="records")}
    if out is not None:
        results["written"] = _write(Path(out), cfg, bt, per_year, per_class, top, results)
    results["_backtest"] = bt
    return results


def _write(out: Path, cfg, bt, per_year, per_class, top, results) -> list[str]:
    from gridminer.data import outputs

    written = []
    tables = {"per_year": per_year, "per_class": per_class, "top_days": top}
    for s in bt.strategies:
        tables[f"hourly_{s}"] = bt.hourly_frame(s)
    for name, df in tables.items():
        written.append(str(outputs.write_csv(out / "tables" / f"{name}.csv", df)))
        written.append(str(outputs.write_parquet(out / "tables" / f"{name}.parquet", df, index=False)))
    try:
        from gridminer.site.report import write_report

        written += write_report(out, cfg, bt, results)
    except ImportError:
        pass
    written.append(str(save_toml(cfg, out / "site.toml")))
    clean = {k: v for k, v in results.items() if not k.startswith("_")}
    written.append(str(outputs.write_json(out / "results.json", outputs.json_ready(clean))))
    return written

