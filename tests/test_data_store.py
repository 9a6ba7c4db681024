"""The store: no-op re-import, overlap rule, gaps, killed and concurrent imports, load semantics."""

import os
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pandas as pd
import pytest

from gridminer import data
from gridminer.data.store import Store


@pytest.fixture
def f2025(shared_data):
    return shared_data / "ercot/as_prices/DAMASMCPC_2025.csv"


def test_reimport_same_file_is_a_noop(tmp_path, f2025):
    s = tmp_path / "s"
    r1 = data.import_paths([f2025], store=s)
    assert r1.series["ercot_as_prices"].rows_added == 12_235
    cur = (s / "CURRENT").read_text()
    r2 = data.import_paths([f2025], store=s)
    assert r2.unchanged == [str(f2025)] and not r2.imported and not r2.series
    assert (s / "CURRENT").read_text() == cur
    # the same bytes inside a zip (as ERCOT ships it) are the same file
    z = tmp_path / "rpt.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.write(f2025, "DAMASMCPC_2025.csv")
    r3 = data.import_paths([z], store=s)
    assert r3.unchanged == [f"{z}!DAMASMCPC_2025.csv"] and (s / "CURRENT").read_text() == cur


def test_overlap_later_file_wins_and_is_reported(tmp_path, f2025):
    s = tmp_path / "s"
    data.import_paths([f2025], store=s)
    lines = f2025.read_text().splitlines(keepends=True)
    assert lines[1].startswith("01/01/2025,01:00,N,0.64,1.09")
    corrected = [lines[0], lines[1].replace(",1.09,", ",1.19,"), lines[2]]  # a correction of HE01 REGUP
    fix = tmp_path / "correction.csv"
    fix.write_text("".join(corrected))
    r = data.import_paths([fix], store=s)
    ch = r.series["ercot_as_prices"]
    assert ch.rows_added == 0 and ch.rows_replaced == 10 and ch.values_changed == 1
    got = data.load("ercot_as_prices", "2025-01-01T06:00Z", "2025-01-01T07:00Z", store=s, with_source=True)
    assert got.set_index("product")["price_usd_per_mw"]["REGUP"] == 1.19
    st = data.status(s)["series"]["ercot_as_prices"]
    rows_in_store = {src["source"]: src["rows_in_store"] for src in st["sources"]}
    assert rows_in_store == {str(f2025): 12_235 - 10, str(fix): 10}
    assert st["superseded_rows"] == 10 and st["duplicates"] == 10  # met across the two files, resolved
    # within one import, the later argument wins
    s2 = tmp_path / "s2"
    data.import_paths([fix, f2025], store=s2)
    assert data.load("ercot_as_prices", "2025-01-01T06:00Z", "2025-01-01T07:00Z", store=s2).set_index("product")["price_usd_per_mw"]["REGUP"] == 1.09


def test_gap_is_recorded_not_filled(tmp_path, f2025):
    lines = f2025.read_text().splitlines(keepends=True)
    assert lines[50].startswith("01/03/2025,02:00")
    p = tmp_path / "gap.csv"
    p.write_text("".join(lines[:50] + lines[51:]))  # drop 2025-01-03 HE02
    s = tmp_path / "s"
    data.import_paths([p], store=s)
    st = data.status(s)["series"]["ercot_as_prices"]
    assert st["missing_intervals"] == 5  # five products, one hour each
    up = next(g for g in st["groups"] if g["id"] == "REGUP")
    assert up["gaps"] == [{"from": "2025-01-03T07:00:00+00:00", "to": "2025-01-03T08:00:00+00:00", "missing": 1}]
    df = data.load("ercot_as_prices", "2025-01-03T07:00Z", "2025-01-03T08:00Z", store=s)
    assert df.empty


def test_load_time_arguments(tmp_path, f2025):
    s = tmp_path / "s"
    data.import_paths([f2025], store=s)
    a = data.load("ercot_as_prices", pd.Timestamp("2025-01-01 01:00", tz="America/Chicago"), "2025-01-01T09:00Z", store=s)
    assert a["interval_start_utc"].min() == pd.Timestamp("2025-01-01T07:00Z")
    assert a["interval_start_utc"].max() == pd.Timestamp("2025-01-01T08:00Z")
    # a naive time is Central (09:00 CST = 15:00 UTC)
    b = data.load("ercot_as_prices", "2025-01-01 01:00", "2025-01-01T09:00", store=s)
    assert b["interval_start_utc"].min() == pd.Timestamp("2025-01-01T07:00Z")
    assert b["interval_start_utc"].max() == pd.Timestamp("2025-01-01T14:00Z")
    with pytest.raises(ValueError, match="end .* must be after start"):
        data.load("ercot_as_prices", "2025-02-01", "2025-01-01", store=s)
    with pytest.raises(ValueError, match="start: expected a date"):
        data.load("ercot_as_prices", "not a date", store=s)


def test_store_location_env_var(tmp_path, monkeypatch, f2025):
    monkeypatch.setenv("GRIDMINER_STORE", str(tmp_path / "env_store"))
    data.import_paths([f2025])
    assert (tmp_path / "env_store" / "CURRENT").exists()
    assert len(data.load("ercot_as_prices")) == 12_235


_IMPORT = "import sys; from gridminer import data; data.import_paths(sys.argv[2:], store=sys.argv[1])"


def test_killed_import_leaves_store_unchanged(tmp_path, f2025, shared_data):
    s = tmp_path / "s"
    data.import_paths([f2025], store=s)
    cur = (s / "CURRENT").read_text()
    marker = tmp_path / "paused"
    env = {**os.environ, "_GRIDMINER_IMPORT_PAUSE": str(marker)}
    proc = subprocess.Popen([sys.executable, "-c", _IMPORT, str(s), str(shared_data / "bitcoin/btc_usd_daily_yahoo_2017_2025.csv")], env=env)
    try:
        for _ in range(600):
            if marker.exists() or proc.poll() is not None:
                break
            time.sleep(0.05)
        assert marker.exists(), "the import did not reach the write phase"
        assert any(".tmp" in p.name for p in s.glob("snap-*"))  # its new snapshot is half-way
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert (s / "CURRENT").read_text() == cur
    assert len(data.load("ercot_as_prices", store=s)) == 12_235
    with pytest.raises(LookupError):
        data.load("btc_price", store=s)
    # the lock was released by the kill; the next import cleans up and succeeds
    data.import_paths([shared_data / "bitcoin/btc_usd_daily_yahoo_2017_2025.csv"], store=s)
    assert len(data.load("btc_price", store=s)) == 3020
    assert not any(".tmp" in p.name for p in s.glob("snap-*"))


def test_concurrent_imports_both_land(tmp_path, f2025, shared_data):
    s = tmp_path / "s"
    files = [
        [str(f2025), str(shared_data / "bitcoin/btc_difficulty_daily_2020_2025.csv")],
        [str(shared_data / "ercot/as_prices/DAMASMCPC_2024.csv"), str(shared_data / "bitcoin/btc_usd_daily_yahoo_2017_2025.csv")],
    ]
    procs = [subprocess.Popen([sys.executable, "-c", _IMPORT, str(s), *f]) for f in files]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    df = data.load("ercot_as_prices", store=s)
    assert len(df) == 12_235 + 43_920 and df.duplicated(["interval_start_utc", "product"]).sum() == 0
    assert len(data.load("btc_price", store=s)) == 3020 and len(data.load("btc_difficulty", store=s)) == 1824
    assert len(Store(s).manifest()["imports"]) == 4
    assert not any(".tmp" in p.name for p in s.iterdir())


def test_duckdb_views_over_the_store(tmp_path, f2025):
    s = tmp_path / "s"
    data.import_paths([f2025], store=s)
    con = Store(s).connect()
    got = dict(con.sql("SELECT product, count(*) FROM ercot_as_prices GROUP BY product").fetchall())
    assert got == {p: 2447 for p in ("REGUP", "REGDN", "RRS", "NSPIN", "ECRS")}
    mean = con.sql("SELECT avg(price_usd_per_mw) FROM ercot_as_prices WHERE product = 'REGUP'").fetchall()[0][0]
    assert round(mean, 2) == 2.57  # PROVENANCE: 2025 (partial) REGUP mean


def test_failure_while_writing_leaves_store_unchanged(tmp_path, f2025, shared_data, monkeypatch):
    import pyarrow.parquet as pq

    s = tmp_path / "s"
    data.import_paths([f2025], store=s)
    cur = (s / "CURRENT").read_text()
    real = pq.write_table
    calls = []

    def failing(table, where, **kw):
        calls.append(where)
        if len(calls) == 2:
            raise OSError("disk full (simulated)")
        return real(table, where, **kw)

    monkeypatch.setattr(pq, "write_table", failing)
    files = [shared_data / "bitcoin/btc_usd_daily_yahoo_2017_2025.csv", shared_data / "bitcoin/btc_difficulty_daily_2020_2025.csv"]
    with pytest.raises(OSError, match="disk full"):
        data.import_paths(files, store=s)
    assert (s / "CURRENT").read_text() == cur and Store(s).series_names() == ["ercot_as_prices"]
    assert [p.name for p in s.glob("snap-*")] == [cur.strip()]  # the half-written snapshot was removed
    monkeypatch.setattr(pq, "write_table", real)
    rep = data.import_paths(files, store=s)
    assert {i["series"] for i in rep.imported} == {"btc_price", "btc_difficulty"}
    assert sorted(p.name for p in s.glob("snap-*")) == sorted({(s / "CURRENT").read_text().strip(), cur.strip()})


def _tidy_copy(tmp_path, f2025, regup_he01):
    """A derived tidy CSV of 2025-01-01 HE01-HE02 (REGUP, REGDN), HE01 REGUP set to ``regup_he01``."""
    p = tmp_path / f"tidy_{regup_he01}.csv"
    p.write_text(
        "interval_start_utc,interval_start_local,delivery_date,hour_ending,repeated_hour_flag,REGUP,REGDN\n"
        f"2025-01-01T06:00:00Z,2025-01-01T00:00:00,2025-01-01,1,N,{regup_he01},0.64\n"
        "2025-01-01T07:00:00Z,2025-01-01T01:00:00,2025-01-01,2,N,5.0,0.5\n"
    )
    return p


def _he01_regup(s):
    got = data.load("ercot_as_prices", "2025-01-01T06:00Z", "2025-01-01T07:00Z", store=s, with_source=True)
    row = got.set_index("product").loc["REGUP"]
    src = {r["id"]: r["source"] for r in Store(s).manifest()["imports"]}
    return row["price_usd_per_mw"], src[int(row["source_id"])]


@pytest.mark.parametrize("order", ["ercot_first", "derived_first", "same_import"])
def test_ercot_file_outranks_a_derived_copy_in_any_order(tmp_path, f2025, order):
    s = tmp_path / "s"
    tidy = _tidy_copy(tmp_path, f2025, 9.99)
    if order == "ercot_first":
        data.import_paths([f2025], store=s)
        r = data.import_paths([tidy], store=s)
        ch = r.series["ercot_as_prices"]
        assert ch.rows_outranked == 4 and ch.rows_added == 0  # the derived rows were not taken
        assert r.imported[0]["origin"] == "derived" and "outranks" in r.overlap_rule
    elif order == "derived_first":
        data.import_paths([tidy], store=s)
        data.import_paths([f2025], store=s)
    else:
        data.import_paths([f2025, tidy], store=s)  # the derived file later in argument order
    assert _he01_regup(s) == (1.09, str(f2025))
    st = data.status(s)["series"]["ercot_as_prices"]
    assert {src["origin"] for src in st["sources"]} == {"publisher", "derived"}


def test_later_file_wins_within_a_rank(tmp_path, f2025):
    s = tmp_path / "s"
    a, b = _tidy_copy(tmp_path, f2025, 3.0), _tidy_copy(tmp_path, f2025, 4.0)
    data.import_paths([a], store=s)
    data.import_paths([b], store=s)
    assert _he01_regup(s) == (4.0, str(b))


def test_daily_on_hours_day_lag_and_gaps():
    daily = pd.Series([100.0, 110.0, 130.0], index=pd.to_datetime(["2023-01-01", "2023-01-02", "2023-01-04"]))
    hours = pd.date_range("2023-01-02T04:00Z", periods=4, freq="h")  # 22:00..01:00 CST on Jan 1/2: UTC day Jan 2
    np.testing.assert_array_equal(data.daily_on_hours(daily, hours), [110.0] * 4)
    # the operating day of 04:00-05:59 UTC is Jan 1 (Central), of 06:00 onwards Jan 2
    np.testing.assert_array_equal(data.daily_on_hours(daily, hours, day="operating"), [100.0, 100.0, 110.0, 110.0])
    # known at the day-ahead offer of operating day d: UTC day d - 2 (none before the record)
    assert np.isnan(data.daily_on_hours(daily, hours, day="operating", lag_days=2)).all()
    gap = pd.date_range("2023-01-03T12:00Z", periods=1, freq="h")
    assert np.isnan(data.daily_on_hours(daily, gap))[0]  # Jan 3 is missing: NaN unless asked
    assert data.daily_on_hours(daily, gap, carry_gaps=True)[0] == 110.0
    late = pd.date_range("2023-01-05T12:00Z", periods=1, freq="h")
    assert np.isnan(data.daily_on_hours(daily, late, carry_gaps=True))[0]  # never past the last day
    with pytest.raises(ValueError, match="day"):
        data.daily_on_hours(daily, hours, day="local")


def test_btc_price_hourly_previous_close_has_no_look_ahead(tmp_path):
    s = tmp_path / "s"
    p = tmp_path / "px.csv"
    p.write_text("date,close\n2023-01-01,100\n2023-01-02,110\n2023-01-03,130\n")
    data.import_paths([p], store=s)
    # the UTC day 2023-01-02 (naive dates would be the Central operating day, 06:00-06:00 UTC)
    hold = data.btc_price_hourly("2023-01-02T00:00Z", "2023-01-03T00:00Z", store=s)
    prev = data.btc_price_hourly("2023-01-02T00:00Z", "2023-01-03T00:00Z", method="previous_close", store=s)
    assert (hold["price_usd"] == 110).all() and hold.attrs["look_ahead"]  # D's close, set at D 24:00
    assert (prev["price_usd"] == 100).all() and not prev.attrs["look_ahead"]  # D-1's close, known at D 00:00
    first = data.btc_price_hourly("2023-01-01T00:00Z", "2023-01-02T00:00Z", method="previous_close", store=s)
    assert first["price_usd"].isna().all() and first.attrs["missing_hours"] == 24  # no close before: NaN, not filled
