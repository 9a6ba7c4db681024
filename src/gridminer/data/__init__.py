"""Market data: ERCOT and Bitcoin series from their native formats into a local store.

Python API (the CLI ``gridminer data ...`` mirrors it):

- :func:`import_paths` - files, folders or zips into the store (formats recognised by content);
- :func:`load` - one series as a tidy DataFrame, ``[start, end)``, sorted;
- :func:`status` - per series first/last interval, rows, missing intervals, sources;
- :func:`fetch` - download from the publishers and import (needs the ``fetch`` extra);
- derived series: :func:`btc_price_hourly`, :func:`btc_difficulty_daily`,
  :func:`btc_difficulty_hourly`, :func:`block_subsidy_hourly`.

Series and columns (all time stamps tz-aware UTC, ``datetime64[ns, UTC]``):

==========================  ================================================================
series                      columns
==========================  ================================================================
ercot_as_prices             interval_start_utc, interval_end_utc, product, price_usd_per_mw
ercot_as_plan               interval_start_utc, interval_end_utc, product, quantity_mw
ercot_as_procured           interval_start_utc, interval_end_utc, product, quantity_mw
ercot_regulation_deployed   interval_start_utc, interval_end_utc, product, deployed_mw
ercot_dam_spp               interval_start_utc, interval_end_utc, settlement_point, price_usd_per_mwh
ercot_rtm_spp               interval_start_utc, interval_end_utc, settlement_point, price_usd_per_mwh
btc_price                   date, price_usd
btc_difficulty              date, difficulty
btc_hashrate                date, hashrate_th_per_s
btc_miners_revenue          date, revenue_usd
==========================  ================================================================

Readers of single files are in :mod:`gridminer.data.ercot` and :mod:`gridminer.data.bitcoin`;
the ERCOT hour-ending / DST convention is handled once, in :mod:`gridminer.data.timestamps`.
"""

from __future__ import annotations

import datetime as _dt

import numpy as np
import pandas as pd

from gridminer.data._common import ORIGIN_RANK, SCHEMAS, DataFormatError
from gridminer.data.store import ImportReport, Store, store_path

__all__ = [
    "SERIES",
    "DataFormatError",
    "ImportReport",
    "block_subsidy_hourly",
    "btc_difficulty_daily",
    "btc_difficulty_hourly",
    "btc_price_hourly",
    "fetch",
    "import_paths",
    "load",
    "status",
    "store_path",
]

#: Names of the stored series.
SERIES: tuple[str, ...] = tuple(SCHEMAS)

_HOW_TO_IMPORT = {
    "ercot_as_prices": "ERCOT NP4-181-ER (DAMASMCPC_<year>.csv/.zip) or NP4-188-CD files",
    "ercot_as_plan": "ERCOT NP4-33-CD DAM AS Plan files",
    "ercot_as_procured": "DAM AS procured quantities (docs/data_formats.md)",
    "ercot_regulation_deployed": "your hourly Reg-Up/Reg-Down deployment CSV (docs/data_formats.md; ERCOT publishes none)",
    "ercot_dam_spp": "ERCOT NP4-180-ER DAMLZHBSPP_<year>.xlsx files",
    "ercot_rtm_spp": "ERCOT NP6-785-ER RTM settlement point price files",
    "btc_price": "a BTC-USD daily price CSV (yfinance or date,close)",
    "btc_difficulty": "a blockchain.com difficulty chart CSV",
    "btc_hashrate": "a blockchain.com hash-rate chart CSV",
    "btc_miners_revenue": "a blockchain.com miners-revenue chart CSV",
}


def _check_series(series: str) -> str:
    if series not in SCHEMAS:
        raise ValueError(f"series: unknown {series!r}; expected one of {', '.join(SERIES)}")
    return series


def _ts(name: str, value) -> pd.Timestamp | None:
    """str/datetime/Timestamp -> tz-aware UTC Timestamp (naive = UTC)."""
    if value is None:
        return None
    try:
        t = pd.Timestamp(value)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{name}: expected a date/time such as '2022-01-01', got {value!r}") from exc
    if t is pd.NaT:
        raise ValueError(f"{name}: got NaT")
    return t.tz_localize("UTC") if t.tzinfo is None else t.tz_convert("UTC")


# ------------------------------------------------------------------------------------ import
def import_paths(paths, store=None, progress: bool = False, console=None) -> ImportReport:
    """Import files, folders and zips into the store.

    Parameters
    ----------
    paths : path or sequence of paths
        Files (any name: the format is recognised from the content), folders (searched
        recursively; files that are no market-data format, e.g. READMEs, are skipped and
        listed) and zips (also nested; members are read in memory, never extracted).
    store : path, optional
        Store folder (default: ``$GRIDMINER_STORE`` or the user cache dir).
    progress : bool
        Show a rich progress bar (on stderr).

    Returns
    -------
    ImportReport
        Per file imported: series, rows, span; files unchanged (same sha256 already stored) and
        skipped; per series: rows added, rows replaced by a later file (overlap) and how many
        of those changed value.

    Raises
    ------
    DataFormatError
        For the first bad file (naming file and row). Nothing is written then: the store is
        exactly as before.
    FileNotFoundError
        For a path that does not exist.

    Notes
    -----
    Overlapping intervals: the publisher's own report (ERCOT's DAMASMCPC_<year>.csv,
    NP4-188-CD, NP4-180-ER workbooks, blockchain.com charts) outranks derived and vendor
    copies of the same hours (the tidy CSVs of shared/data, vendor exports), in any import
    order. Within one rank later files win (later ERCOT corrections win): across imports the
    later import, within one import the later path in argument order (folders sorted by
    path). ``report.overlap_rule`` states this; each file's ``origin`` is in the report and
    in :func:`status`. The store is locked for the whole write, so concurrent imports run
    one after the other.
    """
    from gridminer.data.sources import iter_units, read_unit

    if isinstance(paths, (str, bytes)) or hasattr(paths, "__fspath__"):
        paths = [paths]
    s = Store(store)
    report = ImportReport(store=str(s.root))
    units = list(iter_units(paths))
    bar = _progress(progress, console)
    with bar as pb:
        task = pb.add_task("importing", total=len(units)) if pb else None

        def before(u):
            if pb:
                pb.update(task, description=f"reading {u.name.rsplit('/', 1)[-1][:40]}")

        def after(u):
            if pb:
                pb.advance(task)

        _import_units(units, s, report, read=read_unit, before=before, after=after,
                      storing=lambda: pb.update(task, description="writing store") if pb else None)
    return report


def _import_units(units, s: Store, report: ImportReport, *, read, before=None, after=None, storing=None) -> None:
    """Parse the new units and store them in one snapshot (shared by :func:`import_paths` and fetch).

    A unit whose sha256 is already in the store, or already met earlier in ``units`` (the
    same file twice in one call), is reported as unchanged and not read again. ``read(unit)``
    returns a DataFrame or ``None`` (skipped: not a market-data format). ``before``/``after``
    are called around each unit and ``storing`` once before the write (progress bars).
    """
    known = {imp["sha256"] for imp in s.manifest()["imports"]}
    parsed = []  # (unit, df) in import order
    seen = set()
    for u in units:
        if before:
            before(u)
        if u.sha256 in known or u.sha256 in seen:
            report.unchanged.append(u.name)
        else:
            df = read(u)
            if df is None:
                # found in a folder: an empty file is listed as such, anything else as skipped
                (report.empty if not u.data.strip() else report.skipped).append(u.name)
            else:
                parsed.append((u, df))
                seen.add(u.sha256)
        if after:
            after(u)
    if storing:
        storing()
    _store_parsed(s, parsed, report)


def _store_parsed(s: Store, parsed: list, report: ImportReport) -> None:
    """Merge parsed ``(unit, DataFrame)`` pairs into the store under its lock (one snapshot)."""
    from gridminer.data import store as st

    if not parsed:
        return
    with s.lock():
        manifest = s.manifest()
        have = {imp["sha256"] for imp in manifest["imports"]}
        todo = []
        for u, df in parsed:
            if u.sha256 in have:  # imported meanwhile by a concurrent process
                report.unchanged.append(u.name)
            else:
                todo.append((u, df))
        if not todo:
            return
        next_id = int(manifest.get("next_id", 1))
        now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        batch = int(manifest.get("batches", 0)) + 1
        by_series: dict[str, list] = {}
        records = list(manifest["imports"])
        for u, df in todo:
            series = df.attrs["series"]
            tcol = SCHEMAS[series][0]
            origin = df.attrs.get("origin", "publisher")
            rec = {
                "id": next_id, "source": u.name, "sha256": u.sha256, "bytes": len(u.data), "imported_at": now,
                "batch": batch, "series": series, "rows": len(df), "origin": origin, "rank": ORIGIN_RANK[origin],
                "first": st._iso(df[tcol].min()) if len(df) else None, "last": st._iso(df[tcol].max()) if len(df) else None,
            }
            records.append(rec)
            report.imported.append({k: rec[k] for k in ("source", "series", "rows", "first", "last", "sha256", "origin")})
            by_series.setdefault(series, []).append((next_id, df))
            next_id += 1
        # stores written before ranks existed have no "rank": their files count as publisher files
        ranks = {r["id"]: int(r.get("rank", ORIGIN_RANK["publisher"])) for r in records}
        tables = {}
        for series, parts in by_series.items():
            merged, change = st.merge(series, s._read_all(series), parts, ranks)
            tables[series] = merged
            report.series[series] = change
        s.commit(tables, {**manifest, "imports": records, "next_id": next_id, "batches": batch})


class _NoBar:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def _progress(enabled: bool, console=None):
    if not enabled:
        return _NoBar()
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                    console=console, transient=True)


# ------------------------------------------------------------------------------------ load / status
def load(series: str, start=None, end=None, store=None, *, with_source: bool = False) -> pd.DataFrame:
    """One stored series as a tidy DataFrame.

    Parameters
    ----------
    series : str
        One of :data:`SERIES`.
    start, end : str, datetime or pandas.Timestamp, optional
        ``start`` inclusive, ``end`` exclusive, on the series' time column
        (``interval_start_utc`` or ``date``); naive values are UTC.
    store : path, optional
    with_source : bool
        Add ``source_id`` (the manifest id of the file each row came from).

    Returns
    -------
    pandas.DataFrame
        The series' columns (see the module docstring), sorted by time then product/point.
        ``attrs['span']`` gives the first/last time stamp returned.

    Raises
    ------
    LookupError
        The series is not in the store (the message says how to import it).
    """
    _check_series(series)
    t0, t1 = _ts("start", start), _ts("end", end)
    if t0 is not None and t1 is not None and t1 <= t0:
        raise ValueError(f"end ({t1}) must be after start ({t0})")
    s = Store(store)
    try:
        df = s.read(series, t0, t1, with_source=with_source)
    except LookupError:
        raise LookupError(
            f"series {series!r} is not in the store at {s.root}; import {_HOW_TO_IMPORT[series]} with "
            f"`gridminer data import PATH` (or gridminer.data.import_paths), or download with `gridminer data fetch --series {series}`"
        ) from None
    tcol = SCHEMAS[series][0]
    df.attrs["span"] = (df[tcol].iloc[0], df[tcol].iloc[-1]) if len(df) else (None, None)
    return df


def status(store=None, *, max_gaps: int = 20) -> dict:
    """Coverage of every stored series.

    Returns
    -------
    dict
        ``{"store": path, "series": {name: {"first", "last", "rows", "missing_intervals",
        "duplicates", "superseded_rows", "groups": [per product/point ...], "sources": [...]}},
        "absent": [...]}``. ``duplicates`` counts the (time, id) keys met more than once
        across the imported files, i.e. the rows that the overlap rule set aside before
        storing (``superseded_rows``: rows read from a file and not kept because another
        file's row for the same interval won), plus any repeated key in the stored table
        itself (``groups[].duplicates``; 0 unless the store was edited by hand).
        Gaps are listed (up to ``max_gaps`` per product/point), never filled.
    """
    from gridminer.data.store import coverage

    s = Store(store)
    manifest = s.manifest()
    out = {"store": str(s.root), "series": {}, "absent": []}
    for series in SERIES:
        try:
            df = s.read(series, with_source=True)
        except LookupError:
            out["absent"].append(series)
            continue
        cov = coverage(series, df, max_gaps=max_gaps)
        tcol = SCHEMAS[series][0]
        counts = df["source_id"].value_counts().to_dict()
        sources = [
            {"id": r["id"], "source": r["source"], "origin": r.get("origin", "publisher"), "sha256": r["sha256"], "imported_at": r["imported_at"],
             "rows_read": r["rows"], "rows_in_store": int(counts.get(r["id"], 0)), "first": r["first"], "last": r["last"]}
            for r in manifest["imports"] if r["series"] == series
        ]
        superseded = int(sum(src["rows_read"] - src["rows_in_store"] for src in sources))
        out["series"][series] = {
            "first": df[tcol].min().isoformat() if len(df) else None,
            "last": df[tcol].max().isoformat() if len(df) else None,
            "rows": len(df),
            "missing_intervals": int(sum(g["missing_intervals"] for g in cov["groups"])),
            # rows read from a file but superseded (overlap rule) by another file's row for the
            # same interval and id: the duplicates met across imports, resolved before storing
            "superseded_rows": superseded,
            "duplicates": superseded + int(sum(g["duplicates"] for g in cov["groups"])),
            "groups": cov["groups"],
            "sources": sources,
        }
    return out


def fetch(series: str, start, end, store=None, **kwargs) -> ImportReport:
    """Download ``series`` for ``[start, end)`` from its publisher and import it.

    See :func:`gridminer.data.fetching.fetch_series` for the sources and options (base URLs,
    timeouts, retries, download folder). Needs the ``fetch`` extra (httpx).
    """
    from gridminer.data.fetching import fetch_series

    return fetch_series(series, start, end, store=store, **kwargs)


# ------------------------------------------------------------------------------------ derived
def _hours(start, end) -> pd.DatetimeIndex:
    t0, t1 = _ts("start", start), _ts("end", end)
    if t0 is None or t1 is None or t1 <= t0:
        raise ValueError("start and end are required and end must be after start")
    return pd.date_range(t0.ceil("h"), t1, freq="h", inclusive="left").astype("datetime64[ns, UTC]")


def btc_price_hourly(start, end, method: str = "hold", store=None) -> pd.DataFrame:
    """Hourly BTC price [USD/BTC] from the stored daily closes.

    Parameters
    ----------
    start, end : date-like
        ``[start, end)``, UTC (naive = UTC).
    method : {"hold", "previous_close", "interpolate"}
        ``hold``: every hour of UTC day *D* gets the close of *D* (the value a daily-data
        study uses). **Look-ahead:** the close of *D* is set at the end of *D* (24:00 UTC),
        so hour *h* of *D* sees a price from the future; a day-ahead bidder deciding on *D-1*
        cannot know it. Use it for in-sample (realised) profit, not for decisions.
        ``previous_close``: every hour of day *D* gets the close of *D-1*, the last close
        known when *D* starts (no look-ahead; what an out-of-sample decision on *D* can use).
        ``interpolate``: linear in time between the close of *D-1* (taken at *D* 00:00 UTC,
        when it was set) and the close of *D* (at *D+1* 00:00), evaluated at each hour's
        midpoint; it also looks ahead (to the close of *D*).

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc``, ``price_usd``. Hours whose day (or,
        when interpolating, either neighbouring close) is missing are NaN: gaps are not
        filled. ``attrs['missing_hours']`` counts them.
    """
    from gridminer._validation import check_choice

    check_choice("method", method, ("hold", "previous_close", "interpolate"))
    hours = _hours(start, end)
    days = hours.floor("D")
    px = load("btc_price", days.min() - pd.Timedelta(days=1), days.max() + pd.Timedelta(days=1), store=store)
    close = pd.Series(px["price_usd"].to_numpy(), index=pd.DatetimeIndex(px["date"]))
    today = close.reindex(days).to_numpy()
    yday = close.reindex(days - pd.Timedelta(days=1)).to_numpy()
    if method == "hold":
        price = today
    elif method == "previous_close":
        price = yday
    else:
        w = ((hours - days) / pd.Timedelta(hours=24)).to_numpy(dtype=float) + 0.5 / 24
        price = yday + (today - yday) * w
    out = pd.DataFrame({"interval_start_utc": hours, "interval_end_utc": hours + pd.Timedelta(hours=1), "price_usd": price})
    out.attrs.update(method=method, look_ahead=method != "previous_close", missing_hours=int(np.isnan(price).sum()))
    return out


def btc_difficulty_daily(start=None, end=None, store=None, *, rtol: float = 1e-9) -> pd.DataFrame:
    """Daily difficulty with retarget days resolved.

    blockchain.com's daily difficulty is the mean over that day's blocks, so a day on which
    a retarget happened shows a blend of the old and new values. A blend day is recognised as
    a value strictly between the previous and the next day's value (retargets are ~2 weeks
    apart, so both neighbours are pure). For it this function reports the difficulty in force
    at the start of the day (the previous day's value), at its end (the next day's), and the
    fraction of the day's blocks mined before the retarget,
    ``f = (end - published) / (end - start)`` (a block-count weighting, so also an estimate of
    the fraction of the day before the retarget).

    Returns
    -------
    pandas.DataFrame
        ``date``, ``difficulty`` (as published), ``difficulty_start``, ``difficulty_end``
        [-], ``retarget`` (bool: a blend day), ``fraction_before_retarget`` (0..1; NaN on
        other days). On a day that is not a blend, start = end = published. First/last days
        of the span, or days next to a gap, are not classified (``retarget`` False).
    """
    t0, t1 = _ts("start", start), _ts("end", end)
    lo = None if t0 is None else t0 - pd.Timedelta(days=1)
    hi = None if t1 is None else t1 + pd.Timedelta(days=1)
    df = load("btc_difficulty", lo, hi, store=store)
    d = df["date"]
    v = df["difficulty"].to_numpy(dtype=float)
    one = pd.Timedelta(days=1)
    prev = np.r_[np.nan, v[:-1]]
    nxt = np.r_[v[1:], np.nan]
    prev_ok = np.r_[False, (d.diff().iloc[1:] == one).to_numpy()]
    nxt_ok = np.r_[(d.diff().iloc[1:] == one).to_numpy(), False]
    with np.errstate(invalid="ignore"):
        lo_v, hi_v = np.minimum(prev, nxt), np.maximum(prev, nxt)
        between = (v > lo_v * (1 + rtol)) & (v < hi_v * (1 - rtol))
    blend = prev_ok & nxt_ok & between & ~np.isclose(prev, nxt, rtol=rtol)
    start_v = np.where(blend, prev, v)
    end_v = np.where(blend, nxt, v)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(blend, (nxt - v) / (nxt - prev), np.nan)
    out = pd.DataFrame({"date": d, "difficulty": v, "difficulty_start": start_v, "difficulty_end": end_v,
                        "retarget": blend, "fraction_before_retarget": frac})
    if t0 is not None:
        out = out[out["date"] >= t0]
    if t1 is not None:
        out = out[out["date"] < t1]
    return out.reset_index(drop=True)


def btc_difficulty_hourly(start, end, store=None) -> pd.DataFrame:
    """Difficulty in force in each UTC hour [-], stepping at the estimated retarget time.

    On an ordinary day every hour gets the day's value. On a retarget (blend) day found by
    :func:`btc_difficulty_daily`, the retarget is placed at ``fraction_before_retarget x 24 h``
    into the day: hours whose midpoint falls before it get ``difficulty_start``, later hours
    ``difficulty_end``. Days without data give NaN (not filled).

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc``, ``difficulty``, ``retarget_day`` (bool).
    """
    hours = _hours(start, end)
    days = hours.floor("D")
    d = btc_difficulty_daily(days.min(), days.max() + pd.Timedelta(days=1), store=store).set_index("date")
    d = d.reindex(days)
    frac = ((hours - days) / pd.Timedelta(hours=24)).to_numpy(dtype=float) + 0.5 / 24
    rt = d["retarget"].eq(True).to_numpy(dtype=bool)  # NaN (no data that day) -> False
    before = frac < d["fraction_before_retarget"].to_numpy(dtype=float)
    diff = np.where(rt, np.where(before, d["difficulty_start"], d["difficulty_end"]), d["difficulty"])
    return pd.DataFrame({"interval_start_utc": hours, "interval_end_utc": hours + pd.Timedelta(hours=1),
                         "difficulty": diff.astype(float), "retarget_day": rt})


def block_subsidy_hourly(start, end) -> pd.DataFrame:
    """Block subsidy [BTC/block] for each UTC hour of ``[start, end)``.

    Uses :func:`gridminer.mining.block_subsidy_btc` on the hour's start (halvings: 2020-05-11,
    2024-04-20, from the schedule there).

    Returns
    -------
    pandas.DataFrame
        ``interval_start_utc``, ``interval_end_utc``, ``subsidy_btc``.
    """
    from gridminer.mining import block_subsidy_btc

    hours = _hours(start, end)
    sub = np.asarray(block_subsidy_btc(hours), dtype=float)
    return pd.DataFrame({"interval_start_utc": hours, "interval_end_utc": hours + pd.Timedelta(hours=1), "subsidy_btc": sub})
