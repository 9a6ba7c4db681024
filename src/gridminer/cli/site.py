"""``gridminer site``: backtest a mining site, or write its offer for an operating day (gridminer.site)."""

from __future__ import annotations

from pathlib import Path

import typer

from gridminer.cli import _common as common
from gridminer.cli._common import console, print_json, user_errors, with_verbosity

app = typer.Typer(help="A mining site in ERCOT: backtest every strategy, or write tomorrow's offer.", no_args_is_help=True)


@app.command("backtest")
@with_verbosity
def backtest_cmd(
    site: Path = typer.Argument(..., help="site.toml (see docs/site.md; `gridminer examples DIR` writes one)."),
    start: str = typer.Option(..., "--start", help="First operating day (Central time), YYYY-MM-DD."),
    end: str = typer.Option(..., "--end", help="End operating day, exclusive."),
    strategy: list[str] = typer.Option(None, "--strategy", help="Strategies (repeatable; default all)."),
    out: Path = typer.Option(None, "--out", help="Output folder: tables/, figures/, report.html, results.json, site.toml."),
    as_json: bool = typer.Option(False, "--json", help="Print results as JSON on stdout."),
    price_impact: str = typer.Option(None, "--price-impact", help="none | elasticity[:K]: the site's offer moves its price."),
    store: Path = typer.Option(None, "--store", help="Store folder (default: $GRIDMINER_STORE or the user cache)."),
) -> None:
    """Settle every strategy hour by hour on realised prices; P&L per year, product and machine class."""
    from gridminer.site import load_site, run_backtest

    with user_errors():
        cfg = load_site(site)
        res = run_backtest(cfg, start, end, out, strategies=strategy or None, store=store, price_impact=price_impact)
    res.pop("_backtest", None)
    if as_json:
        print_json(res)
        return
    _print_backtest(res)


def _print_backtest(res: dict) -> None:
    import pandas as pd
    from rich.table import Table

    span = res["span"]
    console.print(f"[bold]{res['site']}[/]: operating days {span['used'][0]} .. {span['used'][1]} (Central time), "
                  f"{span['hours']} hours", highlight=False)
    py = pd.DataFrame(res["per_year"])
    t = Table(title="Net P&L per year [$] (mining + participation + block)")
    t.add_column("strategy")
    years = sorted(py["year"].unique())
    for y in years:
        t.add_column(str(y), justify="right")
    t.add_column("total", justify="right")
    for s, g in py.groupby("strategy", sort=False):
        vals = g.set_index("year")["total_usd"]
        t.add_row(s, *[f"{vals.get(y, float('nan')):,.0f}" for y in years], f"{vals.sum():,.0f}")
    console.print(t)
    for n in res["notes"]:
        console.print(f"[yellow]note[/] {n}", highlight=False)
    for a in res["assumptions"]:
        console.print(f"[dim]assumption[/] {a}", highlight=False)
    for w in res.get("written", [])[-1:]:
        console.print(f"wrote {Path(w).parent}/", highlight=False)


@app.command("offer")
@with_verbosity
def offer_cmd(
    site: Path = typer.Argument(..., help="site.toml"),
    date: str = typer.Option(..., "--date", help="Operating day D (Central time), YYYY-MM-DD."),
    as_json: bool = typer.Option(False, "--json", help="Print the offer as JSON on stdout."),
    out: Path = typer.Option(None, "--out", help="Write the offer table (.csv or .json)."),
    store: Path = typer.Option(None, "--store", help="Store folder."),
) -> None:
    """Hourly MW per product and class for day D, from information at 10:00 CT on D-1 only."""
    import warnings

    from gridminer.site import load_site
    from gridminer.site.offer import offer

    with user_errors():
        cfg = load_site(site)
        if out is not None and out.suffix not in (".csv", ".json"):
            raise ValueError(f"--out: expected a .csv or .json file, got {out}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table, info = offer(cfg, date, store=store)
    for w in info["warnings"]:
        console.print(f"[yellow]warning[/] {w}", highlight=False)
    if out is not None:
        from gridminer.data import outputs

        if out.suffix == ".csv":
            outputs.write_csv(out, table)
        else:
            outputs.write_json(out, outputs.json_ready({**info, "hours": table.to_dict(orient="records")}))
    if as_json:
        print_json({**info, "hours": table.to_dict(orient="records")})
        return
    from rich.table import Table

    t = Table(title=f"Offer for operating day {info['date']} [MW] (decided {info['offer_time_central']})")
    cols = ["interval_start_central"] + [c for c in table.columns if c.startswith("total|")] + ["expected_worth_usd"]
    for c in cols:
        t.add_column(c.replace("total|", ""), justify="right")
    for _, r in table.iterrows():
        t.add_row(r["interval_start_central"], *[f"{r[c]:,.2f}" for c in cols[1:]])
    console.print(t)


@app.command("ensemble")
@with_verbosity
def ensemble_cmd(
    site: Path = typer.Argument(..., help="site.toml"),
    start: str = typer.Option(..., "--start", help="First operating day (Central time), YYYY-MM-DD."),
    end: str = typer.Option(..., "--end", help="End operating day, exclusive."),
    out: Path = typer.Option(..., "--out", help="Study directory (results, manifest, site_ensemble.csv, quantiles.csv)."),
    scenarios: int = typer.Option(100, "--scenarios", help="Number of seeded scenarios."),
    seed: int = typer.Option(2023, "--seed", help="Ensemble seed (scenario i draws from default_rng([seed, i]))."),
    strategy: str = typer.Option("month_hour_out_of_sample", "--strategy", help="Strategy settled in every scenario."),
    btc_vol_per_day: float = typer.Option(0.035, "--btc-vol-per-day", help="Daily volatility of the log BTC price factor [-]."),
    fee_share: str = typer.Option("0,0.1", "--fee-share", help="Uniform range of the fee share [-]: low,high."),
    deployment_up: str = typer.Option("-0.3,-0.05", "--deployment-up", help="Uniform range of the Reg-Up deployment rate [-]."),
    deployment_dn: str = typer.Option("0.1,0.4", "--deployment-dn", help="Uniform range of the Reg-Down deployment rate [-]."),
    store: Path = typer.Option(None, "--store", help="Store folder."),
    scheduler: str = common.SCHEDULER,
    workers: int = common.WORKERS,
    chunk_size: int = common.CHUNK_SIZE,
    quiet: bool = common.NO_PROGRESS,
    as_json: bool = typer.Option(False, "--json", help="Print the quantile table as JSON on stdout."),
) -> None:
    """Scenario ensemble of the site backtest (BTC price paths, fee share, deployment draws), one task per scenario."""
    import hashlib

    import pandas as pd

    from gridminer.data.outputs import json_ready, write_csv
    from gridminer.site import load_site
    from gridminer.site.engine import STRATEGIES
    from gridminer.site.run import assumptions, study_table
    from gridminer.studies import ensembles as E
    from gridminer.studies.figures import plot_site_ensemble
    from gridminer.studies.runner import canonical_json, run_study

    q = None
    with user_errors():
        common.check_out_dir(out)
        cfg = load_site(site)
        if strategy not in STRATEGIES:
            raise ValueError(f"--strategy: expected one of {', '.join(STRATEGIES)}, got {strategy!r}")
        draw = {"btc_vol_per_day": btc_vol_per_day, "fee_share": common.parse_floats("--fee-share", fee_share),
                "deployment_up": common.parse_floats("--deployment-up", deployment_up),
                "deployment_dn": common.parse_floats("--deployment-dn", deployment_dn)}
        E.site_ensemble_tasks(scenarios, seed=seed, **draw)  # bad ranges are refused before the data is read
        hourly, span = study_table(cfg, start, end, store=store)
        site_id = hashlib.sha256(canonical_json(cfg.model_dump(mode="json")).encode()).hexdigest()[:12]
        # the table's content is part of every task's key: revised or other data is never taken as done
        table_id = hashlib.sha256(pd.util.hash_pandas_object(hourly, index=True).to_numpy().tobytes()).hexdigest()[:12]
        data_id = f"{cfg.name}:{site_id}:{span['used'][0]}..{span['used'][1]}:{len(hourly)}h:{table_id}:{strategy}"
        tasks = E.site_ensemble_tasks(scenarios, seed=seed, data_id=data_id, **draw)
        notes = list(span["notes"]) + [
            f"scenarios: BTC price x a seeded daily factor path (driftless geometric random walk, {btc_vol_per_day:g}/day; "
            "the offer sees the factor of operating day d-2), fee share and Reg-Up / Reg-Down deployment rates drawn uniformly; "
            "RRS, ECRS and Non-Spin keep the site's deployment rates; price-taker"]
        conf = json_ready({"site": cfg.model_dump(mode="json"), "span": span, "strategy": strategy, "scenarios": scenarios,
                           "seed": seed, "data": data_id, "assumptions": assumptions(cfg), "notes": notes})
        report = run_study(tasks, out, study=E.SITE_STUDY, config=conf, context=E.SiteEnsembleContext(cfg, hourly, strategy),
                           **common.study_run_kwargs(scheduler, workers, chunk_size, quiet))
        rows = report.read()
        if len(rows):
            rows = rows.drop(columns=["task_key"]).sort_values("scenario").reset_index(drop=True)
            q = E.site_quantiles(rows)
            write_csv(out / "site_ensemble.csv", rows)
            write_csv(out / "quantiles.csv", q)
            plot_site_ensemble(rows, out / "site_ensemble.png", notes=[
                f"{cfg.name}; operating days {span['used'][0]} .. {span['used'][1]} (Central time); strategy {strategy}; "
                f"seed {seed}", *notes,
                "the site as described (a scenario overrides the BTC price path, fee share and Reg deployment): "
                + "; ".join(assumptions(cfg))],
                title=f"{cfg.name}: P&L over {len(rows)} seeded scenarios ({span['used'][0]} .. {span['used'][1]})")
            if not as_json:
                _print_quantiles(cfg.name, span, q, notes, assumptions(cfg))
            console.print(f"wrote {out}/site_ensemble.csv, quantiles.csv, site_ensemble.png ({len(rows)} scenarios)",
                          highlight=False)
    common.finish_study([report], as_json, {"span": span, "notes": notes, "assumptions": assumptions(cfg),
                                     "quantiles": [] if q is None else json_ready(q.to_dict(orient="records"))})


def _print_quantiles(name, span, q, notes, base) -> None:
    from rich.table import Table

    t = Table(title=f"{name}: P&L over scenarios [$], operating days {span['used'][0]} .. {span['used'][1]} (Central time)")
    for c in ("metric", "scenarios", "mean", "5 %", "median", "95 %", "share < 0"):
        t.add_column(c, justify="right")
    for r in q.itertuples(index=False):
        t.add_row(r.metric, str(r.scenarios), f"{r.mean:,.0f}", f"{r.q05:,.0f}", f"{r.q50:,.0f}", f"{r.q95:,.0f}",
                  f"{r.share_below_zero:.0%}")
    console.print(t)
    for n in notes:
        console.print(f"[yellow]note[/] {n}", highlight=False)
    for a in base:
        console.print(f"[dim]assumption (the site as described; a scenario overrides BTC, fee share, Reg deployment)[/] {a}",
                      highlight=False)
