"""Benchmark of the case study: scenario sweep, its decision step, backtest and ``gridminer reproduce``.

Run:  python benchmarks/bench_casestudy.py [--quick] [--data DIR] [--demo] [--no-reproduce]

Rows (each with its same-run baseline and the ratio):

1. sweep, all hours with Reg-Up/Reg-Down prices × N scenarios (BTC × MWh/BTC × λ; default
   100 × 10 × 10 = 10,000), compiled kernel -- baseline: the same sweep in chunked numpy
   with ``participation.worth_up/worth_dn`` (the reference implementation);
2. decision step of that sweep (Eq. optimal_c for every cell × scenario with
   ``participation.decide``) -- baseline: one HiGHS LP per decision
   (``gridminer.reference.participation_lp``), timed on a sample and scaled per decision;
3. backtest of all six strategies on 2019–2022 -- reported (no baseline: nothing else
   computes it), plus the naive hour-by-hour loop of the tests on one month for a ratio;
4. ``gridminer reproduce --data DIR`` end to end in a subprocess with a fresh store.

Data: ``--data DIR`` (default ``../shared/data``) imported into a temporary store (not
timed); ``--demo`` uses the synthetic market instead.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def _best(fn, repeat):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _hourly(args, store):
    from gridminer.casestudy.market import assemble_hourly
    from gridminer.casestudy.reproduce import ReproduceConfig, load_inputs

    cfg = ReproduceConfig(demo=args.demo, store=str(store), fetch=False, data_dir=None if args.demo else str(args.data))
    frames, _ = load_inputs(cfg)
    return assemble_hourly(frames["ercot_as_prices"], btc_price=frames.get("btc_price"),
                           btc_difficulty=frames.get("btc_difficulty"), dam_spp=frames.get("ercot_dam_spp"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1,000 scenarios, one repeat, no reproduce run")
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--demo", action="store_true")
    ap.add_argument("--no-reproduce", action="store_true")
    args = ap.parse_args(argv)
    if not args.demo and not (args.data / "PROVENANCE.md").exists() and not args.data.exists():
        print(f"no data at {args.data}; using --demo")
        args.demo = True

    from gridminer import participation
    from gridminer.casestudy.deployment import deployment_rates
    from gridminer.casestudy.market import select_period
    from gridminer.casestudy.strategies import backtest
    from gridminer.casestudy.sweeps import (
        cell_worth_sums,
        decide_and_settle,
        sweep,
    )
    from gridminer.casestudy.worth import Economics
    from gridminer.reference import participation_lp

    repeat = 1 if args.quick else 3
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        hourly = _hourly(args, Path(tmp) / "store")
        t_import = time.perf_counter() - t0
        hourly = hourly[hourly["btc_price_usd"].notna()]
        dep = deployment_rates(hourly)
        nb, ne, nl = (10, 10, 10) if args.quick else (100, 10, 10)
        b = np.linspace(20000, 100000, nb)
        e = np.linspace(100, 250, ne)
        lam = np.linspace(20, 110, nl)
        n_s = nb * ne * nl
        H = len(hourly)
        print(f"data: {H:,} hours ({hourly.index[0].date()} .. {hourly.index[-1].date()}), "
              f"{'SYNTHETIC demo' if args.demo else args.data}; load/import {t_import:.1f} s (not timed below)")
        sweep(hourly.iloc[:500], dep.subset(np.arange(H) < 500), b[:2], e[:2], lam[:2])  # JIT warm-up (cached)

        t_fast, res = _best(lambda: sweep(hourly, dep, b, e, lam), repeat)
        t_np, res_np = _best(lambda: sweep(hourly, dep, b, e, lam, engine="numpy"), 1)
        err = float(np.max(np.abs(res.avg_profit_usd_per_mw_h - res_np.avg_profit_usd_per_mw_h)))
        rows.append((f"sweep {H:,} h x {n_s:,} scenarios", "numba kernel", t_fast, "numpy reference", t_np,
                     f"max |diff| {err:.1e} $/MW-h"))

        su, sd, cells = cell_worth_sums(hourly, dep, b, e, lam)
        n_h = cells["n_hours"].to_numpy()
        n_dec = su.size
        t_dec, _ = _best(lambda: decide_and_settle(su, sd, n_h, 1.0), repeat)
        ew_up = (su / n_h[:, None]).ravel()
        ew_dn = (sd / n_h[:, None]).ravel()
        rng = np.random.default_rng(0)
        sample = rng.choice(n_dec, size=300 if args.quick else 2000, replace=False)
        t0 = time.perf_counter()
        lp = [participation_lp(float(ew_up[i]), float(ew_dn[i]), 1.0) for i in sample]
        t_lp_each = (time.perf_counter() - t0) / sample.size
        _, cu, cd, _ = participation.decide(ew_up[sample], ew_dn[sample], 1.0)
        agree = np.mean([abs(cu[k] - lp[k][0]) < 1e-7 and abs(cd[k] - lp[k][1]) < 1e-7 for k in range(sample.size)])
        rows.append((f"decision step, {n_dec:,} cell-scenarios", "participation.decide", t_dec,
                     f"HiGHS LP x {n_dec:,} (from {sample.size})", t_lp_each * n_dec, f"LP agrees on {agree:.1%}"))

        bt_h = select_period(hourly, "2019-01-01", "2023-01-01")
        bt_dep = deployment_rates(bt_h)
        t_bt, _ = _best(lambda: backtest(bt_h, Economics(), bt_dep, capacity_mw=10.0), repeat)
        sys.path.insert(0, str(REPO / "tests"))
        from test_casestudy_real import (
            _naive_backtest,  # the tests' hour-by-hour reference
        )

        month = select_period(hourly, "2022-06-01", "2022-07-01")
        m_dep = deployment_rates(month, "paper_2022_flat")
        t_bm, _ = _best(lambda: backtest(month, Economics(), m_dep, capacity_mw=3.0), repeat)
        t0 = time.perf_counter()
        _naive_backtest(month)
        t_naive = time.perf_counter() - t0
        rows.append((f"backtest 6 strategies, {len(month):,} h (Jun 2022)", "vectorised", t_bm, "naive Python loop", t_naive, ""))
        rows.append((f"backtest 6 strategies, {len(bt_h):,} h (2019-2022)", "vectorised", t_bt, "-", float("nan"), ""))

    if not args.quick and not args.no_reproduce and not args.demo:
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-c", "from gridminer.cli import main; main()", "reproduce", "--data", str(args.data), "--store", f"{tmp}/store",
                   "--out", f"{tmp}/out", "--quiet"]
            env = dict(os.environ)
            def once():
                t0 = time.perf_counter()
                p = subprocess.run(cmd, env=env, capture_output=True, text=True)
                if p.returncode:
                    raise SystemExit(f"gridminer reproduce failed ({p.returncode}):\n{p.stderr[-3000:]}")
                return time.perf_counter() - t0

            t_cold = once()
            t_warm = once()
        rows.append(("gridminer reproduce --data (fresh store)", "end to end", t_cold, "goal", 60.0, "incl. import"))
        rows.append(("gridminer reproduce --data (store filled)", "end to end", t_warm, "goal", 60.0, "files unchanged"))

    w = max(len(r[0]) for r in rows)
    print(f"\n{'case':<{w}}  {'ours':<22} {'time [s]':>9}  {'baseline':<28} {'time [s]':>9}  {'ratio':>8}  note")
    for name, a, ta, bname, tb, note in rows:
        ratio = tb / ta if np.isfinite(tb) else float("nan")
        tb_s = f"{tb:9.3f}" if np.isfinite(tb) else f"{'-':>9}"
        r_s = f"{ratio:7.1f}x" if np.isfinite(ratio) else f"{'-':>8}"
        print(f"{name:<{w}}  {a:<22} {ta:9.3f}  {bname:<28} {tb_s}  {r_s}  {note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
