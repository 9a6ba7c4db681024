"""Figures from importing ../shared/data (the `real_store` fixture of conftest.py).

Expected numbers: the paper (El Helou, Menati & Xie, arXiv 2303.09081, Table I and the case
study text) and the checks in shared/data/PROVENANCE.md.
"""

import numpy as np
import pandas as pd
import pytest

from gridminer import data


def _year(y):  # an ERCOT delivery year in UTC: Central midnight to Central midnight (CST)
    return f"{y}-01-01T06:00Z", f"{y + 1}-01-01T06:00Z"


@pytest.fixture(scope="module")
def as_prices(real_store):
    return data.load("ercot_as_prices", store=real_store)


def test_table_i_2022_hourly_means(real_store):
    df = data.load("ercot_as_prices", *_year(2022), store=real_store)
    means = df.groupby("product")["price_usd_per_mw"].mean().round(2)
    # paper Table I: Reg-Up 21.67, Reg-Down 8.46, RRS 20.31, NSRS 22.49 $/MW
    assert means.to_dict() == {"REGUP": 21.67, "REGDN": 8.46, "RRS": 20.31, "NSPIN": 22.49}
    assert "ECRS" not in means


def test_regup_above_100_share_2019_2022(real_store):
    df = data.load("ercot_as_prices", "2019-01-01T06:00Z", "2023-01-01T06:00Z", store=real_store)
    up = df[df["product"] == "REGUP"]
    assert len(up) == 35_064
    share = (up["price_usd_per_mw"] > 100).mean() * 100
    assert round(share, 3) == 2.333  # paper: "about 2.3 %"


@pytest.mark.parametrize("year, hours", [(2019, 8760), (2020, 8784), (2021, 8760), (2022, 8760), (2023, 8760), (2024, 8784)])
def test_hours_per_year(as_prices, year, hours):
    t0, t1 = (pd.Timestamp(t) for t in _year(year))
    up = as_prices[(as_prices["product"] == "REGUP") & (as_prices["interval_start_utc"] >= t0) & (as_prices["interval_start_utc"] < t1)]
    assert len(up) == hours and up["interval_start_utc"].is_unique


@pytest.mark.parametrize("day, n", [("2022-11-06", 25), ("2022-03-13", 23), ("2022-03-14", 24), ("2021-11-07", 25), ("2020-03-08", 23)])
def test_dst_delivery_days(as_prices, day, n):
    local = as_prices["interval_start_utc"].dt.tz_convert("America/Chicago").dt.strftime("%Y-%m-%d")
    up = as_prices[(local == day) & (as_prices["product"] == "REGUP")]
    assert len(up) == n


def test_ecrs_absent_before_launch(as_prices):
    ecrs = as_prices[as_prices["product"] == "ECRS"]
    first = ecrs["interval_start_utc"].min()
    assert first == pd.Timestamp("2023-06-10T05:00Z")  # 2023-06-10 HE01 CDT
    assert first.tz_convert("America/Chicago").strftime("%Y-%m-%d %H:%M") == "2023-06-10 00:00"


def test_every_product_from_2019_to_2026_10_25(as_prices):
    span = as_prices.groupby("product")["interval_start_utc"].agg(["min", "max"])
    for p in ("REGUP", "REGDN", "RRS", "NSPIN"):
        assert span.loc[p, "min"] == pd.Timestamp("2019-01-01T06:00Z")  # 2019-01-01 HE01 CST
    # PROVENANCE: the ERW continuation ends 2026-10-25 HE24 = 2026-10-26T04:00Z (interval start)
    assert (span["max"] == pd.Timestamp("2026-10-26T04:00Z")).all()


@pytest.mark.parametrize("product, means", [
    ("RRS", {2019: 28.81, 2020: 11.61, 2021: 312.24}),   # PROVENANCE: 2019-2021 RRS yearly means
    ("NSPIN", {2019: 15.21, 2020: 4.37, 2021: 134.00}),  # PROVENANCE: 2019-2021 NSPIN yearly means
    ("REGUP", {2019: 23.33, 2020: 10.32, 2021: 244.37, 2023: 26.79, 2024: 6.01}),
    ("ECRS", {2023: 58.15, 2024: 8.23}),                   # 2023 from the 2023-06-10 launch
])
def test_yearly_means_by_operating_day(as_prices, product, means):
    p = as_prices[as_prices["product"] == product]
    year = p["interval_start_utc"].dt.tz_convert("America/Chicago").dt.year  # HE01 starts at 00:00 Central
    got = p.groupby(year)["price_usd_per_mw"].mean().round(2)
    assert {y: got[y] for y in means} == means


def test_load_sorted_and_schema(real_store):
    df = data.load("ercot_as_prices", "2022-11-06", "2022-11-07", store=real_store)
    assert list(df.columns) == ["interval_start_utc", "interval_end_utc", "product", "price_usd_per_mw"]
    assert str(df["interval_start_utc"].dtype) == "datetime64[ns, UTC]"
    assert str(df["interval_end_utc"].dtype) == "datetime64[ns, UTC]"
    keys = list(zip(df["interval_start_utc"], df["product"]))
    assert keys == sorted(keys)
    # naive dates are ERCOT operating days: 2022-11-06 00:00 CDT (05:00 UTC) inclusive ..
    assert df["interval_start_utc"].min() == pd.Timestamp("2022-11-06T05:00Z")
    # .. 2022-11-07 00:00 CST (06:00 UTC) exclusive: the fall-back day has 25 hours
    assert df["interval_start_utc"].max() == pd.Timestamp("2022-11-07T05:00Z")
    assert df.groupby("product").size().eq(25).all()
    # an aware bound is honoured as given
    utc = data.load("ercot_as_prices", "2022-11-06T00:00Z", "2022-11-07T00:00Z", store=real_store)
    assert utc["interval_start_utc"].min() == pd.Timestamp("2022-11-06T00:00Z")
    assert utc.groupby("product").size().eq(24).all()


def test_load_spring_forward_operating_day_has_23_hours(real_store):
    df = data.load("ercot_as_prices", "2022-03-13", "2022-03-14", store=real_store)
    assert df["interval_start_utc"].min() == pd.Timestamp("2022-03-13T06:00Z")  # 00:00 CST
    assert df["interval_end_utc"].max() == pd.Timestamp("2022-03-14T05:00Z")  # 00:00 CDT
    assert df.groupby("product").size().eq(23).all()


def test_load_calendar_2022_gives_table_i_means(real_store):
    # paper Table I (2022 averages): REGUP 21.67, REGDN 8.46, RRS 20.31, NSPIN 22.49 $/MW.
    # ERCOT's year is operating days: naive dates select 2022-01-01 00:00 CST .. 2023-01-01 00:00 CST.
    df = data.load("ercot_as_prices", "2022-01-01", "2023-01-01", store=real_store)
    assert df["interval_start_utc"].min() == pd.Timestamp("2022-01-01T06:00Z")
    assert df["interval_start_utc"].max() == pd.Timestamp("2023-01-01T05:00Z")
    g = df.groupby("product")["price_usd_per_mw"]
    assert g.size().loc[["REGUP", "REGDN", "RRS", "NSPIN"]].eq(8760).all()
    means = g.mean().round(2)
    assert [means[p] for p in ("REGUP", "REGDN", "RRS", "NSPIN")] == [21.67, 8.46, 20.31, 22.49]


def test_naive_time_in_the_repeated_hour_is_refused(real_store):
    with pytest.raises(ValueError, match=r"^end: 2022-11-06 01:30 is ambiguous"):
        data.load("ercot_as_prices", "2022-11-06", "2022-11-06 01:30", store=real_store)


def test_daily_bitcoin_series_take_naive_dates_as_utc_day_labels(real_store):
    d = data.load("btc_price", "2023-02-01", "2023-02-03", store=real_store)
    assert list(d["date"]) == [pd.Timestamp("2023-02-01T00:00Z"), pd.Timestamp("2023-02-02T00:00Z")]


def test_difficulty_2023_02_01(real_store):
    d = data.load("btc_difficulty", "2023-02-01", "2023-02-02", store=real_store)
    assert len(d) == 1 and d["difficulty"].iloc[0] / 1e12 == pytest.approx(39.35, abs=0.005)  # paper: 39.35e12


def test_difficulty_retarget_days(real_store):
    dd = data.btc_difficulty_daily("2023-01-10", "2023-02-05", store=real_store)
    rt = dd[dd["retarget"]]
    assert list(rt["date"].dt.strftime("%Y-%m-%d")) == ["2023-01-15", "2023-01-29"]
    jan15 = rt.iloc[0]
    assert jan15["difficulty_start"] / 1e12 == pytest.approx(34.09, abs=0.01)
    assert jan15["difficulty_end"] / 1e12 == pytest.approx(37.59, abs=0.01)
    assert 0 < jan15["fraction_before_retarget"] < 1
    # the published blend is reproduced by the fraction
    f = jan15["fraction_before_retarget"]
    assert f * jan15["difficulty_start"] + (1 - f) * jan15["difficulty_end"] == pytest.approx(jan15["difficulty"], rel=1e-12)
    plain = dd[~dd["retarget"]]
    assert (plain["difficulty_start"] == plain["difficulty"]).all()


def test_btc_price_and_hourly(real_store):
    p = data.load("btc_price", "2023-01-01", "2023-02-01", store=real_store)
    assert p["price_usd"].mean() == pytest.approx(20_251, abs=1)  # PROVENANCE: Jan 2023 mean close
    h = data.btc_price_hourly("2023-01-01T00:00Z", "2023-01-03T00:00Z", store=real_store)  # UTC days
    assert len(h) == 48 and (h["price_usd"].iloc[:24] == p["price_usd"].iloc[0]).all()
    # naive = ERCOT operating day (00:00 CST = 06:00 UTC): its first 18 hours lie in UTC day 1
    op = data.btc_price_hourly("2023-01-01", "2023-01-02", store=real_store)
    assert len(op) == 24 and op["interval_start_utc"].iloc[0] == pd.Timestamp("2023-01-01T06:00Z")
    assert (op["price_usd"].iloc[:18] == p["price_usd"].iloc[0]).all()
    assert (op["price_usd"].iloc[18:] == p["price_usd"].iloc[1]).all()
    hi = data.btc_price_hourly("2023-01-02T00:00Z", "2023-01-03T00:00Z", method="interpolate", store=real_store)
    c1, c2 = p["price_usd"].iloc[0], p["price_usd"].iloc[1]
    assert hi["price_usd"].iloc[0] == pytest.approx(c1 + (c2 - c1) * 0.5 / 24)
    assert hi["price_usd"].iloc[-1] == pytest.approx(c1 + (c2 - c1) * 23.5 / 24)
    gap = data.btc_price_hourly("2025-04-07T00:00Z", "2025-04-10T00:00Z", store=real_store)  # 2025-04-08 missing
    assert gap.attrs["missing_hours"] == 24 and gap["price_usd"].iloc[24:48].isna().all()


def test_block_subsidy_hourly_halving():
    from gridminer.mining import block_subsidy_hourly

    s = block_subsidy_hourly("2024-04-19", "2024-04-22")
    assert set(s["subsidy_btc"]) == {6.25, 3.125}
    assert s["interval_start_utc"].iloc[0] == pd.Timestamp("2024-04-19T05:00Z")  # 00:00 CDT
    assert s.loc[s["interval_start_utc"] <= "2024-04-20T00:00Z", "subsidy_btc"].eq(6.25).all()
    assert s.loc[s["interval_start_utc"] >= "2024-04-20T01:00Z", "subsidy_btc"].eq(3.125).all()


def test_dam_spp_hub_average_and_pan_start(real_store):
    df = data.load("ercot_dam_spp", *_year(2022), store=real_store)
    hub = df[df["settlement_point"] == "HB_HUBAVG"]["price_usd_per_mwh"]
    assert len(hub) == 8760 and round(hub.mean(), 2) == 64.31  # PROVENANCE
    allp = data.load("ercot_dam_spp", store=real_store)
    pan = allp[allp["settlement_point"] == "HB_PAN"]["interval_start_utc"].min()
    assert pan.tz_convert("America/Chicago").strftime("%Y-%m-%d") == "2019-04-06"
    assert allp["settlement_point"].nunique() == 15


def test_rtm_uri(real_store):
    rt = data.load("ercot_rtm_spp", "2021-02-15T06:00Z", "2021-02-16T06:00Z", store=real_store)
    north = rt[rt["settlement_point"] == "HB_NORTH"]
    assert len(north) == 96 and north["price_usd_per_mwh"].max() == pytest.approx(9117.83)
    length = (rt["interval_end_utc"] - rt["interval_start_utc"]).groupby(rt["settlement_point"] == "HB_HUBAVG").unique()
    # the Uri window's points are 15-minute; the ERW hub average beside them is hourly
    assert [list(length[False]), list(length[True])] == [[pd.Timedelta(minutes=15)], [pd.Timedelta(hours=1)]]
    hub = rt[rt["settlement_point"] == "HB_HUBAVG"]  # PROVENANCE: Uri daily mean 2021-02-15 $6,764.75
    assert len(hub) == 24 and hub["price_usd_per_mwh"].mean() == pytest.approx(6764.75, abs=0.01)


def test_status_real(real_store):
    st = data.status(real_store)
    s = st["series"]
    assert s["ercot_as_prices"]["missing_intervals"] == 0
    # duplicates met across files: every row of the derived 2022-2025 copy (ERCOT's files win)
    tidy = [src for src in s["ercot_as_prices"]["sources"] if src["source"].endswith("2022_2025_tidy.csv")]
    assert tidy[0]["rows_in_store"] == 0 and tidy[0]["origin"] == "derived"
    assert s["ercot_as_prices"]["duplicates"] == s["ercot_as_prices"]["superseded_rows"] == tidy[0]["rows_read"] > 100_000
    assert all(g["duplicates"] == 0 for g in s["ercot_as_prices"]["groups"])  # none in the stored table
    assert s["ercot_as_prices"]["first"] == "2019-01-01T06:00:00+00:00"
    assert s["btc_price"]["missing_intervals"] == 1
    (gap,) = s["btc_price"]["groups"][0]["gaps"]
    assert gap == {"from": "2025-04-08T00:00:00+00:00", "to": "2025-04-09T00:00:00+00:00", "missing": 1}
    assert s["ercot_dam_spp"]["missing_intervals"] == 0  # HB_PAN's late start is not a gap
    assert {"ercot_as_plan", "ercot_as_procured", "ercot_regulation_deployed"} <= set(st["absent"])
    names = {src["source"].rsplit("/", 1)[-1] for src in s["ercot_as_prices"]["sources"]}
    assert "DAMASMCPC_2022.csv" in names
    rtm = {g["id"]: g for g in s["ercot_rtm_spp"]["groups"]}
    assert np.isclose(rtm["HB_NORTH"]["interval_minutes"], 15)
    # the hourly real-time hub average: its two empty days (PROVENANCE: 48 cells) are gaps
    assert np.isclose(rtm["HB_HUBAVG"]["interval_minutes"], 60) and rtm["HB_HUBAVG"]["missing_intervals"] == 24


def test_missing_series_error_says_how_to_import(real_store):
    with pytest.raises(LookupError, match=r"ercot_regulation_deployed.*gridminer data import"):
        data.load("ercot_regulation_deployed", store=real_store)
    with pytest.raises(ValueError, match="unknown 'prices'"):
        data.load("prices", store=real_store)


def test_difficulty_hourly_steps_at_estimated_retarget(real_store):
    h = data.btc_difficulty_hourly("2023-01-15T00:00Z", "2023-01-16T00:00Z", store=real_store)  # the UTC day
    dd = data.btc_difficulty_daily("2023-01-15", "2023-01-16", store=real_store).iloc[0]
    n_before = round(dd["fraction_before_retarget"] * 24)
    # the blended daily mean places this retarget (2023-01-15 21:11:50 UTC) in the same hour as
    # the exact list; the list's values equal blockchain.com's pure days to ~1e-14 (PROVENANCE)
    assert np.allclose(h["difficulty"].iloc[:n_before], dd["difficulty_start"], rtol=1e-12, atol=0)
    assert np.allclose(h["difficulty"].iloc[n_before:], dd["difficulty_end"], rtol=1e-12, atol=0) and h["retarget_day"].all()
    # the hourly mean reproduces the published daily blend to within one hour's share
    assert abs(h["difficulty"].mean() - dd["difficulty"]) < (dd["difficulty_end"] - dd["difficulty_start"]) / 24
    later = data.btc_difficulty_hourly("2024-08-30", "2024-09-01", store=real_store)
    assert later["difficulty"].notna().all()  # covered by the 2020-2025 file
    gone = data.btc_difficulty_hourly("2026-11-24T00:00Z", "2026-11-26T00:00Z", store=real_store)
    assert gone["difficulty"].iloc[:24].notna().all()  # 2026-11-24 is the last stored day
    assert gone["difficulty"].iloc[24:].isna().all()  # past the last day: NaN, not extrapolated


def _sources(real_store, series, start, end):
    """File name (without folder) of every stored row of ``series`` in ``[start, end)``."""
    from gridminer.data.store import Store

    names = {r["id"]: r["source"].rsplit("/", 1)[-1] for r in Store(real_store).manifest()["imports"]}
    df = data.load(series, start, end, store=real_store, with_source=True)
    return df.assign(file=df["source_id"].map(names))


def test_store_keeps_ercot_files_over_derived_copies(real_store):
    # 2022: ERCOT's own NP4-181-ER file, not the derived tidy copy of the same hours
    y22 = _sources(real_store, "ercot_as_prices", *_year(2022))
    assert len(y22) == 35_040 and set(y22["file"]) == {"DAMASMCPC_2022.csv"}
    # 2019-2021: the derived ERW files are the only source, one per product pair
    old = _sources(real_store, "ercot_as_prices", "2019-01-01T06:00Z", "2022-01-01T06:00Z")
    assert set(old["product"]) == {"REGUP", "REGDN", "RRS", "NSPIN"}
    by_file = old.groupby("file")["product"].agg(lambda s: set(s)).to_dict()
    assert by_file == {"ercot_dam_as_mcpc_hourly_2019_2021_regup_regdn.csv": {"REGUP", "REGDN"},
                       "ercot_dam_as_mcpc_hourly_2019_2021_rrs_nspin.csv": {"RRS", "NSPIN"}}
    # the derived 2022-2025 file contributes nothing: every hour of it is in an ERCOT file
    allrows = _sources(real_store, "ercot_as_prices", None, None)
    assert "ercot_dam_as_mcpc_hourly_2022_2025_tidy.csv" not in set(allrows["file"])
    # after ERCOT's last file (2025-04-12 HE24) the ERW continuation is the only source
    new = _sources(real_store, "ercot_as_prices", "2025-04-13T05:00Z", None)
    assert set(new["file"]) == {"ercot_dam_as_mcpc_hourly_2025_2026_from_erw.csv"}
    assert len(new) == 13_464 * 5  # PROVENANCE: 13,464 rows of five products
    # DAM SPP: ERCOT's NP4-180-ER workbooks win over the derived wide CSV
    spp = _sources(real_store, "ercot_dam_spp", *_year(2022))
    assert set(spp["file"]) == {"DAMLZHBSPP_2022.xlsx"}


def test_real_time_hub_average_2019_2026(real_store):
    rt = data.load("ercot_rtm_spp", store=real_store)
    hub = rt[rt["settlement_point"] == "HB_HUBAVG"]
    # PROVENANCE: 68,639 hourly rows 2019-01-01T06Z..2026-10-31T04Z, 48 empty cells (2026-10-15, 2026-10-30)
    assert len(hub) == 68_591 and hub["interval_start_utc"].is_unique
    assert hub["interval_start_utc"].min() == pd.Timestamp("2019-01-01T06:00Z")
    assert ((hub["interval_end_utc"] - hub["interval_start_utc"]) == pd.Timedelta(hours=1)).all()
    local_day = hub["interval_start_utc"].dt.tz_convert("America/Chicago").dt.strftime("%Y-%m-%d")
    assert not local_day.isin(["2026-10-15"]).any()
    year = hub["interval_start_utc"].dt.tz_convert("America/Chicago").dt.year
    means = hub.groupby(year)["price_usd_per_mwh"].mean().round(2).to_dict()
    # PROVENANCE yearly RT means by operating-day year
    assert means == {2019: 35.77, 2020: 21.18, 2021: 148.19, 2022: 62.30, 2023: 48.36, 2024: 26.83, 2025: 32.49, 2026: 31.99}
    # the 15-minute Uri window of the other hubs is still there, beside the hourly hub average
    assert set(rt["settlement_point"]) >= {"HB_HUBAVG", "HB_NORTH", "LZ_SOUTH"}


def test_difficulty_hourly_steps_at_the_exact_retarget_block(real_store):
    # PROVENANCE: retarget list, 177 rows, height 620,928 (2020-03-09) .. 975,744 (2026-11-14 05:02:50 UTC)
    ev = data.load("btc_difficulty_retargets", store=real_store)
    assert len(ev) == 177 and ev["height"].iloc[-1] == 975_744
    assert ev["retarget_utc"].iloc[-1] == pd.Timestamp("2026-11-14T05:02:50Z")
    # 2023-06-14 11:27:42 UTC: the blended daily mean puts it ~2.5 h early (before 09:00)
    h = data.btc_difficulty_hourly("2023-06-14T00:00Z", "2023-06-15T00:00Z", store=real_store)
    new = ev.loc[ev["retarget_utc"] == pd.Timestamp("2023-06-14T11:27:42Z"), "difficulty"].item()
    stepped = h["difficulty"].to_numpy() == new
    assert h["retarget_exact"].all() and stepped.argmax() == 11 and stepped[11:].all() and not stepped[:11].any()
    # every hour 2020-03-10 .. 2026-11-24 comes from the list; the six retarget days of early 2020 are estimated
    span = data.btc_difficulty_hourly("2020-01-01T00:00Z", "2026-11-26T00:00Z", store=real_store)
    assert span.attrs["estimated_retarget_days"] == 6 and span["difficulty"].isna().sum() == 24  # 2026-11-25: no data
    assert span.loc[span["interval_start_utc"] >= pd.Timestamp("2020-03-10T00:00Z"), "retarget_exact"].iloc[:-24].all()


def test_stored_span_from_the_manifest_equals_the_table(real_store, tmp_path):
    first, last = data.stored_span("ercot_as_prices", real_store)
    assert first == pd.Timestamp("2019-01-01 06:00", tz="UTC")  # operating day 2019-01-01, HE 1 (CST)
    st = data.status(real_store)["series"]
    for series in ("ercot_as_prices", "btc_price", "ercot_rtm_spp"):
        a, b = data.stored_span(series, real_store)
        assert (a.isoformat(), b.isoformat()) == (st[series]["first"], st[series]["last"])
    assert data.stored_span("ercot_as_prices", tmp_path / "empty_store") is None
