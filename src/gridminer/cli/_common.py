"""Helpers shared by the CLI modules: JSON output and turning library errors into exit codes."""

from __future__ import annotations

import json
import math
import sys
from contextlib import contextmanager

import numpy as np
import typer
from rich.console import Console

console = Console(stderr=True)


def _default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if hasattr(obj, "isoformat"):
        return obj.isoformat()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _clean(obj):
    """Replace NaN/inf by None so the output is strict JSON."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def print_json(obj) -> None:
    """Print ``obj`` as strict JSON (NaN -> null) on stdout."""
    text = json.dumps(_clean(json.loads(json.dumps(obj, default=_default, allow_nan=True))), indent=2)
    sys.stdout.write(text + "\n")


@contextmanager
def user_errors():
    """Turn ``ValueError``/``FileNotFoundError`` into a red message and exit code 2."""
    try:
        yield
    except (ValueError, FileNotFoundError, KeyError) as exc:
        from rich.markup import escape

        console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        raise typer.Exit(code=2) from exc
