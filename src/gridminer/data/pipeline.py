"""Store pipeline: import files into the store, load a series, report coverage, fetch.

The public names are re-exported by :mod:`gridminer.data`; see there for the series and columns.
"""

from __future__ import annotations

import datetime as _dt

import pandas as pd

from gridminer.data._common import ORIGIN_RANK, SCHEMAS
from gridminer.data.store import ImportReport, Store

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
    "btc_difficulty_retargets": "a difficulty-retarget list CSV (height,time_utc,difficulty; docs/data_formats.md)",
}


def _check_series(series: str) -> str:
    if series not in SCHEMAS:
        raise ValueError(f"series: unknown {series!r}; expected one of {', '.join(SERIES)}")
    return series


def _ts(name: str, value, series: str | None = None) -> pd.Timestamp | None:
    """A user's date/time -> tz-aware UTC Timestamp, by :mod:`gridminer.data.timestamps`' rules.

    Naive values are ERCOT market time (a bare date = the start of that operating day, Central
    midnight); for a daily series keyed by ``date`` (the Bitcoin series, labelled by UTC days)
    a naive date is that UTC day label. Aware values are honoured as given.
    """
    from gridminer.data.timestamps import day_label_utc, market_time_utc

    if series is not None and SCHEMAS[series][0] == "date":
        return day_label_utc(value, name)
    return market_time_utc(value, name)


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
        (``interval_start_utc`` or ``date``). Naive values are ERCOT market time
        (America/Chicago): ``load("ercot_as_prices", "2022-01-01", "2023-01-01")`` is the
        operating days of 2022, 2022-01-01 00:00 CST to 2023-01-01 00:00 CST, as ERCOT reports
        them. For the daily Bitcoin series (``date`` column, UTC days) a naive date is the day
        label: ``load("btc_price", "2023-02-01", "2023-02-02")`` is the one close labelled
        2023-02-01. Aware values (``"2022-01-01T00:00Z"``) are honoured as given. A naive time
        in the repeated fall-back hour or the spring-forward gap is an error (give an offset).
        See :mod:`gridminer.data.timestamps`.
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
    t0, t1 = _ts("start", start, series), _ts("end", end, series)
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


def stored_span(series: str, store=None) -> tuple[pd.Timestamp, pd.Timestamp] | None:
    """First and last interval start [UTC] of ``series`` in the store, from the manifest (no table is
    read), or ``None`` when the store holds none of it.

    The span is that of the imported files together; the overlap rule only chooses between rows
    for the same interval, so it does not change the span.
    """
    _check_series(series)
    st = Store(store)
    if st.table_path(series) is None:
        return None
    rows = [r for r in st.manifest()["imports"] if r.get("series") == series and r.get("first") and r.get("last")]
    if not rows:
        return None
    return (min(pd.Timestamp(r["first"]) for r in rows), max(pd.Timestamp(r["last"]) for r in rows))


def fetch(series: str, start, end, store=None, **kwargs) -> ImportReport:
    """Download ``series`` for ``[start, end)`` from its publisher and import it.

    See :func:`gridminer.data.fetching.fetch_series` for the sources and options (base URLs,
    timeouts, retries, download folder). Needs the ``fetch`` extra (httpx).
    """
    from gridminer.data.fetching import fetch_series

    return fetch_series(series, start, end, store=store, **kwargs)
