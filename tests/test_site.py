"""Site engine without the real data: schema errors, the merit order, ensembles agree with the engine."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gridminer import mining
from gridminer.config import ConfigError, load_toml
from gridminer.site import inputs
from gridminer.site.backtest import backtest, prepare, top_days_share
from gridminer.site.ensemble import (
    draw_scenarios,
    ensemble,
    ensemble_batch,
    run_scenario,
    scenario_draw,
    scenario_params,
)
from gridminer.site.schema import SiteConfig, resolve_machines

ALL = ["REGUP", "REGDN", "RRS", "ECRS", "NSPIN"]


def _cfg(**kw):
    base = {"machines": [{"name": "Antminer S19 XP", "mw": 6.0}, {"name": "Antminer S19j Pro", "units": 1000}],
            "contract": {"kind": "flat", "flat_usd_per_mwh": 50.0}, "pue": 1.1,
            "response": {"agc_4s_following": True, "frequency_relay": True, "ramp_mw_per_s": 5.0, "min_response_time_s": 0.2},
            "products": {"allowed": ALL}}
    base.update(kw)
    return SiteConfig.model_validate(base)


def _hourly(cfg, days=70, seed=1):
    idx = inputs.calendar_hours("2023-06-01", pd.Timestamp("2023-06-01") + pd.Timedelta(days=days))
    rng = np.random.default_rng(seed)
    h = pd.DataFrame(index=idx).join(inputs.local_keys(idx))
    d, hr = h["local_date"].to_numpy("datetime64[D]"), h["hour"].to_numpy(np.int64)
    for p in ALL:
        v = rng.lognormal(2.0, 1.2, len(idx))
        h[f"{p.lower()}_usd_per_mw"] = v
        h[f"{p.lower()}_known_usd_per_mw"] = inputs.same_hour_trailing_mean(d, hr, v, window_days=28, min_days=7, lag_days=1)
    h["btc_usd"] = 27000 * np.exp(np.cumsum(rng.normal(0, 0.002, len(idx))))
    h["btc_known_usd"] = np.r_[np.full(48, np.nan), h["btc_usd"].to_numpy()[:-48]]
    h["difficulty"] = h["difficulty_known"] = 52e12
    h["subsidy_btc"] = 6.25
    h["fee_share"] = h["fee_share_known"] = 0.03
    h["lam_usd_per_mwh"] = h["lam_known_usd_per_mwh"] = 50.0 + 40 * rng.random(len(idx))
    h["market_usd_per_mwh"] = h["lam_usd_per_mwh"]
    return h[h["local_date"] >= pd.Timestamp("2023-07-01")]


def test_machine_classes_resolve_units_pue_and_unknown_names():
    cfg = _cfg()
    cls = resolve_machines(cfg, mining.machines())
    assert cls[1]["mw_it"] == pytest.approx(1000 * 3068 / 1e6) and cls[1]["mw"] == pytest.approx(3.068 * 1.1)
    bad = _cfg(machines=[{"name": "Antminer S19 XPP", "mw": 1.0}])
    with pytest.raises(ValueError, match=r"machines\[0\]\.name: unknown machine 'Antminer S19 XPP'.*'Antminer S19 XP'"):
        resolve_machines(bad, mining.machines())


def test_site_toml_rejects_unknown_keys_and_negative_mw(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[[machines]]\nname = "Antminer S19 XP"\nmw = 1\ncolour = "red"\n[contract]\nflat_usd_per_mwh = 50\n')
    with pytest.raises(ConfigError, match="machines.0.colour"):
        load_toml(SiteConfig, f)
    f.write_text('[[machines]]\nname = "Antminer S19 XP"\nmw = -1\n[contract]\nflat_usd_per_mwh = 50\n')
    with pytest.raises(ConfigError, match="machines.0.mw"):
        load_toml(SiteConfig, f)


def test_merit_order_and_bounds():
    cfg = _cfg()
    h = _hourly(cfg)
    bt = backtest(cfg, h)
    p = bt.prepared
    # the less efficient class has the lower rho every hour; while both mine (rho >= 0) the larger worth of every product
    assert (p.rho_real[:, 1] < p.rho_real[:, 0]).all()
    both = p.rho_real[:, 1] >= 0
    assert 100 < both.sum() < len(both)
    assert (p.w_real[both, 1, :] >= p.w_real[both, 0, :] - 1e-9).all()
    tot = {s: bt.participation[s].sum() for s in bt.strategies}
    assert tot["perfect_foresight"] >= max(tot.values()) - 1e-6 and tot["never"] == 0.0
    per_hour_bound = np.nansum(np.maximum(np.nanmax(p.w_real, axis=2), 0) * p.capacity_mw, axis=1)
    np.testing.assert_allclose(bt.participation["perfect_foresight"].sum(axis=(1, 2)), per_hour_bound, rtol=1e-12)
    assert bt.mining["mine_only"].sum() <= bt.mining["mine_with_curtailment"].sum()
    c = bt.offers["month_hour_out_of_sample"]
    assert (c.sum(axis=2) <= p.capacity_mw + 1e-9).all()
    pick = np.where(c.sum(axis=2) > 0, np.argmax(c, axis=2), -1)
    assert (pick[:, 0] != pick[:, 1]).sum() > 10  # the classes decide differently in some hours: a step offer curve


def test_top_days_share():
    days = np.repeat(pd.date_range("2024-01-01", periods=200).to_numpy(), 24)
    profit = np.ones(len(days))
    profit[:24] = 100.0  # one storm day
    r = top_days_share(days, profit)
    assert r["top_1pct_days"] == 2 and r["best_day"] == "2024-01-01"
    assert r["best_day_share"] == pytest.approx(2400 / (2400 + 199 * 24))


def test_ensemble_batch_equals_engine_per_scenario():
    cfg = _cfg()
    h = _hourly(cfg)
    prep = prepare(cfg, h)
    n_days = int((h["local_date"].max() - h["local_date"].min()).days) + 1
    draws = draw_scenarios(4, n_days, seed=5)
    totals = ensemble_batch(prep, draws)
    rows = [scenario_params(h, scenario_draw(s, n_days, seed=5)) for s in range(4)]
    eng = ensemble(cfg, h, rows)
    np.testing.assert_allclose(totals, eng["total_usd"].to_numpy(), rtol=1e-11)
    assert run_scenario(cfg, h, {})["total_usd"] == pytest.approx(float(backtest(cfg, h, ["month_hour_out_of_sample"]).total_usd(
        "month_hour_out_of_sample").sum()), rel=1e-12)


def test_ensemble_batch_with_binding_caps_and_own_rates_equals_engine():
    """Caps that bind (RRS 1 MW, ECRS 2 MW, NSPIN 0.5 MW of a 10 MW site), a deployment rate of
    each product's own and a product order with NSPIN first: the exact capped path agrees with
    the engine scenario by scenario."""
    cfg = _cfg(products={"allowed": ["NSPIN", "REGUP", "REGDN", "RRS", "ECRS"],
                         "max_mw": {"RRS": 1.0, "ECRS": 2.0, "NSPIN": 0.5},
                         "deployment": {"RRS": -0.01, "ECRS": -0.02, "NSPIN": -0.03}})
    h = _hourly(cfg, days=50)
    prep = prepare(cfg, h)
    n_days = int((h["local_date"].max() - h["local_date"].min()).days) + 1
    totals = ensemble_batch(prep, draw_scenarios(3, n_days, seed=9))
    eng = ensemble(cfg, h, [scenario_params(h, scenario_draw(s, n_days, seed=9)) for s in range(3)])
    np.testing.assert_allclose(totals, eng["total_usd"].to_numpy(), rtol=1e-11)
    free = _cfg(products={"allowed": ["NSPIN", "REGUP", "REGDN", "RRS", "ECRS"],
                          "deployment": {"RRS": -0.01, "ECRS": -0.02, "NSPIN": -0.03}})
    uncapped = ensemble(free, h, [scenario_params(h, scenario_draw(s, n_days, seed=9)) for s in range(3)])
    assert (eng["total_usd"].to_numpy() < uncapped["total_usd"].to_numpy() - 1.0).all()  # the caps bind


def test_price_impact_never_pays_more_than_price_taking():
    from gridminer.site.run import price_impact_function

    cfg = _cfg()
    h = _hourly(cfg, days=50)
    f, texts = price_impact_function("elasticity:1.5")
    taker = backtest(cfg, h, ["month_hour_out_of_sample"])
    moved = backtest(cfg, h, ["month_hour_out_of_sample"], price_impact=f)
    a = taker.participation["month_hour_out_of_sample"].sum()
    b = moved.participation["month_hour_out_of_sample"].sum()
    assert b < a and texts and "elasticity" in texts[0]
    named = {t.split(":", 1)[0] for t in texts}  # every offered product's assumption is stated, not only the first
    assert len(named) >= 3 and all(n.startswith("Price impact (") for n in named)
    with pytest.raises(ValueError, match="--price-impact"):
        price_impact_function("curves")


def test_a_scenario_without_randomness_is_the_backtest():
    cfg = _cfg()
    h = _hourly(cfg, days=45)
    n_days = int((h["local_date"].max() - h["local_date"].min()).days) + 1
    kw = {"btc_vol_per_day": 0.0, "fee_share": (0.03, 0.03), "deployment_up": (-0.16, -0.16), "deployment_dn": (0.25, 0.25)}
    d = scenario_draw(0, n_days, seed=1, **kw)
    want = float(backtest(cfg, h, ["month_hour_out_of_sample"]).total_usd("month_hour_out_of_sample").sum())
    # the first two days too: their known BTC factor is the walk's start, 1
    assert run_scenario(cfg, h, scenario_params(h, d))["total_usd"] == pytest.approx(want, rel=1e-12)
    assert ensemble_batch(prepare(cfg, h), draw_scenarios(1, n_days, seed=1, **kw))[0] == pytest.approx(want, rel=1e-12)


def test_uncleared_part_of_an_offer_keeps_mining():
    cfg = _cfg()
    h = _hourly(cfg, days=50)
    s = "month_hour_out_of_sample"
    taker = backtest(cfg, h, [s])
    half = backtest(cfg, h, [s], price_impact=lambda prod, mw, price: (price, np.full(len(price), 0.5)))
    # the price is unchanged and half of every offer clears: half the worth (price and the cost of
    # deployment / curtailment alike), the other half mines as if not offered
    np.testing.assert_allclose(half.participation[s], 0.5 * taker.participation[s], rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(half.mining[s], taker.mining[s])
    same = backtest(cfg, h, [s], price_impact=lambda prod, mw, price: price)  # the price alone: all clears
    np.testing.assert_allclose(same.participation[s], taker.participation[s], rtol=1e-12)


def test_site_ensemble_tasks_serial_equal_parallel_and_the_batch_kernel(tmp_path):
    from gridminer.studies import StudyStore, run_study
    from gridminer.studies import ensembles as E

    cfg = _cfg()
    h = _hourly(cfg, days=60)
    ctx = E.SiteEnsembleContext(cfg, h)
    tasks = E.site_ensemble_tasks(6, seed=11, data_id="test")
    r1 = run_study(tasks, tmp_path / "a", study=E.SITE_STUDY, context=ctx, scheduler="serial", progress=False)
    r2 = run_study(tasks, tmp_path / "b", study=E.SITE_STUDY, context=ctx, workers=2, chunk_size=1, progress=False)
    assert (r1.computed, r2.computed, r2.missing) == (6, 6, 0)
    assert run_study(tasks, tmp_path / "b", study=E.SITE_STUDY, context=ctx, workers=2, progress=False).computed == 0

    def read(d):
        st = StudyStore(d)
        st.open(E.SITE_STUDY)
        return st.read().sort_values("scenario").reset_index(drop=True).drop(columns=["task_key"])

    a, b = read(tmp_path / "a"), read(tmp_path / "b")
    pd.testing.assert_frame_equal(a, b)
    # scenario i is the same drawn alone (one task) or with the others (the batch kernel)
    draws = draw_scenarios(6, ctx.n_days, seed=11)
    np.testing.assert_allclose(a["total_usd"].to_numpy(), ensemble_batch(prepare(cfg, h), draws), rtol=1e-11)
    np.testing.assert_allclose(a["eps_up"].to_numpy(), draws["eps_up"], rtol=0)
    assert a["total_usd"].nunique() == 6 and (a["fee_share"].between(0.0, 0.1)).all()
    q = E.site_quantiles(a)
    row = q.set_index("metric").loc["total_usd"]
    assert row["q50"] == pytest.approx(a["total_usd"].median()) and row["scenarios"] == 6
    assert row["share_below_zero"] == pytest.approx((a["total_usd"] < 0).mean())
    with pytest.raises(ValueError, match=r"--fee-share: expected 0 <= low <= high <= 0.99, got 0.2, 0.1"):
        E.site_ensemble_tasks(3, fee_share=(0.2, 0.1))
    with pytest.raises(ValueError, match="--scenarios: expected a positive integer, got 0"):
        E.site_ensemble_tasks(0)
