"""Case-study assertions on the real public data (../shared/data, imported with the product's importer).

Paper: El Helou, Menati & Xie, arXiv 2303.09081, Section "Viability Analysis: A Texas Case
Study". Data checks: ../shared/data/PROVENANCE.md.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gridminer.casestudy import paper
from gridminer.casestudy.deployment import deployment_rates
from gridminer.casestudy.market import select_period
from gridminer.casestudy.reproduce import ReproduceConfig
from gridminer.casestudy.strategies import STRATEGIES, _candidates, backtest
from gridminer.casestudy.sweeps import sweep
from gridminer.casestudy.worth import Economics, choice_grid, expected_worth


@pytest.fixture(scope="module")
def real_all(real_hourly_all):
    return real_hourly_all


@pytest.fixture(scope="module")
def real(real_all):
    """Jan 2019 - Dec 2022, the paper's analysis span."""
    return select_period(real_all, "2019-01-01", "2023-01-01")


@pytest.fixture(scope="module")
def dep(real):
    return deployment_rates(real)


def test_public_record_has_no_deployments_so_the_paper_rates_are_assumed(real, dep):
    assert dep.source == "paper_2022_flat"
    assert "ASSUMPTION" in dep.description and "16 %" in dep.description and "25 %" in dep.description
    assert len(real) == 35064  # 2019-2022 hours, PROVENANCE.md


def test_table1_prices_match_the_paper(real_all):
    t = paper.table1(real_all, None, 2022)
    # paper Table I: 21.67 / 8.46 / 20.31 / 22.49 $/MW
    got = [t[p]["mean_price_usd_per_mw"] for p in ("REGUP", "REGDN", "RRS", "NSPIN")]
    assert got == [21.67, 8.46, 20.31, 22.49]
    assert t["REGUP"]["mean_procured_mw"] is None
    assert "not in the public record" in t["REGUP"]["source"]["mean_procured_mw"]


def test_share_of_hours_regup_above_100(real_all):
    s = paper.share_hours_above(real_all, [100.0])
    # paper: "about 2.3 % of the time" over Jan 2019 - Dec 2022; PROVENANCE: 2.333 % and 2.63 % in 2022
    assert round(100 * s["REGUP"]["100"]["2019-2022"], 3) == 2.333
    assert round(100 * s["REGUP"]["100"]["2022"], 2) == 2.63
    assert round(100 * s["REGDN"]["100"]["2022"], 2) == 0.10
    # PROVENANCE (2019-2021 RRS/Non-Spin file): share of hours above $100 per year
    assert {y: round(100 * s["RRS"]["100"][y], 2) for y in ("2019", "2020", "2021")} == {"2019": 2.55, "2020": 0.63, "2021": 4.30}
    assert {y: round(100 * s["NSPIN"]["100"][y], 2) for y in ("2019", "2020", "2021")} == {"2019": 2.09, "2020": 0.30, "2021": 3.24}


def test_fewer_profitable_hours_but_higher_mean_after_feb_2021(real, dep):
    st = paper.potential_profit(real, Economics(), dep)["stats"]
    before, after = st["before 2021-02"], st["from 2021-02"]
    assert before["hours"] + after["hours"] == len(real)
    assert after["share_positive"] < before["share_positive"]
    assert after["mean_positive_usd_per_mw"] > before["mean_positive_usd_per_mw"]


def test_mean_165_after_feb_2021_per_reading(real, dep):
    """Paper: "the average is $165/MW profit after Feb. 2021" (undefined average). Each reading,
    computed from the record (the per-hour ones recomputed independently); none of the
    'after Feb 2021' readings is near 165, the whole span 2019-2022 is nearest (-7.7 %)."""
    d = paper.potential_profit_definitions(real, Economics(), dep)
    got = {k: (round(v["mean_positive_usd_per_mw"], 2), round(v["mean_all_usd_per_mw"], 2)) for k, v in d.items()}
    assert got == {
        "per_hour_from_2021-02": (769.45, 126.45),
        "per_hour_from_2021-03": (52.71, 8.07),
        "regup_only_from_2021-02": (762.63, 125.15),
        "regup_only_from_2021-03": (52.70, 8.06),
        "month_hour_cells_from_2021-02": (565.93, 133.28),
        "month_hour_cells_from_2021-03": (33.86, 6.80),
        "utc_hour_cells_from_2021-02": (579.20, 133.26),
        "monthly_mean_btc_from_2021-02": (784.33, 126.56),
        "monthly_mean_btc_from_2021-03": (53.88, 8.09),
        "per_hour_from_2021-02_without_uri": (117.23, 18.42),
        "per_hour_2022": (55.05, 11.61),
        "per_hour_whole_span": (152.37, 68.04),
    }
    assert d["per_hour_from_2021-02"]["n"] == 16776 and d["per_hour_from_2021-02"]["n_positive"] == 2757
    assert d["month_hour_cells_from_2021-02"]["n"] == 23 * 24
    from gridminer.casestudy.findings import findings as _findings

    f = _findings({"potential_profit_definitions": d}, paper.potential_profit(real, Economics(), dep), None, None,
                  None)["mean_potential_profit_after_split_usd_per_mw"]
    assert f["holds"] is False and f["nearest_after_split"] == "per_hour_from_2021-02_without_uri"
    assert f["definitions"]["per_hour_whole_span"]["deviation_from_paper"] == pytest.approx(152.37 / 165 - 1, abs=1e-4)


def test_six_million_per_year_for_10_mw_both_readings(real, dep):
    """Paper: "for an average cleared Reg-Up capacity of 10 MW, a mining facility can net over
    $6M/yr". Per 10 MW of facility capacity: $5.80M (does not hold); per 10 MW actually cleared
    (about half the hours are 'neither'): $11.66M (holds)."""
    from gridminer.casestudy.findings import findings as _findings

    r = sweep(real, dep, [np.nan], [150.0], [50.0])
    sw = {"historical_btc_avg_profit_usd_per_mw_h": float(r.avg_profit_usd_per_mw_h.ravel()[0]),
          **{f"historical_btc_share_{k}": float(getattr(r, f"share_{k}").ravel()[0]) for k in ("regup", "regdn", "neither")}}
    f = _findings({"sweeps": sw}, None, None, None, ReproduceConfig())["annual_profit_10mw_usd"]
    assert round(f["value_facility_capacity_10mw"] / 1e4) == 580 and f["holds_facility_capacity_10mw"] is False
    assert round(f["share_hours_cleared"], 4) == round(1 - 0.5024, 4)
    assert round(f["value_cleared_capacity_10mw"] / 1e4) == 1166 and f["holds"] is True
    assert round(f["value_cleared_regup_capacity_10mw"] / 1e4) == 1511
    assert "in-sample" in f["scenario"] and "150 MWh/BTC" in f["scenario"]


def test_more_neither_as_btc_rises(real, dep):
    grids = paper.choice_grids(real, dep, Economics(), [20000.0, 60000.0, 100000.0])
    neither = [float((grids[k].to_numpy() == 0).mean()) for k in ("$20k/BTC", "$60k/BTC", "$100k/BTC")]
    assert neither[0] < neither[1] < neither[2]
    res = sweep(real, dep, np.arange(20000.0, 100001.0, 10000.0), [150.0], [50.0])
    assert np.all(np.diff(res.share_neither[:, 0, 0]) >= 0)
    # (c) even at $100k some Reg-Up month-hours remain (grid stress)
    assert (grids["$100k/BTC"].to_numpy() == 1).any()


def test_regup_vs_regdn_separated_by_hour_of_day(real, dep):
    grid = choice_grid(expected_worth(real, Economics(), dep, "in_sample"))
    s = paper.hour_vs_month_separation(grid)
    assert s["both_products"] and s["cells"] == 575
    # observed purity vs a seeded permutation null (2000 shuffles, seed 0)
    assert [round(s[f"purity_by_{k}"], 3) for k in ("hour", "month", "year_month")] == [0.819, 0.783, 0.878]
    assert round(s["null_purity"]["hour"], 3) == 0.771 and round(s["null_purity"]["month"], 3) == 0.770
    assert s["p_value"]["hour"] < 0.01
    # hour of day beats chance and month of year, but the year-month (BTC regime) separates more
    assert s["excess_over_null"]["hour"] > s["excess_over_null"]["month"]
    assert s["best_key"] == "year_month"
    from gridminer.casestudy.findings import findings as _findings

    f = _findings({"choice_separation": {"Historical BTC": s}, "choice_shares": {}}, None, {"Historical BTC": grid}, None,
                  None)["regup_vs_regdn_separated_by_hour"]
    assert f["holds"] is False and f["holds_vs_month_of_year"] is True and "not the key factor" in f["verdict"]


def test_choice_grid_equals_brute_force_over_cells(real, dep):
    econ = Economics()
    grid = choice_grid(expected_worth(real, econ, dep, "in_sample"))
    u = real["btc_price_usd"].to_numpy()
    sums = {}
    for i, (y, m, hr, pu, pdn) in enumerate(zip(real["year"], real["month"], real["hour"],
                                                  real["regup_usd_per_mw"], real["regdn_usd_per_mw"])):
        rho = u[i] / 150.0 - 50.0
        wu = pu + rho * (-0.16 + (1.0 if rho < 0 else 0.0))
        wd = pdn + rho * (0.25 - (1.0 if rho >= 0 else 0.0))
        s = sums.setdefault((y, m, hr), [0.0, 0.0, 0])
        s[0] += wu
        s[1] += wd
        s[2] += 1
    n_checked = 0
    for (y, m, hr), (su, sd, n) in sums.items():
        eu, ed = su / n, sd / n
        if abs(eu - ed) < 1e-9 or abs(eu) < 1e-9 or abs(ed) < 1e-9:
            continue  # a floating-point tie could go either way
        expect = 1 if (eu >= ed and eu > 0) else 2 if (ed > eu and ed > 0) else 0
        assert grid.loc[pd.Period(year=y, month=m, freq="M"), hr] == expect, (y, m, hr, eu, ed)
        n_checked += 1
    assert n_checked == 48 * 24


def _naive_rho(h, energy, electricity, window):
    """Realised and known-at-offer rho per hour in plain loops ("flat": 150 MWh/BTC, $50/MWh;
    energy "jth": 29.5 J/TH, D * 2^32 hashes per block, 6.25 BTC (2022); electricity "dam":
    the hour's DAM price, known = mean of the same hour's DAM over the past ``window`` days)."""
    n = len(h)
    u, uk = h["btc_price_usd"].to_numpy(), h["btc_price_known_usd"].to_numpy()
    days, hours = h["local_date"].to_numpy(), h["hour"].to_numpy()
    dam = h["dam_usd_per_mwh"].to_numpy()
    one_day = np.timedelta64(1, "D")
    by_day_hour = {}
    for i in range(n):
        by_day_hour.setdefault((days[i], hours[i]), []).append(i)

    def e_of(d):
        return 29.5 * d * 2.0**32 / 1e12 / 6.25 / 3.6e9 if energy == "jth" else 150.0

    rho, rho_k = np.empty(n), np.empty(n)
    for i in range(n):
        if electricity == "dam":
            lam = dam[i]
            past = [np.mean([dam[j] for j in by_day_hour[(days[i] - k * one_day, hours[i])]])
                    for k in range(1, window + 1) if (days[i] - k * one_day, hours[i]) in by_day_hour]
            lam_k = np.mean(past) if past else np.nan
        else:
            lam = lam_k = 50.0
        rho[i] = u[i] / e_of(h["difficulty"].iat[i]) - lam
        rho_k[i] = uk[i] / e_of(h["difficulty_known"].iat[i]) - lam_k
    return rho, rho_k


def _naive_backtest(h, cap=3.0, window=28, min_days=7, alpha=0.9, lam=0.5, step=0.1, energy="flat", electricity="flat"):
    """Hour-by-hour reference: plain Python loops, the paper's formulas written out."""
    n = len(h)
    pu, pdn = h["regup_usd_per_mw"].to_numpy(), h["regdn_usd_per_mw"].to_numpy()
    days, hours = h["local_date"].to_numpy(), h["hour"].to_numpy()
    rho_r, rho_k = _naive_rho(h, energy, electricity, window)
    eu, ed = -0.16, 0.25

    def worth(p_up, p_dn, rho):
        return p_up + rho * (eu + (rho < 0)), p_dn + rho * (ed - (rho >= 0))

    def choose(wu, wd):
        if wu >= wd and wu > 0:
            return cap, 0.0
        if wd > wu and wd > 0:
            return 0.0, cap
        return 0.0, 0.0

    real_w = [worth(pu[i], pdn[i], rho_r[i]) for i in range(n)]
    cells = {}
    for i in range(n):
        c = cells.setdefault((h["year"].iat[i], h["month"].iat[i], hours[i]), [0.0, 0.0, 0])
        c[0] += real_w[i][0]
        c[1] += real_w[i][1]
        c[2] += 1
    by_day_hour = {}
    for i in range(n):
        by_day_hour.setdefault((days[i], hours[i]), []).append(i)
    cand = [tuple(c) for c in _candidates(step)]
    cand = sorted(cand, key=lambda c: round(c[0] + c[1], 9))
    out = {s: np.zeros(n) for s in STRATEGIES}
    one_day = np.timedelta64(1, "D")
    for i in range(n):
        wu, wd = real_w[i]
        out["never"][i] = 0.0
        out["always_regup"][i] = cap * wu
        a, b = choose(wu, wd)
        out["perfect_foresight"][i] = a * wu + b * wd
        c = cells[(h["year"].iat[i], h["month"].iat[i], hours[i])]
        a, b = choose(c[0] / c[2], c[1] / c[2])
        out["month_hour_in_sample"][i] = a * wu + b * wd
        past_up, past_dn = [], []
        for k in range(1, window + 1):
            rows = by_day_hour.get((days[i] - k * one_day, hours[i]), [])
            if rows:
                past_up.append(np.mean([pu[j] for j in rows]))
                past_dn.append(np.mean([pdn[j] for j in rows]))
        rho_hat = rho_k[i]
        if len(past_up) >= min_days and not np.isnan(rho_hat):
            ewu, ewd = worth(np.mean(past_up), np.mean(past_dn), rho_hat)
            a, b = choose(ewu, ewd)
            out["month_hour_out_of_sample"][i] = a * wu + b * wd
            samples = [worth(x, y, rho_hat) for x, y in zip(past_up, past_dn)]
            m = max(int(np.ceil((1 - alpha) * len(samples))), 1)
            best, best_obj = (0.0, 0.0), -np.inf
            for fa, fb in cand:
                prof = sorted(fa * su + fb * sd for su, sd in samples)
                obj = np.mean(prof) - lam * (-np.mean(prof[:m]))
                if obj > best_obj:
                    best, best_obj = (fa, fb), obj
            out["risk_aware_cvar"][i] = cap * (best[0] * wu + best[1] * wd)
    return out


@pytest.mark.parametrize("start, end, energy, electricity", [
    ("2022-06-01", "2022-07-20", "flat", "flat"),
    # a sample with the 25-hour fall-back day 2022-11-06, the hourly DAM price and the J/TH path
    ("2022-10-15", "2022-11-20", "flat", "dam"),
    ("2022-10-15", "2022-11-20", "jth", "dam"),
])
def test_vectorised_backtest_equals_naive_hourly_loop(real, start, end, energy, electricity):
    sample = select_period(real, start, end)
    if start == "2022-10-15":
        assert (sample["local_date"] == pd.Timestamp("2022-11-06")).sum() == 25
    dep = deployment_rates(sample, "paper_2022_flat")
    econ = Economics(energy_per_btc_mwh=None if energy == "jth" else 150.0, efficiency_j_per_th=29.5,
                     electricity_price_usd_per_mwh=None if electricity == "dam" else 50.0)
    fast = backtest(sample, econ, dep, capacity_mw=3.0)
    slow = _naive_backtest(sample, energy=energy, electricity=electricity)
    for s in STRATEGIES:
        np.testing.assert_allclose(fast.profit[s].to_numpy(), slow[s], rtol=0, atol=1e-9, err_msg=s)
    assert (fast.profit["month_hour_out_of_sample"] != 0).any() and (fast.profit["risk_aware_cvar"] != 0).any()


def test_perfect_foresight_dominates_every_year_and_never_is_zero(real, dep):
    bt = backtest(real, Economics(), dep, capacity_mw=10.0)
    per_year = bt.total_per_mw_year()
    assert list(per_year.index) == [2019, 2020, 2021, 2022]
    for s in STRATEGIES:
        assert (per_year["perfect_foresight"] >= per_year[s]).all(), s
    assert (bt.profit["never"].to_numpy() == 0.0).all()
    assert (per_year["never"] == 0.0).all()
    # the in-sample rule cannot lose on a cell it chose (it knows the cell's mean)
    assert (per_year["month_hour_in_sample"] > 0).all()
