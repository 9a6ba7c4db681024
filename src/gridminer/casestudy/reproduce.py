"""The paper's case study end to end: store -> every table and figure -> report.

:func:`run` is what ``gridminer reproduce`` calls. Stages (each with a progress bar):

1. **data** -- :func:`load_inputs`: the *only* place that reads data. ``--data DIR`` is
   imported into the store first (:func:`gridminer.data.import_paths`); then each series is
   read with :func:`gridminer.data.load`. When the store lacks the AS prices it tries the
   data layer's fetch, and stops with :class:`MissingDataError` (naming ``--data DIR`` and
   ``--demo``) when that is impossible. ``demo=True`` uses
   :func:`gridminer.casestudy.demo.synthetic_market` instead, and everything is stamped
   "SYNTHETIC DATA".
2. **tables** -- Table I, Table II, shares of hours above price thresholds.
3. **worth** -- potential profit (Fig. max_reward), Fig. profit_margin_example, the choice
   grids for historical / fixed BTC (Fig. choices_BTC_scenarios).
4. **sweeps** -- Figs. profit_per_BTC_and_energy and _and_electricity_price.
5. **backtest** -- all strategies, every year.
6. **figures**, 7. **report** -- (:mod:`gridminer.casestudy.outputs`) ``OUT/figures/*.png|svg``, ``OUT/report.html``,
   ``OUT/results.json`` (keys in ``docs/results_keys.md``) and ``OUT/config.toml``.

A figure whose inputs are missing is replaced by a placeholder naming the missing series
and span, and the report says so; the rest still renders.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from gridminer.casestudy.findings import lam_text
from gridminer.casestudy.inputs import (  # noqa: F401 - re-exported: the case study's settings and inputs
    _SERIES,
    MissingDataError,
    ReproduceConfig,
    data_span,
    deployment_for,
    hourly_tables,
    load_inputs,
)
from gridminer.casestudy.outputs import figures_stage, sweep_note, write_tables
from gridminer.config import save_toml
from gridminer.data.outputs import json_ready

__all__ = [
    "MAIN_RESULTS", "RESULTS_VERSION", "MissingDataError", "ReproduceConfig", "RunState", "compute_stage", "figures_stage",
    "is_paper_period", "load_inputs", "load_stage", "report_stage", "run", "write_stage",
]

#: Version of the results.json layout (bump on any incompatible key change).
RESULTS_VERSION = 1

# ------------------------------------------------------------------------------------ helpers
class _Stages:
    """One rich progress bar per stage (or nothing when disabled)."""

    def __init__(self, names, console=None, enabled=True):
        self.names = list(names)
        self.enabled = enabled
        self.console = console
        self.times: dict[str, float] = {}
        self._p = None

    def __enter__(self):
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._p = Progress(TextColumn("[bold]{task.description:<10}"), BarColumn(), TextColumn("{task.fields[msg]}"),
                               TimeElapsedColumn(), console=self.console)
            self._p.__enter__()
            self._tasks = {n: self._p.add_task(n, total=1, start=False, msg="") for n in self.names}
        return self

    def __exit__(self, *exc):
        if self._p is not None:
            self._p.__exit__(*exc)
        return False

    def stage(self, name, msg=""):
        stages = self

        class _S:
            def __enter__(self_inner):
                self_inner.t0 = time.perf_counter()
                if stages._p is not None:
                    stages._p.start_task(stages._tasks[name])
                    stages._p.update(stages._tasks[name], msg=msg)
                return self_inner

            def __exit__(self_inner, *exc):
                stages.times[name] = time.perf_counter() - self_inner.t0
                if stages._p is not None:
                    stages._p.update(stages._tasks[name], completed=1, msg=f"{stages.times[name]:.1f} s")
                return False

        return _S()


# ------------------------------------------------------------------------------------ pipeline
#: Results without which the case study is not reproduced (``--strict`` exits 1 when one is
#: missing). The others (procured/deployed quantities absent from the public record, the
#: machine-based sweep, the example window) are listed but do not fail a strict run.
MAIN_RESULTS = ("analysis_span", "table1", "btc_price", "max_reward", "choices_BTC_scenarios", "sweeps", "strategies")


@dataclass
class RunState:
    """Everything one ``reproduce`` run has loaded and computed, passed from stage to stage.

    Attributes
    ----------
    cfg : ReproduceConfig
    frames, info
        From :func:`load_inputs`.
    hourly_all, dep_all
        The whole joined hourly table and its deployment rates; ``hourly``/``dep`` the
        analysis span.
    econ : Economics
    note : str
        The assumption sentence stamped on every figure.
    missing : dict
        ``{artefact: which series and span is missing}``.
    results : dict
        What goes into ``results.json``.
    """

    cfg: ReproduceConfig
    frames: dict
    info: dict
    hourly_all: pd.DataFrame
    dep_all: object
    hourly: pd.DataFrame
    dep: object
    econ: object
    span_text: str
    note: str
    missing: dict = field(default_factory=dict)
    results: dict = field(default_factory=dict)
    figs: dict = field(default_factory=dict)
    pot: dict | None = None
    example: pd.DataFrame | None = None
    grids: dict | None = None
    sw_e: object = None
    sw_l: object = None
    bt: object = None
    resolved: ReproduceConfig | None = None
    frequency: dict | None = None
    ramp_series: dict | None = None
    html_config: dict = field(default_factory=dict)

    @property
    def synthetic(self) -> bool:
        return bool(self.info["synthetic"])


def load_stage(cfg: ReproduceConfig, *, console=None) -> RunState:
    """Stage 1: read the store (:func:`load_inputs`), join the hourly table, pick the analysis span."""
    from gridminer.casestudy.worth import Economics

    frames, info = load_inputs(cfg, console=console, progress=False)
    hourly_all, dep_all, hourly, dep = hourly_tables(cfg, frames)
    econ = Economics(btc_price_usd=cfg.btc_price_usd, energy_per_btc_mwh=None if cfg.efficiency_j_per_th else cfg.mwh_per_btc,
                     efficiency_j_per_th=cfg.efficiency_j_per_th or 21.5,
                     electricity_price_usd_per_mwh=None if cfg.electricity_source == "dam" else cfg.electricity_usd_per_mwh)
    span_text = (f"analysis span {cfg.start} to {cfg.end} (exclusive), {len(hourly):,} hours with Reg-Up and Reg-Down prices"
                 if len(hourly) else f"analysis span {cfg.start} to {cfg.end}: NO hours with Reg-Up/Reg-Down prices")
    note = f"{'SYNTHETIC DATA. ' if info['synthetic'] else ''}{econ.describe()}. {dep.description} {span_text}."
    st = RunState(cfg, frames, info, hourly_all, dep_all, hourly, dep, econ, span_text, note)
    end = pd.Timestamp(cfg.end)
    expected_years = set(range(pd.Timestamp(cfg.start).year, end.year + (end.day_of_year > 1 or end.hour > 0)))
    have_years = set(hourly["year"].unique().tolist())
    if expected_years - have_years:
        st.missing["analysis_span"] = (f"ercot_as_prices REGUP/REGDN missing for {sorted(expected_years - have_years)} "
                                       f"of the analysis span {cfg.start}..{cfg.end}")
    have_btc = len(hourly) > 0 and hourly["btc_price_usd"].notna().all()
    if not have_btc and cfg.btc_price_usd is None:
        st.missing["btc_price"] = (f"btc_price missing for {int(hourly['btc_price_usd'].isna().sum())} hours of "
                                   f"{cfg.start}..{cfg.end}: historical-BTC results are not computed")
    st.results = {"results_version": RESULTS_VERSION, "synthetic": st.synthetic,
                  "assumptions": {"economics": econ.describe(), "deployment": dep.description, "deployment_source": dep.source,
                                  "analysis_span": [cfg.start, cfg.end], "capacity_mw": cfg.capacity_mw,
                                  "paper_period": is_paper_period(cfg)},
                  "data_span": data_span(frames, hourly_all), "store": info}
    return st


def is_paper_period(cfg: ReproduceConfig) -> bool:
    """True when the analysis span is the paper's (Jan 2019 – Dec 2022): only then are the paper's checks shown."""
    return pd.Timestamp(cfg.start) == pd.Timestamp("2019-01-01") and pd.Timestamp(cfg.end) == pd.Timestamp("2023-01-01")


def _compute_tables(st: RunState) -> None:
    from gridminer.casestudy import paper

    cfg, r = st.cfg, st.results
    t1_mask = np.asarray(st.hourly_all["year"] == cfg.table1_year)
    r["table1"] = paper.table1(st.hourly_all, st.dep_all.subset(t1_mask) if t1_mask.any() else None, cfg.table1_year)
    if not t1_mask.any():
        st.missing["table1"] = f"ercot_as_prices missing for {cfg.table1_year}"
    no_proc = [p for p, v in r["table1"].items() if p in ("REGUP", "REGDN") and v.get("mean_procured_mw") is None]
    if no_proc:
        st.missing["table1_procured"] = (f"ercot_as_procured / ercot_as_plan (procured {', '.join(no_proc)} MW) missing for "
                                         f"{cfg.table1_year}: Table I 'capacity procured' cells are empty"
                                         + ("" if st.dep.source == "measured" else
                                            "; the deployment-rate row is the stated assumption, not data"))
    r["energy_per_btc_mwh"] = paper.table2(cfg.machines, cfg.table2_difficulty, cfg.table2_subsidy_btc)
    r["share_hours_price_above_usd_per_mw"] = paper.share_hours_above(st.hourly_all, cfg.price_thresholds_usd_per_mw)


def _compute_worth(st: RunState) -> None:
    from gridminer.casestudy import paper

    cfg, r, hourly, hourly_all = st.cfg, st.results, st.hourly, st.hourly_all
    if "btc_price" in st.missing or not len(hourly):
        r["potential_profit"] = None
        for k in ("max_reward", "profit_margin_example", "choices_BTC_scenarios"):
            st.missing.setdefault(k, st.missing.get("btc_price", "ercot_as_prices missing for the analysis span"))
        return
    st.pot = paper.potential_profit(hourly, st.econ, st.dep, cfg.split)
    r["potential_profit"] = st.pot["stats"]
    r["potential_profit_definitions"] = paper.potential_profit_definitions(hourly, st.econ, st.dep, cfg.split)
    ex_mask = np.asarray((hourly_all["local_date"] >= pd.Timestamp(cfg.example_start))
                         & (hourly_all["local_date"] < pd.Timestamp(cfg.example_end)))
    if ex_mask.any() and hourly_all.loc[ex_mask, "btc_price_usd"].notna().all():
        st.example = paper.profit_margin_example(hourly_all.loc[ex_mask], st.econ, st.dep_all.subset(ex_mask),
                                                 cfg.example_start, cfg.example_end)
    else:
        st.missing["profit_margin_example"] = (f"ercot_as_prices REGUP or btc_price missing for "
                                               f"{cfg.example_start}..{cfg.example_end}")
    st.grids = paper.choice_grids(hourly, st.dep, st.econ, cfg.scenario_btc_usd)
    r["choice_shares"] = {k: {lab: float((g.to_numpy() == c).mean()) for c, lab in ((1, "regup"), (2, "regdn"), (0, "neither"))}
                          for k, g in st.grids.items()}
    r["choice_separation"] = {k: paper.hour_vs_month_separation(g) for k, g in st.grids.items()}


def _compute_sweeps(st: RunState) -> None:
    from gridminer.casestudy.sweeps import sweep

    cfg, hourly, dep = st.cfg, st.hourly, st.dep
    if not len(hourly):
        st.missing["sweeps"] = "ercot_as_prices missing for the analysis span"
        return
    b = np.asarray(cfg.sweep_btc_usd, float)
    # the base electricity price follows electricity_source (NaN = hourly DAM price in sweep);
    # the electricity sweep itself is over flat prices by construction
    lam0 = np.nan if cfg.electricity_source == "dam" else cfg.electricity_usd_per_mwh
    st.sw_e = sw_e = sweep(hourly, dep, b, cfg.sweep_mwh_per_btc, [lam0])
    st.sw_l = sw_l = sweep(hourly, dep, b, [cfg.mwh_per_btc], cfg.sweep_electricity_usd_per_mwh)
    hist = None if "btc_price" in st.missing else sweep(hourly, dep, [np.nan], [cfg.mwh_per_btc], [lam0], capacity_mw=10.0)
    r = st.results
    r["sweeps"] = {
        "btc_usd": b.tolist(),
        "avg_profit_usd_per_mw_h_by_mwh_per_btc": {f"{e:g}": sw_e.avg_profit_usd_per_mw_h[:, i, 0].tolist()
                                                    for i, e in enumerate(cfg.sweep_mwh_per_btc)},
        "avg_profit_usd_per_mw_h_by_electricity_usd_per_mwh": {
            f"{v:g}": sw_l.avg_profit_usd_per_mw_h[:, 0, i].tolist() for i, v in enumerate(cfg.sweep_electricity_usd_per_mwh)},
        "share_neither_by_mwh_per_btc": {f"{e:g}": sw_e.share_neither[:, i, 0].tolist() for i, e in enumerate(cfg.sweep_mwh_per_btc)},
        "historical_btc_avg_profit_usd_per_mw_h": None if hist is None else float(hist.avg_profit_usd_per_mw_h.ravel()[0]),
        # the paper's "$6M/yr for 10 MW": a year of the 10 MW facility (see findings.annual_profit_10mw_usd)
        "historical_btc_annual_profit_10mw_usd": None if hist is None else float(hist.annual_profit_usd().ravel()[0]),
        **({} if hist is None else {f"historical_btc_share_{k}": float(getattr(hist, f"share_{k}").ravel()[0])
                                    for k in ("regup", "regdn", "neither")}),
        "hours": sw_e.hours,
        "electricity_base": lam_text(cfg),
        "notes": {"profit_per_BTC_and_energy": sweep_note(cfg, dep, st.span_text, st.synthetic, "energy"),
                  "profit_per_BTC_and_electricity_price": sweep_note(cfg, dep, st.span_text, st.synthetic, "electricity")},
    }
    if hourly["difficulty"].notna().all():
        sw_m = sweep(hourly, dep, b, list(cfg.machines.values()), [lam0], energy_axis="efficiency_j_per_th")
        r["sweeps"]["avg_profit_usd_per_mw_h_by_machine_historical_difficulty"] = {
            m: sw_m.avg_profit_usd_per_mw_h[:, i, 0].tolist() for i, m in enumerate(cfg.machines)}
    else:
        st.missing["sweeps_by_machine"] = "btc_difficulty missing for part of the analysis span"


def _compute_backtest(st: RunState) -> None:
    from gridminer.casestudy.strategies import STRATEGY_LABELS, backtest

    cfg = st.cfg
    if "btc_price" in st.missing or not len(st.hourly):
        st.results["strategies"] = None
        st.missing["strategies"] = st.missing.get("btc_price", "ercot_as_prices missing for the analysis span")
        return
    st.bt = bt = backtest(st.hourly, st.econ, st.dep, capacity_mw=cfg.capacity_mw, window_days=cfg.window_days,
                          min_days=cfg.min_days, cvar_alpha=cfg.cvar_alpha, risk_aversion=cfg.risk_aversion,
                          cvar_step=cfg.cvar_step, oos_method=cfg.oos_method)
    per_year = bt.total_per_mw_year()
    st.results["strategies"] = {
        s: {"label": STRATEGY_LABELS[s], "information": bt.information[s],
            "annual_profit_usd_per_mw": {str(y): float(per_year.loc[y, s]) for y in per_year.index},
            "share_hours": {k: float(bt.annual.loc[s, f"share_{k}"].mean()) for k in ("regup", "regdn", "neither")},
            "worst_day": {str(y): {"date": bt.annual.loc[(s, y), "worst_day"],
                                   "profit_usd_per_mw": float(bt.annual.loc[(s, y), "worst_day_usd"]) / cfg.capacity_mw}
                          for y in per_year.index}}
        for s in bt.profit.columns
    }


def _compute_disclosure(st: RunState) -> None:
    """Storm disclosure, year by year, top-1 % shares and bootstrap CIs of every headline (``results["storm"]``)."""
    from gridminer.casestudy.events import URI_SOURCE, URI_WINDOW
    from gridminer.casestudy.storm import disclose, storm_sweeps

    cfg, hourly = st.cfg, st.hourly
    if st.pot is None or st.bt is None:
        st.results["storm"] = None
        return
    kw = {"n_boot": cfg.bootstrap_replicates, "seed": cfg.bootstrap_seed}
    lam0 = np.nan if cfg.electricity_source == "dam" else cfg.electricity_usd_per_mwh
    per_mw = st.bt.profit / st.bt.capacity_mw
    st.results["storm"] = {
        "window": list(URI_WINDOW), "source": URI_SOURCE,
        "potential_profit_usd_per_mw_h": disclose(hourly, st.pot["values"]["all"], **kw),
        "annual_profit_10mw_usd": disclose(hourly, per_mw["month_hour_in_sample"].to_numpy(), scale=8760 * 10.0, **kw),
        "sweeps": storm_sweeps(hourly, st.dep, cfg.sweep_btc_usd, cfg.mwh_per_btc, lam0, historical=cfg.btc_price_usd is None),
        "strategies_usd_per_mw_yr": {s: disclose(hourly, per_mw[s].to_numpy(), scale=8760.0, **kw)
                                     for s in per_mw.columns if s != "never"},
        "notes": ("potential_profit / annual_profit_10mw / strategies: the same hourly decisions, the storm days' "
                  "hours left out of the mean; sweeps: the rule re-decided on the data without the storm days. "
                  "Means per hour scaled: $/MW per hour, $/yr for 10 MW (x 87,600), $/MW-yr (x 8,760)."),
    }


def _compute_sensitivity(st: RunState) -> None:
    """Headlines under other deployment, electricity and energy assumptions (``results["sensitivity"]``)."""
    from gridminer.casestudy.sensitivity import sensitivity

    if st.pot is None or st.cfg.btc_price_usd is not None:
        st.results["sensitivity"] = None
        return
    st.results["sensitivity"] = sensitivity(st.hourly, st.econ, machines=st.cfg.machines, split=st.cfg.split)


def _compute_engines(st: RunState) -> None:
    """Dispatch comparison, frequency scenarios and sweep, regulation ramp estimate (``results["dispatch"|"frequency"|"ramp"]``)."""
    from gridminer.casestudy import engines

    cfg, r = st.cfg, st.results
    if not cfg.engines:
        return
    from gridminer import dispatch

    if cfg.frequency_trace is not None:
        from gridminer.data.traces import read_frequency_trace

        freq, syn, label = read_frequency_trace(cfg.frequency_trace), False, f"measured trace {cfg.frequency_trace}"
        freq = np.asarray(getattr(freq, "to_numpy", lambda: freq)(), float)
    else:
        freq, syn = dispatch.synthetic_frequency(cfg.dispatch_hours * dispatch.STEPS_PER_HOUR, seed=cfg.seed), True
        label = f"SYNTHETIC {cfg.dispatch_hours}-h Ornstein-Uhlenbeck frequency trace (seed {cfg.seed})"
    r["dispatch"] = engines.dispatch_comparison(freq, synthetic=syn, trace_label=label)
    fr = engines.frequency_section()
    st.frequency = fr
    r["frequency"] = {k: v for k, v in fr.items() if not k.startswith("results")}
    r["ramp"] = {"paper_mw_per_s": {"up": 1.50, "dn": 1.15}}
    if cfg.regulation_trace is not None:
        try:
            trace = pd.read_csv(cfg.regulation_trace)
        except (OSError, ValueError) as exc:
            raise ValueError(f"regulation_trace {cfg.regulation_trace}: cannot read it as CSV ({exc})") from exc
        r["ramp"]["measured"] = engines.ramp_from_trace(trace)
    else:
        st.missing["freq_reg"] = ("4-s ERCOT frequency and deployed regulation (not in the public record, PROVENANCE "
                                  "'Not found' 3-4): Fig. 2 and the 1.50 / 1.15 MW/s ramp estimate are shown on a SYNTHETIC "
                                  "closed-loop series only; set regulation_trace to a measured file to apply it")
    demo = engines.demo_ramp_estimate()
    st.ramp_series = demo.pop("series")
    r["ramp"]["synthetic_demo"] = demo


def _compute_since(st: RunState) -> None:
    """The market since the paper (``results["since_paper"]``), 2023-01 to the end of the data."""
    from gridminer.casestudy.since import since_paper

    cfg = st.cfg
    machine = next(iter(cfg.machines.items()), ("Antminer S19 XP", 21.5))
    st.results["since_paper"] = since_paper(st.hourly_all, st.econ, machine=machine, window_days=cfg.window_days,
                                            min_days=cfg.min_days, frames=st.frames) if cfg.engines else None


def compute_stage(st: RunState, stages: _Stages | None = None) -> RunState:
    """Stage 2: Tables I/II, potential profit and choice grids, sweeps, backtest, then the findings."""
    from gridminer.casestudy.findings import findings

    for name, step in (("tables", _compute_tables), ("worth", _compute_worth), ("sweeps", _compute_sweeps),
                       ("backtest", _compute_backtest), ("storm", _compute_disclosure), ("sensitivity", _compute_sensitivity),
                       ("engines", _compute_engines), ("since", _compute_since)):
        with (stages.stage(name) if stages is not None else contextlib.nullcontext()):
            step(st)
    st.results["findings"] = findings(st.results, st.pot, st.grids, st.sw_e, st.cfg, st.hourly)
    st.results["missing"] = st.missing
    return st


def report_stage(st: RunState, out: Path) -> RunState:
    """Stage 4: CSV tables beside the page, the list of missing main results, the resolved configuration."""
    cfg, r = st.cfg, st.results
    tables = write_tables(out / "tables", st.hourly, st.econ, st.dep, st.grids, st.bt, st.sw_e, st.sw_l, cfg)
    r["tables"] = {k: str(Path(v).relative_to(out)) for k, v in tables.items()}
    r["figures"] = {k: {e: str(Path(p).relative_to(out)) for e, p in v.items()} for k, v in st.figs.items()}
    r["missing_main"] = [k for k in MAIN_RESULTS if k in st.missing]
    # the configuration actually used: absolute data folder and the resolved store
    st.resolved = cfg.model_copy(update={
        "data_dir": None if cfg.data_dir is None else str(Path(cfg.data_dir).resolve()),
        "store": None if st.info.get("store") is None else str(Path(st.info["store"]).resolve()),
    })
    save_toml(st.resolved, out / "config.toml")
    st.html_config = st.resolved.model_dump(mode="json")
    return st


def write_stage(st: RunState, out: Path) -> dict:
    """Stage 5: ``results.json`` and ``report.html``, each written once, atomically, after every number is known."""
    from gridminer.casestudy import report

    st.results = json_ready(st.results)
    report.atomic_write_text(out / "results.json", json.dumps(st.results, indent=2, allow_nan=False))
    report.write_report(out / "report.html", st.results, st.html_config, st.note, base=out)
    return st.results


def run(cfg: ReproduceConfig, out: str | Path, *, console=None, progress: bool = True) -> dict:
    """Run the whole case study and write ``out/report.html``, ``out/figures/``, ``out/results.json``, ``out/config.toml``.

    Stages: :func:`load_stage` → :func:`compute_stage` → :func:`figures_stage` →
    :func:`report_stage` → :func:`write_stage`.

    Parameters
    ----------
    cfg : ReproduceConfig
    out : path
        Output folder (created).
    console : rich.console.Console, optional
        Where progress goes (stderr in the CLI).
    progress : bool
        Show the progress bars.

    Returns
    -------
    dict
        The results written to ``results.json``; ``missing_main`` lists the main results
        (:data:`MAIN_RESULTS`) that could not be computed.
    """
    out = Path(out)
    figdir = out / "figures"  # made at the figures stage: a run that fails earlier leaves no folder behind
    t_start = time.perf_counter()
    stages = _Stages(["data", "tables", "worth", "sweeps", "backtest", "storm", "sensitivity", "engines", "since", "figures", "report"], console, progress)
    with stages:
        with stages.stage("data", "import/load" if cfg.data_dir else "load"):
            st = load_stage(cfg, console=console)
        compute_stage(st, stages)
        with stages.stage("figures"):
            figures_stage(st, figdir)
        with stages.stage("report"):
            report_stage(st, out)
    st.results["timings_s"] = {k: round(v, 3) for k, v in stages.times.items()}
    st.results["timings_s"]["total"] = round(time.perf_counter() - t_start, 3)
    return write_stage(st, out)
