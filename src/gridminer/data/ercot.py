"""Readers for ERCOT's public market reports (and the derived tidy files built from them).

Each ``read_*`` takes a path, bytes or a binary file object (zip members are read through
:func:`gridminer.data.import_paths`, which opens ERCOT's zips) and returns a tidy long table in
the schema of its series (see :data:`gridminer.data._common.SCHEMAS`), with tz-aware UTC
interval bounds computed by :func:`gridminer.data.timestamps.ercot_interval_utc`. Empty cells
(ECRS before its 2023-06-10 launch, HB_PAN before 2019-04-06, vendor gaps) are gaps: they give
no row, they are never filled.

Formats (details and examples in ``docs/data_formats.md``):

=================================  =====================================================
reader                             formats
=================================  =====================================================
:func:`read_dam_as_prices`         NP4-181-ER yearly wide CSV/XLSX (``"REGUP "`` with its
                                   trailing space), NP4-188-CD daily long CSV
:func:`read_dam_spp`               NP4-180-ER yearly XLSX (one sheet per month), the same
                                   columns as CSV, vendor hourly day-ahead CSV
:func:`read_rtm_spp`               NP6-785-ER RTM workbook/CSV, vendor 15-min real-time CSV
:func:`read_as_plan`               NP4-33-CD DAM AS Plan (long CSV)
:func:`read_as_procured`           DAM AS procured quantities (long CSV, documented form)
:func:`read_regulation_deployed`   gridminer's documented hourly deployment CSV
:func:`read_tidy_hourly`           the derived tidy/wide CSVs of shared/data
=================================  =====================================================
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd

from gridminer.data._common import (
    AS_PRODUCTS,
    DataFormatError,
    csv_lines,
    finish,
    open_source,
    parse_utc_iso,
    read_csv_text,
    require_columns,
    show,
    sniff_header,
    to_float,
)
from gridminer.data.timestamps import MARKET_TZ, ercot_interval_utc, local_start_to_ercot
from gridminer.data.xlsx import _each_sheet, _sheet_where, _stack_sheets, read_xlsx_sheets

__all__ = [
    "read_as_plan",
    "read_as_procured",
    "read_dam_as_prices",
    "read_dam_spp",
    "read_regulation_deployed",
    "read_rtm_spp",
    "read_tidy_hourly",
    "read_xlsx_sheets",
]

WIDE_TIME = ("Delivery Date", "Hour Ending", "Repeated Hour Flag")
LONG_TIME = ("DeliveryDate", "HourEnding")
TIDY_TIME = ("interval_start_utc", "interval_start_local", "delivery_date", "hour_ending", "repeated_hour_flag")
#: optional time columns of a tidy file (checked against interval_start_utc, never read as values)
TIDY_END = ("interval_end_utc", "interval_end_local")
TIDY_MINUTES = (5, 15, 30, 60)
SPP_LONG = ("Delivery Date", "Hour Ending", "Repeated Hour Flag", "Settlement Point", "Settlement Point Price")
RTM_LONG = ("Delivery Date", "Delivery Hour", "Delivery Interval", "Repeated Hour Flag",
            "Settlement Point Name", "Settlement Point Price")
MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")
DEPLOYED_COLS = ("regup_deployed_mw", "regdn_deployed_mw")
PROCURED_QTY = ("ProcuredQuantity", "Procured Quantity", "Total Procured", "TotalProcured")

XLSX_MAGIC = b"PK\x03\x04"


# ----------------------------------------------------------------------------- parsers
def _intervals_by_group(name: str, group, dates, hours, flags, where, *, intervals=None, minutes: int = 60):
    """UTC interval bounds for long tables (one row per product/point and interval).

    Time stamps are computed once per distinct (date, hour[, interval], flag) through
    :func:`ercot_interval_utc` and mapped back; a (group, interval) seen twice is re-run through
    that function for the group alone so that the error message is the canonical one.
    """
    n = len(dates)
    cols = {"d": pd.Series(np.asarray(dates, dtype=object)).astype(str).str.strip(),
            "h": pd.Series(np.asarray(hours, dtype=object)).astype(str).str.strip(),
            "f": (pd.Series(np.asarray(flags, dtype=object)).fillna("").astype(str).str.strip().str.upper()
                  if flags is not None else pd.Series([""] * n, dtype=object))}
    if intervals is not None:
        cols["k"] = pd.Series(np.asarray(intervals, dtype=object)).astype(str).str.strip()
    key = pd.DataFrame(cols)
    full = key.assign(g=np.asarray(group))
    dup = full.duplicated(keep="first").to_numpy()
    if dup.any():
        g = full["g"].iloc[int(np.flatnonzero(dup)[0])]
        pos = np.flatnonzero(full["g"].to_numpy() == g)
        ercot_interval_utc(
            key["d"].to_numpy()[pos], key["h"].to_numpy()[pos], None if flags is None else key["f"].to_numpy()[pos],
            interval_number=None if intervals is None else key["k"].to_numpy()[pos], interval_minutes=minutes,
            source=f"{name} ({g})", where=lambda i: where(pos[i]),
        )
        raise DataFormatError(name, f"{g}: an interval appears twice", row=where(int(np.flatnonzero(dup)[0])))
    codes, uniq = pd.factorize(pd.MultiIndex.from_frame(key))
    first = np.zeros(len(uniq), dtype=np.int64)
    first[codes[::-1]] = np.arange(n)[::-1]  # first occurrence of each distinct stamp
    u = key.iloc[first]
    s, e = ercot_interval_utc(
        u["d"].to_numpy(), u["h"].to_numpy(), None if flags is None else u["f"].to_numpy(),
        interval_number=None if intervals is None else u["k"].to_numpy(), interval_minutes=minutes,
        source=name, where=lambda i: where(first[i]),
    )
    return s[codes], e[codes]


def _parse_wide_as(name: str, df: pd.DataFrame, where) -> pd.DataFrame:
    require_columns(name, df.columns, WIDE_TIME, "NP4-181-ER DAM clearing prices for capacity")
    products = [c for c in df.columns if c not in WIDE_TIME]
    unknown = [c for c in products if c.upper() not in AS_PRODUCTS]
    if unknown or not products:
        raise DataFormatError(
            name, f"unexpected column(s) {unknown or '(no product columns)'}; expected products among {list(AS_PRODUCTS)}",
            row="line 1 (header)" if where(0) == 2 else "header",
        )
    start, end = ercot_interval_utc(df["Delivery Date"], df["Hour Ending"], df["Repeated Hour Flag"], source=name, where=where)
    parts = []
    for p in products:
        v = to_float(name, df[p].to_numpy(), p, where)
        parts.append(pd.DataFrame({"interval_start_utc": start, "interval_end_utc": end, "product": p.upper(), "price_usd_per_mw": v}))
    return pd.concat(parts, ignore_index=True)


def _parse_long(name: str, df: pd.DataFrame, where, value_col: str, out_col: str, what: str,
                allowed=AS_PRODUCTS, nonnegative=False) -> pd.DataFrame:
    require_columns(name, df.columns, LONG_TIME + ("AncillaryType", value_col), what)
    prod = df["AncillaryType"].astype(str).str.strip().str.upper()
    bad = ~prod.isin(allowed)
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise DataFormatError(name, f"AncillaryType: unknown product {show(df['AncillaryType'].iloc[i])}; expected one of {list(allowed)}", row=where(i))
    flag = df["DSTFlag"].to_numpy() if "DSTFlag" in df.columns else None
    start, end = _intervals_by_group(name, prod.to_numpy(), df["DeliveryDate"].to_numpy(), df["HourEnding"].to_numpy(), flag, where)
    v = to_float(name, df[value_col].to_numpy(), value_col, where)
    if nonnegative and (v < 0).any():
        i = int(np.flatnonzero(v < 0)[0])
        raise DataFormatError(name, f"field {value_col!r}: expected a non-negative quantity [MW], got {v[i]}", row=where(i))
    return pd.DataFrame({"interval_start_utc": start, "interval_end_utc": end, "product": prod.to_numpy(), out_col: v})


def _parse_spp_long(name: str, df: pd.DataFrame, where) -> pd.DataFrame:
    require_columns(name, df.columns, SPP_LONG, "NP4-180-ER DAM settlement point prices")
    point = df["Settlement Point"].astype(str).str.strip()
    start, end = _intervals_by_group(name, point.to_numpy(), df["Delivery Date"].to_numpy(), df["Hour Ending"].to_numpy(),
                                     df["Repeated Hour Flag"].to_numpy(), where)
    v = to_float(name, df["Settlement Point Price"].to_numpy(), "Settlement Point Price", where)
    return pd.DataFrame({"interval_start_utc": start, "interval_end_utc": end,
                         "settlement_point": point.to_numpy(), "price_usd_per_mwh": v})


def _parse_rtm_long(name: str, df: pd.DataFrame, where) -> pd.DataFrame:
    require_columns(name, df.columns, RTM_LONG, "NP6-785-ER RTM settlement point prices")
    point = df["Settlement Point Name"].astype(str).str.strip()
    start, end = _intervals_by_group(name, point.to_numpy(), df["Delivery Date"].to_numpy(), df["Delivery Hour"].to_numpy(),
                                     df["Repeated Hour Flag"].to_numpy(), where, intervals=df["Delivery Interval"].to_numpy(), minutes=15)
    v = to_float(name, df["Settlement Point Price"].to_numpy(), "Settlement Point Price", where)
    return pd.DataFrame({"interval_start_utc": start, "interval_end_utc": end,
                         "settlement_point": point.to_numpy(), "price_usd_per_mwh": v})


def _parse_vendor(name: str, df: pd.DataFrame, value_col: str, minutes: int) -> pd.DataFrame:
    where = csv_lines()
    require_columns(name, df.columns, ("Date and Time", "Geo", value_col), "vendor settlement-point price export")
    point = df["Geo"].astype(str).str.strip()
    dates, he, k = local_start_to_ercot(df["Date and Time"], interval_minutes=minutes, source=name, where=where)
    st, _ = _intervals_by_group(name, point.to_numpy(), dates, he, None, where,
                                intervals=k if minutes < 60 else None, minutes=minutes)
    v = to_float(name, df[value_col].to_numpy(), value_col, where)
    return pd.DataFrame({"interval_start_utc": st, "interval_end_utc": st + pd.Timedelta(minutes=minutes),
                         "settlement_point": point.to_numpy(), "price_usd_per_mwh": v})


# ----------------------------------------------------------------------------- public readers
def read_dam_as_prices(src, name: str | None = None) -> pd.DataFrame:
    """Read ERCOT DAM ancillary-service clearing prices (MCPC) [$/MW per hour].

    Accepts the NP4-181-ER yearly wide report (CSV or XLSX: ``Delivery Date, Hour Ending,
    Repeated Hour Flag, REGDN, REGUP , RRS, NSPIN[, ECRS]``; header names are stripped, so
    ERCOT's ``"REGUP "`` is ``REGUP``) and the NP4-188-CD daily long report (``DeliveryDate,
    HourEnding, AncillaryType, MCPC, DSTFlag``), and the derived tidy CSV (via
    :func:`read_tidy_hourly`).

    Parameters
    ----------
    src : path, bytes or binary file
    name : str, optional
        Name used in error messages (default: the path).

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc`` (``datetime64[ns, UTC]``), ``product``
        (REGUP, REGDN, RRS, NSPIN, ECRS), ``price_usd_per_mw`` [$/MW]. Empty cells give no row.
    """
    name, data = open_source(src, name)
    if data[:4] == XLSX_MAGIC:
        sheets = _each_sheet(name, read_xlsx_sheets(data, name), WIDE_TIME, "NP4-181-ER")
        parts = [_parse_wide_as(name, d, _sheet_where(s)) for s, d in sheets]
        # locator for finish(): position in the stacked parts -> sheet and row (an hour repeated across sheets)
        bounds = np.cumsum([0] + [len(p) for p in parts])

        def where(i):
            k = int(np.searchsorted(bounds, int(i), side="right") - 1)
            return _sheet_where(sheets[k][0])((int(i) - bounds[k]) % len(sheets[k][1]))

        return finish("ercot_as_prices", pd.concat(parts, ignore_index=True), name, where=where)
    if "interval_start_utc" in (sniff_header(data, 1) or [[]])[0]:
        return read_tidy_hourly(data, name, series="ercot_as_prices")
    df = read_csv_text(name, data)
    if "AncillaryType" in df.columns:
        out = _parse_long(name, df, csv_lines(), "MCPC", "price_usd_per_mw", "NP4-188-CD DAM clearing prices for capacity")
        return finish("ercot_as_prices", out, name, where=csv_lines())
    out = _parse_wide_as(name, df, csv_lines())
    n = len(df)  # one block of n file rows per product column
    return finish("ercot_as_prices", out, name, where=lambda i: csv_lines()(int(i) % n))


def read_dam_spp(src, name: str | None = None) -> pd.DataFrame:
    """Read ERCOT DAM hub and load-zone settlement point prices [$/MWh].

    Accepts the NP4-180-ER yearly workbook (one sheet per month, ``Jan``..``Dec``, columns
    ``Delivery Date, Hour Ending, Repeated Hour Flag, Settlement Point, Settlement Point
    Price``), the same columns as CSV, and the vendor hourly export (``Date and Time, Geo,
    Day-Ahead Price in US Dollars``; local hour-beginning time stamps), and the derived wide
    hourly CSV of shared/data (via :func:`read_tidy_hourly`).

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc``, ``settlement_point``,
        ``price_usd_per_mwh`` [$/MWh].

    Raises
    ------
    DataFormatError
        Also for a workbook sheet not named as a month or without the report's header.
    """
    return _read_spp(src, name, "ercot_dam_spp", "NP4-180-ER", SPP_LONG, _parse_spp_long,
                     ("Day-Ahead Price", "Day-Ahead Price in US Dollars"), 60,
                     expected_names=MONTHS)


def read_rtm_spp(src, name: str | None = None) -> pd.DataFrame:
    """Read ERCOT real-time (15-min) settlement point prices [$/MWh].

    Accepts ERCOT's NP6-785-ER report (XLSX or CSV: ``Delivery Date, Delivery Hour, Delivery
    Interval, Repeated Hour Flag, Settlement Point Name, Settlement Point Type, Settlement
    Point Price``) and the vendor export ``Date and Time, Geo, Real-Time Pricee in US
    Dollars`` (sic; local 15-min interval starts, which cannot mark the repeated fall-back
    hour - such a file spanning a fall-back night raises).
    """
    return _read_spp(src, name, "ercot_rtm_spp", "NP6-785-ER", RTM_LONG, _parse_rtm_long,
                     ("Real-Time Price", "Real-Time Pricee in US Dollars"), 15)


def _read_spp(src, name, series, report, columns, parse_long, vendor_col, vendor_minutes, expected_names=None):
    """One reader of the settlement point price formats: ERCOT's ``report`` as a workbook
    (sheets with ``columns``) or CSV (parsed by ``parse_long``), the vendor export (the price
    column is the first starting ``vendor_col[0]``, else ``vendor_col[1]`` is required; local
    interval starts of ``vendor_minutes``) and the tidy hourly CSV; returns the ``series`` frame."""
    name, data = open_source(src, name)
    if data[:4] == XLSX_MAGIC:
        sheets = _each_sheet(name, read_xlsx_sheets(data, name), columns, report, expected_names=expected_names)
        return finish(series, parse_long(name, *_stack_sheets(sheets, columns)), name)
    if "interval_start_utc" in (sniff_header(data, 1) or [[]])[0]:
        return read_tidy_hourly(data, name, series=series)
    df = read_csv_text(name, data)
    if "Geo" in df.columns:
        col = next((c for c in df.columns if c.startswith(vendor_col[0])), vendor_col[1])
        return finish(series, _parse_vendor(name, df, col, vendor_minutes), name, origin="vendor")
    return finish(series, parse_long(name, df, csv_lines()), name)


def read_as_plan(src, name: str | None = None) -> pd.DataFrame:
    """Read ERCOT's DAM Ancillary Service Plan NP4-33-CD (hourly requirement per product) [MW].

    Columns ``DeliveryDate, HourEnding, AncillaryType, Quantity[, DSTFlag]``.

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc``, ``product``, ``quantity_mw`` [MW].
    """
    name, data = open_source(src, name)
    df = read_csv_text(name, data)
    out = _parse_long(name, df, csv_lines(), "Quantity", "quantity_mw", "NP4-33-CD DAM AS Plan", nonnegative=True)
    return finish("ercot_as_plan", out, name)


def read_as_procured(src, name: str | None = None) -> pd.DataFrame:
    """Read DAM ancillary-service procured quantities [MW] (documented long CSV).

    Columns ``DeliveryDate, HourEnding, AncillaryType, ProcuredQuantity[, DSTFlag]`` (see
    ``docs/data_formats.md``; the public record we hold has no ERCOT sample of this report, so
    the form mirrors NP4-33-CD with the quantity column renamed).
    """
    name, data = open_source(src, name)
    df = read_csv_text(name, data)
    col = next((c for c in PROCURED_QTY if c in df.columns), PROCURED_QTY[0])
    out = _parse_long(name, df, csv_lines(), col, "quantity_mw", "DAM AS procured quantities", nonnegative=True)
    return finish("ercot_as_procured", out, name)


def read_regulation_deployed(src, name: str | None = None) -> pd.DataFrame:
    """Read hourly regulation deployments [MW] in gridminer's documented CSV format.

    ERCOT publishes no regulation deployment series, so QSEs that have their own bring it in
    this form (``docs/data_formats.md``)::

        delivery_date,hour_ending,repeated_hour_flag,regup_deployed_mw,regdn_deployed_mw
        2022-11-06,2,N,31.5,12.0
        2022-11-06,2,Y,28.0,10.25

    ``delivery_date`` is ``YYYY-MM-DD`` or ``MM/DD/YYYY``, ``hour_ending`` 1..24 or
    ``HH:00`` (Central Prevailing Time), ``repeated_hour_flag`` Y on the second fall-back hour
    (optional column when the file spans no fall-back night). Instead of these three columns a
    file may give ``interval_start_utc`` (ISO 8601). Values are the hourly-average deployed
    MW, non-negative magnitudes (Reg-Down deployment is reported as a positive number); either
    product column may be absent or empty.

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc``, ``product`` (REGUP, REGDN),
        ``deployed_mw`` [MW, >= 0].
    """
    name, data = open_source(src, name)
    df = read_csv_text(name, data)
    df.columns = [c.lower() for c in df.columns]
    where = csv_lines()
    cols = [c for c in DEPLOYED_COLS if c in df.columns]
    if not cols:
        raise DataFormatError(name, f"header lacks {list(DEPLOYED_COLS)} (at least one is required); found {list(df.columns)}", row="line 1 (header)")
    if "interval_start_utc" in df.columns:
        start = parse_utc_iso(name, df["interval_start_utc"], "interval_start_utc", where)
        end = start + pd.Timedelta(hours=1)
    else:
        require_columns(name, df.columns, ("delivery_date", "hour_ending"), "regulation deployment CSV")
        start, end = ercot_interval_utc(df["delivery_date"], df["hour_ending"], df.get("repeated_hour_flag"), source=name, where=where)
    parts = []
    for c in cols:
        v = to_float(name, df[c].to_numpy(), c, where)
        if (v < 0).any():
            i = int(np.flatnonzero(v < 0)[0])
            raise DataFormatError(name, f"field {c!r}: deployed MW must be a non-negative magnitude, got {v[i]}", row=where(i))
        parts.append(pd.DataFrame({"interval_start_utc": start, "interval_end_utc": end, "product": c.split("_")[0].upper(), "deployed_mw": v}))
    return finish("ercot_regulation_deployed", pd.concat(parts, ignore_index=True), name)


def _check_local(name: str, values, utc: pd.DatetimeIndex, field: str, where) -> None:
    """A Central-time wall-clock column must be the UTC stamps in America/Chicago (naive or with offset)."""
    s = pd.Series(np.asarray(values, dtype=object)).astype(str).str.strip()
    t = pd.to_datetime(s, errors="coerce", format="ISO8601", utc=False)
    if not isinstance(t.dtype, pd.DatetimeTZDtype) and t.dtype == object:  # mixed offsets (CDT/CST)
        t = pd.to_datetime(s, errors="coerce", format="ISO8601", utc=True)
    idx = pd.DatetimeIndex(t)
    if idx.tz is not None:
        idx = idx.tz_convert(MARKET_TZ).tz_localize(None)
    want = pd.DatetimeIndex(utc).tz_convert(MARKET_TZ).tz_localize(None)
    bad = np.asarray(idx.isna() | (idx != want))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise DataFormatError(name, f"{field} {s.iloc[i]!r} is not interval_start_utc in Central time "
                              f"(expected {want[i]:%Y-%m-%d %H:%M})", row=where(i))


def read_tidy_hourly(src, name: str | None = None, series: str | None = None) -> pd.DataFrame:
    """Read the **derived** tidy/wide CSVs of shared/data (one column per product or point).

    Columns ``interval_start_utc`` (ISO, Z), ``interval_start_local`` and, for hourly files,
    ``delivery_date, hour_ending, repeated_hour_flag``; then one value column per AS product
    (-> ``ercot_as_prices``) or per settlement point (-> ``ercot_dam_spp`` when hourly,
    ``ercot_rtm_spp`` when sub-hourly, unless ``series`` says otherwise). Where the ERCOT
    columns are present the UTC stamp is checked against them through
    :func:`~gridminer.data.timestamps.ercot_interval_utc`; a disagreement raises. The
    interval length is the smallest spacing of ``interval_start_utc`` (5, 15, 30 or 60 min).
    ``interval_start_local`` (wall clock in America/Chicago, naive or with offset) and the
    optional ``interval_end_utc`` / ``interval_end_local`` are checked against the UTC start
    and are never read as value columns.

    Returns
    -------
    pandas.DataFrame
        The tidy long table of the series (``attrs['series']`` names it).
    """
    name, data = open_source(src, name)
    df = read_csv_text(name, data)
    where = csv_lines()
    require_columns(name, df.columns, ("interval_start_utc",), "tidy hourly CSV")
    start = parse_utc_iso(name, df["interval_start_utc"], "interval_start_utc", where)
    if all(c in df.columns for c in TIDY_TIME[2:]):
        chk, _ = ercot_interval_utc(df["delivery_date"], df["hour_ending"], df["repeated_hour_flag"], source=name, where=where)
        off = np.asarray(chk != start)
        if off.any():
            i = int(np.flatnonzero(off)[0])
            raise DataFormatError(
                name, f"interval_start_utc {df['interval_start_utc'].iloc[i]} disagrees with delivery_date/hour_ending/"
                f"repeated_hour_flag ({df['delivery_date'].iloc[i]} HE{df['hour_ending'].iloc[i]} {df['repeated_hour_flag'].iloc[i]} -> {chk[i]})",
                row=where(i),
            )
    if "interval_start_local" in df.columns:
        _check_local(name, df["interval_start_local"], start, "interval_start_local", where)
    uniq = np.unique(start.asi8)
    step_ns = int(np.min(np.diff(uniq))) if len(uniq) > 1 else 3_600_000_000_000
    minutes = step_ns / 60_000_000_000
    if minutes not in TIDY_MINUTES:
        raise DataFormatError(name, f"interval_start_utc: smallest spacing is {minutes:g} min; expected one of "
                              f"{', '.join(map(str, TIDY_MINUTES))} min")
    step = pd.Timedelta(minutes=int(minutes))
    if "interval_end_utc" in df.columns:
        end_given = parse_utc_iso(name, df["interval_end_utc"], "interval_end_utc", where)
        off = np.asarray(end_given != start + step)
        if off.any():
            i = int(np.flatnonzero(off)[0])
            raise DataFormatError(name, f"interval_end_utc {df['interval_end_utc'].iloc[i]} is not interval_start_utc + "
                                  f"{int(minutes)} min (the file's interval length)", row=where(i))
    if "interval_end_local" in df.columns:
        _check_local(name, df["interval_end_local"], start + step, "interval_end_local", where)
    values = [c for c in df.columns if c not in TIDY_TIME + TIDY_END]
    if not values:
        raise DataFormatError(name, "no value columns besides the time stamps", row="line 1 (header)")
    is_as = all(c.upper() in AS_PRODUCTS for c in values)
    points, market = ({c: c for c in values}, None) if is_as else _spp_columns(name, values)
    inferred = "ercot_as_prices" if is_as else (market or ("ercot_dam_spp" if minutes == 60 else "ercot_rtm_spp"))
    if series is None:
        series = inferred
    elif market is not None and series != market:
        raise DataFormatError(name, f"columns are marked {'real-time' if market == 'ercot_rtm_spp' else 'day-ahead'} "
                              f"({', '.join(values)}) but the file was read as {series}", row="line 1 (header)")
    end = start + step
    idcol, vcol = ("product", "price_usd_per_mw") if series == "ercot_as_prices" else ("settlement_point", "price_usd_per_mwh")
    if series == "ercot_as_prices" and not is_as:
        bad = [c for c in values if c.upper() not in AS_PRODUCTS]
        raise DataFormatError(name, f"unexpected column(s) {bad}; expected products among {list(AS_PRODUCTS)}", row="line 1 (header)")
    parts = [
        pd.DataFrame({"interval_start_utc": start, "interval_end_utc": end, idcol: c.upper() if is_as else points[c],
                      vcol: to_float(name, df[c].to_numpy(), c, where)})
        for c in values
    ]
    n = len(df)  # parts stack one block of n file rows per value column
    return finish(series, pd.concat(parts, ignore_index=True), name, origin="derived", where=lambda i: where(int(i) % n))


#: Market markers of a tidy settlement-point column name (``HB_HUBAVG_RT_usd_per_mwh``).
_MARKET_SUFFIX = {"RT": "ercot_rtm_spp", "RTM": "ercot_rtm_spp", "DA": "ercot_dam_spp", "DAM": "ercot_dam_spp"}
_UNIT_SUFFIX = "_usd_per_mwh"


def _spp_columns(name: str, values: list[str]) -> tuple[dict[str, str], str | None]:
    """Settlement point and market of each tidy price column.

    A column is ``<point>[_<market>][_usd_per_mwh]`` with market ``RT``/``RTM`` (real time) or
    ``DA``/``DAM`` (day ahead), case-insensitive: ``HB_HUBAVG_RT_usd_per_mwh`` is the real-time
    price of ``HB_HUBAVG``. Without a marker the market follows from the interval length
    (hourly: day ahead, sub-hourly: real time; see docs/data_formats.md). A file mixing
    markets, or marking some columns and not others, is refused.
    """
    points, markets = {}, set()
    for c in values:
        base = c[: -len(_UNIT_SUFFIX)] if c.lower().endswith(_UNIT_SUFFIX) else c
        head, _, tail = base.rpartition("_")
        market = _MARKET_SUFFIX.get(tail.upper()) if head else None
        markets.add(market)
        points[c] = head if market else base
    if len(markets) > 1:
        raise DataFormatError(name, f"price columns {values} mix real-time, day-ahead and unmarked columns; "
                              "one file holds one market", row="line 1 (header)")
    if len(set(points.values())) < len(points):
        raise DataFormatError(name, f"price columns {values} name the same settlement point twice", row="line 1 (header)")
    return points, markets.pop()


# ----------------------------------------------------------------------------- detection
def _detect_csv(rows: list[list[str]]) -> str | None:
    """Which ERCOT reader fits a CSV whose first rows are ``rows`` (``None``: not ERCOT)."""
    if not rows:
        return None
    h = set(rows[0])
    if "interval_start_utc" in h:
        if h & set(DEPLOYED_COLS) or {c.lower() for c in h} & set(DEPLOYED_COLS):
            return "regulation_deployed"
        return "tidy"
    if {c.lower() for c in h} & set(DEPLOYED_COLS):
        return "regulation_deployed"
    if "AncillaryType" in h and h & set(LONG_TIME):
        if "MCPC" in h:
            return "as_prices"
        if "Quantity" in h:
            return "as_plan"
        if h & set(PROCURED_QTY):
            return "as_procured"
        return None
    if {"Date and Time", "Geo"} <= h:
        if any(c.startswith("Real-Time Price") for c in h):
            return "rtm_spp"
        if any(c.startswith("Day-Ahead Price") for c in h):
            return "dam_spp"
        return None
    # report families are recognised by their distinctive columns, so that a file with one
    # column missing gets the reader's "missing column" error rather than "unknown format"
    if "Settlement Point Name" in h or "Delivery Interval" in h:
        return "rtm_spp"
    if "Settlement Point" in h or "Settlement Point Price" in h:
        return "dam_spp"
    if ({"Delivery Date", "Hour Ending"} & h) and any(c.upper() in AS_PRODUCTS for c in h):
        return "as_prices"
    return None


def _detect_xlsx(name: str, data: bytes) -> str | None:
    """Which ERCOT reader fits a workbook, judged from its first sheet's header."""
    try:
        from python_calamine import CalamineWorkbook

        wb = CalamineWorkbook.from_filelike(io.BytesIO(data))
        first = wb.get_sheet_by_index(0).to_python(nrows=1) if wb.sheet_names else []
        header = {str(c).strip() for c in (first[0] if first else [])}
    except ImportError:  # pragma: no cover
        sheets = read_xlsx_sheets(data, name)
        header = set(next(iter(sheets.values())).columns) if sheets else set()
    except Exception as exc:
        raise DataFormatError(name, f"not a readable XLSX workbook ({type(exc).__name__}: {exc})") from exc
    return _detect_csv([sorted(header)]) if header else None


READERS = {
    "as_prices": read_dam_as_prices,
    "dam_spp": read_dam_spp,
    "rtm_spp": read_rtm_spp,
    "as_plan": read_as_plan,
    "as_procured": read_as_procured,
    "regulation_deployed": read_regulation_deployed,
    "tidy": read_tidy_hourly,
}


def detect(name: str, data: bytes) -> str | None:
    """Name of the ERCOT reader for these bytes (by content), or ``None``."""
    if data[:4] == XLSX_MAGIC:
        return _detect_xlsx(name, data)
    return _detect_csv(sniff_header(data, 1))

