"""Bad inputs: each gives a clear error naming the file (and row), and leaves the store as it was."""

import hashlib
import io
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from gridminer import data
from gridminer.data import DataFormatError


def _fingerprint(store: Path) -> dict:
    """Every file of the store (except the lock) with its hash: equal = store unchanged."""
    return {
        str(p.relative_to(store)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(store.rglob("*")) if p.is_file() and p.name != ".lock"
    }


@pytest.fixture(scope="module")
def csv2022(shared_data):
    return (shared_data / "ercot/as_prices/DAMASMCPC_2022.csv").read_text().splitlines(keepends=True)


def _write(tmp_path, name, lines_or_bytes):
    p = tmp_path / name
    if isinstance(lines_or_bytes, bytes):
        p.write_bytes(lines_or_bytes)
    else:
        p.write_text("".join(lines_or_bytes))
    return p


def _zip(members: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for n, b in members.items():
            z.writestr(n, b)
    return buf.getvalue()


def _expect(store, path, pattern):
    before = _fingerprint(store)
    with pytest.raises(DataFormatError, match=pattern) as ei:
        data.import_paths([path], store=store)
    assert str(path) in str(ei.value) or Path(path).name in str(ei.value)
    assert _fingerprint(store) == before
    assert len(data.load("ercot_as_prices", store=store)) == 12_235  # still the 2025 file only
    return ei.value


def test_duplicated_hour_without_flag(store, tmp_path, csv2022):
    lines = list(csv2022)
    assert lines[7418].startswith("11/06/2022,02:00,Y")  # file line 7419
    lines[7418] = lines[7418].replace(",Y,", ",N,")
    err = _expect(store, _write(tmp_path, "dup.csv", lines), r"dup.csv, line 7419: interval 2022-11-06 HE02 appears twice")
    assert err.row == "line 7419"


def test_non_numeric_price(store, tmp_path, csv2022):
    lines = list(csv2022)
    f = lines[99].split(",")  # file line 100
    f[4] = "n/a"  # REGUP
    lines[99] = ",".join(f)
    _expect(store, _write(tmp_path, "nan.csv", lines), r"nan.csv, line 100: field 'REGUP': expected a number, got 'n/a'")


def test_header_missing_column(store, tmp_path, csv2022):
    lines = [",".join(c for i, c in enumerate(line.rstrip("\n").split(",")) if i != 2) + "\n" for line in csv2022]
    _expect(store, _write(tmp_path, "nocol.csv", lines), r"nocol.csv, line 1 \(header\): .*missing column\(s\) \['Repeated Hour Flag'\]")


def test_empty_file(store, tmp_path):
    _expect(store, _write(tmp_path, "empty.csv", b""), r"empty.csv: the file is empty")


def test_header_only_file(store, tmp_path, csv2022):
    _expect(store, _write(tmp_path, "head.csv", csv2022[:1]), r"head.csv: has a header but no data rows")


def test_truncated_zip(store, tmp_path, csv2022):
    z = _zip({"DAMASMCPC_2022.csv": "".join(csv2022)})
    _expect(store, _write(tmp_path, "cut.zip", z[: len(z) // 2]), r"cut.zip: truncated or corrupt zip")


def test_zip_slip_member(store, tmp_path, csv2022):
    z = _zip({"ok.csv": "".join(csv2022), "../../etc/evil.csv": "".join(csv2022)})
    _expect(store, _write(tmp_path, "slip.zip", z), r"slip.zip: zip member '../../etc/evil.csv' has a path that escapes")
    assert not (tmp_path.parent.parent / "etc" / "evil.csv").exists()


def test_xlsx_with_unexpected_sheet(store, tmp_path):
    openpyxl = pytest.importorskip("openpyxl")
    wb = openpyxl.Workbook()
    ws = wb.active
    ws.title = "Jan"
    ws.append(["Delivery Date", "Hour Ending", "Repeated Hour Flag", "Settlement Point", "Settlement Point Price"])
    for h in range(1, 25):
        ws.append(["01/01/2022", f"{h:02d}:00", "N", "HB_NORTH", 30.0 + h])
    notes = wb.create_sheet("Notes")
    notes.append(["these prices are preliminary"])
    p = tmp_path / "spp.xlsx"
    wb.save(p)
    _expect(store, p, r"spp.xlsx, sheet 'Notes': unexpected sheet 'Notes' in a NP4-180-ER workbook")
    # the same workbook without the stray sheet imports fine (so the check is the sheet, not the file)
    del wb["Notes"]
    wb.save(p)
    data.import_paths([p], store=store)
    assert len(data.load("ercot_dam_spp", store=store)) == 24


def test_unknown_format(store, tmp_path):
    _expect(store, _write(tmp_path, "prices.csv", b"foo,bar\n1,2\n"), r"prices.csv: unknown format.*'foo,bar'")


def test_one_bad_file_aborts_the_whole_import(store, tmp_path, shared_data, csv2022):
    lines = list(csv2022)
    lines[5] = lines[5].rsplit(",", 1)[0] + ",x\n"
    bad = _write(tmp_path, "bad.csv", lines)
    good = shared_data / "bitcoin/btc_usd_daily_yahoo_2017_2025.csv"
    before = _fingerprint(store)
    with pytest.raises(DataFormatError, match=r"bad.csv, line 6: field 'NSPIN'"):
        data.import_paths([good, bad], store=store)
    assert _fingerprint(store) == before
    with pytest.raises(LookupError):
        data.load("btc_price", store=store)


def test_reader_errors_name_xlsx_sheet_and_row(tmp_path):
    openpyxl = pytest.importorskip("openpyxl")
    from gridminer.data.ercot import read_dam_spp

    wb = openpyxl.Workbook()
    ws = wb.active
    ws.title = "Feb"
    ws.append(["Delivery Date", "Hour Ending", "Repeated Hour Flag", "Settlement Point", "Settlement Point Price"])
    ws.append(["02/01/2022", "01:00", "N", "HB_NORTH", 30.0])
    ws.append(["02/01/2022", "02:00", "N", "HB_NORTH", "oops"])
    p = tmp_path / "x.xlsx"
    wb.save(p)
    with pytest.raises(DataFormatError, match=r"x.xlsx, sheet 'Feb' row 3: field 'Settlement Point Price'.*'oops'"):
        read_dam_spp(p)


def test_negative_deployment_refused(tmp_path):
    from gridminer.data.ercot import read_regulation_deployed

    p = _write(tmp_path, "dep.csv", b"delivery_date,hour_ending,regup_deployed_mw,regdn_deployed_mw\n2022-07-01,1,3.5,-2\n")
    with pytest.raises(DataFormatError, match=r"dep.csv, line 2: field 'regdn_deployed_mw': .*non-negative"):
        read_regulation_deployed(p)


def test_tidy_utc_disagreeing_with_hour_ending(tmp_path, shared_data):
    src = (shared_data / "ercot/as_prices/ercot_dam_as_mcpc_hourly_2019_2021_regup_regdn.csv").read_text().splitlines(keepends=True)
    lines = src[:30]
    lines[10] = lines[10].replace("T15:00:00Z", "T16:00:00Z", 1)
    p = _write(tmp_path, "tidy.csv", lines)
    from gridminer.data.ercot import read_tidy_hourly

    with pytest.raises(DataFormatError, match=r"tidy.csv, line 11: interval_start_utc .* disagrees"):
        read_tidy_hourly(p)


@pytest.mark.parametrize("cell", ['"2,5"', '"1,23"', '"12,3456.7"', '",500"'])
def test_decimal_or_misplaced_comma_is_refused(store, tmp_path, csv2022, cell):
    lines = list(csv2022)
    f = lines[99].split(",")  # file line 100
    f[4] = cell  # REGUP; quoted, as a CSV writer must for a comma
    lines[99] = ",".join(f)
    err = _expect(store, _write(tmp_path, "comma.csv", lines), r"comma.csv, line 100: field 'REGUP': expected a number, got")
    assert "thousands separator" in str(err)


def test_thousands_separator_is_read(tmp_path, csv2022):
    from gridminer.data.ercot import read_dam_as_prices

    lines = list(csv2022[:3])
    f = lines[1].split(",")
    f[4] = '"2,977.77"'
    lines[1] = ",".join(f)
    df = read_dam_as_prices(_write(tmp_path, "k.csv", lines))
    assert df.set_index("product").loc["REGUP", "price_usd_per_mw"].iloc[0] == 2977.77


def _chart_json(points):
    import json

    return json.dumps({"name": "Difficulty", "unit": "", "values": [{"x": x, "y": y} for x, y in points]}).encode()


def test_chart_json_bad_y_names_file_and_point():
    from gridminer.data.bitcoin import read_blockchain_chart

    doc = _chart_json([(1675209600, 39.35e12), (1675296000, "n/a")])  # 2023-02-01, 2023-02-02
    with pytest.raises(DataFormatError, match=r"d.json, values\[1\]: field 'difficulty \(y\)': expected a number, got 'n/a'"):
        read_blockchain_chart(doc, "d.json")
    with pytest.raises(DataFormatError, match=r"d.json, values\[0\]: field 'x': expected a number"):
        read_blockchain_chart(_chart_json([("soon", 1.0)]), "d.json")


def test_chart_json_point_off_midnight_is_refused_like_csv():
    from gridminer.data.bitcoin import read_blockchain_chart

    ok = read_blockchain_chart(_chart_json([(1675209600, 39.35e12)]), "d.json")
    assert ok["date"].iloc[0] == pd.Timestamp("2023-02-01", tz="UTC")
    noon = _chart_json([(1675209600, 1.0), (1675209600 + 86400 + 43200, 2.0)])  # 2023-02-02 12:00 UTC
    with pytest.raises(DataFormatError, match=r"d.json, values\[1\]: field 'x': expected a daily date \(midnight\), got '2023-02-02 12:00:00'"):
        read_blockchain_chart(noon, "d.json")


def test_duplicate_rows_are_reported_with_their_lines(tmp_path, shared_data):
    from gridminer.data import bitcoin, ercot

    p = _write(tmp_path, "px.csv", ["date,close\n", "2023-01-01,16600\n", "2023-01-02,16700\n", "2023-01-01,16601\n"])
    with pytest.raises(DataFormatError, match=r"px.csv, line 4: .*date=2023-01-01 00:00:00\+00:00 at line 2 and line 4") as ei:
        bitcoin.read_btc_price(p)
    assert ei.value.row == "line 4"
    c = _write(tmp_path, "d.csv", ["Date,Mining_Difficulty\n", "2023-01-02,2\n", "2023-01-01,1\n", "2023-01-02,3\n"])
    with pytest.raises(DataFormatError, match=r"d.csv, line 4: .* at line 2 and line 4"):
        bitcoin.read_blockchain_chart(c)
    j = _chart_json([(1675209600, 1.0), (1675209600, 2.0)])
    with pytest.raises(DataFormatError, match=r"values\[0\] and values\[1\]"):
        bitcoin.read_blockchain_chart(j, "d.json")
    head = "interval_start_utc,interval_start_local,REGUP,REGDN\n"
    t = _write(tmp_path, "t.csv", [head, "2022-01-01T06:00:00Z,2022-01-01 00:00,1,2\n", "2022-01-01T07:00:00Z,2022-01-01 01:00,1,2\n",
                                   "2022-01-01T06:00:00Z,2022-01-01 00:00,3,4\n"])
    with pytest.raises(DataFormatError, match=r"t.csv, line 4: .* at line 2 and line 4"):
        ercot.read_tidy_hourly(t)


_TIDY_HEAD = "interval_start_utc,interval_start_local,delivery_date,hour_ending,repeated_hour_flag"


def test_tidy_interval_end_columns_are_time_not_prices(tmp_path):
    from gridminer.data.ercot import read_tidy_hourly

    ok = _write(tmp_path, "e.csv", [f"{_TIDY_HEAD},interval_end_utc,REGUP\n",
                                    "2022-01-01T06:00:00Z,2022-01-01 00:00,2022-01-01,1,N,2022-01-01T07:00:00Z,5.65\n",
                                    "2022-01-01T07:00:00Z,2022-01-01 01:00,2022-01-01,2,N,2022-01-01T08:00:00Z,4.25\n"])
    df = read_tidy_hourly(ok)
    assert set(df["product"]) == {"REGUP"} and len(df) == 2
    bad = _write(tmp_path, "e2.csv", [f"{_TIDY_HEAD},interval_end_utc,REGUP\n",
                                      "2022-01-01T06:00:00Z,2022-01-01 00:00,2022-01-01,1,N,2022-01-01T07:00:00Z,5.65\n",
                                      "2022-01-01T07:00:00Z,2022-01-01 01:00,2022-01-01,2,N,2022-01-01T09:00:00Z,4.25\n"])
    with pytest.raises(DataFormatError, match=r"e2.csv, line 3: interval_end_utc 2022-01-01T09:00:00Z is not interval_start_utc \+ 60 min"):
        read_tidy_hourly(bad)


def test_tidy_local_start_checked_against_utc(tmp_path, shared_data):
    from gridminer.data.ercot import read_tidy_hourly

    lines = (shared_data / "ercot/as_prices/ercot_dam_as_mcpc_hourly_2022_2025_tidy.csv").read_text().splitlines(keepends=True)
    assert lines[7418].startswith("2022-11-06T07:00:00Z,2022-11-06 01:00,2022-11-06,2,Y")  # file line 7419, CST 01:00
    sub = [lines[0]] + lines[7410:7425]
    assert len(read_tidy_hourly(_write(tmp_path, "ok.csv", sub))) > 0  # the repeated 01:00 is consistent
    sub[9] = sub[9].replace(",2022-11-06 01:00,", ",2022-11-06 02:00,")  # line 7419's local start
    with pytest.raises(DataFormatError, match=r"loc.csv, line 10: interval_start_local '2022-11-06 02:00' is not "
                                              r"interval_start_utc in Central time \(expected 2022-11-06 01:00\)"):
        read_tidy_hourly(_write(tmp_path, "loc.csv", sub))


def test_tidy_spacing_message_lists_the_accepted_lengths(tmp_path):
    from gridminer.data.ercot import read_tidy_hourly

    p = _write(tmp_path, "sp.csv", ["interval_start_utc,HB_NORTH\n", "2021-02-07T06:00:00Z,1\n", "2021-02-07T06:10:00Z,2\n"])
    with pytest.raises(DataFormatError, match=r"smallest spacing is 10 min; expected one of 5, 15, 30, 60 min"):
        read_tidy_hourly(p)


def test_empty_file_in_a_folder_is_listed_as_empty(store, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "DAMASMCPC_2026.csv").write_bytes(b"")
    (folder / "README.txt").write_text("notes\n")
    rep = data.import_paths([folder], store=store)
    assert rep.empty == [str(folder / "DAMASMCPC_2026.csv")] and rep.skipped == [str(folder / "README.txt")]


@pytest.mark.parametrize("reader", ["read_blockchain_chart", "read_btc_price"])
def test_empty_bitcoin_input_says_empty(reader):
    from gridminer.data import bitcoin

    with pytest.raises(DataFormatError, match=r"x.csv: the file is empty"):
        getattr(bitcoin, reader)(b"", "x.csv")


def test_length_mismatch_names_the_source():
    from gridminer.data.timestamps import ercot_interval_utc

    with pytest.raises(DataFormatError, match=r"^src.csv: delivery_date and hour_ending must have the same length"):
        ercot_interval_utc(["2022-01-01", "2022-01-01"], ["01:00"], None, source="src.csv")


def test_hour_repeated_across_xlsx_sheets_names_both_rows(tmp_path):
    openpyxl = pytest.importorskip("openpyxl")
    from gridminer.data.ercot import read_dam_as_prices

    wb = openpyxl.Workbook(write_only=True)
    for sheet, rows in (("a", [("01/01/2022", "01:00", "N", 1.0), ("01/01/2022", "02:00", "N", 2.0)]),
                        ("b", [("01/01/2022", "03:00", "N", 3.0), ("01/01/2022", "02:00", "N", 4.0)])):
        ws = wb.create_sheet(sheet)
        ws.append(["Delivery Date", "Hour Ending", "Repeated Hour Flag", "REGUP "])
        for r in rows:
            ws.append(list(r))
    p = tmp_path / "two.xlsx"
    wb.save(p)
    with pytest.raises(DataFormatError, match=r"two.xlsx, sheet 'b' row 3: .* at sheet 'a' row 3 and sheet 'b' row 3"):
        read_dam_as_prices(p)
