"""The case-study report as a document: stage functions, --strict, storm disclosure, restated
verdicts, sensitivity, the self-contained page. Real-data checks use the session store
(``real_store``); paper: El Helou, Menati & Xie, arXiv 2303.09081, Section IV."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from gridminer.casestudy.reproduce import (
    MAIN_RESULTS,
    ReproduceConfig,
    compute_stage,
    load_stage,
)
from gridminer.cli import app


@pytest.fixture(scope="module")
def state(real_store):
    """The paper's analysis (2019-2022) computed on the real data, stages 1-2 only."""
    st = load_stage(ReproduceConfig(store=str(real_store), fetch=False))
    return compute_stage(st)


def test_strict_fails_with_1_when_a_main_result_is_missing_and_default_lists_it(real_store, tmp_path):
    cfg = tmp_path / "past.toml"
    cfg.write_text('start = "2027-01-01"\nend = "2027-03-01"\nfetch = false\n')
    args = ["reproduce", "--config", str(cfg), "--store", str(real_store), "--out", str(tmp_path / "o"), "--quiet"]
    res = CliRunner().invoke(app, args)
    text = " ".join(res.output.split())
    assert res.exit_code == 0, res.output
    assert "main results: analysis_span, btc_price" in text and "missing analysis_span (main result)" in text
    r = json.loads((tmp_path / "o" / "results.json").read_text())
    assert r["missing_main"] == ["analysis_span", "btc_price", "max_reward", "choices_BTC_scenarios", "sweeps", "strategies"]
    res = CliRunner().invoke(app, [*args, "--strict"])
    assert res.exit_code == 1 and "--strict" in res.output


def test_paper_period_has_no_main_result_missing(state):
    assert not [k for k in MAIN_RESULTS if k in state.missing]
    # capacity_deployed is added when the figure is drawn; freq_reg: no public 4-s regulation series
    assert set(state.missing) == {"table1_procured", "freq_reg"}


def test_storm_disclosure_matches_an_independent_computation(state):
    """Winter Storm Uri = Central operating days 2021-02-14..19. R* = max(w_up, w_dn, 0) with
    rho = u/150 - 50, eps -0.16/+0.25 (Eqs. mining_return, w_up, w_dn, max_reward); the 10 MW
    figure = the in-sample month-hour rule, re-decided on the data without the storm days."""
    h, s = state.hourly, state.results["storm"]
    day = h.index.tz_convert("America/Chicago").tz_localize(None).normalize()  # hour beginning, local
    storm = np.asarray((day >= "2021-02-14") & (day <= "2021-02-19"))
    assert storm.sum() == 6 * 24
    rho = h["btc_price_usd"].to_numpy() / 150.0 - 50.0
    wu = h["regup_usd_per_mw"].to_numpy() + rho * (-0.16 + (rho < 0))
    wd = h["regdn_usd_per_mw"].to_numpy() + rho * (0.25 - (rho >= 0))
    r = np.maximum(np.maximum(wu, wd), 0.0)
    pp = s["potential_profit_usd_per_mw_h"]
    assert pp["mean"] == pytest.approx(r.mean(), rel=1e-9)
    assert pp["mean_without_storm"] == pytest.approx(r[~storm].mean(), rel=1e-9)
    assert pp["storm_share_of_total"] == pytest.approx(r[storm].sum() / r.sum(), rel=1e-9)
    daily = pd.Series(r).groupby(day.to_numpy()).sum().sort_values()
    assert pp["top_1pct_days_share"] == pytest.approx(daily.iloc[-int(np.ceil(0.01 * len(daily))):].sum() / r.sum(), rel=1e-9)
    # without the storm: R* mean $16.35/MW per hour against $68.04 with it (76 % of the total in 6 days)
    assert round(pp["mean"], 2) == 68.04 and round(pp["mean_without_storm"], 2) == 16.35

    def ten_mw(m):
        f = pd.DataFrame({"y": h["year"].to_numpy()[m], "mo": h["month"].to_numpy()[m], "hr": h["hour"].to_numpy()[m],
                          "wu": wu[m], "wd": wd[m]})
        cells = f.groupby(["y", "mo", "hr"]).agg(n=("wu", "size"), eu=("wu", "mean"), ed=("wd", "mean"))
        total = (cells["n"] * np.maximum(np.maximum(cells["eu"], cells["ed"]), 0.0)).sum()
        return total / m.sum() * 8760 * 10

    sw = s["sweeps"]
    assert sw["annual_profit_10mw_usd"] == pytest.approx(ten_mw(np.ones(len(h), bool)), rel=1e-6)
    assert sw["annual_profit_10mw_usd_without_storm"] == pytest.approx(ten_mw(~storm), rel=1e-6)
    assert round(sw["annual_profit_10mw_usd"] / 1e4) == 580 and round(sw["annual_profit_10mw_usd_without_storm"] / 1e4) == 133
    # strategy P&L with the same decisions, storm hours left out
    p = (state.bt.profit["perfect_foresight"] / state.bt.capacity_mw).to_numpy()
    st_pf = s["strategies_usd_per_mw_yr"]["perfect_foresight"]
    assert st_pf["mean_without_storm"] == pytest.approx(p[~storm].mean() * 8760, rel=1e-9)
    assert st_pf["by_year"]["2021"] == pytest.approx(p[h["year"].to_numpy() == 2021].mean() * 8760, rel=1e-9)


def test_bootstrap_is_seeded_and_brackets_the_mean(state):
    from gridminer.casestudy.storm import block_bootstrap_ci

    s = state.results["storm"]["annual_profit_10mw_usd"]
    lo, hi = s["ci95"]
    assert lo < s["mean"] < hi and s["bootstrap"]["seed"] == 2023
    v = state.bt.profit["month_hour_in_sample"].to_numpy() / state.bt.capacity_mw
    days = pd.factorize(state.hourly["local_date"])[0]
    again = block_bootstrap_ci(v, days, n_boot=2000, seed=2023, scale=87600.0)
    assert again == pytest.approx((lo, hi), rel=1e-12)
    assert block_bootstrap_ci(v, days, n_boot=2000, seed=7, scale=87600.0) != again
    # a few storm days dominate: the interval is wide ($2.5M..$10.0M around $5.80M)
    assert 2.0e6 < lo < 3.0e6 and 9.0e6 < hi < 11.0e6


def test_restated_verdicts_carry_their_numbers(state):
    f = state.results["findings"]
    # "over $6M/yr for 10 MW": the facility reading, $5.80M = -3.3 %, approximately reproduced;
    # the "cleared" reading ($11.66M) is the profit of a ~20 MW facility; without Uri $1.33M
    t = f["annual_profit_10mw_usd"]
    assert round(t["value"] / 1e4) == 580 and round(100 * t["deviation_from_paper"], 1) == -3.3
    assert t["verdict"] == "approximately reproduced" and t["holds"] is True and t["holds_facility_capacity_10mw"] is False
    assert round(t["facility_mw_for_10mw_cleared"], 1) == 20.1 and round(t["value_cleared_capacity_10mw"] / 1e4) == 1166
    assert round(t["value_without_storm"] / 1e4) == 133
    # "time of day is the key factor": flat deployment + flat electricity -> year-month separates most;
    # the hourly DAM electricity price -> hour of day separates most
    tod = f["regup_vs_regdn_separated_by_hour"]
    flat, dam = tod["readings"]["flat_up0.16_dn0.25"], tod["readings"]["dam_electricity"]
    assert flat["best_key"] == "year_month" and dam["best_key"] == "hour"
    assert round(flat["excess_over_null"]["hour"], 3) == 0.049 and round(flat["excess_over_null"]["year_month"], 3) == 0.104
    assert round(dam["excess_over_null"]["hour"], 3) == 0.014 and round(dam["excess_over_null"]["year_month"], 3) == 0.008
    assert tod["holds"] is None and tod["holds_by_assumption"]["hour_profile"] is False
    # "Reg-Up at $100k only under stress", stress from outside the Reg-Up price: 36 of the 47 Reg-Up cells
    # lie in the 5 of 48 months with a documented EEA/conservation event, all 47 in the 8 months whose DAM
    # hub price reached $1,000/MWh
    s = f["regup_at_highest_btc_only_under_stress"]
    assert s["regup_cells"] == 47 and s["holds"] is True
    assert s["events"]["months"] == ["2019-08", "2021-02", "2021-04", "2021-06", "2022-07"]
    assert round(s["events"]["share_regup_cells"] * 47) == 36 and round(s["events"]["share_of_months"] * 48) == 5
    assert s["hub_spikes"]["share_regup_cells"] == 1.0 and round(s["hub_spikes"]["share_of_months"] * 48) == 8
    # the $165/MW miss: the deployment assumption moves the same mean from $769 to $1,584 (eps -0.30/+0.10)
    m = f["mean_potential_profit_after_split_usd_per_mw"]["mean_positive_from_split_by_flat_deployment_usd_per_mw"]
    assert round(m["flat_up0.16_dn0.25"]) == 769 and round(m["flat_up0.30_dn0.10"]) == 1584


def test_sensitivity_readings(state):
    s = state.results["sensitivity"]
    assert round(s["dam_electricity"]["annual_profit_10mw_usd"] / 1e4) == 350
    assert round(s["flat_up0.05_dn0.10"]["annual_profit_10mw_usd"] / 1e4) == 616
    assert round(s["machine_Antminer S19 XP"]["annual_profit_10mw_usd"] / 1e4) == 535
    # the stylised hour-of-day profile keeps the Table I means
    from gridminer.casestudy.sensitivity import paper_fig3_profile

    up, dn = paper_fig3_profile()
    assert up.mean() == pytest.approx(-0.16) and dn.mean() == pytest.approx(0.25) and up[6] > up[12] and dn[3] > dn[12]


@pytest.fixture(scope="module")
def real_out(state, tmp_path_factory):
    """The full page of the paper's analysis (stages 3-5 on the computed state)."""
    from gridminer.casestudy.reproduce import figures_stage, report_stage, write_stage

    out = tmp_path_factory.mktemp("real_report")
    (out / "figures").mkdir()
    figures_stage(state, out / "figures")
    report_stage(state, out)
    write_stage(state, out)
    return out


def test_page_moved_alone_still_shows_every_figure(real_out, tmp_path):
    alone = tmp_path / "elsewhere" / "report.html"
    alone.parent.mkdir()
    shutil.copy(real_out / "report.html", alone)
    text = alone.read_text(encoding="utf-8")
    srcs = re.findall(r'\ssrc="([^"]*)"', text)
    assert len(srcs) == len(json.loads((real_out / "results.json").read_text())["figures"])
    assert all(s.startswith("data:image/png;base64,") for s in srcs), [s[:40] for s in srcs if not s.startswith("data:")]
    # captions carry the paper's figure numbers; the findings are sentences with numbers, not raw keys
    assert "Fig. 3: " in text and "Fig. 9: " in text and "New figure C: " in text
    assert "A 10 MW facility makes $5.80M/yr (-3.3 % from $6M)" in text.replace("&#x27;", "'")
    assert "value_facility_capacity_10mw" not in text


def test_one_colour_per_strategy_in_every_figure():
    from gridminer.casestudy.figures import (
        STRATEGY_COLORS,
        cumulative_profit,
        strategy_comparison,
    )
    from gridminer.casestudy.strategies import STRATEGIES, STRATEGY_LABELS

    idx = pd.date_range("2021-01-01", periods=48, freq="h", tz="UTC")
    order = list(reversed(STRATEGIES))  # column order differs from STRATEGIES
    cum = pd.DataFrame({s: np.arange(48.0) * (i + 1) for i, s in enumerate(order)}, index=idx)
    per_year = pd.DataFrame({s: [1000.0 * (i + 1)] for i, s in enumerate(order)}, index=[2021])
    bars = strategy_comparison(per_year, STRATEGY_LABELS)
    lines = cumulative_profit(cum, STRATEGY_LABELS)
    from matplotlib.colors import to_hex

    bar_c = {t.get_label(): to_hex(t.patches[0].get_facecolor()) for t in bars.axes[0].containers}
    line_c = {ln.get_label(): to_hex(ln.get_color()) for ln in lines.axes[0].get_lines() if not ln.get_label().startswith("_")}
    for s in STRATEGIES:
        assert bar_c[STRATEGY_LABELS[s]] == line_c[STRATEGY_LABELS[s]] == STRATEGY_COLORS[s], s
    assert len(set(STRATEGY_COLORS.values())) == len(STRATEGIES)


@pytest.mark.browser
def test_real_report_in_headless_chromium(real_out):
    from browser_probe import assert_page_ok

    assert_page_ok(real_out / "report.html", extra_sections=("How much rests on Winter Storm Uri", "Sensitivity",
                                                                "Since the paper"))


def test_ramp_estimate_recovers_the_simulated_ramp_and_is_missing_for_public_data(state):
    """Paper Section IV.A (d): ~1.50 MW/s Reg-Up, 1.15 MW/s Reg-Down. The estimator applied to the
    closed-loop SFR series of the existing-regulation scenario (true ramp 1.5 MW/s) gets it back."""
    ramp = state.results["ramp"]
    assert ramp["synthetic_demo"]["synthetic"] is True
    assert ramp["synthetic_demo"]["estimate"]["ramp_up_mw_per_s"] == pytest.approx(1.5, rel=0.02)
    assert "freq_reg" in state.missing and "measured" not in ramp
    from gridminer.casestudy.engines import estimate_ramp_rates

    t = np.arange(0, 400, 4.0)
    f = np.where(t < 200, 59.95, 60.05)  # low, then high frequency
    p = np.where(t < 200, np.minimum(t * 1.5, 252), np.maximum(252 - (t - 200) * 1.15, 0))
    est = estimate_ramp_rates(t, p, f)
    assert est["ramp_up_mw_per_s"] == pytest.approx(1.5) and est["ramp_dn_mw_per_s"] == pytest.approx(1.15)


def test_dispatch_and_frequency_sections_from_the_engines(state):
    d = state.results["dispatch"]
    assert d["trace"]["synthetic"] is True and d["trace"]["hours"] == 24
    # sparse moves fewer facilities per step than equitable (less wear), the point of paper Eq. sparse
    assert d["sparse"]["share_of_steps_moved"] < d["equitable"]["share_of_steps_moved"]
    fr = state.results["frequency"]
    m = fr["metrics"]
    assert m["existing"]["recovery_s_001"] is None  # 1.5 MW/s does not recover in 120 s
    assert m["miners"]["recovery_s_001"] < m["fast_10x"]["recovery_s_001"]
    e = fr["metrics_ercot_sized"]
    assert round(e["existing"]["regulation_total_mw"]) == 359 and round(e["fast_10x"]["regulation_total_mw"]) == 359
    assert e["fast_10x"]["recovery_s_001"] is None and e["miners"]["recovery_s_001"] is not None
    cell = next(x for x in fr["sweep"] if x["beta_mw_per_hz"] == 2000.0 and x["loss_mw"] == 477.3)
    assert cell["ranking_001"] is True and cell["miners_advantage_001"] is True


def test_since_the_paper(state):
    """After the paper's data: Reg-Up mean $6.01/MW in 2024, and the rule's 10 MW figure collapses."""
    sp = state.results["since_paper"]
    assert sp["span"][0] == "2023-01-01" and sp["span"][1] >= "2026-10-01"
    assert round(sp["mean_price_usd_per_mw"]["REGUP"]["2024"], 2) == 6.01
    assert round(sp["mean_price_usd_per_mw"]["REGUP"]["2022"], 2) == 21.67
    assert "2023" in sp["mean_price_usd_per_mw"]["ECRS"]
    ten = sp["machine"]["annual_profit_10mw_usd_by_year"]
    assert ten["2024"] < 0.1 * 6e6 and ten["2025"] < ten["2023"]
    h = state.hourly_all
    d = pd.to_datetime(h["local_date"])
    assert sp["regup_mean_2024_before_after_halving"]["after"] == pytest.approx(
        h.loc[(d >= "2024-04-20") & (d < "2025-01-01"), "regup_usd_per_mw"].mean())


def test_since_the_paper_every_product_through_the_site_engine(state):
    """ECRS (from 2023-06-10) carries the Load Resource's income after the paper; its 2024 price
    collapse (mean $58.15 -> $8.23/MW, PROVENANCE) shows in the rule's P&L."""
    se = state.results["since_paper"]["site_engine"]
    assert se["products"] == ["REGUP", "REGDN", "RRS", "ECRS", "NSPIN"]
    assert se["span"]["used"][0] == "2023-01-01" and any("ECRS starts 2023-06-10" in n for n in se["span"]["notes"])
    rule, pf, mine = (se["per_year"][s] for s in ("month_hour_out_of_sample", "perfect_foresight", "mine_only"))
    for y, v in rule.items():
        assert v["participation_usd"] == pytest.approx(sum(v[f"{p}_usd"] for p in se["products"]), rel=1e-9)
        assert v["participation_usd"] <= pf[y]["participation_usd"] + 1e-6
        assert mine[y]["participation_usd"] == 0.0 and v["mining_usd"] <= mine[y]["mining_usd"] + 1e-6
    assert se["largest_product"] == "ECRS"
    assert rule["2023"]["ECRS_usd"] > 4 * rule["2024"]["ECRS_usd"] > 0  # 2023: from June 10 only
    assert rule["2023"]["ECRS_usd"] > 10 * abs(rule["2023"]["REGUP_usd"])
    assert 0 < se["top_days"]["top_1pct_share"] < 1
    assert se["partial_years"] == ["2026"]  # data to 2026-10-25
    v26 = rule["2026"]
    assert se["annualised_participation_usd_by_year"]["2026"] == pytest.approx(v26["participation_usd"] * 8760 / v26["hours"])
    assert se["annualised_participation_usd_by_year"]["2024"] == pytest.approx(rule["2024"]["participation_usd"])
    verdict = state.results["since_paper"]["verdict"]
    assert "every product a Load Resource can sell" in verdict and "(annualised from data to 2026-10-25)" in verdict
