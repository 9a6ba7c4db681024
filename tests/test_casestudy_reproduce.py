"""``gridminer reproduce`` end to end: files written, report structure, missing data, offline stop."""

from __future__ import annotations

import json
import time
from html.parser import HTMLParser
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gridminer.casestudy.reproduce import ReproduceConfig
from gridminer.cli import app
from gridminer.config import load_toml

FIGURES = ("capacity_deployed", "reg_prices", "profit_margin_example", "max_reward", "choices_BTC_scenarios",
           "profit_per_BTC_and_energy", "profit_per_BTC_and_electricity_price", "strategy_comparison", "cumulative_profit")
KEYS = ("table1", "energy_per_btc_mwh", "share_hours_price_above_usd_per_mw", "potential_profit", "strategies", "data_span")
VOID = {"meta", "img", "br", "hr", "link", "input", "col", "source", "wbr", "area", "base", "embed", "param", "track"}


class _Checker(HTMLParser):
    def __init__(self):
        super().__init__()
        self.stack, self.errors, self.refs, self.external = [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.refs.append(a.get("src"))
        if tag == "a" and a.get("href"):
            self.refs.append(a["href"])
        if tag in ("script", "link"):
            self.external.append(tag)
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"unexpected </{tag}> with open {self.stack[-3:]}")
        else:
            self.stack.pop()


def _check_outputs(out: Path) -> tuple[dict, str]:
    for name in ("report.html", "results.json", "config.toml"):
        assert (out / name).is_file(), name
    for f in FIGURES:
        for ext in ("png", "svg"):
            assert (out / "figures" / f"{f}.{ext}").stat().st_size > 1000, (f, ext)
    text = (out / "report.html").read_text(encoding="utf-8")
    chk = _Checker()
    chk.feed(text)
    chk.close()
    assert text.startswith("<!DOCTYPE html>")
    assert not chk.errors, chk.errors[:5]
    assert not chk.stack, chk.stack
    assert not chk.external  # self-contained: no scripts or stylesheets to fetch
    # figures are embedded: the page moved alone still shows them
    assert len([r for r in chk.refs if r.startswith("data:image/png;base64,")]) >= len(FIGURES)
    for ref in (r for r in chk.refs if not r.startswith("data:")):
        assert not ref.startswith(("http:", "https:", "/")), ref
        assert (out / ref).is_file(), ref
    results = json.loads((out / "results.json").read_text())
    for k in KEYS:
        assert k in results, k
    cfg = load_toml(ReproduceConfig, out / "config.toml")
    assert cfg.mwh_per_btc == 150.0 and cfg.electricity_usd_per_mwh == 50.0
    return results, text


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    res = CliRunner().invoke(app, ["reproduce", "--demo", "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    return out


def test_demo_end_to_end_is_marked_synthetic(demo_out):
    out = demo_out
    results, text = _check_outputs(out)
    assert results["synthetic"] is True
    assert "SYNTHETIC DATA" in text
    svg = (out / "figures" / "max_reward.svg").read_text()
    assert "SYNTHETIC DATA" in svg
    assert results["assumptions"]["deployment_source"] == "measured"  # the demo market carries deployments
    assert set(results["strategies"]) == {"never", "month_hour_in_sample", "month_hour_out_of_sample", "always_regup",
                                          "perfect_foresight", "risk_aware_cvar"}


def test_offline_without_data_stops_fast_naming_data_and_demo(tmp_path):
    t0 = time.perf_counter()
    res = CliRunner().invoke(app, ["reproduce", "--store", str(tmp_path / "empty"), "--out", str(tmp_path / "o"),
                                   "--no-fetch", "--quiet"])
    assert res.exit_code == 2
    msg = " ".join(res.output.split())  # rich wraps long lines
    assert "--data DIR" in msg and "--demo" in msg
    assert time.perf_counter() - t0 < 30  # "within seconds" (generous for a loaded CI machine)


def test_missing_btc_renders_the_rest_and_names_the_gap(tmp_path, shared_data):
    from gridminer import data

    store = tmp_path / "store"
    data.import_paths([shared_data / "ercot" / "as_prices"], store=store)
    out = tmp_path / "partial"
    res = CliRunner().invoke(app, ["reproduce", "--store", str(store), "--out", str(out), "--no-fetch", "--quiet"])
    assert res.exit_code == 0, res.output
    results, text = _check_outputs(out)
    assert "btc_price" in results["missing"]
    assert "btc_price missing" in results["missing"]["strategies"]
    assert results["strategies"] is None and results["potential_profit"] is None
    assert results["table1"]["REGUP"]["mean_price_usd_per_mw"] == 21.67  # the rest still computed
    assert results["data_span"]["btc_price"]["available"] is False
    assert "Not drawn" in (out / "figures" / "max_reward.svg").read_text()
    assert "btc_price missing" in text


@pytest.mark.slow
def test_reproduce_from_shared_data_end_to_end(tmp_path, shared_data):
    out = tmp_path / "X"
    res = CliRunner().invoke(app, ["reproduce", "--data", str(shared_data), "--store", str(tmp_path / "store"),
                                   "--out", str(out), "--quiet", "--strict"])
    assert res.exit_code == 0, res.output
    results, text = _check_outputs(out)
    assert results["synthetic"] is False and "SYNTHETIC DATA" not in text
    # the configuration saved is the one used (absolute data folder, resolved store);
    # results.json written once with the total time; no temporary files left
    saved = load_toml(ReproduceConfig, out / "config.toml")
    assert saved.data_dir == str(shared_data.resolve()) and saved.store == str((tmp_path / "store").resolve())
    assert results["timings_s"]["total"] >= results["timings_s"]["report"] > 0
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    # the public record lacks procured and deployed quantities; the report names them
    assert set(results["missing"]) == {"capacity_deployed", "table1_procured", "freq_reg"}
    assert results["missing"]["capacity_deployed"].startswith(
        "ercot_as_procured / ercot_as_plan and ercot_regulation_deployed missing for 2019-01-01..2023-01-01")
    assert "REGUP, REGDN" in results["missing"]["table1_procured"] and "2022" in results["missing"]["table1_procured"]
    assert "Missing inputs" in text
    # the example window's length is stated (5 days; the paper's text says "4-day")
    import html

    assert "(5 operating days, Central time)" in text and "'4-day example'" in html.unescape(text)
    assert "Jun 28 – Jul 2, 2022 (5 days)" in (out / "figures" / "profit_margin_example.svg").read_text()
    assert [results["table1"][p]["mean_price_usd_per_mw"] for p in ("REGUP", "REGDN", "RRS", "NSPIN")] == [21.67, 8.46, 20.31, 22.49]
    # the store has no deployments, so the rate is the paper's assumption -- and says so (the value itself
    # is the assumption fed back: what can fail is which source was picked and how it is labelled)
    assert results["data_span"]["ercot_regulation_deployed"]["available"] is False
    assert results["assumptions"]["deployment_source"] == "paper_2022_flat"
    assert results["table1"]["REGUP"]["source"]["deployment_rate"].startswith("assumption (paper_2022_flat)")
    assert round(results["energy_per_btc_mwh"]["Antminer S19 XP"]["paper"]) == 147
    assert round(100 * results["share_hours_price_above_usd_per_mw"]["REGUP"]["100"]["2019-2022"], 3) == 2.333
    for s, v in results["strategies"].items():
        for y, p in v["annual_profit_usd_per_mw"].items():
            assert results["strategies"]["perfect_foresight"]["annual_profit_usd_per_mw"][y] >= p - 1e-6, (s, y)
    f = results["findings"]
    assert f["fewer_profitable_hours_higher_mean_after_split"]["holds"] is True
    assert f["more_neither_as_btc_rises"]["holds"] is True
    # hour of day separates beyond chance and better than month, but year-month separates more
    # ... under the paper's flat assumptions; with the hourly DAM electricity price hour wins, so no yes/no verdict
    assert f["regup_vs_regdn_separated_by_hour"]["holds"] is None
    assert f["regup_vs_regdn_separated_by_hour"]["holds_by_assumption"]["dam_electricity"] is True
    assert f["regup_vs_regdn_separated_by_hour"]["holds_vs_month_of_year"] is True
    assert f["regup_at_highest_btc_only_under_stress"]["holds"] is True
    # the paper's "$165/MW average after Feb 2021" is not reproduced; the report must say so plainly
    m = f["mean_potential_profit_after_split_usd_per_mw"]
    assert m["holds"] is False
    assert m["mean_positive_usd_per_mw"]["from 2021-02"] == pytest.approx(769.45, abs=0.01)
    assert m["nearest_after_split"] == "per_hour_from_2021-02_without_uri"
    assert results["potential_profit_definitions"]["per_hour_whole_span"]["mean_positive_usd_per_mw"] == pytest.approx(152.37, abs=0.01)
    assert "per_hour_from_2021-02_without_uri" in text and "117.23" in text
    assert "is <b>NOT reproduced</b>" in text
    assert results["data_span"]["ercot_regulation_deployed"]["available"] is False
    import pandas as pd

    cells = pd.read_csv(out / results["tables"]["expected_worth_in_sample"])
    assert len(cells) == 48 * 24 and cells["n_hours"].sum() == 35064
    hourly = pd.read_csv(out / results["tables"]["strategies_hourly"])
    assert len(hourly) == 35064 and (hourly["never_usd_per_mw"] == 0).all()
    assert "ercot_as_prices" in results["data_span"] and results["data_span"]["btc_price"]["first"].startswith("2017-01-01")


def test_config_file_is_validated_and_round_trips(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('demo = true\nmwh_per_btcc = 150\n')
    res = CliRunner().invoke(app, ["reproduce", "--config", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "mwh_per_btcc" in " ".join(res.output.split())
    bad.write_text('demo = true\nelectricity_source = "rtm"\n')
    res = CliRunner().invoke(app, ["reproduce", "--config", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "electricity_source" in " ".join(res.output.split())
    for text, msg in (('start = "2022-13-01"', "start: Value error, expected an operating day YYYY-MM-DD (Central time), "
                                               "got '2022-13-01'"),
                      ('start = "2022-01-01T05:00"', "expected an operating day YYYY-MM-DD"),
                      ('start = "2022-06-01"\nend = "2022-01-01"', "the analysis span 2022-06-01..2022-01-01 is empty")):
        bad.write_text(f"demo = true\n{text}\n")
        res = CliRunner().invoke(app, ["reproduce", "--config", str(bad), "--out", str(tmp_path / "o")])
        assert res.exit_code == 2 and msg in " ".join(res.output.split()), res.output
        assert not (tmp_path / "o").exists()
    res = CliRunner().invoke(app, ["reproduce", "--data", str(tmp_path / "nope"), "--store", str(tmp_path / "s"),
                                   "--out", str(tmp_path / "o"), "--quiet"])
    assert res.exit_code == 2 and "no such folder" in " ".join(res.output.split())


def test_config_overrides_reach_the_results(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('demo = true\nstart = "2020-07-01"\nend = "2021-07-01"\nmwh_per_btc = 200.0\n'
                   'electricity_usd_per_mwh = 70.0\nscenario_btc_usd = [30000.0, 90000.0]\ncapacity_mw = 2.5\n')
    out = tmp_path / "o"
    res = CliRunner().invoke(app, ["reproduce", "--config", str(cfg), "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    r = json.loads((out / "results.json").read_text())
    assert "200 MWh/BTC" in r["assumptions"]["economics"] and "$70/MWh" in r["assumptions"]["economics"]
    assert set(r["choice_shares"]) == {"Historical BTC", "$30k/BTC", "$90k/BTC"}
    assert set(r["strategies"]["never"]["annual_profit_usd_per_mw"]) == {"2020", "2021"}
    saved = load_toml(ReproduceConfig, out / "config.toml")
    assert saved.capacity_mw == 2.5 and saved.start == "2020-07-01" and saved.demo is True
    assert "total" in r["timings_s"] and saved.store is None  # the demo uses no store
    # a custom period: the paper's checks (2019-2022) are left out of the page
    page = (out / "report.html").read_text(encoding="utf-8")
    assert r["assumptions"]["paper_period"] is False
    assert "The paper's findings</h2>" in page and "findings, checked" not in page and "NOT reproduced" not in page


def test_sweeps_follow_dam_electricity_and_carry_their_own_note(tmp_path):
    """with electricity_source = "dam" the base-case sweeps use the hourly DAM price
    (the electricity sweep stays flat by construction), and sweep figures do not carry the
    base case's footer."""
    runs = {}
    for src in ("flat", "dam"):
        cfg = tmp_path / f"{src}.toml"
        cfg.write_text(f'demo = true\nstart = "2021-01-01"\nend = "2021-05-01"\nelectricity_source = "{src}"\n')
        out = tmp_path / src
        res = CliRunner().invoke(app, ["reproduce", "--config", str(cfg), "--out", str(out), "--quiet"])
        assert res.exit_code == 0, res.output
        runs[src] = (json.loads((out / "results.json").read_text()), out)
    (flat, _), (dam, out) = runs["flat"], runs["dam"]
    assert dam["sweeps"]["electricity_base"] == "hourly DAM price at HB_HUBAVG"
    assert flat["sweeps"]["electricity_base"] == "flat electricity $50/MWh"
    assert dam["sweeps"]["avg_profit_usd_per_mw_h_by_mwh_per_btc"] != flat["sweeps"]["avg_profit_usd_per_mw_h_by_mwh_per_btc"]
    assert dam["sweeps"]["avg_profit_usd_per_mw_h_by_electricity_usd_per_mwh"] == \
        flat["sweeps"]["avg_profit_usd_per_mw_h_by_electricity_usd_per_mwh"]
    svg = (out / "figures" / "profit_per_BTC_and_energy.svg").read_text()
    assert "BTC price swept" in svg and "hourly DAM price" in svg and "historical daily BTC close" not in svg
    svg = (out / "figures" / "profit_per_BTC_and_electricity_price.svg").read_text()
    assert "flat by construction" in svg and "historical daily BTC close" not in svg


@pytest.mark.browser
def test_report_renders_in_headless_chromium(demo_out):
    """The demo page in a real browser: no console error, every image decoded, no horizontal
    overflow at 1,024 and 1,400 px, each section heading present, figure notes >= 12 px."""
    from browser_probe import assert_page_ok

    assert_page_ok(demo_out / "report.html")


def test_empty_store_tries_the_fetcher_and_stops_with_advice(tmp_path, monkeypatch):
    from gridminer import data
    from gridminer.casestudy.reproduce import MissingDataError, load_inputs

    calls = []

    def offline_fetch(series, start, end, store=None, **kw):
        calls.append(series)
        raise ConnectionError("ercot.com: name resolution failed (offline?)")

    monkeypatch.setattr(data, "fetch", offline_fetch)
    monkeypatch.delenv("GRIDMINER_OFFLINE", raising=False)
    with pytest.raises(MissingDataError, match="--data DIR.*--demo") as err:
        load_inputs(ReproduceConfig(store=str(tmp_path / "empty")))
    assert calls[0] == "ercot_as_prices" and "name resolution failed" in str(err.value)
    monkeypatch.setenv("GRIDMINER_OFFLINE", "1")
    calls.clear()
    with pytest.raises(MissingDataError, match="GRIDMINER_OFFLINE"):
        load_inputs(ReproduceConfig(store=str(tmp_path / "empty")))
    assert calls == []


def test_fetched_series_are_used(tmp_path, monkeypatch, shared_data):
    from gridminer import data
    from gridminer.casestudy.reproduce import load_inputs

    def fake_fetch(series, start, end, store=None, **kw):  # stands in for the download: imports a local copy
        src = {"ercot_as_prices": shared_data / "ercot" / "as_prices" / "ercot_dam_as_mcpc_hourly_2019_2021_regup_regdn.csv",
               "btc_price": shared_data / "bitcoin" / "btc_usd_daily_yahoo_2017_2025.csv"}.get(series)
        if src is None:
            raise ConnectionError("offline")
        return data.import_paths([src], store=store)

    monkeypatch.setattr(data, "fetch", fake_fetch)
    monkeypatch.delenv("GRIDMINER_OFFLINE", raising=False)
    frames, info = load_inputs(ReproduceConfig(store=str(tmp_path / "s")))
    assert info["fetched"] == ["ercot_as_prices", "btc_price"]
    assert "btc_difficulty" in info["fetch_errors"] and "btc_difficulty" in info["absent"]
    assert len(frames["ercot_as_prices"]) == 2 * 26304
