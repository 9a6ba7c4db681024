"""Site engine on the real data: the paper's case, an independent naive loop, no look-ahead, the sample.

The naive loop below is written from the formulas (paper Eqs. mining_return, w_up, w_dn,
optimal_c generalised per product and class) in plain Python over hours; it shares no code
with gridminer.site.
"""

from __future__ import annotations

import datetime
import re
from collections import defaultdict

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from gridminer import data, participation
from gridminer.cli import app
from gridminer.site import load_site, run_backtest, study_table
from gridminer.site.backtest import prepare
from gridminer.site.engine import offer_mw
from gridminer.site.schema import SiteConfig

EX = "src/gridminer/examples/site.toml"
ALL = ["REGUP", "REGDN", "RRS", "ECRS", "NSPIN"]


def _site(machines, products=ALL, **kw):
    return SiteConfig.model_validate({
        "name": "test", "machines": machines, "contract": {"kind": "flat", "flat_usd_per_mwh": 50.0},
        "response": {"agc_4s_following": True, "frequency_relay": True, "ramp_mw_per_s": 5.0, "min_response_time_s": 0.2},
        "products": {"allowed": products, "deployment": {"REGUP": -0.16, "REGDN": 0.25}}, **kw})


def test_two_product_paper_case_equals_participation_decide(real_store):
    cfg = _site([{"name": "Antminer S19 XP", "mw": 10.0}], ["REGUP", "REGDN"], mining={"difficulty": "daily_mean"})
    hourly, span = study_table(cfg, "2019-01-01", "2023-01-01", store=real_store)
    assert span["used"] == ["2019-01-01", "2022-12-31"]
    p = prepare(cfg, hourly)
    c = offer_mw("month_hour_out_of_sample", w_known=p.w_known, w_real=p.w_real, capacity_mw=p.capacity_mw)
    wu = participation.worth_up(hourly["regup_known_usd_per_mw"].to_numpy(), p.rho_known[:, 0], -0.16)
    wd = participation.worth_dn(hourly["regdn_known_usd_per_mw"].to_numpy(), p.rho_known[:, 0], 0.25)
    _, cu, cd, _ = participation.decide(wu, wd, 10.0)
    assert np.array_equal(c[:, 0, 0], cu) and np.array_equal(c[:, 0, 1], cd)
    assert (cu > 0).sum() > 1000 and (cu == 0).sum() > 1000  # Reg-Up in some hours, nothing in others
    # the same hours and information set as the case study's out-of-sample rule
    from gridminer.casestudy.deployment import deployment_rates
    from gridminer.casestudy.market import assemble_hourly, select_period
    from gridminer.casestudy.worth import Economics, expected_worth

    frames = {s: data.load(s, store=real_store) for s in ("ercot_as_prices", "btc_price", "btc_difficulty")}
    h2 = select_period(assemble_hourly(frames["ercot_as_prices"], btc_price=frames["btc_price"],
                                       btc_difficulty=frames["btc_difficulty"]), "2019-01-01", "2023-01-01")
    econ = Economics(energy_per_btc_mwh=None, efficiency_j_per_th=21.5, electricity_price_usd_per_mwh=50.0)
    est = expected_worth(h2, econ, deployment_rates(h2, "paper_2022_flat"), "out_of_sample")
    assert list(h2.index) == list(hourly.index)
    np.testing.assert_allclose(p.w_known[:, 0, 0], est.w_up, rtol=0, atol=1e-8, equal_nan=True)
    np.testing.assert_allclose(p.w_known[:, 0, 1], est.w_dn, rtol=0, atol=1e-8, equal_nan=True)


# ----------------------------------------------------------------------------- naive loop
def _naive(real_store, classes, start, end, window=28, min_days=7, flat=50.0, eps=None):
    """Plain-Python hour-by-hour backtest of the out-of-sample rule; returns {(year, product): $} and per year totals."""
    eps = eps or {"REGUP": -0.16, "REGDN": 0.25, "RRS": 0.0, "ECRS": 0.0, "NSPIN": 0.0}
    t0 = pd.Timestamp(start).tz_localize("America/Chicago").tz_convert("UTC")
    t1 = pd.Timestamp(end).tz_localize("America/Chicago").tz_convert("UTC")
    asp = data.load("ercot_as_prices", t0 - pd.Timedelta(days=40), t1, store=real_store)
    price = defaultdict(dict)  # utc hour -> product -> $/MW
    for t, prod, v in zip(asp["interval_start_utc"], asp["product"], asp["price_usd_per_mw"]):
        price[pd.Timestamp(t)][prod] = float(v)
    btc = {pd.Timestamp(d).tz_localize(None).normalize(): float(v) for d, v in
           zip(data.load("btc_price", store=real_store)["date"], data.load("btc_price", store=real_store)["price_usd"])}
    dd = data.load("btc_difficulty", store=real_store)
    diff = {pd.Timestamp(d).tz_localize(None).normalize(): float(v) for d, v in zip(dd["date"], dd["difficulty"])}
    dh = data.btc_difficulty_hourly(t0, t1, store=real_store)
    diff_h = {pd.Timestamp(t): float(v) for t, v in zip(dh["interval_start_utc"], dh["difficulty"])}

    def last(table, day):
        for back in range(10):
            v = table.get(day - pd.Timedelta(days=back))
            if v is not None:
                return v
        return None

    # same-hour daily values (a fall-back day's repeated hour averaged)
    hours = pd.date_range(t0 - pd.Timedelta(days=40), t1, freq="h", inclusive="left")
    local = hours.tz_convert("America/Chicago")
    keys = list(zip(local.date, local.hour, local.year))
    day_hour = defaultdict(lambda: defaultdict(list))
    for t, (d, h, _) in zip(hours, keys):
        for prod, v in price.get(t, {}).items():
            day_hour[prod][(d, h)].append(v)
    trail = {}

    def expected(prod, d, h):
        if (prod, d, h) not in trail:
            vals = []
            for back in range(1, window + 1):
                x = day_hour[prod].get((d - datetime.timedelta(days=back), h))
                if x:
                    vals.append(sum(x) / len(x))
            trail[(prod, d, h)] = round(sum(vals) / len(vals), 9) if len(vals) >= min_days else None
        return trail[(prod, d, h)]

    halving_2020 = pd.Timestamp("2020-05-11 19:23:43", tz="UTC")
    halving_2024 = pd.Timestamp("2024-04-20 00:09:27", tz="UTC")
    out = defaultdict(float)
    choices = []
    for t, (d, h, y) in zip(hours, keys):
        if t < t0 or not price.get(t):
            continue
        utc_day = t.tz_localize(None).normalize()
        op2 = pd.Timestamp(d) - pd.Timedelta(days=2)
        sub = 3.125 if t >= halving_2024 else (6.25 if t >= halving_2020 else 12.5)
        hour_choice = []
        for eff, mw in classes:
            def rho(u, dif, eff=eff, sub=sub):
                e = eff * dif * 2.0**32 / 1e12 / 3.6e9 / sub
                return u / e - flat
            r_real = rho(last(btc, utc_day), diff_h[t])
            r_known = rho(last(btc, op2), last(diff, op2))
            best, best_w = None, 0.0
            for prod in ALL:
                pi_hat = expected(prod, d, h)
                if pi_hat is None:
                    continue
                if prod == "REGDN":
                    w = pi_hat + r_known * (eps[prod] - (1.0 if r_known >= 0 else 0.0))
                else:
                    w = pi_hat + r_known * (eps[prod] + (1.0 if r_known < 0 else 0.0))
                if w > best_w:
                    best, best_w = prod, w
            out[(y, "mining")] += mw * max(r_real, 0.0)
            hour_choice.append(best)
            if best is not None:
                pi = price[t][best]
                if best == "REGDN":
                    w_real = pi + r_real * (eps[best] - (1.0 if r_real >= 0 else 0.0))
                else:
                    w_real = pi + r_real * (eps[best] + (1.0 if r_real < 0 else 0.0))
                out[(y, best)] += mw * w_real
        choices.append(tuple(hour_choice))
    return out, choices


def _engine(real_store, cfg, start, end):
    res = run_backtest(cfg, start, end, store=real_store, strategies=["month_hour_out_of_sample"])
    return pd.DataFrame(res["per_year"]).set_index("year"), res


@pytest.mark.parametrize("fleet", ["s19xp", "two_class"])
def test_site_backtest_equals_naive_loop(real_store, fleet):
    if fleet == "s19xp":
        machines, classes = [{"name": "Antminer S19 XP", "mw": 10.0}], [(21.5, 10.0)]
    else:
        machines = [{"name": "Antminer S19 XP", "mw": 6.0}, {"name": "Antminer S19j Pro", "mw": 4.0}]
        classes = [(21.5, 6.0), (29.5, 4.0)]
    cfg = _site(machines)
    per_year, res = _engine(real_store, cfg, "2019-01-01", "2027-01-01")
    assert res["span"]["used"] == ["2019-01-01", "2026-10-25"] and res["span"]["clipped"]
    naive, choices = _naive(real_store, classes, "2019-01-01", "2026-10-26")
    assert sorted(per_year.index) == list(range(2019, 2027))
    for y in range(2019, 2027):
        row = per_year.loc[y]
        assert row["mining_usd"] == pytest.approx(naive[(y, "mining")], rel=1e-9, abs=1e-6)
        for prod in ALL:
            assert row[f"{prod}_usd"] == pytest.approx(naive[(y, prod)], rel=1e-9, abs=1e-6), (y, prod)
        assert row["total_usd"] == pytest.approx(naive[(y, "mining")] + sum(naive[(y, p)] for p in ALL), rel=1e-9)
    if fleet == "two_class":  # the merit order matters: in some hours the classes decide differently
        assert sum(1 for c in choices if c[0] != c[1]) > 100


# ----------------------------------------------------------------------------- no look-ahead
@pytest.mark.parametrize("day", ["2025-04-10", "2026-10-20"])
def test_offer_uses_nothing_after_the_offer_time(real_store, day):
    from gridminer.site import inputs
    from gridminer.site.offer import known_before, offer

    cfg = load_site(EX)
    frames = inputs.load_frames(cfg, pd.Timestamp(day) - pd.Timedelta(days=5), pd.Timestamp(day) + pd.Timedelta(days=20),
                                real_store)
    table, _ = offer(cfg, day, frames=frames)
    cut = known_before(day)
    bumped, n_changed = {}, 0
    for name, df in frames.items():
        df = df.copy()
        if "interval_start_utc" in df.columns:
            t = pd.to_datetime(df["interval_start_utc"], utc=True)
            later = t >= (cut["daily_before"].tz_localize("UTC") if name.startswith("btc_") else cut["ercot_before_utc"])
        else:
            later = pd.to_datetime(df["date"]).dt.tz_localize(None) >= cut["daily_before"]
        col = next(c for c in df.columns if df[c].dtype.kind == "f")
        df.loc[later, col] = df.loc[later, col] * 7.0 + 1000.0
        n_changed += int(later.sum())
        bumped[name] = df
    assert n_changed > 100
    table2, _ = offer(cfg, day, frames=bumped)
    pd.testing.assert_frame_equal(table, table2)
    mw = table[[c for c in table.columns if c.startswith("total|")]].to_numpy()
    assert len(table) == 24 and mw.sum() > 0 and (mw.sum(axis=1) <= 10.0 * 1.05 + 1e-9).all()


# ----------------------------------------------------------------------------- sample + CLI
def test_sample_site_runs_backtest_and_offer(real_store, tmp_path):
    r = CliRunner().invoke(app, ["site", "backtest", EX, "--start", "2023-06-01", "--end", "2023-08-01",
                                 "--store", str(real_store), "--out", str(tmp_path / "bt")])
    assert r.exit_code == 0, r.output
    for f in ("tables/per_year.csv", "tables/per_year.parquet", "results.json", "site.toml", "report.html"):
        assert (tmp_path / "bt" / f).exists(), f
    r = CliRunner().invoke(app, ["site", "offer", EX, "--date", "2025-04-10", "--store", str(real_store), "--json"])
    assert r.exit_code == 0, r.output
    import json

    js = json.loads(r.stdout[r.stdout.index("{"):])
    assert len(js["hours"]) == 24 and js["date"] == "2025-04-10"


def test_uri_reserve_income_is_stated_as_an_upper_bound(real_store):
    """Winter Storm Uri's EEA 3 (2021-02-15..19): the RRS / Non-Spin income of those days is
    named with its share, because Load Resources carrying reserves may be deployed in an EEA."""
    cfg = load_site(EX)
    res = run_backtest(cfg, "2021-01-01", "2021-04-01", store=real_store, strategies=["month_hour_out_of_sample"])
    bt = res["_backtest"]
    h = bt.hourly_frame("month_hour_out_of_sample")
    days = bt.prepared.hourly["local_date"].to_numpy("datetime64[D]")
    eea = (days >= np.datetime64("2021-02-15")) & (days <= np.datetime64("2021-02-19"))
    part = bt.participation["month_hour_out_of_sample"]
    j = [i for i, q in enumerate(bt.prepared.products) if q in ("RRS", "NSPIN")]
    share = part[eea][:, :, j].sum() / part.sum()
    assert len(h) == len(days) and share > 0.5  # most of the quarter's participation P&L
    note = next(n for n in res["notes"] if "EEA days" in n)
    assert note.startswith(f"month_hour_out_of_sample: {share:.0%} of the participation P&L")
    assert "2021-02-15..2021-02-19 EEA 3" in note and "upper bound" in note


def test_sample_site_ensemble_on_the_store_resumes_and_matches_the_engine(real_store, tmp_path):
    import json

    from gridminer.site import load_site
    from gridminer.site.ensemble import run_scenario, scenario_draw, scenario_params
    from gridminer.site.run import study_table

    args = ["site", "ensemble", EX, "--start", "2024-03-01", "--end", "2024-06-01", "--store", str(real_store),
            "--scenarios", "3", "--seed", "4", "--workers", "1", "--out", str(tmp_path / "ens"), "--json"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    js = json.loads(r.stdout[r.stdout.index("{"):])
    assert js["runs"][0]["computed"] == 3 and js["span"]["used"] == ["2024-03-01", "2024-05-31"]
    rows = pd.read_csv(tmp_path / "ens" / "site_ensemble.csv")
    assert (tmp_path / "ens" / "site_ensemble.png").stat().st_size > 10_000
    # scenario 2 through the engine by hand: the same total (the April 2024 halving is inside the span)
    cfg = load_site(EX)
    h, _ = study_table(cfg, "2024-03-01", "2024-06-01", store=real_store)
    n_days = int((h["local_date"].max() - h["local_date"].min()).days) + 1
    want = run_scenario(cfg, h, scenario_params(h, scenario_draw(2, n_days, seed=4)))["total_usd"]
    assert rows.set_index("scenario").loc[2, "total_usd"] == pytest.approx(want, rel=1e-9)
    r2 = CliRunner().invoke(app, args)
    assert r2.exit_code == 0 and json.loads(r2.stdout[r2.stdout.index("{"):])["runs"][0]["computed"] == 0
    bad = CliRunner().invoke(app, [*args[:-1], "--deployment-up", "0.1,0.2"])
    assert bad.exit_code == 2 and "--deployment-up: expected -1 <= low <= high <= 0, got 0.1, 0.2" in bad.output


BAD = {
    "unknown_machine": ('[[machines]]\nname = "Antminer S19 XPP"\nmw = 5\n', "machines[0].name", "Antminer S19 XP"),
    "negative_mw": ('[[machines]]\nname = "Antminer S19 XP"\nmw = -5\n', "machines.0.mw", ">= 0"),
}


@pytest.mark.parametrize("case", ["unknown_machine", "negative_mw", "undeliverable", "settlement_point", "no_data"])
def test_bad_site_inputs_exit_2_naming_the_field(real_store, tmp_path, case):
    base = '[contract]\nkind = "flat"\nflat_usd_per_mwh = 50\n[response]\nagc_4s_following = true\n'
    args = ["--start", "2022-01-01", "--end", "2022-02-01"]
    machines = '[[machines]]\nname = "Antminer S19 XP"\nmw = 5\n'
    if case in BAD:
        text, field, expect = BAD[case][0] + base, BAD[case][1], BAD[case][2]
    elif case == "undeliverable":
        text = machines + base.replace("true", "false") + '[products]\nallowed = ["REGUP"]\n'
        field, expect = "products.allowed", "REGUP cannot be delivered"
    elif case == "settlement_point":
        text = machines + '[contract]\nkind = "index"\nsettlement_point = "HB_NOWHERE"\n[response]\nagc_4s_following = true\n'
        field, expect = "contract.settlement_point", "HB_HUBAVG"
    else:
        text, field, expect = machines + base, "--start/--end", "no data"
        args = ["--start", "2012-01-01", "--end", "2012-02-01"]
    f = tmp_path / "site.toml"
    f.write_text(text)
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["site", "backtest", str(f), *args, "--store", str(real_store), "--out", str(out)])
    assert r.exit_code == 2, r.output
    msg = " ".join(r.output.split())
    assert field in msg and expect in msg, msg
    assert not out.exists()
    if case == "no_data":  # where the store's data is, not an empty window's "None .. None"
        assert re.search(r"REGUP, REGDN: none \(the store's ercot_as_prices spans operating days 2019-01-01 \.\. 20\d\d-", msg), msg
        assert re.search(r"btc_price: none \(the store's btc_price spans UTC days \d{4}-\d\d-\d\d \.\. 20", msg), msg
        assert "None" not in msg


@pytest.mark.parametrize("day", ["2031-06-01", "2012-06-01"])
def test_offer_outside_the_data_names_where_the_prices_are(real_store, day):
    r = CliRunner().invoke(app, ["site", "offer", EX, "--date", day, "--store", str(real_store)])
    assert r.exit_code == 2, r.output
    msg = " ".join(r.output.split())
    assert f"--date {day}: the offer's inputs are missing" in msg and "None" not in msg
    assert "no AS price is known at the offer time" in msg
    assert re.search(r"the store's ercot_as_prices span operating days 2019-01-01 \.\. 20\d\d-\d\d-\d\d\)", msg), msg


def test_fixed_energy_per_btc_warning(real_store):
    from gridminer.site.economics import fixed_energy_warning, implied_energy_per_btc

    # 2024 (difficulty ~70-110 T, the April halving): an S19 XP needs several times the paper's 150 MWh/BTC
    mean, lo, hi = implied_energy_per_btc(21.5, "2024-01-01", "2025-01-01", store=real_store)
    assert 450 < mean < 800 and lo < 350 and hi > 800
    w = fixed_energy_warning(150.0, "2024-01-01", "2025-01-01", store=real_store)
    assert w is not None and "25%" in w and "--machine" in w
    # winter 2022/23, the paper's Table II conditions (D = 39.35 T, 6.25 BTC): 150 is close
    assert fixed_energy_warning(150.0, "2022-11-01", "2023-03-01", store=real_store) is None


def test_index_contract_outside_the_data_is_a_no_data_error_not_an_unknown_point(real_store, tmp_path):
    f = tmp_path / "site.toml"
    f.write_text('[[machines]]\nname = "Antminer S19 XP"\nmw = 5\n[contract]\nkind = "index"\nsettlement_point = "HB_WEST"\n'
                 '[response]\nagc_4s_following = true\n')
    r = CliRunner().invoke(app, ["site", "backtest", str(f), "--start", "2012-01-01", "--end", "2012-02-01",
                                 "--store", str(real_store), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    msg = " ".join(r.output.split())
    assert "--start/--end: no data for 2012-01-01 .. 2012-01-31" in msg and "is not in the store" not in msg, msg
    assert re.search(r"energy price at HB_WEST: none \(the store's ercot_dam_spp spans operating days 2019-01-01 \.\. ", msg), msg
    assert not (tmp_path / "out").exists()
