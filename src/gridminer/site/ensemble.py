"""Scenario ensembles of a site backtest: BTC price paths, fee share and deployment draws.

Two ways in:

- :func:`ensemble` — a list of scenario parameter sets, each run through the ordinary engine
  (:func:`gridminer.site.backtest.backtest`) by :func:`run_scenario`, a pure function of
  (site, hourly table, parameters) that a task runner can call once per scenario (one task
  per scenario, e.g. on dask).
- :func:`ensemble_batch` — the same out-of-sample rule for many scenarios at once, for large
  ensembles (``benchmarks/bench_site.py``). Where no product cap can bind (every product's
  cap ≥ the site's MW), RRS, ECRS and Non-Spin share one deployment rate and the products list
  REGUP, then REGDN, before the others, a numba kernel scenario-major (each scenario's hours in
  one pass, scenarios in parallel: each class on its best product, about 2 ms per scenario of
  2019–2026); otherwise the exact capped optimum of every hour-scenario
  (:func:`gridminer.products.decide_and_settle`, 16 scenarios at a time, about 0.2 s per
  scenario: some 85× slower, still faster than the per-scenario engine).

A scenario's parameters (all optional):

- ``btc_factor``: multiplies the BTC price [-]: a float, or one value per hour (a price path;
  the value known at the offer is the factor of operating day d − 2, applied by the caller through
  ``btc_factor_known``)
- ``btc_factor_known``: the factor applied to the known-at-offer price (default =
  ``btc_factor``)
- ``fee_share``: transaction-fee share of the block reward [-]
- ``deployment``: dict product -> flat deployment rate [-]
- ``seed``: recorded with the result
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gridminer.site.backtest import backtest, prepare
from gridminer.site.engine import binding_caps
from gridminer.site.schema import SiteConfig

__all__ = ["draw_scenarios", "ensemble", "ensemble_batch", "run_scenario", "scenario_draw", "scenario_params", "table_days"]


def run_scenario(cfg: SiteConfig, hourly: pd.DataFrame, params: dict, strategy: str = "month_hour_out_of_sample") -> dict:
    """P&L of one scenario [$]: ``total_usd``, ``participation_usd``, ``mining_usd`` and per product."""
    h = hourly.copy()
    f = params.get("btc_factor", 1.0)
    fk = params.get("btc_factor_known", f)
    h["btc_usd"] = h["btc_usd"].to_numpy(float) * np.asarray(f, float)
    h["btc_known_usd"] = h["btc_known_usd"].to_numpy(float) * np.asarray(fk, float)
    c = cfg
    upd = {}
    if "fee_share" in params:
        h["fee_share"] = h["fee_share_known"] = float(params["fee_share"])
        upd["mining"] = cfg.mining.model_copy(update={"fee_share": float(params["fee_share"])})
    if "deployment" in params:
        upd["products"] = cfg.products.model_copy(update={"deployment": {**cfg.products.deployment, **params["deployment"]}})
    if upd:
        c = SiteConfig.model_validate({**cfg.model_dump(), **{k: v.model_dump() for k, v in upd.items()}})
    bt = backtest(c, h, [strategy], prepared=prepare(c, h))
    part = bt.participation[strategy]
    out = {"total_usd": float(bt.total_usd(strategy).sum()), "participation_usd": float(part.sum()),
           "mining_usd": float(bt.mining[strategy].sum())}
    for j, p in enumerate(bt.prepared.products):
        out[f"{p}_usd"] = float(part[:, :, j].sum())
    return {**{k: v for k, v in params.items() if np.ndim(v) == 0 or k == "deployment"}, **out}


def ensemble(cfg: SiteConfig, hourly: pd.DataFrame, scenarios: list[dict], strategy: str = "month_hour_out_of_sample") -> pd.DataFrame:
    """One row per scenario (see :func:`run_scenario`), in order."""
    return pd.DataFrame([run_scenario(cfg, hourly, s, strategy) for s in scenarios])


def scenario_draw(index: int, n_days: int, *, seed: int = 2023, btc_vol_per_day: float = 0.035,
                  fee_share=(0.0, 0.1), deployment_up=(-0.3, -0.05), deployment_dn=(0.1, 0.4)) -> dict:
    """Scenario ``index`` of a seeded ensemble, drawn from its own stream (``default_rng([seed, index])``).

    So scenario i is the same whether it is drawn alone (one task of a study), or with the
    others by :func:`draw_scenarios`, in any order, on any worker.

    Parameters
    ----------
    index : int
        Scenario number (≥ 0).
    n_days : int
        Operating days of the BTC factor path.
    seed : int
        Ensemble seed.
    btc_vol_per_day : float
        Daily volatility of the log BTC factor [-] (a driftless geometric random walk that starts
        at 1 before day 0).
    fee_share, deployment_up, deployment_dn : (low, high)
        Uniform ranges of the fee share [-] and of the Reg-Up-like (RRS, ECRS, Non-Spin keep
        the site's rate) and Reg-Down deployment rates ε [-].

    Returns
    -------
    dict
        ``btc_factor_daily`` (n_days,), ``fee_share``, ``eps_up``, ``eps_dn``, ``index``, ``seed``.
    """
    if int(index) < 0 or int(n_days) < 1:
        raise ValueError(f"scenario_draw: expected index >= 0 and n_days >= 1, got {index}, {n_days}")
    rng = np.random.default_rng([int(seed), int(index)])
    path = np.exp(np.cumsum(rng.normal(0.0, btc_vol_per_day, int(n_days))))
    return {"btc_factor_daily": path, "fee_share": float(rng.uniform(*fee_share)),
            "eps_up": float(rng.uniform(*deployment_up)), "eps_dn": float(rng.uniform(*deployment_dn)),
            "index": int(index), "seed": int(seed)}


def draw_scenarios(n: int, n_days: int, *, seed: int = 2023, **ranges) -> dict:
    """Scenarios 0 … n − 1 of :func:`scenario_draw`, stacked: ``btc_factor_daily`` (n, n_days),
    ``fee_share``, ``eps_up``, ``eps_dn`` (n,), ``seed``."""
    d = [scenario_draw(i, n_days, seed=seed, **ranges) for i in range(int(n))]
    return {"btc_factor_daily": np.array([x["btc_factor_daily"] for x in d]).reshape(len(d), int(n_days)),
            "fee_share": np.array([x["fee_share"] for x in d]), "eps_up": np.array([x["eps_up"] for x in d]),
            "eps_dn": np.array([x["eps_dn"] for x in d]), "seed": int(seed)}


def table_days(hourly: pd.DataFrame) -> np.ndarray:
    """Operating-day number of every hour of ``hourly`` (0 = its first day) [-]."""
    days = hourly["local_date"].to_numpy("datetime64[D]")
    return ((days - days.min()) / np.timedelta64(1, "D")).astype(np.int64)


def scenario_params(hourly: pd.DataFrame, draw: dict) -> dict:
    """The :func:`run_scenario` parameters of one draw: the hourly BTC factor of the hour's
    operating day, the known factor of operating day d − 2 (1 for the first two days: the walk
    starts at 1 before day 0), fee share, Reg-Up / Reg-Down deployment rates."""
    di = table_days(hourly)
    f = np.asarray(draw["btc_factor_daily"], float)
    if f.size < int(di.max()) + 1:
        raise ValueError(f"draw: btc_factor_daily has {f.size} days, the table {int(di.max()) + 1}")
    return {"btc_factor": f[di], "btc_factor_known": np.where(di >= 2, f[np.maximum(di - 2, 0)], 1.0),
            "fee_share": float(draw["fee_share"]),
            "deployment": {"REGUP": float(draw["eps_up"]), "REGDN": float(draw["eps_dn"])}}


def _kernel():
    import numba as nb

    @nb.njit(parallel=True, cache=True)
    def run(pi, pi_k, rev, rev_k, lam, lam_k, cap, day, day_k, fac, fee_adj, eps_up, eps_dn, j_up, j_dn,
            j_oth_k, eps_oth, out):
        # candidates per class and hour: Reg-Up, Reg-Down (deployment drawn per scenario) and the best of the other
        # up products (same deployment rate for all of them, so the best one does not depend on the scenario)
        n_s = fac.shape[0]
        n_h = pi.shape[0]
        n_k = cap.shape[0]
        for s in nb.prange(n_s):
            tot = 0.0
            eu = eps_up[s]
            ed = eps_dn[s]
            for h in range(n_h):
                a = fac[s, day[h]] * fee_adj[s]
                ak = (fac[s, day_k[h]] if day_k[h] >= 0 else 1.0) * fee_adj[s]  # the walk is 1 before day 0
                pu = pi_k[h, j_up] if j_up >= 0 else np.nan
                pd_ = pi_k[h, j_dn] if j_dn >= 0 else np.nan
                jo = j_oth_k[h]
                po = pi_k[h, jo] if jo >= 0 else np.nan
                for k in range(n_k):
                    r = a * rev[h, k] - lam[h]
                    rk = ak * rev_k[h, k] - lam_k[h]
                    tot += cap[k] * max(r, 0.0)
                    neg = 1.0 if rk < 0 else 0.0
                    best = -1
                    bw = 0.0
                    w = pu + rk * (eu + neg)
                    if w > bw:  # NaN never wins; earlier products win ties
                        bw = w
                        best = 0
                    w = pd_ + rk * (ed - (1.0 - neg))
                    if w > bw:
                        bw = w
                        best = 1
                    w = po + rk * (eps_oth + neg)
                    if w > bw:
                        bw = w
                        best = 2
                    if best >= 0:
                        negr = 1.0 if r < 0 else 0.0
                        if best == 0:
                            w = pi[h, j_up] + r * (eu + negr)
                        elif best == 1:
                            w = pi[h, j_dn] + r * (ed - (1.0 - negr))
                        else:
                            w = pi[h, jo] + r * (eps_oth + negr)
                        tot += cap[k] * w
            out[s] = tot

    return run


_KERNEL = None


def ensemble_batch(prepared, draws: dict) -> np.ndarray:
    """Total P&L [$] of the out-of-sample rule for every drawn scenario (numba; scenario-major).

    ``prepared`` is :func:`gridminer.site.backtest.prepare`'s result for the base case;
    ``draws`` as :func:`draw_scenarios` (daily BTC factors indexed by operating day, the known
    factor of day d − 2; fee share rescales revenue per MWh by (1 − f_base)/(1 − f); ε per
    scenario for Reg-Up and Reg-Down, the site's own rate for the other products). Per-product
    caps (deliverable MW, ``products.max_mw``) are applied as in the engine.
    """
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = _kernel()
    p = prepared
    h = p.hourly
    day = table_days(h)
    day_k = day - 2
    lam = h["lam_usd_per_mwh"].to_numpy(float)
    lam_k = h["lam_known_usd_per_mwh"].to_numpy(float)
    rev = p.rho_real + lam[:, None]
    rev_k = p.rho_known + lam_k[:, None]
    pi = np.ascontiguousarray(np.column_stack([h[f"{q.lower()}_usd_per_mw"].to_numpy(float) for q in p.products]))
    pi_k = np.ascontiguousarray(np.column_stack([h[f"{q.lower()}_known_usd_per_mw"].to_numpy(float) for q in p.products]))
    prods = list(p.products)
    j_up = prods.index("REGUP") if "REGUP" in prods else -1
    j_dn = prods.index("REGDN") if "REGDN" in prods else -1
    others = [j for j, q in enumerate(prods) if q not in ("REGUP", "REGDN")]
    eps_o = {float(p.eps[j]) for j in others}
    n = draws["btc_factor_daily"].shape[0]
    base_f = float(np.nanmean(h["fee_share"].to_numpy(float)))
    fee_adj = (1.0 - base_f) / (1.0 - draws["fee_share"])
    fac = np.ascontiguousarray(draws["btc_factor_daily"][:, : int(day.max()) + 1])
    if fac.shape[1] < int(day.max()) + 1:
        raise ValueError(f"draws: btc_factor_daily has {fac.shape[1]} days, the table {int(day.max()) + 1}")
    order_ok = not ((others and (j_up > min(others) or j_dn > min(others))) or (j_up >= 0 and j_dn >= 0 and j_dn < j_up))
    cap = binding_caps(p.cap_mw, p.capacity_mw)
    if len(eps_o) > 1 or not order_ok or cap is not None:
        eps = np.broadcast_to(np.asarray(p.eps, float), (n, len(prods))).copy()  # (S, P)
        for j, key in ((j_up, "eps_up"), (j_dn, "eps_dn")):
            if j >= 0:
                eps[:, j] = draws[key]
        return _capped_totals(p, cap, pi, pi_k, rev, rev_k, lam, lam_k, day, day_k, fac * fee_adj[:, None], fee_adj, eps)
    # best known price among the other up products (earlier on ties; NaN never wins)
    if others:
        po = pi_k[:, others]
        filled = np.where(np.isnan(po), -np.inf, po)
        arg = np.argmax(filled, axis=1)
        j_oth_k = np.where(np.isfinite(filled[np.arange(len(arg)), arg]), np.asarray(others)[arg], -1).astype(np.int64)
    else:
        j_oth_k = np.full(len(h), -1, np.int64)
    out = np.empty(n)
    _KERNEL(pi, pi_k, np.ascontiguousarray(rev), np.ascontiguousarray(rev_k), lam, lam_k, p.capacity_mw.astype(float),
            day, day_k, fac, fee_adj, np.asarray(draws["eps_up"], float), np.asarray(draws["eps_dn"], float),
            j_up, j_dn, j_oth_k, float(eps_o.pop()) if eps_o else 0.0, out)
    return out + float(p.block_usd.sum())


def _capped_totals(p, cap, pi, pi_k, rev, rev_k, lam, lam_k, day, day_k, fac_adj, fee_adj, eps, chunk: int = 16):
    """:func:`ensemble_batch` by the exact hourly optimum with the caps ``cap`` (None: none can
    bind) and per-product rates: ρ of every hour, class and scenario (as the kernel: factor × fee
    adjustment × revenue − energy), decided on the known inputs and settled on the realised ones,
    ``chunk`` scenarios at a time."""
    from gridminer.products import decide_and_settle

    n = fac_adj.shape[0]
    out = np.empty(n)
    for s0 in range(0, n, chunk):
        sl = slice(s0, min(n, s0 + chunk))
        known = np.where(day_k[None, :] >= 0, fac_adj[sl][:, np.maximum(day_k, 0)], fee_adj[sl, None])  # (s, H)
        rho = fac_adj[sl][:, day].T[:, :, None] * rev[:, None, :] - lam[:, None, None]  # (H, s, K)
        rho_k = known.T[:, :, None] * rev_k[:, None, :] - lam_k[:, None, None]
        e = eps[sl][None]  # (1, s, P)
        st = decide_and_settle((pi_k, rho_k, e), (pi, rho, e), p.capacity_mw.astype(float), cap,
                               products=list(p.products))
        out[sl] = st.total_usd[0]
    return out + float(p.block_usd.sum())
