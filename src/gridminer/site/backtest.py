"""Site backtest: every strategy settled hour by hour on realised prices over a period.

:func:`prepare` turns a site and its hourly table into the arrays every strategy needs
(realised and known-at-offer ρ per class, worths per class × product, the CVaR scores);
:func:`backtest` runs the strategies and returns a :class:`SiteBacktest` with hourly
results and the summary tables (P&L per year, per product, per machine class, top days'
share). I/O (loading, clipping to the data span, writing) is in :mod:`gridminer.site.run`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from gridminer import mining
from gridminer.site import economics
from gridminer.site.engine import (
    STRATEGIES,
    lower_tail_mean,
    offer_mw,
    settle,
)
from gridminer.site.inputs import day_hour_matrix
from gridminer.site.schema import SiteConfig, resolve_machines

__all__ = ["Prepared", "SiteBacktest", "backtest", "prepare", "tail_price", "top_days_share"]


@dataclass
class Prepared:
    """Arrays of one site over the hours of ``hourly`` (H hours, K classes, P products)."""

    hourly: pd.DataFrame
    classes: list
    products: tuple
    capacity_mw: np.ndarray      # (K,) facility MW per class
    cap_mw: np.ndarray           # (P,) deliverable / user-capped MW per product
    eps: np.ndarray              # (P,) flat deployment rates
    rho_real: np.ndarray         # (H, K) [$/MWh]
    rho_known: np.ndarray        # (H, K)
    w_real: np.ndarray           # (H, K, P) [$/MW]
    w_known: np.ndarray          # (H, K, P)
    cvar_score: np.ndarray       # (H, K, P)
    block_usd: np.ndarray        # (H,)
    tie_order: np.ndarray        # merit order: least profitable class first


def _deliverable(cfg: SiteConfig, site_mw: float) -> dict[str, float]:
    """Deliverable MW of every allowed product (:func:`gridminer.products.deliverability`); refusal names the rule."""
    from gridminer import products

    r = cfg.response
    res = products.deliverability(site_mw, r.ramp_mw_per_s, r.min_response_time_s, agc_4s=r.agc_4s_following,
                                  frequency_relay=r.frequency_relay, products=list(cfg.products.allowed))
    out = {}
    for p in cfg.products.allowed:
        if res[p].reason is not None or res[p].deliverable_mw <= 0:
            raise ValueError(f"products.allowed: {p} cannot be delivered by this site: {res[p].reason}")
        out[p] = res[p].deliverable_mw
    return out


def tail_price(hourly: pd.DataFrame, values: np.ndarray, *, window_days: int, min_days: int, alpha: float) -> np.ndarray:
    """Mean of the lowest ``ceil((1 − α) n)`` same-hour prices over the window ending d − 1 [$/MW]."""
    days = hourly["local_date"].to_numpy("datetime64[D]")
    hours = hourly["hour"].to_numpy(np.int64)
    mat, di = day_hour_matrix(days, hours, values)
    n_days = mat.shape[0]
    pad = np.vstack([np.full((window_days, 24), np.nan), mat])
    win = np.lib.stride_tricks.sliding_window_view(pad, window_days, axis=0)  # row r: days r-window .. r-1
    win = win[:n_days]
    tail = lower_tail_mean(win, alpha)
    enough = np.sum(~np.isnan(win), axis=-1) >= min_days
    tail = np.where(enough, tail, np.nan)
    return tail[di, hours]


def prepare(cfg: SiteConfig, hourly: pd.DataFrame) -> Prepared:
    """Per-class economics and per-product worths of every hour of ``hourly``.

    Raises
    ------
    ValueError
        A product the site cannot deliver (``products.allowed``), an unknown machine
        (``machines[i].name``).
    """
    classes = resolve_machines(cfg, mining.machines())
    cap_k = np.array([c["mw"] for c in classes], float)
    prods = tuple(cfg.products.allowed)
    deliver = _deliverable(cfg, float(cap_k.sum()))
    cap_p = np.array([min(deliver[p], cfg.products.max_mw.get(p, np.inf)) for p in prods], float)
    eps = economics.deployment_vector(prods, cfg.products)
    eff = [c["efficiency_j_per_th"] for c in classes]
    kw = {"pue": cfg.pue, "pool_fee": cfg.mining.pool_fee, "convention": cfg.mining.convention}
    rho_real = economics.rate_of_return(hourly, eff, **kw)
    rho_known = economics.rate_of_return(hourly, eff, known=True, **kw)
    pr = np.column_stack([hourly[f"{p.lower()}_usd_per_mw"].to_numpy(float) for p in prods])
    pk = np.column_stack([hourly[f"{p.lower()}_known_usd_per_mw"].to_numpy(float) for p in prods])
    w_real = economics.worths(pr, rho_real, eps, prods)
    w_known = economics.worths(pk, rho_known, eps, prods)
    st = cfg.strategy
    tail = np.column_stack([tail_price(hourly, hourly[f"{p.lower()}_usd_per_mw"].to_numpy(float), window_days=st.window_days,
                                       min_days=st.min_days, alpha=st.cvar_alpha) for p in prods])
    w_tail = economics.worths(tail, rho_known, eps, prods)
    score = w_known + st.risk_aversion * w_tail
    c = cfg.contract
    if c.block_mw > 0:
        block = c.block_mw * (hourly["market_usd_per_mwh"].to_numpy(float) - c.block_usd_per_mwh)
    else:
        block = np.zeros(len(hourly))
    # merit order: least profitable first (by efficiency: the worst J/TH has the lowest ρ every hour)
    order = np.argsort(-np.asarray(eff), kind="stable")
    return Prepared(hourly, classes, prods, cap_k, cap_p, eps, rho_real, rho_known, w_real, w_known, score, block, order)


@dataclass
class SiteBacktest:
    """Hourly results of every strategy and their summaries."""

    prepared: Prepared
    strategies: tuple
    offers: dict = field(default_factory=dict)          # strategy -> (H, K, P) MW or None
    participation: dict = field(default_factory=dict)   # strategy -> (H, K, P) $
    mining: dict = field(default_factory=dict)          # strategy -> (H, K) $

    def total_usd(self, strategy: str) -> np.ndarray:
        """Net P&L of each hour [$] (participation + mining + block)."""
        return self.participation[strategy].sum(axis=(1, 2)) + self.mining[strategy].sum(axis=1) + self.prepared.block_usd

    def hourly_frame(self, strategy: str) -> pd.DataFrame:
        """Per hour: MW per class × product, participation and mining [$] (long columns)."""
        p = self.prepared
        h = p.hourly
        out = pd.DataFrame({"interval_start_utc": h.index, "local_date": h["local_date"].to_numpy(),
                            "hour": h["hour"].to_numpy()})
        c = self.offers[strategy]
        for k in range(len(p.classes)):
            out[f"rho_{k}_usd_per_mwh"] = p.rho_real[:, k]
            for j, prod in enumerate(p.products):
                out[f"mw_{k}_{prod}"] = 0.0 if c is None else c[:, k, j]
        out["participation_usd"] = self.participation[strategy].sum(axis=(1, 2))
        out["mining_usd"] = self.mining[strategy].sum(axis=1)
        out["block_usd"] = p.block_usd
        out["total_usd"] = self.total_usd(strategy)
        return out

    def per_year(self) -> pd.DataFrame:
        """P&L per (strategy, Central calendar year) [$]: total, mining, participation, block, per product, per class."""
        p = self.prepared
        years = p.hourly["year"].to_numpy()
        rows = []
        for s in self.strategies:
            part, mine = self.participation[s], self.mining[s]
            for y in np.unique(years):
                m = years == y
                row = {"strategy": s, "year": int(y), "hours": int(m.sum()),
                       "total_usd": float(self.total_usd(s)[m].sum()), "mining_usd": float(mine[m].sum()),
                       "participation_usd": float(part[m].sum()), "block_usd": float(p.block_usd[m].sum())}
                for j, prod in enumerate(p.products):
                    row[f"{prod}_usd"] = float(part[m][:, :, j].sum())
                for k in range(len(p.classes)):
                    row[f"class_{k}_usd"] = float(part[m][:, k, :].sum() + mine[m][:, k].sum())
                rows.append(row)
        return pd.DataFrame(rows)

    def per_class(self) -> pd.DataFrame:
        """Per (strategy, class): MW, participation, mining, MWh offered per product."""
        p = self.prepared
        rows = []
        for s in self.strategies:
            for k, cls in enumerate(p.classes):
                row = {"strategy": s, "class": cls["label"], "efficiency_j_per_th": cls["efficiency_j_per_th"],
                       "mw": cls["mw"], "participation_usd": float(self.participation[s][:, k, :].sum()),
                       "mining_usd": float(self.mining[s][:, k].sum())}
                c = self.offers[s]
                for j, prod in enumerate(p.products):
                    row[f"{prod}_mw_h"] = 0.0 if c is None else float(c[:, k, j].sum())
                    row[f"{prod}_usd"] = float(self.participation[s][:, k, j].sum())
                rows.append(row)
        return pd.DataFrame(rows)

    def top_days(self) -> pd.DataFrame:
        """Per strategy: share of participation profit made on the top 1 % of days and on the best day."""
        rows = []
        for s in self.strategies:
            r = top_days_share(self.prepared.hourly["local_date"].to_numpy(), self.participation[s].sum(axis=(1, 2)))
            rows.append({"strategy": s, **r})
        return pd.DataFrame(rows)


def top_days_share(local_date: np.ndarray, profit_usd: np.ndarray) -> dict:
    """Share of the total of ``profit_usd`` made on the top 1 % of days and on the single best day.

    Shares are of the period's total (so they can exceed 1 when other days lose money); NaN
    when the total is not positive.
    """
    daily = pd.Series(profit_usd).groupby(pd.Series(local_date)).sum().sort_values(ascending=False)
    total = float(daily.sum())
    n_top = max(1, int(np.ceil(0.01 * len(daily))))
    top = float(daily.iloc[:n_top].sum()) if len(daily) else 0.0
    best = float(daily.iloc[0]) if len(daily) else 0.0
    ok = total > 0
    return {"days": len(daily), "total_usd": total, "top_1pct_days": n_top, "top_1pct_usd": top,
            "top_1pct_share": top / total if ok else float("nan"),
            "best_day": str(pd.Timestamp(daily.index[0]).date()) if len(daily) else None,
            "best_day_usd": best, "best_day_share": best / total if ok else float("nan")}


def backtest(cfg: SiteConfig, hourly: pd.DataFrame, strategies=None, *, prepared: Prepared | None = None,
             price_impact=None) -> SiteBacktest:
    """Run ``strategies`` (default all) on the hours of ``hourly`` and settle them.

    Parameters
    ----------
    cfg : SiteConfig
    hourly : DataFrame
        :func:`gridminer.site.inputs.build_hourly`, already restricted to the study period
        (trailing estimates computed on the longer table).
    strategies : sequence of str, optional
        From :data:`gridminer.site.engine.STRATEGIES`.
    price_impact : callable, optional
        ``f(product, offered_mw (H,), price (H,)) -> (price (H,) [$/MW], cleared share (H,) [-])``
        (or the price alone): the site's offer moves the price it is paid and may clear only in
        part; the uncleared MW keep mining (:func:`gridminer.site.run.price_impact_function`).
    """
    strategies = tuple(strategies or STRATEGIES)
    for s in strategies:
        if s not in STRATEGIES:
            raise ValueError(f"--strategy: unknown {s!r}; expected some of {', '.join(STRATEGIES)}")
    p = prepared or prepare(cfg, hourly)
    bt = SiteBacktest(p, strategies)
    for s in strategies:
        c = offer_mw(s, w_known=p.w_known, w_real=p.w_real, capacity_mw=p.capacity_mw, cap_mw=p.cap_mw,
                     cvar_score=p.cvar_score, tie_order=p.tie_order)
        w_real = p.w_real
        if price_impact is not None and c is not None:
            w_real = _impacted_worths(p, c, price_impact)
        part, mine = settle(s, c, w_real, p.rho_real, p.capacity_mw)
        bt.offers[s], bt.participation[s], bt.mining[s] = c, part, mine
    return bt


def _impacted_worths(p: Prepared, c: np.ndarray, impact) -> np.ndarray:
    """Realised worths per offered MW with the site in the stack [$/MW].

    ``impact`` returns the clearing price with the site's offer and the share of the offer that
    clears (or the price alone: all of it clears). A cleared MW earns the new price and bears
    its deployment / curtailment term ρ·e (w − π); an uncleared MW keeps mining, worth 0 over the
    mining baseline. So the worth of an offered MW is share · (π_new + w − π).
    """
    w = p.w_real.copy()
    for j, prod in enumerate(p.products):
        price = p.hourly[f"{prod.lower()}_usd_per_mw"].to_numpy(float)
        r = impact(prod, c[:, :, j].sum(axis=1), price)
        new, share = (r if isinstance(r, tuple) else (r, 1.0))
        new = np.asarray(new, float)
        share = np.broadcast_to(np.asarray(share, float), new.shape)
        w[:, :, j] = share[:, None] * (w[:, :, j] + (new - price)[:, None])
    return w

