"""``gridminer simulate contingencies | montecarlo | ensemble``: studies of many runs.

Every command writes a study directory (``--out``: Parquet parts, ``manifest.jsonl``,
``study.json`` with the resolved configuration) and its tables and figures; running the same
command again computes only what is missing. Where the tasks run: ``--scheduler`` /
``GRIDMINER_SCHEDULER`` (see :mod:`gridminer.studies.runner`). Exit code 0 when every task
finished, 1 when some failed or are missing, 2 on bad input.
"""

from __future__ import annotations

from pathlib import Path

import typer

from gridminer.cli._common import (
    CHUNK_SIZE,
    NO_PROGRESS,
    SCHEDULER,
    WORKERS,
    console,
    finish_study,
    parse_floats,
    study_run_kwargs,
    user_errors,
    with_verbosity,
)
from gridminer.data.outputs import json_ready


@with_verbosity
def contingencies(
    out: Path = typer.Option(..., "--out", help="Study directory (results, manifest, tables, figures)."),
    raw: Path = typer.Option(None, "--raw", help="PSS/E RAW case (default: ACTIVSg2000 under $GRIDMINER_SHARED_DATA/grid)."),
    dyr: Path = typer.Option(None, "--dyr", help="PSS/E DYR file of the case."),
    threshold_mw: float = typer.Option(100.0, "--threshold-mw", help="Screen every generator dispatching at least this [MW]."),
    beta: str = typer.Option("500,1000,2000,3000,5000", "--beta", help="AGC gains [MW/Hz per 4-s step], comma-separated."),
    fleet_mw: str = typer.Option("0,500,1000", "--fleet-mw", help="Miner fleet sizes [MW] (0 = existing regulation only)."),
    miner_switch_s: float = typer.Option(10.0, "--miner-switch-s", help="Seconds for the miners to switch fully off."),
    andes_worst: int = typer.Option(0, "--andes-worst", help="Rerun the K worst trips on the ANDES network backend (~24 s each)."),
    scheduler: str = SCHEDULER,
    workers: int = WORKERS,
    chunk_size: int = CHUNK_SIZE,
    quiet: bool = NO_PROGRESS,
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
) -> None:
    """Screen every generator trip of a network case, with and without a miner fleet (SFR; ANDES for the worst K)."""
    from gridminer.data.grid import read_network_case
    from gridminer.data.outputs import write_csv, write_json, write_parquet
    from gridminer.studies import contingency as C
    from gridminer.studies import figures as F

    with user_errors():
        if (raw is None) != (dyr is None):
            raise ValueError("--raw/--dyr: give both files or neither")
        if raw is None:
            from gridminer.dynamics.network import default_case_paths

            paths = default_case_paths()
            if paths is None:
                import os

                root = Path(os.environ.get("GRIDMINER_SHARED_DATA", "")) / "grid" / "ACTIVSg2000"
                raise ValueError(f"--raw/--dyr: not given and no ACTIVSg2000 case at {root} (set GRIDMINER_SHARED_DATA)")
            raw, dyr = paths
        if andes_worst < 0:
            raise ValueError(f"--andes-worst: expected K >= 0, got {andes_worst}")
        if andes_worst:
            from gridminer.dynamics.network import ANDES_MISSING, andes_available

            if not andes_available():
                raise ValueError(ANDES_MISSING)
        case, records = read_network_case(raw, dyr)
        reports, results, summary = C.run_screen(
            case, records, out, threshold_mw=threshold_mw, betas=parse_floats("--beta", beta),
            fleets=parse_floats("--fleet-mw", fleet_mw), andes_worst=andes_worst, miner_switch_s=miner_switch_s,
            raw_path=raw, dyr_path=dyr, **study_run_kwargs(scheduler, workers, chunk_size, quiet))
        table = results.drop(columns=["task_key"]).sort_values(
            ["backend", "kind", "loss_mw", "contingency", "beta_mw_per_hz", "fleet_mw"],
            ascending=[False, False, False, True, True, True])
        cols = [c for c in table.columns if not isinstance(table[c].iloc[0] if len(table) else None, list)]
        table = table[cols]
        write_parquet(out / "contingencies.parquet", table, index=False)
        write_csv(out / "contingencies.csv", table)
        cov = C.coverage_table(results)
        write_csv(out / "coverage.csv", cov)
        summary["assumptions"] = ("SFR model of the case without the tripped unit(s); D = 1 %/% and 0.036 Hz governor "
                                  "deadband assumed; existing regulation 1,000 MW at 1.5/1.15 MW/s; miners offer Reg-Up "
                                  f"only and switch off in {miner_switch_s:g} s; trip at t = 5 s of a 135-s run; "
                                  "'recovered' = inside the band no later than 120 s after the trip and to the end "
                                  "(>= 10 s); NaN recovery = did not recover")
        write_json(out / "summary.json", json_ready(summary), allow_nan=False)
        if len(results):
            F.plot_contingency_coverage(results, out / "contingency_coverage.png", beta=C.REFERENCE_BETA)
            F.plot_contingency_advantage(cov, out / "contingency_advantage.png")
        console.print(f"wrote {out}/contingencies.parquet|csv, coverage.csv, summary.json, contingency_*.png")
        if not as_json:
            _print_coverage(cov, summary)
    finish_study(reports, as_json, {"summary": json_ready(summary)})


def _print_coverage(cov, summary) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"Unit trips recovered within 120 s ({summary['trips_screened']} trips screened, SFR)")
    for c in ("backend", "fleet MW", "β MW/Hz", "±0.036 Hz", "±0.01 Hz", "diverged", "largest recovered MW",
              "worst nadir Hz"):
        t.add_column(c, justify="right")
    for r in cov.itertuples(index=False):
        big = "–" if r.largest_recovered_mw != r.largest_recovered_mw else f"{r.largest_recovered_mw:.0f}"
        t.add_row(r.backend, f"{r.fleet_mw:g}", f"{r.beta_mw_per_hz:g}", f"{r.recovered_0036}/{r.trips}",
                  f"{r.recovered_001}/{r.trips}", str(r.diverged), big, f"{r.worst_nadir_hz:.3f}")
    Console().print(t)


@with_verbosity
def montecarlo(
    out: Path = typer.Option(..., "--out", help="Study directory."),
    traces: int = typer.Option(200, "--traces", help="Number of seeded synthetic frequency traces."),
    hours: int = typer.Option(24, "--hours", help="Hours per trace (one-hour episodes)."),
    seed: int = typer.Option(0, "--seed", help="Study seed (trace i uses SeedSequence([seed, i]))."),
    fleet: list[str] = typer.Option(None, "--fleet", help="Built-in fleet (uniform_10, mixed_20) or facility CSV; repeatable. Default: both built-ins."),
    method: str = typer.Option("equitable,sparse", "--method", help="Allocation methods, comma-separated."),
    sigma_hz: float = typer.Option(0.015, "--sigma-hz", help="Stationary std of the synthetic frequency [Hz]."),
    tau_s: float = typer.Option(120.0, "--tau-s", help="Correlation time of the synthetic frequency [s]."),
    deadband_hz: float = typer.Option(0.0, "--deadband-hz", help="AGC deadband half-width [Hz] (0.036 = ERCOT style)."),
    scheduler: str = SCHEDULER,
    workers: int = WORKERS,
    chunk_size: int = CHUNK_SIZE,
    quiet: bool = NO_PROGRESS,
    as_json: bool = typer.Option(False, "--json", help="Print the quantile table as JSON on stdout."),
) -> None:
    """Monte Carlo dispatch: seeded SYNTHETIC frequency traces x fleets through the dispatch engine."""
    from gridminer.data.outputs import write_csv, write_parquet
    from gridminer.studies import montecarlo as M
    from gridminer.studies.figures import plot_montecarlo
    from gridminer.studies.runner import run_study

    with user_errors():
        fleets = {}
        for f in fleet or list(M.BUILTIN_FLEETS):
            if f in M.BUILTIN_FLEETS:
                fleets[f] = M.builtin_fleet(f)
            else:
                from gridminer.data.traces import read_facilities
                from gridminer.dispatch import Fleet

                p = Path(f)
                if not p.exists():
                    raise ValueError(f"--fleet: {f!r} is neither a built-in fleet {list(M.BUILTIN_FLEETS)} nor a file")
                fleets[p.stem] = Fleet.from_frame(read_facilities(p), source=str(p))
        methods = [m.strip() for m in method.split(",") if m.strip()]
        tasks = M.montecarlo_tasks(fleets, traces, hours=hours, seed=seed, methods=methods, sigma_hz=sigma_hz,
                                   tau_s=tau_s, deadband_hz=deadband_hz)
        config = {"traces": traces, "hours": hours, "seed": seed, "methods": methods, "sigma_hz": sigma_hz,
                  "tau_s": tau_s, "deadband_hz": deadband_hz, "frequency": "SYNTHETIC Ornstein-Uhlenbeck, open loop",
                  "fleets": {n: fl.to_frame().to_dict(orient="list") for n, fl in fleets.items()}}
        report = run_study(tasks, out, study=M.STUDY, config=config, context=fleets,
                           **study_run_kwargs(scheduler, workers, chunk_size, quiet))
        res = report.read()
        q = M.quantile_table(res) if len(res) else None
        if q is not None:
            write_parquet(out / "montecarlo.parquet", res.drop(columns=["task_key"]), index=False)
            write_csv(out / "quantiles.csv", q)
            plot_montecarlo(res, out / "montecarlo.png")
            console.print(f"wrote {out}/montecarlo.parquet, quantiles.csv, montecarlo.png (SYNTHETIC frequency)")
            if not as_json:
                _print_quantiles(q)
    finish_study([report], as_json, {"quantiles": [] if q is None else q.to_dict(orient="records")})


def _print_quantiles(q) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title="Monte Carlo dispatch over SYNTHETIC traces: median [5 %, 95 %]")
    for c in ("fleet", "method", "metric", "traces", "median", "5 %", "95 %"):
        t.add_column(c, justify="right")
    for r in q.itertuples(index=False):
        t.add_row(r.fleet, r.method, r.metric, str(r.traces), f"{r.q50:.4g}", f"{r.q05:.4g}", f"{r.q95:.4g}")
    Console().print(t)


@with_verbosity
def ensemble(
    out: Path = typer.Option(..., "--out", help="Study directory."),
    config: Path = typer.Option(None, "--config", help="Case-study TOML (as for `gridminer reproduce`); default settings if absent."),
    demo: bool = typer.Option(False, "--demo", help="Run on the SYNTHETIC demo market instead of the store."),
    btc: str = typer.Option("10000,20000,30000,40000,50000,60000,70000,80000", "--btc", help="BTC prices [$/BTC] ('nan' = historical)."),
    mwh_per_btc: str = typer.Option("100,150,200,250,300,350,400", "--mwh-per-btc", help="Energy per BTC [MWh/BTC]."),
    electricity: str = typer.Option("nan", "--electricity", help="Electricity prices [$/MWh] ('nan' = hourly DAM)."),
    chunk: int = typer.Option(4, "--chunk", help="Values of each axis per task."),
    scheduler: str = SCHEDULER,
    workers: int = WORKERS,
    quiet: bool = NO_PROGRESS,
    as_json: bool = typer.Option(False, "--json", help="Print the scenario table as JSON on stdout."),
) -> None:
    """Scenario ensemble of the case-study sweep (BTC price x MWh/BTC x electricity), split into tasks."""

    from gridminer.casestudy.inputs import ReproduceConfig, hourly_tables, load_inputs
    from gridminer.config import ConfigError, load_toml
    from gridminer.data.outputs import write_csv
    from gridminer.studies import ensembles as E
    from gridminer.studies.runner import run_study

    with user_errors():
        try:
            cfg = load_toml(ReproduceConfig, config) if config is not None else ReproduceConfig()
        except ConfigError as exc:
            raise ValueError(str(exc)) from exc
        if demo:
            cfg = cfg.model_copy(update={"demo": True})
        frames, info = load_inputs(cfg)
        _, _, hourly, dep = hourly_tables(cfg, frames)
        if not len(hourly):
            raise ValueError(f"ercot_as_prices: no hours with Reg-Up/Reg-Down prices in {cfg.start}..{cfg.end}")
        b, e, lam = parse_floats("--btc", btc), parse_floats("--mwh-per-btc", mwh_per_btc), parse_floats("--electricity", electricity)
        data_id = f"{'demo' if info['synthetic'] else 'store'}:{cfg.start}..{cfg.end}:{len(hourly)}h:{dep.source}"
        tasks = E.sweep_tasks(b, e, lam, chunk=chunk, data_id=data_id)
        conf = {"reproduce_config": cfg.model_dump(mode="json"), "btc_usd": b, "mwh_per_btc": e,
                "electricity_usd_per_mwh": lam, "data": data_id, "deployment": dep.description,
                "synthetic": bool(info["synthetic"])}
        conf = json_ready(conf)
        report = run_study(tasks, out, study=E.SWEEP_STUDY, config=conf, context=E.SweepContext(hourly, dep),
                           **study_run_kwargs(scheduler, workers, 1, quiet))
        rows = report.read()
        if len(rows):
            write_csv(out / "sweep_ensemble.csv", rows.drop(columns=["task_key"]))
            console.print(f"wrote {out}/sweep_ensemble.csv ({len(rows)} scenarios"
                          f"{', SYNTHETIC demo market' if info['synthetic'] else ''})")
    finish_study([report], as_json, {"rows": [] if not len(rows) else json_ready(rows.drop(columns=["task_key"]).to_dict(orient="records"))})
