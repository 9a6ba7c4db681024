"""Scenario ensembles: the case-study sweeps split into tasks, and the hook for the site ensemble.

Case-study sweeps
-----------------
:func:`gridminer.casestudy.sweeps.sweep` evaluates the paper's month-hour rule on a grid BTC
price x energy per BTC x electricity price in one process. :func:`sweep_tasks` splits the
grid into blocks (``chunk`` values of each axis per task); each task runs ``sweep`` on its
block (the numba kernel, one thread per worker process) and returns one row per scenario.
:func:`assemble_sweep` puts the rows back into the arrays of a
:class:`~gridminer.casestudy.sweeps.SweepResult`; a test checks they equal one ``sweep`` call
on the whole grid. A ``None`` axis value means "the historical hourly series" (NaN in
``sweep``; task parameters must be finite JSON numbers).

Site ensembles
--------------
:func:`site_ensemble_tasks` makes one task per scenario of a site backtest
(:mod:`gridminer.site.ensemble`): a seeded BTC price path (daily factors, a driftless
geometric random walk; the offer sees the factor of operating day d − 2), a fee share and Reg-Up /
Reg-Down deployment rates, each drawn from the scenario's own stream
(:func:`gridminer.site.ensemble.scenario_draw`), so a scenario's numbers do not depend on which
worker runs it or on the other scenarios. :func:`run_site_scenario` settles the site's
strategy on the drawn inputs with the ordinary engine (per-product caps, every product's own
deployment rate, price impact off); :func:`site_quantiles` summarises the rows. The batch
route :func:`gridminer.site.ensemble.ensemble_batch` gives the same totals and is faster on one
machine; the tasks are for ensembles that need many workers, a cluster or resuming.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gridminer.studies.runner import Task, one_thread_per_worker

__all__ = [
    "SITE_STUDY",
    "SWEEP_STUDY",
    "SiteEnsembleContext",
    "SweepContext",
    "assemble_sweep",
    "run_site_scenario",
    "run_sweep_block",
    "site_ensemble_tasks",
    "site_quantiles",
    "sweep_tasks",
]

SWEEP_STUDY = "casestudy_sweep"
SITE_STUDY = "site_ensemble"


class SweepContext:
    """Inputs shared by every sweep block: the hourly case-study table and its deployment rates."""

    def __init__(self, hourly: pd.DataFrame, deployment, *, energy_axis: str = "mwh_per_btc",
                 difficulty: float | None = None, convention: str = "exact"):
        self.hourly, self.deployment = hourly, deployment
        self.energy_axis, self.difficulty, self.convention = energy_axis, difficulty, convention


def _axis(name, values):
    out = []
    for v in np.atleast_1d(np.asarray(values, dtype=float)).ravel():
        out.append(None if np.isnan(v) else float(v))
    if not out:
        raise ValueError(f"{name}: at least one value is required")
    return out


def _blocks(values, n):
    return [values[i:i + n] for i in range(0, len(values), n)]


def sweep_tasks(btc_usd, mwh_per_btc, electricity_usd_per_mwh, *, chunk: int = 8, data_id: str = "") -> list[Task]:
    """Blocks of at most ``chunk`` values per axis (NaN = historical series).

    ``data_id`` identifies the input table (e.g. the store span and settings): part of every
    task's parameters, so blocks computed on other data are never taken as done."""
    if int(chunk) < 1:
        raise ValueError(f"--chunk: expected a positive integer, got {chunk}")
    b = _axis("btc_usd", btc_usd)
    e = _axis("mwh_per_btc", mwh_per_btc)
    lam = _axis("electricity_usd_per_mwh", electricity_usd_per_mwh)
    if any(v is None or v <= 0 for v in e):
        raise ValueError("mwh_per_btc: expected positive values (no historical series for this axis)")
    tasks = []
    for bb in _blocks(b, int(chunk)):
        for ee in _blocks(e, int(chunk)):
            for ll in _blocks(lam, int(chunk)):
                tasks.append(Task(run_sweep_block, {"btc_usd": bb, "mwh_per_btc": ee,
                                                    "electricity_usd_per_mwh": ll, "data": data_id}))
    return tasks


def run_sweep_block(params: dict, ctx: SweepContext) -> pd.DataFrame:
    """One block: :func:`gridminer.casestudy.sweeps.sweep` on the block, one row per scenario."""
    from gridminer.casestudy.sweeps import sweep

    one_thread_per_worker()
    nan = lambda xs: [np.nan if v is None else v for v in xs]
    b, e, lam = nan(params["btc_usd"]), nan(params["mwh_per_btc"]), nan(params["electricity_usd_per_mwh"])
    r = sweep(ctx.hourly, ctx.deployment, b, e, lam, energy_axis=ctx.energy_axis, difficulty=ctx.difficulty,
              convention=ctx.convention)
    bi, ei, li = np.meshgrid(np.arange(len(b)), np.arange(len(e)), np.arange(len(lam)), indexing="ij")
    bi, ei, li = bi.ravel(), ei.ravel(), li.ravel()
    return pd.DataFrame({
        "btc_usd": np.asarray(b, float)[bi], "mwh_per_btc": np.asarray(e, float)[ei],
        "electricity_usd_per_mwh": np.asarray(lam, float)[li],
        "avg_profit_usd_per_mw_h": r.avg_profit_usd_per_mw_h.ravel(),
        "share_regup": r.share_regup.ravel(), "share_regdn": r.share_regdn.ravel(),
        "share_neither": r.share_neither.ravel(), "hours": r.hours})


def assemble_sweep(rows: pd.DataFrame, btc_usd, mwh_per_btc, electricity_usd_per_mwh, *, capacity_mw: float = 1.0,
                   energy_axis: str = "mwh_per_btc"):
    """The :class:`~gridminer.casestudy.sweeps.SweepResult` of the whole grid from the block rows.

    Raises
    ------
    ValueError
        A scenario of the grid has no row (the study is incomplete).
    """
    from gridminer.casestudy.sweeps import SweepResult

    b = np.asarray(np.atleast_1d(btc_usd), float)
    e = np.asarray(np.atleast_1d(mwh_per_btc), float)
    lam = np.asarray(np.atleast_1d(electricity_usd_per_mwh), float)
    key = lambda x: np.where(np.isnan(x), -1.0, x)
    idx = pd.MultiIndex.from_arrays([key(rows["btc_usd"].to_numpy(float)), key(rows["mwh_per_btc"].to_numpy(float)),
                                     key(rows["electricity_usd_per_mwh"].to_numpy(float))])
    table = rows.set_axis(idx)
    table = table[~table.index.duplicated()]
    bb, ee, ll = (x.ravel() for x in np.meshgrid(key(b), key(e), key(lam), indexing="ij"))
    want = pd.MultiIndex.from_arrays([bb, ee, ll])
    missing = ~want.isin(table.index)
    if missing.any():
        raise ValueError(f"sweep ensemble: {int(missing.sum())} of {len(want)} scenarios have no result yet "
                         "(run the study again to compute them)")
    t = table.loc[want]
    shape = (b.size, e.size, lam.size)
    arr = lambda c: t[c].to_numpy(float).reshape(shape)
    return SweepResult(b, e, lam, arr("avg_profit_usd_per_mw_h"), arr("share_regup"), arr("share_regdn"),
                       arr("share_neither"), int(t["hours"].iloc[0]), float(capacity_mw), energy_axis)


class SiteEnsembleContext:
    """Inputs shared by every scenario of a site ensemble: the site, its hourly table, the strategy."""

    def __init__(self, cfg, hourly: pd.DataFrame, strategy: str = "month_hour_out_of_sample"):
        from gridminer.site.ensemble import table_days

        self.cfg, self.hourly, self.strategy = cfg, hourly, strategy
        self.n_days = int(table_days(hourly).max()) + 1


def _range(name: str, value, low: float, high: float) -> list[float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected two numbers (low, high), got {value!r}") from exc
    if not (low <= a <= b <= high):
        raise ValueError(f"{name}: expected {low:g} <= low <= high <= {high:g}, got {a:g}, {b:g}")
    return [a, b]


def site_ensemble_tasks(n: int, *, seed: int = 2023, data_id: str = "", btc_vol_per_day: float = 0.035,
                        fee_share=(0.0, 0.1), deployment_up=(-0.3, -0.05), deployment_dn=(0.1, 0.4)) -> list[Task]:
    """One task per scenario 0 … n − 1 (see the module docstring).

    Parameters
    ----------
    n : int
        Scenarios (≥ 1).
    seed : int
        Ensemble seed.
    data_id : str
        Identifies the site and its hourly table (part of every task's parameters, so results
        computed for another site or period are never taken as done).
    btc_vol_per_day : float
        Daily volatility of the log BTC factor [-], ≥ 0.
    fee_share : (low, high)
        Uniform range of the fee share of the block reward [-], within [0, 1).
    deployment_up, deployment_dn : (low, high)
        Uniform ranges of the Reg-Up ε [-] (within [−1, 0]) and Reg-Down ε [-] (within [0, 1]).
    """
    if int(n) < 1:
        raise ValueError(f"--scenarios: expected a positive integer, got {n}")
    if not (float(btc_vol_per_day) >= 0):
        raise ValueError(f"--btc-vol-per-day: expected >= 0, got {btc_vol_per_day}")
    fs = _range("--fee-share", fee_share, 0.0, 0.99)
    up = _range("--deployment-up", deployment_up, -1.0, 0.0)
    dn = _range("--deployment-dn", deployment_dn, 0.0, 1.0)
    return [Task(run_site_scenario, {"scenario": i, "seed": int(seed), "btc_vol_per_day": float(btc_vol_per_day),
                                     "fee_share_range": fs, "deployment_up_range": up, "deployment_dn_range": dn,
                                     "data": data_id}) for i in range(int(n))]


def run_site_scenario(params: dict, ctx: SiteEnsembleContext) -> dict:
    """One scenario: its draw, then :func:`gridminer.site.ensemble.run_scenario` [$]."""
    from gridminer.site.ensemble import run_scenario, scenario_draw, scenario_params

    one_thread_per_worker()
    d = scenario_draw(params["scenario"], ctx.n_days, seed=params["seed"], btc_vol_per_day=params["btc_vol_per_day"],
                      fee_share=params["fee_share_range"], deployment_up=params["deployment_up_range"],
                      deployment_dn=params["deployment_dn_range"])
    row = run_scenario(ctx.cfg, ctx.hourly, scenario_params(ctx.hourly, d), ctx.strategy)
    row.pop("deployment", None)
    f = d["btc_factor_daily"]
    return {**row, "strategy": ctx.strategy, "eps_up": d["eps_up"], "eps_dn": d["eps_dn"],
            "btc_factor_mean": float(f.mean()), "btc_factor_final": float(f[-1])}


def site_quantiles(rows: pd.DataFrame) -> pd.DataFrame:
    """Per P&L column [$] (``total_usd``, ``participation_usd``, ``mining_usd``, ``<PRODUCT>_usd``):
    scenarios, mean, 5 / 50 / 95 % quantiles and the share of scenarios below zero."""
    cols = [c for c in rows.columns if c.endswith("_usd")]
    out = []
    for c in cols:
        v = rows[c].to_numpy(float)
        v = v[np.isfinite(v)]
        if not v.size:
            continue
        q05, q50, q95 = np.quantile(v, [0.05, 0.5, 0.95])
        out.append({"metric": c, "scenarios": int(v.size), "mean": float(v.mean()), "q05": float(q05),
                    "q50": float(q50), "q95": float(q95), "share_below_zero": float((v < 0).mean())})
    return pd.DataFrame(out)
