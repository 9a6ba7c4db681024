"""Helpers shared by the readers: the error type, opening inputs, strict numeric parsing.

Every reader works on *bytes* plus a display name (``/path/file.zip!member.csv``) so that the
same code reads a file on disk, a zip member and a download. Errors are
:class:`DataFormatError` (a ``ValueError``) whose message starts with the source name and,
where one is at fault, the row (CSV: the line number in the file, header = line 1; XLSX: the
sheet and its Excel row number).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["FREQUENCIES", "SCHEMAS", "SERIES_KEYS", "DataFormatError", "check_csv", "open_source", "show"]

NS_UTC = "datetime64[ns, UTC]"

#: Columns of every stored series, in order (the contract other modules code against).
SCHEMAS: dict[str, tuple[str, ...]] = {
    "ercot_as_prices": ("interval_start_utc", "interval_end_utc", "product", "price_usd_per_mw"),
    "ercot_as_plan": ("interval_start_utc", "interval_end_utc", "product", "quantity_mw"),
    "ercot_as_procured": ("interval_start_utc", "interval_end_utc", "product", "quantity_mw"),
    "ercot_regulation_deployed": ("interval_start_utc", "interval_end_utc", "product", "deployed_mw"),
    "ercot_dam_spp": ("interval_start_utc", "interval_end_utc", "settlement_point", "price_usd_per_mwh"),
    "ercot_rtm_spp": ("interval_start_utc", "interval_end_utc", "settlement_point", "price_usd_per_mwh"),
    "btc_price": ("date", "price_usd"),
    "btc_difficulty": ("date", "difficulty"),
    "btc_hashrate": ("date", "hashrate_th_per_s"),
    "btc_miners_revenue": ("date", "revenue_usd"),
    "btc_difficulty_retargets": ("retarget_utc", "height", "difficulty"),
}

#: Columns identifying one row of each series (time, then product / settlement point).
SERIES_KEYS: dict[str, tuple[str, ...]] = {
    name: cols[:1] + tuple(c for c in cols if c in ("product", "settlement_point"))
    for name, cols in SCHEMAS.items()
}

#: Nominal spacing of each series, used to count missing intervals (``None``: inferred per
#: product/point from the data, e.g. 15-min real-time prices).
FREQUENCIES: dict[str, pd.Timedelta | None] = {
    "ercot_as_prices": pd.Timedelta(hours=1),
    "ercot_as_plan": pd.Timedelta(hours=1),
    "ercot_as_procured": pd.Timedelta(hours=1),
    "ercot_regulation_deployed": pd.Timedelta(hours=1),
    "ercot_dam_spp": pd.Timedelta(hours=1),
    "ercot_rtm_spp": None,
    "btc_price": pd.Timedelta(days=1),
    "btc_difficulty": pd.Timedelta(days=1),
    "btc_hashrate": pd.Timedelta(days=1),
    "btc_miners_revenue": pd.Timedelta(days=1),
    "btc_difficulty_retargets": None,  # events: gaps are counted in blocks (store.coverage)
}

AS_PRODUCTS = ("REGUP", "REGDN", "RRS", "NSPIN", "ECRS")


class DataFormatError(ValueError):
    """An input file is not in the format it claims, or is malformed.

    Attributes
    ----------
    source : str
        File name (``archive.zip!member`` for zip members).
    row : str or None
        Where in the file (``"line 17"``, ``"sheet 'Mar' row 5"``), when one row is at fault.
    """

    def __init__(self, source: str, message: str, row: str | int | None = None):
        self.source = str(source)
        self.row = None if row is None else (f"line {row}" if isinstance(row, (int, np.integer)) else str(row))
        where = f"{self.source}, {self.row}" if self.row else self.source
        super().__init__(f"{where}: {message}")


Where = Callable[[int], "str | int"]


def label(row) -> str:
    """Human row label: an int is a CSV line number."""
    return f"line {row}" if isinstance(row, (int, np.integer)) else str(row)


def csv_lines(offset: int = 2) -> Where:
    """Row locator for a CSV read with one header line: position ``i`` -> file line ``i + offset``."""
    return lambda i: int(i) + offset


def open_source(src, name: str | None = None) -> tuple[str, bytes]:
    """Return ``(display name, bytes)`` for a path, bytes or a binary file object."""
    if isinstance(src, (bytes, bytearray, memoryview)):
        return (name or "<bytes>"), bytes(src)
    if hasattr(src, "read"):
        data = src.read()
        return (name or getattr(src, "name", "<stream>")), data
    path = Path(os.fspath(src))
    if path.is_dir():
        raise DataFormatError(str(path), "is a folder; readers take one file (use import_paths for folders)")
    return (name or str(path)), path.read_bytes()


def sha256_file(path) -> str:
    """Hex sha256 of a file, read in 1 MiB blocks."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_not_empty(name: str, data: bytes) -> None:
    if not data or not data.strip():
        raise DataFormatError(name, "the file is empty (0 data bytes); expected a header and data rows")


#: Resource limits checked on the raw bytes before any parsing (a CSV beyond them is refused
#: in milliseconds with bounded memory, instead of a parser building a huge frame first).
MAX_HEADER_BYTES = 64 * 1024
MAX_COLUMNS = 1000
MAX_LINE_BYTES = 1024 * 1024
#: How much of an offending value an error message shows.
MAX_ECHO = 80

_BOMS = ((b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"),
         (b"\xff\xfe", "UTF-16"), (b"\xfe\xff", "UTF-16"))


def show(value, limit: int = MAX_ECHO) -> str:
    """``repr`` of a value for an error message, elided to about ``limit`` characters.

    numpy scalars are shown as plain Python numbers (``0.0``, not ``np.float64(0.0)``).
    """
    if isinstance(value, np.generic):
        value = value.item()
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 5] + "'...'"


def line_of(data: bytes, offset: int) -> int:
    """1-based line number of byte ``offset`` in ``data``."""
    return data.count(b"\n", 0, offset) + 1


def utf8_text(name: str, data: bytes) -> bytes:
    """The bytes as UTF-8: a UTF-16 file with its BOM (Excel's "Unicode text") is transcoded.

    Raises
    ------
    DataFormatError
        Naming the encoding found: UTF-32, a UTF-16 file that does not decode, or the first
        byte that is not UTF-8 with its line (``not UTF-8: byte 0xE9 at line 11``).
    """
    for bom, enc in _BOMS:
        if data.startswith(bom):
            if enc == "UTF-32":
                raise DataFormatError(name, "is UTF-32 text (byte-order mark at the start); re-save it as UTF-8")
            try:
                return data.decode("utf-16").encode("utf-8")
            except UnicodeDecodeError as exc:
                raise DataFormatError(name, f"starts with a UTF-16 byte-order mark but is not valid UTF-16 "
                                      f"(at byte {exc.start}); re-save it as UTF-8") from exc
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        byte = data[exc.start]
        line = line_of(data, exc.start)
        guess = " (looks like Latin-1/Windows-1252)" if 0x80 <= byte <= 0xFF else ""
        raise DataFormatError(
            name, f"not UTF-8: byte 0x{byte:02X} at line {line}{guess}; re-save the file as UTF-8 "
            "(e.g. Excel: Save As > CSV UTF-8, or `iconv -f latin1 -t utf-8`)",
        ) from exc
    return data


def check_csv(name: str, data: bytes) -> list[str]:
    """Check a CSV's raw bytes before parsing; return the header fields as written.

    Checked over the whole file: UTF-8 (see :func:`utf8_text`), the header line at most
    :data:`MAX_HEADER_BYTES` bytes and :data:`MAX_COLUMNS` fields, every line at most
    :data:`MAX_LINE_BYTES` bytes, and **every row with exactly as many fields as the header**
    (a row cut short - a truncated download - or with an extra field is an error naming its
    line, never a row of empty cells). Blank lines are allowed (and skipped by the readers).
    """
    data = check_text(name, data)
    buf, nl, starts, ends = _lines(data)
    lengths = ends - starts
    n_cr = data.count(b"\r")
    if b'"' in data or n_cr != data.count(b"\r\n"):
        return _check_fields_csv(name, data.decode("utf-8"))
    # fast path (no quoting): fields = commas + 1 on every non-blank line
    commas = np.bincount(np.searchsorted(nl, np.flatnonzero(buf == 44)), minlength=len(starts))[: len(starts)]
    cr = np.zeros(len(starts), dtype=np.int64)
    if n_cr:
        cr = (buf[np.maximum(ends - 1, 0)] == 13).astype(np.int64)
    nonblank = np.flatnonzero(lengths - cr > 0)
    if not len(nonblank):
        return []
    hdr = int(nonblank[0])
    width = int(commas[hdr]) + 1
    off = nonblank[commas[nonblank] + 1 != width]
    if len(off):
        i = int(off[0])
        _field_count_error(name, i + 1, int(commas[i]) + 1, width, hdr + 1,
                           last=i == len(starts) - 1 and not data.endswith(b"\n"))
    return next(csv.reader([data[starts[hdr]:ends[hdr]].decode("utf-8").rstrip("\r")]))


def _lines(data: bytes):
    """The bytes as uint8, the positions of their line feeds, and each line's [start, end)."""
    buf = np.frombuffer(data, dtype=np.uint8)
    nl = np.flatnonzero(buf == 10)
    starts = np.r_[0, nl + 1]
    ends = np.r_[nl, len(data)]
    if len(starts) > 1 and starts[-1] == len(data):  # the file ends with a line break
        starts, ends = starts[:-1], ends[:-1]
    return buf, nl, starts, ends


def check_text(name: str, data: bytes) -> bytes:
    """The size limits and the encoding of a text file (UTF-8 BOM removed); see :func:`check_csv`."""
    if data.startswith(tuple(b for b, _ in _BOMS)):
        data = utf8_text(name, data)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    lines = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n") if b"\r" in data else data  # CR-only files too
    first_nl = lines.find(b"\n")
    head_len = len(lines) if first_nl < 0 else first_nl
    if head_len > MAX_HEADER_BYTES:
        raise DataFormatError(name, f"header line is longer than {MAX_HEADER_BYTES // 1024} KB "
                              f"({head_len:,} bytes); not a market-data CSV", row=1)
    ncols = lines.count(b",", 0, head_len) + 1
    if ncols > MAX_COLUMNS:
        raise DataFormatError(name, f"header has {ncols:,} columns; at most {MAX_COLUMNS:,} are accepted "
                              "(not a market-data CSV)", row=1)
    _, _, starts, ends = _lines(lines)
    lengths = ends - starts
    if len(lengths) and lengths.max() > MAX_LINE_BYTES:
        i = int(np.flatnonzero(lengths > MAX_LINE_BYTES)[0])
        raise DataFormatError(name, f"line is longer than {MAX_LINE_BYTES // (1024 * 1024)} MB ({int(lengths[i]):,} bytes); "
                              "not a market-data CSV", row=i + 1)
    nul = lines.find(b"\x00")
    if nul >= 0:
        line = line_of(lines, nul)
        raise DataFormatError(name, f"NUL byte (0x00) at line {line}: binary data, not a CSV text file", row=line)
    utf8_text(name, data)
    return data


def _field_count_error(name: str, line: int, got: int, width: int, header_line: int, last: bool) -> None:
    hint = ("; the last line ends without a line break: the file looks truncated (cut during a download or copy?)"
            if last else "")
    raise DataFormatError(name, f"row has {got} field(s); the header (line {header_line}) has {width}{hint}", row=line)


def _check_fields_csv(name: str, text: str) -> list[str]:
    """Field counts with the csv module (quoted fields may hold commas and line breaks)."""
    reader = csv.reader(io.StringIO(text, newline=""))
    header, width, header_line = None, 0, 1
    try:
        for row in reader:
            if not row or (len(row) == 1 and not row[0].strip("\r")):
                continue
            if header is None:
                header, width, header_line = row, len(row), reader.line_num
                continue
            if len(row) != width:
                line = reader.line_num
                last = not text.endswith(("\n", "\r")) and not any(True for _ in reader)
                _field_count_error(name, line, len(row), width, header_line, last)
    except csv.Error as exc:
        raise DataFormatError(name, f"not a readable CSV file ({exc})", row=reader.line_num) from exc
    return header or []


def read_csv_text(name: str, data: bytes, *, skiprows=None, header="infer") -> pd.DataFrame:
    """Read a CSV as strings (nothing coerced), with stripped header names; errors name the file.

    The bytes are checked first by :func:`check_csv` (encoding, size limits, the same number
    of fields on every row). Column names are the header as written (stripped), never
    renamed by the parser: a repeated or empty name is an error.
    """
    check_not_empty(name, data)
    data = utf8_text(name, data)
    written = check_csv(name, data)
    names = None
    if header is not None:
        names = [str(c).strip() for c in written]
        seen: dict[str, int] = {}
        for k, c in enumerate(names, start=1):
            if not c:
                raise DataFormatError(name, f"header column {k} has no name; found {show(written, 300)}", row="line 1 (header)")
            if c in seen:
                raise DataFormatError(name, f"header names column {c!r} twice (columns {seen[c]} and {k}); "
                                      f"found {show(written, 300)}", row="line 1 (header)")
            seen[c] = k
    try:
        df = pd.read_csv(
            io.BytesIO(data), dtype=str, keep_default_na=False, skiprows=skiprows,
            header=None if header is None else 0, names=names,
            encoding="utf-8-sig", skip_blank_lines=True,
        )
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise DataFormatError(name, f"not a readable CSV file ({show(str(exc), 200)})") from exc
    if len(df) == 0:
        raise DataFormatError(name, "has a header but no data rows")
    return df


def sniff_header(data: bytes, nlines: int = 4) -> list[list[str]]:
    """First ``nlines`` CSV rows of ``data`` (stripped cells), or ``[]`` if they are not UTF-8 text.

    Only those lines are decoded (the whole file is checked when a reader reads it, so that
    a bad byte further down is reported with its line rather than as an unknown format). A
    UTF-16 file with its byte-order mark is sniffed as the text it holds.
    """
    head = data[:MAX_HEADER_BYTES]
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            head = data[: 2 * MAX_HEADER_BYTES]
            head = head[: len(head) - len(head) % 2].decode("utf-16", "ignore").encode("utf-8")
        except UnicodeDecodeError:
            return []
    cut = 0
    for _ in range(nlines):
        nxt = head.find(b"\n", cut)
        if nxt < 0:
            cut = len(head)
            break
        cut = nxt + 1
    head = head[:cut]
    if b"\x00" in head:
        return []
    try:
        text = head.decode("utf-8-sig")
    except UnicodeDecodeError:
        return []
    lines = text.splitlines()[:nlines]
    try:
        return [[c.strip() for c in row] for row in csv.reader(lines)]
    except csv.Error:
        return []


def require_columns(name: str, columns, required, what: str, where: str = "line 1 (header)") -> None:
    """Raise naming the missing columns of a header and the columns found."""
    have = set(columns)
    missing = [c for c in required if c not in have]
    if missing:
        raise DataFormatError(
            name, f"{what}: header is missing column(s) {missing}; found {list(columns)}", row=where
        )


_THOUSANDS = r"-?\d{1,3}(?:,\d{3})+(?:\.\d+)?"


def to_float(name: str, values, field: str, where: Where, *, allow_empty: bool = True) -> np.ndarray:
    """Parse strings (or numbers) to float64; the first non-numeric entry raises naming its row.

    Empty cells become NaN when ``allow_empty`` (ERCOT leaves ECRS empty before its launch).
    """
    s = pd.Series(values)
    if s.dtype.kind in "fiu":
        out = s.to_numpy(dtype=float)
        bad_empty = np.isnan(out)
    else:
        out = np.array(pd.to_numeric(s, errors="coerce"), dtype=float)  # a writable copy
        nan = np.flatnonzero(np.isnan(out))
        bad_empty = np.zeros(len(out), dtype=bool)
        if len(nan):
            orig = s.iloc[nan]
            text = orig.astype(str).str.strip()
            empty = (text == "") | text.isin(["nan", "NaN", "None", "<NA>"]) | orig.isna().to_numpy()
            # thousands separators as some exports write them ("1,234.5" quoted), and only
            # those: a decimal comma ("2,5") or a misplaced one ("1,23") is not a number here
            grouped = text.str.fullmatch(_THOUSANDS).fillna(False).to_numpy(dtype=bool)
            retry = pd.to_numeric(text.str.replace(",", "", regex=False).where(grouped & ~empty, None),
                                  errors="coerce").to_numpy(dtype=float)
            out[nan] = retry
            bad = np.isnan(retry) & ~np.asarray(empty)
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                hint = ("; a comma is read only as a thousands separator (1,234.5), not as a decimal comma"
                        if "," in text.iloc[k] else "")
                raise DataFormatError(
                    name, f"field {field!r}: expected a number, got {show(orig.iloc[k])} ({int(bad.sum())} such value(s)){hint}",
                    row=where(int(nan[k])),
                )
            bad_empty[nan] = np.asarray(empty)
    if not allow_empty and bad_empty.any():
        i = int(np.flatnonzero(bad_empty)[0])
        raise DataFormatError(name, f"field {field!r}: empty value where a number is required", row=where(i))
    if np.isinf(out).any():
        i = int(np.flatnonzero(np.isinf(out))[0])
        raise DataFormatError(name, f"field {field!r}: infinite value", row=where(i))
    return out


#: Dates outside these years are refused as typing errors (and stay inside the nanosecond
#: time stamps pandas stores, 1677-2262); later checks refuse dates in the future.
YEARS = (1900, 2199)


def check_years(name: str, idx, text, field: str, where: Where) -> None:
    """Refuse the first time stamp whose year is outside :data:`YEARS`, naming its row."""
    years = np.asarray(pd.DatetimeIndex(idx).year)
    bad = (years < YEARS[0]) | (years > YEARS[1])
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise DataFormatError(name, f"field {field!r}: year {int(years[i])} in {show(pd.Series(text).iloc[i])} is outside "
                              f"{YEARS[0]}-{YEARS[1]}", row=where(i))


def parse_iso_strict(name: str, values, label: str, expected: str, where: Where, *, field: str | None = None,
                     utc: bool = False) -> tuple[pd.Series, pd.DatetimeIndex]:
    """ISO-8601 text to time stamps, refusing the first unparsable one or one outside :data:`YEARS`.

    Returns the stripped text and the parsed index (tz-aware UTC with ``utc=True``, else as
    written). The error reads ``"{label}: expected {expected}, got ..."`` with the row;
    ``field`` names the column in the year check (default ``label``).
    """
    s = pd.Series(np.asarray(values, dtype=object)).astype(str).str.strip()
    out = pd.to_datetime(s, utc=utc, errors="coerce", format="ISO8601")
    bad = out.isna().to_numpy()
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise DataFormatError(name, f"{label}: expected {expected}, got {show(s.iloc[i])}", row=where(i))
    idx = pd.DatetimeIndex(out)
    check_years(name, idx, s, field or label, where)
    return s, idx


def parse_utc_iso(name: str, values, field: str, where: Where) -> pd.DatetimeIndex:
    """Parse ISO-8601 UTC time stamps (``2022-01-01T06:00:00Z``) strictly."""
    _, out = parse_iso_strict(name, values, f"field {field!r}", "an ISO-8601 UTC time stamp", where, field=field, utc=True)
    return out.astype(NS_UTC)


def parse_daily_dates(name: str, values, field: str, where: Where) -> pd.DatetimeIndex:
    """Parse ``YYYY-MM-DD`` or ``YYYY-MM-DD 00:00:00`` dates to UTC midnight (ns)."""
    s, idx = parse_iso_strict(name, values, f"field {field!r}", "a date YYYY-MM-DD", where, field=field)
    if idx.tz is not None:
        idx = idx.tz_convert("UTC").tz_localize(None)
    notmid = idx != idx.normalize()
    if notmid.any():
        i = int(np.flatnonzero(notmid)[0])
        raise DataFormatError(name, f"field {field!r}: expected a daily date (midnight), got {show(s.iloc[i])}", row=where(i))
    return idx.tz_localize("UTC").astype(NS_UTC)


#: Where a file's numbers come from, and the rank that decides overlaps in the store (higher
#: wins; within one rank the later import wins). ``publisher``: the publisher's own report
#: (ERCOT's NP4-181-ER/NP4-188-CD/NP4-180-ER/..., blockchain.com's charts, the price CSV);
#: ``derived``: the tidy CSVs built from such reports (PROVENANCE.md marks them **derived**);
#: ``vendor``: a third party's export of the publisher's data.
ORIGIN_RANK: dict[str, int] = {"publisher": 1, "derived": 0, "vendor": 0}


def finish(series: str, df: pd.DataFrame, name: str, *, origin: str = "publisher", where: Where | None = None) -> pd.DataFrame:
    """Order columns as the schema says, drop empty values (a gap is no row), sort, tag the series.

    ``origin`` (a key of :data:`ORIGIN_RANK`) is kept in ``attrs['origin']`` for the store's
    overlap rule. ``where`` maps a position in ``df`` to its row in the file, so that a
    repeated (time, id) key is reported with the rows of its first pair.
    """
    if origin not in ORIGIN_RANK:
        raise ValueError(f"origin: expected one of {list(ORIGIN_RANK)}, got {origin!r}")
    cols = list(SCHEMAS[series])
    value = cols[-1]
    out = df[cols].assign(_pos=np.arange(len(df)))
    out = out[~np.isnan(out[value].to_numpy(dtype=float))]
    for c in cols:
        if c.endswith("_utc") or c == "date":
            out[c] = out[c].astype(NS_UTC)
        elif c in ("product", "settlement_point"):
            out[c] = out[c].astype(object).astype(str)
        else:
            out[c] = out[c].astype("float64")
    key = list(SERIES_KEYS[series])
    from gridminer.data import plausibility

    def raise_at(k, message):
        pos = int(out["_pos"].iloc[k])
        raise DataFormatError(name, message, row=None if where is None else label(where(pos)))

    plausibility.check(series, out, cols[0], key[1] if len(key) > 1 else None, value, raise_at)
    out = out.sort_values(key + ["_pos"], kind="stable").reset_index(drop=True)
    dup = out.duplicated(key, keep=False).to_numpy()
    if dup.any():
        i = int(np.flatnonzero(dup)[0])  # sorted by key then position: i and i + 1 are the first pair
        first, second = out.iloc[i], out.iloc[i + 1]
        rows = (None if where is None else
                [label(where(int(min(first["_pos"], second["_pos"])))), label(where(int(max(first["_pos"], second["_pos"]))))])
        raise DataFormatError(
            name, f"{int(dup.sum())} rows share a time stamp and id with another row, e.g. "
            f"{', '.join(f'{k}={first[k]}' for k in key)}"
            + (f" at {rows[0]} and {rows[1]}" if rows else "") + "; each interval must appear once",
            row=rows[1] if rows else None,
        )
    out = out.drop(columns="_pos")
    out.attrs["series"] = series
    out.attrs["source"] = name
    out.attrs["origin"] = origin
    return out
