"""Case-study mechanics on small hand-made tables and the SYNTHETIC demo market.

No case-study *finding* is asserted here (those run on real data in
test_casestudy_real.py); these tests check that the machinery computes what it says.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from gridminer.casestudy import demo, paper
from gridminer.casestudy.deployment import PAPER_EPS_DN, PAPER_EPS_UP, deployment_rates
from gridminer.casestudy.market import assemble_hourly, local_keys, select_period
from gridminer.casestudy.strategies import STRATEGIES, backtest, cvar_allocation, settle
from gridminer.casestudy.sweeps import cell_worth_sums, cell_worth_sums_numpy, sweep
from gridminer.casestudy.worth import (
    Economics,
    choice_grid,
    expected_worth,
    rate_of_return,
    trailing_same_hour_mean,
)


@pytest.fixture(scope="module")
def demo_frames():
    return demo.synthetic_market(seed=7, start="2021-01-01", end="2022-01-01")


@pytest.fixture(scope="module")
def demo_hourly(demo_frames):
    f = demo_frames
    return assemble_hourly(f["ercot_as_prices"], btc_price=f["btc_price"], btc_difficulty=f["btc_difficulty"],
                           dam_spp=f["ercot_dam_spp"], as_procured=f["ercot_as_procured"],
                           regulation_deployed=f["ercot_regulation_deployed"])


def _as_prices(t, up, dn):
    return pd.concat([pd.DataFrame({"interval_start_utc": t, "product": "REGUP", "price_usd_per_mw": up}),
                      pd.DataFrame({"interval_start_utc": t, "product": "REGDN", "price_usd_per_mw": dn})])


# ---------------------------------------------------------------------------------- market
def test_local_keys_handle_dst_days():
    # 2022-11-06 (fall back: 25 h, local hour 1 twice) and 2022-03-13 (spring forward: 23 h, no hour 2)
    fall = pd.date_range("2022-11-06 05:00", periods=25, freq="h", tz="UTC")
    k = local_keys(fall)
    assert (k["local_date"] == pd.Timestamp("2022-11-06")).all()
    assert list(k["hour"]).count(1) == 2 and k["hour"].iloc[-1] == 23
    spring = pd.date_range("2022-03-13 06:00", periods=23, freq="h", tz="UTC")
    k = local_keys(spring)
    assert (k["local_date"] == pd.Timestamp("2022-03-13")).all()
    assert 2 not in set(k["hour"]) and k["hour"].iloc[-1] == 23


def test_assemble_joins_daily_btc_and_known_price():
    t = pd.date_range("2022-01-01 06:00", periods=24 * 5, freq="h", tz="UTC")
    f = _as_prices(t, 10.0, 5.0)
    btc = pd.DataFrame({"date": pd.date_range("2021-12-29", periods=8, freq="D"), "price_usd": 1000.0 * np.arange(1, 9)})
    h = assemble_hourly(f, btc_price=btc)
    # 2022-01-03 12:00 UTC is UTC day 2022-01-03 (6th row of btc: 6000); operating day 2022-01-03 -> known close of 01-01 (4000)
    row = h.loc[pd.Timestamp("2022-01-03 12:00", tz="UTC")]
    assert row["btc_price_usd"] == 6000.0
    assert row["btc_price_known_usd"] == 4000.0
    assert np.isnan(h["dam_usd_per_mwh"]).all()


def test_assemble_errors_name_the_table_and_column():
    with pytest.raises(ValueError, match="ercot_as_prices: missing column"):
        assemble_hourly(pd.DataFrame({"interval_start_utc": [], "price": []}))
    t = pd.date_range("2022-01-01", periods=3, freq="h", tz="UTC")
    only_up = pd.DataFrame({"interval_start_utc": t, "product": "REGUP", "price_usd_per_mw": 1.0})
    with pytest.raises(ValueError, match="no REGDN rows"):
        assemble_hourly(only_up)
    spp = pd.DataFrame({"interval_start_utc": t, "settlement_point": "HB_NORTH", "price_usd_per_mwh": 20.0})
    with pytest.raises(ValueError, match="settlement point 'HB_HUBAVG' not found"):
        assemble_hourly(_as_prices(t, 1.0, 1.0), dam_spp=spp)


def test_missing_difficulty_is_named_when_energy_comes_from_a_machine():
    t = pd.date_range("2022-01-01", periods=48, freq="h", tz="UTC")
    h = assemble_hourly(_as_prices(t, 1.0, 1.0))
    with pytest.raises(ValueError, match="btc_difficulty: missing"):
        rate_of_return(h, Economics(btc_price_usd=20000, energy_per_btc_mwh=None))
    with pytest.raises(ValueError, match="btc_price: no BTC prices"):
        rate_of_return(h, Economics())


def test_machine_energy_uses_subsidy_by_date_across_the_2024_halving():
    t = pd.DatetimeIndex(["2024-04-18 12:00", "2024-04-22 12:00"], tz="UTC")
    h = assemble_hourly(_as_prices(t, 1.0, 1.0), btc_difficulty=pd.DataFrame(
        {"date": pd.to_datetime(["2024-04-18", "2024-04-22"]), "difficulty": [86e12, 86e12]}))
    rho = rate_of_return(h, Economics(btc_price_usd=60000.0, energy_per_btc_mwh=None, efficiency_j_per_th=20.0,
                                      electricity_price_usd_per_mwh=0.0))
    # same difficulty, half the subsidy after the halving -> twice the energy per BTC -> half the revenue per MWh
    assert rho[1] == pytest.approx(rho[0] / 2, rel=1e-12)


# ---------------------------------------------------------------------------------- deployment
def test_deployment_auto_measured_on_demo_and_flat_without_quantities(demo_hourly):
    d = deployment_rates(demo_hourly)
    assert d.source == "measured"
    r = demo_hourly["deployed_regup_mw"] / demo_hourly["procured_regup_mw"]
    np.testing.assert_allclose(d.realised_up, -r.clip(0, 1).to_numpy())
    assert (d.expected_up <= 0).all() and (d.expected_dn >= 0).all()
    # the demo is calibrated to the paper's Table I means (16 % / 25 %)
    assert d.mean_up == pytest.approx(0.16, abs=0.01) and d.mean_dn == pytest.approx(0.25, abs=0.01)
    bare = demo_hourly.drop(columns=["deployed_regup_mw", "deployed_regdn_mw"])
    f = deployment_rates(bare)
    assert f.source == "paper_2022_flat" and (f.realised_up == PAPER_EPS_UP).all() and (f.realised_dn == PAPER_EPS_DN).all()
    assert "ASSUMPTION" in f.description
    with pytest.raises(ValueError, match="no procured and deployed"):
        deployment_rates(bare, "measured")
    with pytest.raises(ValueError, match="eps_up"):
        deployment_rates(bare, "flat", eps_up=0.2)


# ---------------------------------------------------------------------------------- worth
def _naive_worth(pi_up, pi_dn, rho, eu, ed):
    wu = pi_up + rho * (eu + (1.0 if rho < 0 else 0.0))
    wd = pi_dn + rho * (ed - (1.0 if rho >= 0 else 0.0))
    return wu, wd


def test_in_sample_cells_equal_a_loop_over_hours(demo_hourly):
    h = demo_hourly
    dep = deployment_rates(h)
    econ = Economics()
    est = expected_worth(h, econ, dep, "in_sample")
    rho = rate_of_return(h, econ)
    acc = {}
    for i, (y, m, hr, pu, pdn) in enumerate(zip(h["year"], h["month"], h["hour"], h["regup_usd_per_mw"], h["regdn_usd_per_mw"])):
        wu, wd = _naive_worth(pu, pdn, rho[i], dep.realised_up[i], dep.realised_dn[i])
        a = acc.setdefault((y, m, hr), [0.0, 0.0, 0])
        a[0] += wu
        a[1] += wd
        a[2] += 1
    cells = est.cells.set_index(["year", "month", "hour"])
    assert len(cells) == len(acc)
    for key, (su, sd, n) in acc.items():
        assert cells.loc[key, "n_hours"] == n
        assert cells.loc[key, "E_w_up"] == pytest.approx(su / n, rel=1e-12, abs=1e-9)
        assert cells.loc[key, "E_w_dn"] == pytest.approx(sd / n, rel=1e-12, abs=1e-9)


def test_out_of_sample_uses_only_past_days(demo_hourly):
    h = demo_hourly.copy()
    dep = deployment_rates(h)
    econ = Economics()
    base = expected_worth(h, econ, dep, "out_of_sample")
    cut = pd.Timestamp("2021-06-15")
    later = h["local_date"] >= cut
    h2 = h.copy()
    h2.loc[later, ["regup_usd_per_mw", "regdn_usd_per_mw"]] *= 50.0
    h2.loc[later, "btc_price_usd"] *= 3.0  # realised BTC on the day must not leak either
    moved = expected_worth(h2, econ, dep, "out_of_sample")
    upto = np.asarray(h["local_date"] <= cut)  # day `cut` itself only knows days before it
    np.testing.assert_array_equal(base.w_up[upto], moved.w_up[upto])
    np.testing.assert_array_equal(base.w_dn[upto], moved.w_dn[upto])
    assert not np.allclose(base.w_up[~upto][48:], moved.w_up[~upto][48:], equal_nan=True)
    # the first min_days days have no estimate: no offer
    first = np.asarray(h["local_date"] < pd.Timestamp("2021-01-08"))
    assert np.isnan(base.w_up[first]).all()


def _rebuild(f):
    return assemble_hourly(f["ercot_as_prices"], btc_price=f["btc_price"], btc_difficulty=f["btc_difficulty"],
                           dam_spp=f["ercot_dam_spp"], as_procured=f["ercot_as_procured"],
                           regulation_deployed=f["ercot_regulation_deployed"])


def _perturb_future(f, cut, *, deployments=False):
    """Copy of the demo frames with every series from operating/UTC day ``cut`` on changed."""
    g = {k: v.copy() for k, v in f.items()}
    for name, col in (("ercot_as_prices", "price_usd_per_mw"), ("ercot_dam_spp", "price_usd_per_mwh")):
        t = pd.to_datetime(g[name]["interval_start_utc"], utc=True).dt.tz_convert("America/Chicago").dt.tz_localize(None)
        g[name].loc[t >= cut, col] *= 7.0
    for name, col in (("btc_price", "price_usd"), ("btc_difficulty", "difficulty")):
        g[name].loc[pd.to_datetime(g[name]["date"]) >= cut, col] *= 2.0
    if deployments:
        t = pd.to_datetime(g["ercot_regulation_deployed"]["interval_start_utc"], utc=True).dt.tz_convert(
            "America/Chicago").dt.tz_localize(None)
        g["ercot_regulation_deployed"].loc[t >= cut, "deployed_mw"] *= 3.0
    return g


def test_out_of_sample_energy_from_machine_uses_difficulty_known_at_offer(demo_frames):
    """doubling the difficulty (and BTC, prices, DAM) from day `cut` on leaves every
    out-of-sample decision up to and including day `cut` unchanged (J/TH energy, DAM electricity)."""
    cut = pd.Timestamp("2021-06-15")
    h = _rebuild(demo_frames)
    h2 = _rebuild(_perturb_future(demo_frames, cut))
    econ = Economics(energy_per_btc_mwh=None, efficiency_j_per_th=29.5, electricity_price_usd_per_mwh=None)
    dep, dep2 = deployment_rates(h, "paper_2022_flat"), deployment_rates(h2, "paper_2022_flat")
    base = expected_worth(h, econ, dep, "out_of_sample")
    moved = expected_worth(h2, econ, dep2, "out_of_sample")
    upto = np.asarray(h["local_date"] <= cut)
    assert np.isfinite(base.rho[upto]).sum() > 1000
    np.testing.assert_array_equal(base.rho[upto], moved.rho[upto])
    np.testing.assert_array_equal(base.choice()[upto], moved.choice()[upto])
    later = np.asarray(h["local_date"] >= cut + pd.Timedelta(days=3))
    assert not np.allclose(base.rho[later], moved.rho[later])
    # the difficulty known at the offer of operating day d is that of UTC day d - 2
    row = h.index[np.flatnonzero(np.asarray(h["local_date"] == cut))[0]]
    d2 = demo_frames["btc_difficulty"].set_index("date")["difficulty"]
    assert h.loc[row, "difficulty_known"] == pytest.approx(d2[cut - pd.Timedelta(days=2)])


def test_out_of_sample_measured_deployment_uses_only_days_before_the_offer(demo_frames):
    """tripling the measured deployments (and every other series) from day `cut` on
    leaves the out-of-sample and CVaR decisions up to day `cut` unchanged, while the
    full-span (in-sample) expected rate does move."""
    cut = pd.Timestamp("2021-06-15")
    h = _rebuild(demo_frames)
    h2 = _rebuild(_perturb_future(demo_frames, cut, deployments=True))
    dep, dep2 = deployment_rates(h), deployment_rates(h2)
    assert dep.source == dep2.source == "measured"
    upto = np.asarray(h["local_date"] <= cut)
    assert not np.allclose(dep.expected_up[upto], dep2.expected_up[upto])  # in-sample uses the future
    np.testing.assert_array_equal(dep.known_up[upto], dep2.known_up[upto])
    np.testing.assert_array_equal(dep.known_dn[upto], dep2.known_dn[upto])
    econ = Economics()
    base = expected_worth(h, econ, dep, "out_of_sample")
    moved = expected_worth(h2, econ, dep2, "out_of_sample")
    np.testing.assert_array_equal(base.w_up[upto], moved.w_up[upto])
    np.testing.assert_array_equal(base.w_dn[upto], moved.w_dn[upto])
    strat = ("month_hour_out_of_sample", "risk_aware_cvar")
    b1 = backtest(h, econ, dep, strategies=strat)
    b2 = backtest(h2, econ, dep2, strategies=strat)
    for s in strat:
        np.testing.assert_array_equal(b1.c_up[s].to_numpy()[upto], b2.c_up[s].to_numpy()[upto])
        np.testing.assert_array_equal(b1.c_dn[s].to_numpy()[upto], b2.c_dn[s].to_numpy()[upto])
    # the known rate of day d, hour h is the mean of that hour over days up to d - 2
    ru = (h["deployed_regup_mw"] / h["procured_regup_mw"]).clip(0, 1)
    i = np.flatnonzero(np.asarray((h["local_date"] == cut) & (h["hour"] == 15)))[0]
    past = (h["local_date"] <= cut - pd.Timedelta(days=2)) & (h["hour"] == 15)
    assert -dep.known_up[i] == pytest.approx(ru[past].mean(), rel=1e-12)
    assert np.isnan(dep.known_up[np.asarray(h["local_date"] < h["local_date"].min() + pd.Timedelta(days=2))]).all()


def test_trailing_mean_equals_explicit_window():
    days = pd.date_range("2022-01-01 06:00", periods=24 * 40, freq="h", tz="UTC")
    h = local_keys(days)
    v = np.arange(len(h), dtype=float)
    est = trailing_same_hour_mean(h, v, window_days=5, min_days=5)
    d = pd.Timestamp("2022-01-20")
    rows = np.flatnonzero((h["local_date"] == d) & (h["hour"] == 13))
    past = np.flatnonzero((h["local_date"] >= d - pd.Timedelta(days=5)) & (h["local_date"] <= d - pd.Timedelta(days=1))
                          & (h["hour"] == 13))
    assert len(past) == 5
    assert est[rows[0]] == pytest.approx(v[past].mean())


def test_choice_grid_shape_and_codes(demo_hourly):
    est = expected_worth(demo_hourly, Economics(), deployment_rates(demo_hourly), "in_sample")
    g = choice_grid(est)
    assert g.shape == (12, 24) and set(np.unique(g)) <= {0, 1, 2}
    with pytest.raises(ValueError, match="in-sample"):
        choice_grid(expected_worth(demo_hourly, Economics(), deployment_rates(demo_hourly), "out_of_sample"))


# ---------------------------------------------------------------------------------- strategies
def test_never_is_exactly_zero_and_settle_ignores_nan_when_not_offered():
    p = settle([0.0, 1.0, 0.0], [0.0, 0.0, 2.0], [np.nan, 3.0, 1.0], [np.nan, np.nan, -4.0])
    np.testing.assert_array_equal(p, [0.0, 3.0, -8.0])


def test_backtest_demo_bounds_and_shares(demo_hourly):
    dep = deployment_rates(demo_hourly)
    r = backtest(demo_hourly, Economics(), dep, capacity_mw=5.0)
    assert list(r.profit.columns) == list(STRATEGIES)
    assert (r.profit["never"] == 0.0).all()
    for s in STRATEGIES:
        assert (r.c_up[s] + r.c_dn[s] <= 5.0 + 1e-12).all()
        assert (r.profit["perfect_foresight"] >= r.profit[s] - 1e-9).all()
    shares = r.annual[["share_regup", "share_regdn", "share_neither"]].sum(axis=1)
    np.testing.assert_allclose(shares, 1.0)
    assert r.annual.loc[("always_regup", 2021), "share_regup"] == 1.0
    np.testing.assert_allclose(r.cumulative().iloc[-1], r.profit.sum())
    assert "16 %" in r.assumptions or "measured" in r.assumptions


def test_cvar_rule_without_risk_aversion_is_the_out_of_sample_rule(demo_hourly):
    h = select_period(demo_hourly, "2021-03-01", "2021-05-01")
    dep = deployment_rates(h, "paper_2022_flat")
    r = backtest(h, Economics(), dep, strategies=("month_hour_out_of_sample", "risk_aware_cvar"), risk_aversion=0.0)
    np.testing.assert_allclose(r.profit["risk_aware_cvar"], r.profit["month_hour_out_of_sample"], atol=1e-9)


def test_cvar_allocation_hand_case():
    # Reg-Up: mean 10, occasional -100 loss; Reg-Down: mean 4, never negative.
    up = np.array([[20.0] * 9 + [-80.0]])
    dn = np.array([[4.0] * 10])
    a, b = cvar_allocation(up, dn, alpha=0.9, risk_aversion=0.0, step=0.5, min_samples=1)
    assert (a[0], b[0]) == (1.0, 0.0)  # risk neutral: the larger mean
    a, b = cvar_allocation(up, dn, alpha=0.9, risk_aversion=1.0, step=0.5, min_samples=1)
    # mean - CVaR: up 10-80=-70, dn 4-(-4)=8, half/half 7-(-(-38))... -> all Reg-Down
    assert (a[0], b[0]) == (0.0, 1.0)
    with pytest.raises(ValueError, match="cvar_step"):
        cvar_allocation(up, dn, step=0.3)
    a, b = cvar_allocation(up, dn, min_samples=11)
    assert (a[0], b[0]) == (0.0, 0.0)


# ---------------------------------------------------------------------------------- sweeps
def test_sweep_kernel_equals_numpy_reference(demo_hourly):
    h = select_period(demo_hourly, "2021-01-01", "2021-04-01")
    dep = deployment_rates(h)
    b, e, lam = [np.nan, 15000.0, 60000.0], [120.0, 200.0], [np.nan, 40.0]
    su, sd, _ = cell_worth_sums(h, dep, b, e, lam)
    su2, sd2, _ = cell_worth_sums_numpy(h, dep, b, e, lam)
    np.testing.assert_allclose(su, su2, rtol=1e-11, atol=1e-7)
    np.testing.assert_allclose(sd, sd2, rtol=1e-11, atol=1e-7)


@pytest.mark.parametrize("btc, elec", [(25000.0, 50.0), (None, None), (80000.0, None)])
def test_sweep_equals_in_sample_backtest(demo_hourly, btc, elec):
    """The sweep's cell shortcut gives the same average profit as settling every hour."""
    dep = deployment_rates(demo_hourly)
    res = sweep(demo_hourly, dep, [np.nan if btc is None else btc], [150.0], [np.nan if elec is None else elec])
    econ = Economics(btc_price_usd=btc, energy_per_btc_mwh=150.0, electricity_price_usd_per_mwh=elec)
    bt = backtest(demo_hourly, econ, dep, strategies=("month_hour_in_sample",))
    assert res.avg_profit_usd_per_mw_h[0, 0, 0] == pytest.approx(bt.profit["month_hour_in_sample"].mean(), rel=1e-10)
    ann = bt.annual.loc["month_hour_in_sample"]
    assert res.share_regup[0, 0, 0] == pytest.approx(ann["share_regup"].iloc[0], abs=1e-12)


def test_sweep_capacity_scales_the_annual_profit_only(demo_hourly):
    dep = deployment_rates(demo_hourly)
    one = sweep(demo_hourly, dep, [30000.0], [150.0], [50.0])
    ten = sweep(demo_hourly, dep, [30000.0], [150.0], [50.0], capacity_mw=10.0)
    np.testing.assert_array_equal(one.avg_profit_usd_per_mw_h, ten.avg_profit_usd_per_mw_h)  # all-or-nothing rule
    assert ten.annual_profit_usd()[0, 0, 0] == pytest.approx(10 * 8760 * one.avg_profit_usd_per_mw_h[0, 0, 0], rel=1e-12)
    assert one.annual_profit_usd(10.0)[0, 0, 0] == ten.annual_profit_usd()[0, 0, 0]
    with pytest.raises(ValueError, match="capacity_mw"):
        sweep(demo_hourly, dep, [30000.0], [150.0], [50.0], capacity_mw=0.0)


def test_sweep_rejects_missing_inputs(demo_hourly):
    h = demo_hourly.copy()
    h.loc[h.index[:5], "btc_price_usd"] = np.nan
    with pytest.raises(ValueError, match="btc_price: historical scenario"):
        sweep(h, deployment_rates(h), [np.nan], [150.0], [50.0])
    with pytest.raises(ValueError, match="energy_per_btc_mwh"):
        sweep(h, deployment_rates(h), [20000.0], [0.0], [50.0])


# ---------------------------------------------------------------------------------- demo
def test_demo_is_seeded_and_shaped_like_the_store(demo_frames):
    again = demo.synthetic_market(seed=7, start="2021-01-01", end="2022-01-01")
    pd.testing.assert_frame_equal(demo_frames["ercot_as_prices"], again["ercot_as_prices"])
    other = demo.synthetic_market(seed=8, start="2021-01-01", end="2022-01-01")
    assert not demo_frames["ercot_as_prices"]["price_usd_per_mw"].equals(other["ercot_as_prices"]["price_usd_per_mw"])
    assert list(demo_frames["ercot_as_prices"].columns) == ["interval_start_utc", "interval_end_utc", "product", "price_usd_per_mw"]
    assert str(demo_frames["ercot_as_prices"]["interval_start_utc"].dt.tz) == "UTC"
    assert list(demo_frames["btc_price"].columns) == ["date", "price_usd"]


def test_table2_paper_convention():
    t = paper.table2({"Antminer S19 XP": 21.5, "Antminer S19j Pro": 29.5})
    # paper Table II text: 147 and 202 MWh/BTC
    assert round(t["Antminer S19 XP"]["paper"]) == 147 and round(t["Antminer S19j Pro"]["paper"]) == 202
    assert t["Antminer S19 XP"]["exact"] / t["Antminer S19 XP"]["paper"] == pytest.approx(2**40 / 1e12, rel=1e-4)  # values rounded to 0.01 MWh


def test_hour_vs_month_separation_hand_grid():
    months = pd.period_range("2020-01", periods=4, freq="M")
    grid = pd.DataFrame(0, index=months, columns=range(24))
    grid.loc[:, [2, 3, 4]] = 2  # Reg-Down at night every month
    grid.loc[:, [7, 8, 17]] = 1  # Reg-Up by day
    s = paper.hour_vs_month_separation(grid, n_permutations=500, seed=1)
    assert s["purity_by_hour"] == 1.0 and s["purity_by_month"] == 0.5 and s["both_products"]
    # 24 cells, half Reg-Up: shuffled, the 6 hours of 4 cells are far less pure; month purity 0.5 is the minimum
    assert s["null_purity"]["hour"] < 0.8 and s["p_value"]["hour"] < 0.01 and s["p_value"]["month"] == 1.0
    assert s["best_key"] == "hour"
    again = paper.hour_vs_month_separation(grid, n_permutations=500, seed=1)
    assert again["null_purity"] == s["null_purity"]  # seeded
    assert s["regdn_hours"] == [2, 3, 4] and s["regup_hours"] == [7, 8, 17]
    assert math.isclose(s["cells"], 24)


def test_dispatch_deployment_takes_the_engine_rates(demo_hourly):
    from gridminer import dispatch

    freq = dispatch.synthetic_frequency(900, seed=3)
    fleet = dispatch.Fleet(name=["f"], c_up_mw=[5.0], c_dn_mw=[5.0], ramp_up_mw_per_s=[1.0], ramp_dn_mw_per_s=[1.0])
    m = dispatch.replay(freq, fleet).metrics()
    d = deployment_rates(demo_hourly, "dispatch", frequency_hz=freq, fleet=fleet)
    assert d.source == "dispatch" and "dispatch engine" in d.description
    assert d.realised_up[0] == pytest.approx(m["deployment_rate_up"]) and d.realised_dn[0] == pytest.approx(m["deployment_rate_dn"])
    assert d.realised_up[0] < 0 < d.realised_dn[0]
    with pytest.raises(ValueError, match="needs frequency_hz"):
        deployment_rates(demo_hourly, "dispatch")


def test_dam_electricity_realised_and_known_at_offer(demo_hourly):
    econ = Economics(electricity_price_usd_per_mwh=None, electricity_adder_usd_per_mwh=5.0)
    rho = rate_of_return(demo_hourly, econ)
    np.testing.assert_allclose(rho, demo_hourly["btc_price_usd"] / 150.0 - demo_hourly["dam_usd_per_mwh"] - 5.0)
    known = rate_of_return(demo_hourly, econ, known_at_offer=True, window_days=7)
    lam_hat = trailing_same_hour_mean(demo_hourly, demo_hourly["dam_usd_per_mwh"], window_days=7, min_days=1)
    np.testing.assert_allclose(known, demo_hourly["btc_price_known_usd"] / 150.0 - lam_hat - 5.0)
    assert "hourly DAM price + $5/MWh" in econ.describe()


def test_sweep_over_machine_efficiency_uses_difficulty_and_subsidy(demo_hourly):
    dep = deployment_rates(demo_hourly)
    res = sweep(demo_hourly, dep, [40000.0], [21.5, 29.5], [50.0], energy_axis="efficiency_j_per_th")
    for i, eff in enumerate((21.5, 29.5)):
        econ = Economics(btc_price_usd=40000.0, energy_per_btc_mwh=None, efficiency_j_per_th=eff, electricity_price_usd_per_mwh=50.0)
        bt = backtest(demo_hourly, econ, dep, strategies=("month_hour_in_sample",))
        assert res.avg_profit_usd_per_mw_h[0, i, 0] == pytest.approx(bt.profit["month_hour_in_sample"].mean(), rel=1e-10)
    su, sd, _ = cell_worth_sums(demo_hourly, dep, [np.nan], [25.0], [np.nan], energy_axis="efficiency_j_per_th",
                                difficulty=30e12, convention="paper")
    su2, sd2, _ = cell_worth_sums_numpy(demo_hourly, dep, [np.nan], [25.0], [np.nan], energy_axis="efficiency_j_per_th",
                                        difficulty=30e12, convention="paper")
    np.testing.assert_allclose(su, su2, rtol=1e-11, atol=1e-7)
    np.testing.assert_allclose(sd, sd2, rtol=1e-11, atol=1e-7)
    with pytest.raises(ValueError, match="energy_axis"):
        sweep(demo_hourly, dep, [40000.0], [21.5], [50.0], energy_axis="joules")


def test_previous_year_out_of_sample_rule(demo_frames):
    f = demo.synthetic_market(seed=11, start="2020-01-01", end="2022-01-01")
    h = assemble_hourly(f["ercot_as_prices"], btc_price=f["btc_price"])
    dep = deployment_rates(h)
    est = expected_worth(h, Economics(), dep, "out_of_sample", oos_method="same_month_previous_year")
    y2020 = np.asarray(h["year"] == 2020)
    assert np.isnan(est.pi_up[y2020]).all()
    row = np.flatnonzero((h["year"] == 2021) & (h["month"] == 7) & (h["hour"] == 17))[0]
    cell = (h["year"] == 2020) & (h["month"] == 7) & (h["hour"] == 17)
    assert est.pi_up[row] == pytest.approx(h.loc[cell, "regup_usd_per_mw"].mean())
    bt = backtest(h, Economics(), dep, strategies=("month_hour_out_of_sample", "perfect_foresight"),
                  oos_method="same_month_previous_year")
    assert (bt.profit.loc[y2020, "month_hour_out_of_sample"] == 0).all()
    assert bt.information["month_hour_out_of_sample"] == "out_of_sample (same_month_previous_year)"
    with pytest.raises(ValueError, match="oos_method"):
        expected_worth(h, Economics(), dep, "out_of_sample", oos_method="oracle")


def test_partly_measured_deployment_says_how_gaps_are_filled(demo_hourly):
    h = demo_hourly.copy()
    h.loc[h.index[:100], "deployed_regup_mw"] = np.nan
    d = deployment_rates(h)
    assert d.source == "measured" and "100 of 8760 hours have no measurement" in d.description
    np.testing.assert_allclose(d.realised_up[:100], d.by_hour_up[h["hour"].to_numpy()[:100]])
