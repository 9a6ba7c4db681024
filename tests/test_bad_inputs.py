"""The bad-input corpus: each class of malformed file gives one clear error naming file and line,
and leaves the store byte-identical; nothing wrong is ever stored.

Inputs are generated here from the real files of shared/data (never copied into the repo)."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import pytest

from gridminer import data
from gridminer.data import DataFormatError


def fingerprint(store: Path) -> dict:
    """Every file of the store (except the lock) with its hash: equal = store byte-identical."""
    return {str(p.relative_to(store)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(store.rglob("*")) if p.is_file() and p.name != ".lock"}


def edited(tmp_path, raw: bytes, name: str, index: int, edit) -> Path:
    """``raw`` with line ``index`` (0-based) replaced by ``edit(line)``, written to ``tmp_path/name``."""
    lines = raw.splitlines(keepends=True)
    lines[index] = edit(lines[index])
    p = tmp_path / name
    p.write_bytes(b"".join(lines))
    return p


@pytest.fixture(scope="module")
def raw2022(shared_data) -> bytes:
    return (shared_data / "ercot/as_prices/DAMASMCPC_2022.csv").read_bytes()


def refused(store: Path, path: Path, pattern: str) -> DataFormatError:
    before = fingerprint(store)
    with pytest.raises(DataFormatError, match=pattern) as ei:
        data.import_paths([path], store=store)
    assert path.name in str(ei.value)
    assert fingerprint(store) == before
    return ei.value


# ------------------------------------------------------------------ 1. field counts
def test_truncated_download_is_refused_not_stored(store, tmp_path, raw2022):
    # `head -c 183893 DAMASMCPC_2022.csv`: cut inside 2022-07-20 HE17 (REGUP 473.16 read as 4)
    p = tmp_path / "t.csv"
    p.write_bytes(raw2022[:183893])
    err = refused(store, p, r"line 4817: row has 5 field\(s\); the header \(line 1\) has 7.*truncated")
    assert err.row == "line 4817"


def test_short_row_in_the_middle_is_refused(store, tmp_path, raw2022):
    # RRS and NSPIN gone
    p = edited(tmp_path, raw2022, "short.csv", 99, lambda ln: b",".join(ln.split(b",")[:5]) + b"\n")
    refused(store, p, r"line 100: row has 5 field\(s\); the header \(line 1\) has 7$")


def test_extra_field_is_refused(store, tmp_path, raw2022):
    # one field too many made pandas take the first column as the index and shift every value
    p = edited(tmp_path, raw2022, "extra.csv", 9, lambda ln: ln.rstrip(b"\n") + b",12.5\n")
    refused(store, p, r"line 10: row has 8 field\(s\); the header \(line 1\) has 7")


def test_quoted_file_field_counts_are_checked_too(store, tmp_path, raw2022):
    lines = raw2022.splitlines(keepends=True)
    lines[0] = b'"Delivery Date","Hour Ending","Repeated Hour Flag","REGDN","REGUP ","RRS","NSPIN"\n'
    lines[20] = b",".join(lines[20].split(b",")[:6]) + b"\n"
    p = tmp_path / "quoted.csv"
    p.write_bytes(b"".join(lines))
    refused(store, p, r"line 21: row has 6 field\(s\)")


# ------------------------------------------------------------------ 4. resource limits
def test_huge_header_is_refused_at_once(store, tmp_path):
    # 100,000 columns took 59 s and 3.8 GB before being refused
    header = "Delivery Date,Hour Ending,Repeated Hour Flag," + ",".join(f"REGUP{i}" for i in range(100_000))
    p = tmp_path / "wide.csv"
    p.write_text(header + "\n01/01/2022,01:00,N" + ",1" * 100_000 + "\n")
    t0 = time.process_time()
    refused(store, p, r"line 1: header (has 100,003 columns|line is longer than 64 KB)")
    assert time.process_time() - t0 < 5  # generous bound: the check itself takes milliseconds


def test_ten_mb_header_line_does_not_abort(store, tmp_path):
    p = tmp_path / "long.csv"
    p.write_bytes(b"Delivery Date,Hour Ending,Repeated Hour Flag,REGUP," + b"x" * 10_000_000 + b"\n1,2,3,4,5\n")
    refused(store, p, r"header line is longer than 64 KB \(10,000,05\d bytes\)")


def test_long_line_is_refused(store, tmp_path, raw2022):
    p = edited(tmp_path, raw2022, "longline.csv", 5, lambda ln: ln[:30] + b"9" * 2_000_000 + ln[30:])
    refused(store, p, r"line 6: line is longer than 1 MB")


def test_huge_invalid_field_is_echoed_elided(store, tmp_path, raw2022):
    lines = raw2022.splitlines(keepends=True)
    cells = lines[5].split(b",")
    cells[4] = b"x" * 500_000
    lines[5] = b",".join(cells)
    p = tmp_path / "bigfield.csv"
    p.write_bytes(b"".join(lines))
    err = refused(store, p, r"line 6: field 'REGUP': expected a number, got 'x{10,}'\.\.\.'")
    assert len(str(err)) < len(str(p)) + 200


# ------------------------------------------------------------------ 6. encodings, header names
def test_latin1_byte_far_down_names_encoding_and_line(store, tmp_path, raw2022):
    # the sniff read only the first 64 KB: a bad byte on line 11 was "unknown format"
    p = edited(tmp_path, raw2022, "latin1.csv", 10, lambda ln: ln.replace(b"N", b"N\xe9", 1))
    refused(store, p, r"not UTF-8: byte 0xE9 at line 11 \(looks like Latin-1/Windows-1252\); re-save the file as UTF-8")


def test_latin1_byte_beyond_64_kb(store, tmp_path, raw2022):
    p = edited(tmp_path, raw2022, "latin1b.csv", 3000, lambda ln: ln.replace(b"N", b"\xe9", 1))
    refused(store, p, r"not UTF-8: byte 0xE9 at line 3001")


def test_utf16_with_bom_is_read_as_the_text_it_holds(tmp_path, raw2022):
    # Excel's "Unicode text": UTF-16 LE with its byte-order mark
    p = tmp_path / "unicode.csv"
    p.write_bytes(raw2022.decode().encode("utf-16"))
    s = tmp_path / "s"
    data.import_paths([p], store=s)
    ref = tmp_path / "ref"
    data.import_paths([_save(tmp_path / "utf8.csv", raw2022)], store=ref)
    a, b = data.load("ercot_as_prices", store=s), data.load("ercot_as_prices", store=ref)
    assert len(a) == 35_040 and a.equals(b)


def test_utf32_is_refused_naming_it(store, tmp_path, raw2022):
    p = tmp_path / "u32.csv"
    p.write_bytes(raw2022[:2000].decode().encode("utf-32"))
    refused(store, p, "UTF-32")


def _save(p: Path, b: bytes) -> Path:
    p.write_bytes(b)
    return p


def test_repeated_header_name_shown_as_written(store, tmp_path, raw2022):
    # pandas renamed the second one to 'REGUP .1'
    p = edited(tmp_path, raw2022, "dup.csv", 0, lambda ln: ln.replace(b"NSPIN", b"REGUP "))
    err = refused(store, p, r"header names column 'REGUP' twice \(columns 5 and 7\)")
    assert ".1" not in str(err)


def test_empty_header_name_is_not_unnamed(store, tmp_path, raw2022):
    lines = [ln.rstrip(b"\n") + b",\n" for ln in raw2022.splitlines(keepends=True)]
    p = tmp_path / "trailing_comma.csv"
    p.write_bytes(b"".join(lines))
    err = refused(store, p, r"header column 8 has no name")
    assert "Unnamed" not in str(err)


# ------------------------------------------------------------------ 5. plausibility ranges
@pytest.mark.parametrize(("col", "value", "product"), [(4, b"-5.0", "REGUP"), (4, b"1e12", "REGUP"),
                                                       (3, b"-0.01", "REGDN"), (6, b"30000.01", "NSPIN")])
def test_implausible_mcpc_is_refused_with_its_bound_and_source(store, tmp_path, raw2022, col, value, product):
    lines = raw2022.splitlines(keepends=True)
    cells = lines[200].rstrip(b"\n").split(b",")
    cells[col] = value
    lines[200] = b",".join(cells) + b"\n"
    p = tmp_path / "implausible.csv"
    p.write_bytes(b"".join(lines))
    err = refused(store, p, rf"line 201: {product} 2022-01-0\d \d\d:00 UTC: price_usd_per_mw .* is outside the plausible "
                            r"range \[0, 30,000\] \$/MW per hour \(.*PUCT 25.505")
    assert err.row == "line 201"


def test_uri_prices_are_plausible(shared_data, tmp_path):
    # the highest MCPCs and real-time SPP on record (2021-02) are accepted as they are
    s = tmp_path / "s"
    data.import_paths([shared_data / "ercot/as_prices/ercot_dam_as_mcpc_hourly_2019_2021_rrs_nspin.csv",
                       shared_data / "ercot/spp/ercot_rtm_spp_15min_2021-02-07_2021-02-22_uri_wide.csv"], store=s)
    assert data.load("ercot_as_prices", store=s)["price_usd_per_mw"].max() == pytest.approx(25_674.30)
    assert data.load("ercot_rtm_spp", store=s)["price_usd_per_mwh"].max() == pytest.approx(9_349.19)


def test_implausible_spp_is_refused(tmp_path):
    p = tmp_path / "spp.csv"
    p.write_text("Delivery Date,Hour Ending,Repeated Hour Flag,Settlement Point,Settlement Point Price\n"
                 "01/01/2022,01:00,N,HB_NORTH,25.1\n01/01/2022,02:00,N,HB_NORTH,2.5e6\n")
    with pytest.raises(DataFormatError, match=r"HB_NORTH 2022-01-01 07:00 UTC: price_usd_per_mwh 2500000.0 is outside "
                                              r"the plausible range \[-5,000, 15,000\] \$/MWh"):
        data.import_paths([p], store=tmp_path / "s")


# ------------------------------------------------------------------ 7. decisions
def test_dam_prices_dated_in_the_future_are_refused(store, tmp_path, raw2022):
    text = "".join(raw2022.decode().splitlines(keepends=True)[:500]).replace("/2022,", "/2052,")  # January only
    p = tmp_path / "future.csv"
    p.write_text(text)
    refused(store, p, r"line 2: REGDN 2052-01-01 06:00 UTC is in the future \(more than 2 day\(s\) after now")


def test_trace_messages_print_plain_numbers(tmp_path):
    from gridminer.data.traces import read_frequency_trace

    p = tmp_path / "f.csv"
    p.write_text("timestamp,frequency_hz\n2022-01-01T00:00:00Z,60.0\n2022-01-01T00:00:04Z,0.0\n")
    with pytest.raises(DataFormatError, match=r"line 3: field 'frequency_hz': 0.0 is not a plausible") as ei:
        read_frequency_trace(p)
    assert "np.float64" not in str(ei.value)


def test_nominal_frequency_far_from_the_trace_is_refused(tmp_path):
    from typer.testing import CliRunner

    from gridminer.cli import app

    fleet = tmp_path / "fleet.csv"
    fleet.write_text("name,c_up_mw,c_dn_mw,ramp_up_mw_per_s,ramp_dn_mw_per_s\nA,5,5,1,1\n")
    trace = tmp_path / "f.csv"
    rows = [f"2022-01-01T00:{m:02d}:{s:02d}Z,{60 + 0.01 * ((m * 15 + s // 4) % 3 - 1):.3f}"
            for m in range(2) for s in range(0, 60, 4)]
    trace.write_text("timestamp,frequency_hz\n" + "\n".join(rows) + "\n")
    r = CliRunner().invoke(app, ["dispatch", "--facilities", str(fleet), "--frequency", str(trace), "--nominal-hz", "50"])
    assert r.exit_code == 2
    assert "--nominal-hz 50" in r.output and "is 60.000 Hz, 10.00 Hz away" in " ".join(r.output.split())


def test_year_3025_is_a_row_error_not_a_crash(store, tmp_path, raw2022):
    # found by the mutation property test: a flipped digit gave pandas' OutOfBoundsDatetime
    p = tmp_path / "y3025.csv"
    p.write_bytes(raw2022.replace(b"01/01/2022,05:00", b"01/01/3022,05:00", 1))
    refused(store, p, r"line 6: field 'delivery date': year 3022 in '01/01/3022' is outside 1900-2199")


def test_nul_byte_is_named_with_its_line(store, tmp_path, raw2022):
    p = edited(tmp_path, raw2022, "nul.csv", 40, lambda ln: ln.replace(b",", b",\x00", 1))
    refused(store, p, r"line 41: NUL byte \(0x00\) at line 41: binary data")


@pytest.mark.parametrize("cell", [b"0x10", b"1_000", b"=1+1", "\uff11".encode(), b"inf", b"1e999"])
def test_cells_python_or_excel_would_read_are_not_numbers_here(store, tmp_path, raw2022, cell):
    lines = raw2022.splitlines(keepends=True)
    cells = lines[10].split(b",")
    cells[3] = cell
    lines[10] = b",".join(cells)
    p = tmp_path / "cell.csv"
    p.write_bytes(b"".join(lines))
    refused(store, p, r"line 11: field 'REGDN': (expected a number|infinite value)")


def test_cr_only_line_ends_are_read_like_lf(tmp_path, raw2022):
    a, b = tmp_path / "lf.csv", tmp_path / "cr.csv"
    head = b"".join(raw2022.splitlines(keepends=True)[:200])
    a.write_bytes(head)
    b.write_bytes(head.replace(b"\n", b"\r"))
    data.import_paths([a], store=tmp_path / "s1")
    data.import_paths([b], store=tmp_path / "s2")
    assert data.load("ercot_as_prices", store=tmp_path / "s1").equals(data.load("ercot_as_prices", store=tmp_path / "s2"))
