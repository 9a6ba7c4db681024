"""Site backtest ensemble: 2019-2026 hourly x 5 products x 10 machine classes x 1,000 scenarios.

Run:  python benchmarks/bench_site.py [--quick] [--store DIR]

Scenarios (seeded): daily BTC price factor paths (geometric random walk), fee share, Reg-Up /
Reg-Down deployment rates. Both routes of ``gridminer.site.ensemble.ensemble_batch`` are
timed: the numba kernel (no product cap can bind; 1,000 scenarios) and the exact capped route
(the same site with RRS / ECRS / Non-Spin capped at 3 / 4 / 5 MW; a tenth of the scenarios),
each against the per-scenario engine (``gridminer.site.ensemble.run_scenario``) measured on 3
of its scenarios in the same run; batch and engine must agree on those (checked, printed,
exit code 1 otherwise). Wall and CPU time (all threads of the
process) are both printed: on a shared machine the wall time mostly measures the other load. Without ``--store`` the market is a
seeded SYNTHETIC table of the real shape (68,519 hours); with it, the real store.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd
from _util import print_table


def _site(n_classes: int):
    from gridminer.site.schema import SiteConfig

    effs = np.linspace(13.5, 34.0, n_classes)
    return SiteConfig.model_validate({
        "name": "bench", "pue": 1.05, "machines": [{"efficiency_j_per_th": float(e), "mw": 1.0 + i} for i, e in enumerate(effs)],
        "contract": {"kind": "flat", "flat_usd_per_mwh": 50.0}, "mining": {"fee_share": 0.02, "pool_fee": 0.02},
        "response": {"agc_4s_following": True, "frequency_relay": True, "ramp_mw_per_s": 5.0, "min_response_time_s": 0.2},
        "products": {"allowed": ["REGUP", "REGDN", "RRS", "ECRS", "NSPIN"]}})


def _synthetic(cfg):
    from gridminer.site import inputs

    idx = inputs.calendar_hours("2018-11-28", "2026-10-26")
    rng = np.random.default_rng(7)
    h = pd.DataFrame(index=idx).join(inputs.local_keys(idx))
    days = h["local_date"].to_numpy("datetime64[D]")
    hrs = h["hour"].to_numpy(np.int64)
    for p, m in zip(["REGUP", "REGDN", "RRS", "ECRS", "NSPIN"], [12, 7, 10, 15, 8]):
        v = rng.lognormal(np.log(m), 1.0, len(idx))
        if p == "ECRS":
            v[idx < pd.Timestamp("2023-06-10 05:00", tz="UTC")] = np.nan
        h[f"{p.lower()}_usd_per_mw"] = v
        h[f"{p.lower()}_known_usd_per_mw"] = inputs.same_hour_trailing_mean(days, hrs, v, window_days=28, min_days=7, lag_days=1)
    t = np.arange(len(idx)) / 8760.0
    h["btc_usd"] = 8000 * np.exp(0.35 * t) * np.exp(0.3 * np.sin(t * 3))
    h["btc_known_usd"] = np.r_[np.full(48, np.nan), h["btc_usd"].to_numpy()[:-48]]
    h["difficulty"] = 6e12 * np.exp(0.45 * t)
    h["difficulty_known"] = np.r_[np.full(48, np.nan), h["difficulty"].to_numpy()[:-48]]
    from gridminer import mining

    h["subsidy_btc"] = np.asarray(mining.block_subsidy_btc(idx), float)
    h["fee_share"] = h["fee_share_known"] = 0.02
    h["lam_usd_per_mwh"] = h["lam_known_usd_per_mwh"] = 50.0
    h["market_usd_per_mwh"] = np.nan
    return h[h["local_date"] >= pd.Timestamp("2019-01-01")]


def _measure(cfg, hourly, n_scen: int, n_days: int, label: str, market: str) -> tuple[dict, float]:
    """Time ensemble_batch on ``n_scen`` scenarios and the per-scenario engine on 3 of them."""
    from gridminer.site.backtest import prepare
    from gridminer.site.ensemble import draw_scenarios, ensemble_batch, run_scenario, scenario_params

    prep = prepare(cfg, hourly)
    draws = draw_scenarios(n_scen, n_days, seed=2023)
    ensemble_batch(prep, {k: (v[:2] if isinstance(v, np.ndarray) else v) for k, v in draws.items()})  # compile
    t0, c0 = time.perf_counter(), time.process_time()
    totals = ensemble_batch(prep, draws)
    t_batch, cpu_batch = time.perf_counter() - t0, time.process_time() - c0
    # baseline: the per-scenario engine on a few scenarios, same draws, through the same
    # draw -> parameters rule as the CLI (scenario_params)
    n_base = 3
    t0, c0 = time.perf_counter(), time.process_time()
    diffs = []
    for s in range(n_base):
        one = {"btc_factor_daily": draws["btc_factor_daily"][s], **{k: float(draws[k][s]) for k in ("fee_share", "eps_up", "eps_dn")}}
        r = run_scenario(cfg, hourly, scenario_params(hourly, one))
        diffs.append(abs(r["total_usd"] - totals[s]) / max(abs(r["total_usd"]), 1.0))  # NaN stays NaN
    t_base = (time.perf_counter() - t0) / n_base
    cpu_base = (time.process_time() - c0) / n_base
    return ({"site": label, "hours": len(hourly), "classes": len(cfg.machines), "products": 5, "scenarios": n_scen,
             "market": market, "batch_wall_s": t_batch, "batch_cpu_s": cpu_batch, "engine_wall_s_per_scenario": t_base,
             "engine_cpu_s_per_scenario": cpu_base, "speed-up_wall": t_base * n_scen / t_batch,
             "speed-up_cpu": cpu_base * n_scen / cpu_batch, "max_rel_diff": float(np.max(diffs))}, float(np.max(diffs)))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="100 scenarios (10 with caps)")
    ap.add_argument("--store", default=None, help="real store instead of the SYNTHETIC market")
    args = ap.parse_args()
    n_classes, n_scen = 10, 100 if args.quick else 1000
    cfg = _site(n_classes)
    if args.store:
        from gridminer.site import study_table

        hourly, _ = study_table(cfg, "2019-01-01", "2027-01-01", store=args.store)
        market = "real store"
    else:
        hourly = _synthetic(cfg)
        market = "SYNTHETIC"
    n_days = int((hourly["local_date"].max() - hourly["local_date"].min()).days) + 1
    # the same site with RRS / ECRS / Non-Spin capped at 3 / 4 / 5 MW of its 57.75 MW: the exact capped route
    capped = cfg.model_copy(update={"products": cfg.products.model_copy(update={"max_mw": {"RRS": 3.0, "ECRS": 4.0, "NSPIN": 5.0}})})
    rows, errs = [], []
    for site, label, n in ((cfg, "no product cap (kernel)", n_scen), (capped, "RRS/ECRS/NSPIN capped 3/4/5 MW (exact)", n_scen // 10)):
        row, err = _measure(site, hourly, n, n_days, label, market)
        rows.append(row)
        errs.append(err)
    print_table(rows, "site ensemble: batch vs per-scenario engine (same run)")
    ok = all(e <= 1e-9 for e in errs)  # a NaN difference fails
    print("batch = engine on the checked scenarios (1e-9 relative):", "yes" if ok else "NO")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
