"""What the case study writes besides the page: every figure and the CSV tables behind them.

:func:`figures_stage` draws each figure of the report (a placeholder naming the missing series
and span where its inputs are missing); :func:`write_tables` writes the numbers behind the
figures as CSV; :func:`sweep_note` is the footer that says what a sweep figure varies and
what it holds. :mod:`gridminer.casestudy.reproduce` runs them as its figures and report stages.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from gridminer.casestudy.findings import lam_text
from gridminer.data.timestamps import MARKET_TZ

if TYPE_CHECKING:
    from gridminer.casestudy.inputs import ReproduceConfig
    from gridminer.casestudy.reproduce import RunState


def figures_stage(st: RunState, figdir: Path) -> RunState:
    """Stage 3: draw every figure into ``figdir`` (a placeholder naming the gap where inputs are missing)."""
    from gridminer.casestudy import engine_figures as EF
    from gridminer.casestudy import figures as F
    from gridminer.casestudy import paper
    from gridminer.casestudy.strategies import STRATEGY_LABELS

    cfg, hourly, dep, note, synthetic, missing = st.cfg, st.hourly, st.dep, st.note, st.synthetic, st.missing

    def put(name, make, missing_key=None):
        if missing_key is not None and missing_key in missing:
            fig = F.missing_figure(name, f"Not drawn: {missing[missing_key]}.", note=note, synthetic=synthetic)
        else:
            fig = make()
        st.figs[name] = F.save(fig, figdir, name)

    by_hour, measured = paper.capacity_by_hour(hourly, dep)
    if not measured:
        absent = [c for c, col in (("ercot_as_procured / ercot_as_plan", "procured_regup_mw"),
                                   ("ercot_regulation_deployed", "deployed_regup_mw"))
                  if col not in hourly or hourly[col].isna().all()]
        missing["capacity_deployed"] = (
            f"{' and '.join(absent) or 'measured deployment'} missing for {cfg.start}..{cfg.end}: the figure shows "
            f"the assumed deployment rates by hour of day ({dep.source}), not procured vs deployed MW")
    put("capacity_deployed", lambda: F.capacity_deployed(by_hour, measured=measured, note=note, synthetic=synthetic))
    if len(hourly):
        local = hourly[["regup_usd_per_mw", "regdn_usd_per_mw"]].set_axis(hourly.index.tz_convert(MARKET_TZ))
        exc = paper.exceedance(hourly, np.logspace(0, 4, 25))
        put("reg_prices", lambda: F.reg_prices(local, exc, note=note, synthetic=synthetic))
    else:
        put("reg_prices", None, "analysis_span")
    if st.example is not None:
        put("profit_margin_example", lambda: F.profit_margin_example(st.example, note=note, synthetic=synthetic))
    else:
        put("profit_margin_example", None, "profit_margin_example")
    if st.pot is not None:
        groups = {k: v for k, v in st.pot["values"].items() if k != "all" and "without" not in k}
        put("max_reward", lambda: F.max_reward(groups, note=note, synthetic=synthetic))
        btc_m = hourly.groupby(pd.PeriodIndex.from_fields(year=hourly["year"].to_numpy(), month=hourly["month"].to_numpy(),
                                                          freq="M"))["btc_price_usd"].mean()
        put("choices_BTC_scenarios", lambda: F.choices_btc_scenarios(st.grids, btc_m, note=note, synthetic=synthetic))
    else:
        put("max_reward", None, "max_reward")
        put("choices_BTC_scenarios", None, "choices_BTC_scenarios")
    sw_e, sw_l = st.sw_e, st.sw_l
    if sw_e is not None:
        put("profit_per_BTC_and_energy", lambda: F.profit_per_btc(
            sw_e.btc_price_usd, {f"{e:g} MWh/BTC": sw_e.avg_profit_usd_per_mw_h[:, i, 0] for i, e in enumerate(sw_e.energy_per_btc_mwh)},
            title=f"Average profit vs BTC price, by energy per BTC ({lam_text(cfg)})",
            note=sweep_note(cfg, dep, st.span_text, synthetic, "energy"), synthetic=synthetic))
        put("profit_per_BTC_and_electricity_price", lambda: F.profit_per_btc(
            sw_l.btc_price_usd, {f"${v:g}/MWh ({v / 10:g} ¢/kWh)": sw_l.avg_profit_usd_per_mw_h[:, 0, i]
                           for i, v in enumerate(sw_l.electricity_price_usd_per_mwh)},
            title=f"Average profit vs BTC price, by electricity price ({cfg.mwh_per_btc:g} MWh/BTC)",
            note=sweep_note(cfg, dep, st.span_text, synthetic, "electricity"), synthetic=synthetic))
    else:
        put("profit_per_BTC_and_energy", None, "sweeps")
        put("profit_per_BTC_and_electricity_price", None, "sweeps")
    bt = st.bt
    if bt is not None:
        put("strategy_comparison", lambda: F.strategy_comparison(bt.total_per_mw_year(), STRATEGY_LABELS, note=note,
                                                                 synthetic=synthetic))
        cum = bt.cumulative() / cfg.capacity_mw
        cum.index = cum.index.tz_convert(MARKET_TZ)
        put("cumulative_profit", lambda: F.cumulative_profit(cum, STRATEGY_LABELS, note=note, synthetic=synthetic))
    else:
        put("strategy_comparison", None, "strategies")
        put("cumulative_profit", None, "strategies")
    st.results["figure_notes"] = {n: sweep_note(cfg, dep, st.span_text, synthetic, ax) for n, ax in (
        ("profit_per_BTC_and_energy", "energy"), ("profit_per_BTC_and_electricity_price", "electricity"), ("storm_sweep", "energy"))}
    storm = st.results.get("storm")
    if storm:
        sw = storm["sweeps"]
        put("storm_sweep", lambda: F.storm_sweep(sw["btc_usd"], sw["avg_profit_usd_per_mw_h"],
                                                 sw["avg_profit_usd_per_mw_h_without_storm"], sw["by_year"],
                                                 note=sweep_note(cfg, dep, st.span_text, synthetic, "energy"),
                                                 synthetic=synthetic))
    if st.results.get("dispatch"):
        put("dispatch", lambda: EF.dispatch_comparison(st.results["dispatch"], synthetic=synthetic))
    if st.frequency is not None:
        from gridminer.dynamics.figures import plot_frequency

        put("frequency_simulation", lambda: plot_frequency(st.frequency["results"]))
        put("frequency_heatmap", lambda: EF.frequency_heatmap(st.frequency["sweep"], st.frequency["sweep_ercot_sized"]))
    if st.ramp_series is not None:
        put("freq_reg", lambda: EF.freq_reg(st.ramp_series, st.results["ramp"]["synthetic_demo"], synthetic=True))
    if st.results.get("since_paper"):
        put("since_paper", lambda: EF.since_paper(st.results["since_paper"], synthetic=synthetic))
    sens = st.results.get("sensitivity")
    if sens:
        labs = [f"{v['deployment']}; {v['electricity']}; {v['energy']}" for v in sens.values()]
        base = next((lab for lab, k in zip(labs, sens) if k == "flat_up0.16_dn0.25"), None)
        sens_note = (f"{'SYNTHETIC DATA. ' if synthetic else ''}In-sample month-hour rule, historical BTC, 10 MW; one "
                     f"assumption varied at a time from the paper's (flat 16 %/25 %, $50/MWh, 150 MWh/BTC). {st.span_text}.")
        st.results["figure_notes"]["sensitivity"] = sens_note
        put("sensitivity", lambda: F.sensitivity_bars(
            labs, [v["annual_profit_10mw_usd"] for v in sens.values()],
            [v["annual_profit_10mw_usd_without_storm"] for v in sens.values()], base_label=base, note=sens_note,
            synthetic=synthetic))
    return st



def write_tables(tdir: Path, hourly, econ, dep, grids, bt, sw_e, sw_l, cfg: ReproduceConfig) -> dict:
    """CSV tables beside the report (the numbers behind the figures, for further analysis)."""
    from gridminer.casestudy.worth import expected_worth

    tdir.mkdir(parents=True, exist_ok=True)
    out = {}

    def put(name, df, **kw):
        path = tdir / f"{name}.csv"
        df.to_csv(path, float_format="%.6g", **kw)
        out[name] = str(path)

    if grids is not None:
        cells = expected_worth(hourly, econ, dep, "in_sample").cells
        put("expected_worth_in_sample", cells, index=False)
        for label, g in grids.items():
            slug = "".join(ch if ch.isalnum() else "_" for ch in label).strip("_").lower()
            put(f"choices_{slug}", g.rename_axis("month"))
    if bt is not None:
        hourly_p = (bt.profit / bt.capacity_mw).add_suffix("_usd_per_mw")
        hourly_p.insert(0, "interval_start_local", hourly_p.index.tz_convert(MARKET_TZ).strftime("%Y-%m-%d %H:%M%z"))
        put("strategies_hourly", hourly_p)
        put("strategies_annual", bt.annual)
    if sw_e is not None:
        put("sweep_by_mwh_per_btc", pd.DataFrame(sw_e.avg_profit_usd_per_mw_h[:, :, 0], index=pd.Index(sw_e.btc_price_usd, name="btc_usd"),
                                                 columns=[f"{e:g}_mwh_per_btc" for e in sw_e.energy_per_btc_mwh]))
        put("sweep_by_electricity", pd.DataFrame(sw_l.avg_profit_usd_per_mw_h[:, 0, :], index=pd.Index(sw_l.btc_price_usd, name="btc_usd"),
                                                 columns=[f"{v:g}_usd_per_mwh" for v in sw_l.electricity_price_usd_per_mwh]))
    return out


def sweep_note(cfg: ReproduceConfig, dep, span_text: str, synthetic: bool, axis: str) -> str:
    """Footer of a sweep figure: what is swept and what is held (not the base case's BTC/energy)."""
    btc = f"BTC price swept ${min(cfg.sweep_btc_usd) / 1e3:,.0f}k–${max(cfg.sweep_btc_usd) / 1e3:,.0f}k (x axis)"
    if axis == "energy":
        held = (f"energy per BTC swept {', '.join(f'{e:g}' for e in cfg.sweep_mwh_per_btc)} MWh/BTC (lines); "
                f"{lam_text(cfg)}")
    else:
        held = (f"{cfg.mwh_per_btc:g} MWh/BTC; flat electricity price swept "
                f"{', '.join(f'${v:g}' for v in cfg.sweep_electricity_usd_per_mwh)}/MWh (lines; flat by construction, "
                f"whatever electricity_source is)")
    return (f"{'SYNTHETIC DATA. ' if synthetic else ''}{btc}; {held}; paper's month-hour rule, in-sample, average over "
            f"all hours. {dep.description} {span_text}.")
