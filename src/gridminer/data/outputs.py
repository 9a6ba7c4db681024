"""Writing a run's outputs safely: every file appears whole or not at all.

All gridminer commands that write results (dispatch paths, frequency time series, metrics,
figures, resolved configurations) go through these helpers: the content is written to a
temporary file in the destination folder, flushed to disk, then moved over the final name
with :func:`os.replace` (atomic on POSIX and Windows within one file system). A crash or an
exception mid-write leaves any previous file of that name untouched and no partial file
behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "write_text", "write_json", "write_csv", "write_parquet", "save_figure"]


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; on success move it over ``path``.

    The temporary name keeps ``path``'s suffix, so writers that choose a format by suffix
    (matplotlib, pandas) behave as for the final name.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _write(path: str | Path, writer: Callable[[Path], None]) -> Path:
    with atomic_path(path) as tmp:
        writer(tmp)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return _write(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_json(path: str | Path, obj, **kwargs) -> Path:
    """Write ``obj`` as JSON (indent 2 unless given) to ``path`` atomically."""
    kwargs.setdefault("indent", 2)
    return write_text(path, json.dumps(obj, **kwargs) + "\n")


def write_csv(path: str | Path, frame, **kwargs) -> Path:
    """Write a DataFrame to CSV atomically (``index=False`` unless given)."""
    kwargs.setdefault("index", False)
    return _write(path, lambda p: frame.to_csv(p, **kwargs))


def write_parquet(path: str | Path, frame, **kwargs) -> Path:
    """Write a DataFrame to Parquet atomically."""
    return _write(path, lambda p: frame.to_parquet(p, **kwargs))


def save_figure(fig, path: str | Path, **kwargs) -> Path:
    """Save a matplotlib figure atomically (format from ``path``'s suffix)."""
    return _write(path, lambda p: fig.savefig(p, **kwargs))
