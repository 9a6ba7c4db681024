"""Excel workbooks of ERCOT reports (NP4-180-ER, NP3-911-ER, ...): every sheet as a table of cells,
and the checks the ERCOT readers apply to each sheet (header, expected sheet names, locators
back to sheet and row for error messages).
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd

from gridminer.data._common import DataFormatError, check_not_empty, open_source

__all__ = ["read_xlsx_sheets"]


def _frame(rows: list) -> pd.DataFrame:
    """First row = header; cells kept as read (str / float / datetime); blank rows dropped."""
    if not rows:
        return pd.DataFrame()
    header = [str(c).strip() for c in rows[0]]
    width = len(header)
    body = rows[1:]
    if any(len(r) != width for r in body):  # ragged (not from calamine's rectangles): pad
        body = [(list(r) + [""] * width)[:width] for r in body]
    if not body:
        return pd.DataFrame({h: np.array([], dtype=object) for h in header}, columns=header)
    a = np.empty((len(body), width), dtype=object)
    a[:] = body
    blank = np.ones(len(body), dtype=bool)
    for j in range(width):
        col = a[:, j]
        blank &= (col == "") | pd.isna(col)
    if blank.any():
        a = a[~blank]
    return pd.DataFrame({h: a[:, j] for j, h in enumerate(header)}, columns=header)


def read_xlsx_sheets(src, name: str | None = None) -> dict[str, pd.DataFrame]:
    """Every sheet of a workbook as a DataFrame of cells (first row = header).

    Uses python-calamine directly (Rust; several times faster than openpyxl on ERCOT's
    workbooks, and than pandas' calamine wrapper, which converts cell by cell); falls back to
    openpyxl through pandas when calamine is not installed.

    Raises
    ------
    DataFormatError
        If the bytes are not a readable workbook.
    """
    name, data = open_source(src, name)
    check_not_empty(name, data)
    try:
        from python_calamine import CalamineWorkbook
    except ImportError:  # pragma: no cover - calamine is a dependency
        CalamineWorkbook = None
    try:
        if CalamineWorkbook is not None:
            wb = CalamineWorkbook.from_filelike(io.BytesIO(data))
            return {sheet: _frame(wb.get_sheet_by_name(sheet).to_python()) for sheet in wb.sheet_names}
        sheets = pd.read_excel(io.BytesIO(data), sheet_name=None, header=None, dtype=object, engine="openpyxl")
    except Exception as exc:  # engines raise many types for corrupt files
        raise DataFormatError(name, f"not a readable XLSX workbook ({type(exc).__name__}: {exc})") from exc
    return {sheet: _frame(raw.fillna("").values.tolist()) for sheet, raw in sheets.items()}


def _sheet_where(sheet: str):
    return lambda i: f"sheet {sheet!r} row {int(i) + 2}"


def _stack_sheets(sheets: list[tuple[str, pd.DataFrame]], header):
    """Concatenate checked sheets (parsed in one pass) with a locator back to sheet and row."""
    df = pd.concat([d[list(header)] for _, d in sheets], ignore_index=True)
    names = np.concatenate([np.full(len(d), k) for k, (_, d) in enumerate(sheets)])
    rows = np.concatenate([np.arange(len(d)) for _, d in sheets])
    labels = [n for n, _ in sheets]
    return df, (lambda i: f"sheet {labels[names[int(i)]]!r} row {rows[int(i)] + 2}")


def _each_sheet(name: str, sheets: dict[str, pd.DataFrame], header: tuple[str, ...], what: str,
                expected_names=None) -> list[tuple[str, pd.DataFrame]]:
    """Check every sheet has the report's header (and an expected name); skip blank sheets."""
    keep = []
    for sheet, df in sheets.items():
        if df.shape[0] == 0 and df.shape[1] == 0:
            continue
        if expected_names is not None and sheet not in expected_names:
            raise DataFormatError(
                name, f"unexpected sheet {sheet!r} in a {what} workbook; expected sheets named "
                f"{', '.join(expected_names)} with header {list(header)}", row=f"sheet {sheet!r}",
            )
        missing = [c for c in header if c not in df.columns]
        if missing:
            raise DataFormatError(
                name, f"unexpected sheet {sheet!r} in a {what} workbook: header lacks {missing}; found {list(df.columns)}",
                row=f"sheet {sheet!r} row 1",
            )
        if len(df):
            keep.append((sheet, df))
    if not keep:
        raise DataFormatError(name, f"{what} workbook has no data rows")
    return keep
