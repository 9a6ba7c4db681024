"""Helpers shared by the CLI modules: JSON output and turning library errors into exit codes."""

from __future__ import annotations

import errno
import functools
import inspect
import json
import logging
import math
import os
import sys
from contextlib import contextmanager

import typer
from rich.console import Console

#: Width of tables and text written to a pipe or file: wide enough that nothing (file names
#: such as ``DAMASMCPC_2022.csv``) is ever cut. On a terminal rich measures the window.
PIPE_WIDTH = 4096


def _width(stream) -> int | None:
    if os.environ.get("COLUMNS"):  # the user's explicit choice wins
        return None
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    return None if tty else PIPE_WIDTH


console = Console(stderr=True, width=_width(sys.stderr))


def _flags_read_as_flags() -> None:
    """Help shows ``--json`` as a flag, not ``--json <bool>`` (which reads as if it took a value).

    typer's rich help prints every option's type, flags included; for a flag there is no value
    to describe. Patched once, on the class, so every command (and ``--help``) is covered.
    """
    try:
        from typer.core import TyperOption
    except ImportError:  # pragma: no cover - other typer layouts: keep typer's display
        return
    orig = getattr(TyperOption, "display_type_rich", None)
    if orig is None or getattr(orig, "_gridminer", False):
        return

    def display_type_rich(self, ctx):
        if getattr(self, "is_flag", False) and not self.metavar:
            return None
        return orig(self, ctx)

    display_type_rich._gridminer = True
    TyperOption.display_type_rich = display_type_rich


_flags_read_as_flags()


def stdout_console() -> Console:
    """The console for results (stdout): full width when piped, so tables are never cut."""
    return Console(highlight=False, width=_width(sys.stdout))


def with_verbosity(func):
    """Add the shared ``--quiet`` / ``--verbose`` options to a typer command.

    ``--verbose`` sets gridminer's log level to DEBUG (INFO messages and the details behind
    them), ``--quiet`` to ERROR (warnings and progress notes are dropped); the default is
    WARNING. Log records go to stderr. The wrapped command gets the flags as keyword
    arguments only if it declares ``quiet`` / ``verbose`` itself.
    """
    sig = inspect.signature(func)
    own = {n for n in ("quiet", "verbose") if n in sig.parameters}
    extra = [
        inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=opt, annotation=bool)
        for n, opt in (("quiet", QUIET), ("verbose", VERBOSE)) if n not in own
    ]

    @functools.wraps(func)
    def wrapper(*args, quiet: bool = False, verbose: bool = False, **kwargs):
        log = logging.getLogger("gridminer")
        before = log.level
        set_verbosity(quiet=quiet, verbose=verbose)
        if "quiet" in own:
            kwargs["quiet"] = quiet
        if "verbose" in own:
            kwargs["verbose"] = verbose
        try:
            return func(*args, **kwargs)
        finally:  # the command's level ends with it (matters when commands run in one process)
            log.setLevel(before)
            for h in [h for h in log.handlers if getattr(h, "_gridminer", False)]:
                log.removeHandler(h)

    params = list(sig.parameters.values())
    # keyword-only parameters must follow the others: typer reads the signature, not the order
    wrapper.__signature__ = sig.replace(parameters=[p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in params] + extra)
    return wrapper


QUIET = typer.Option(False, "--quiet", "-q", help="Only errors on stderr (no warnings, notes or progress).")
VERBOSE = typer.Option(False, "--verbose", "-v", help="Debug-level log messages on stderr.")


def set_verbosity(*, quiet: bool = False, verbose: bool = False) -> int:
    """Set the ``gridminer`` logger's level from the flags; returns the level."""
    if quiet and verbose:
        raise typer.BadParameter("--quiet and --verbose: give one of them, not both")
    level = logging.ERROR if quiet else logging.DEBUG if verbose else logging.WARNING
    log = logging.getLogger("gridminer")
    log.setLevel(level)
    if not any(getattr(h, "_gridminer", False) for h in log.handlers):
        from rich.logging import RichHandler

        h = RichHandler(console=console, show_time=False, show_path=False, markup=False)
        h._gridminer = True
        log.addHandler(h)
    for h in log.handlers:
        if getattr(h, "_gridminer", False):
            h.setLevel(level)
    return level


def is_quiet() -> bool:
    """True when the current command runs with ``--quiet``."""
    return logging.getLogger("gridminer").level >= logging.ERROR


def warn(message: str) -> None:
    """A one-line warning on stderr (dropped with ``--quiet``)."""
    if is_quiet():
        return
    from rich.markup import escape

    console.print(f"[yellow]warning:[/] {escape(message)}", highlight=False)


def zero_noise(value: float, scale: float = 1.0, rtol: float = 1e-12) -> float:
    """``value`` with floating-point noise (``|value| <= rtol * scale``, e.g. 2.879e-19) shown as 0."""
    if value is None or not math.isfinite(value):
        return value
    return 0.0 if abs(value) <= rtol * max(abs(scale), 1e-300) else value


def print_json(obj) -> None:
    """Print ``obj`` as strict JSON (NaN -> null) on stdout."""
    from gridminer.data.outputs import json_ready

    text = json.dumps(json_ready(obj), indent=2, allow_nan=False)
    sys.stdout.write(text + "\n")


#: Set by the global ``--debug`` option (or ``GRIDMINER_DEBUG=1``): errors show their traceback.
DEBUG = {"on": bool(os.environ.get("GRIDMINER_DEBUG"))}

_ERRNO_HINTS = {
    errno.ENOSPC: "no space left on the device (disk full); free space and run again",
    errno.EDQUOT: "disk quota exceeded; free space and run again",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOTDIR: "a part of this path is a file, not a folder",
    errno.ENOENT: "no such file or folder",
}

#: Exceptions that are the user's input or environment (exit code 2); anything else is a bug.
USER_ERRORS = (OSError, ValueError, KeyError, LookupError, UnicodeError)


def error_line(exc: BaseException) -> str:
    """One line for an error: ``<path>: <what>`` where a path is known."""
    if isinstance(exc, OSError):
        what = _ERRNO_HINTS.get(exc.errno) or exc.strerror
        if exc.filename and what:
            return f"{exc.filename}: {what}"
        return " ".join(str(exc).split())  # raised with our own message (path included)
    if type(exc).__name__ == "ValidationError" and hasattr(exc, "errors"):  # pydantic
        parts = [f"{'.'.join(str(p) for p in e.get('loc', ())) or '<root>'}: {e.get('msg')}" for e in exc.errors()]
        return "invalid value: " + "; ".join(parts)
    if isinstance(exc, UnicodeDecodeError):
        return f"not UTF-8 text: byte 0x{exc.object[exc.start]:02X} at byte {exc.start}; re-save the file as UTF-8"
    if isinstance(exc, KeyError) and exc.args:
        text = str(exc.args[0])
    else:
        text = str(exc) or type(exc).__name__
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return "; ".join(lines).replace(":;", ":")


def report(exc: BaseException) -> None:
    """Print ``error: ...`` (one line, stderr) for a user error, or a short bug notice."""
    from rich.markup import escape

    if isinstance(exc, USER_ERRORS):
        console.print(f"[bold red]error:[/] {escape(error_line(exc))}", highlight=False, soft_wrap=True)
    else:
        console.print(f"[bold red]internal error:[/] {escape(type(exc).__name__)}: {escape(error_line(exc))} "
                      "(a bug in gridminer: rerun with --debug and report the traceback)", highlight=False, soft_wrap=True)


@contextmanager
def user_errors():
    """Turn input and environment errors into one ``error:`` line and exit code 2 (``--debug``: re-raise)."""
    try:
        yield
    except USER_ERRORS as exc:
        if DEBUG["on"]:
            raise
        report(exc)
        raise typer.Exit(code=2) from exc


def check_out_dir(path, option: str = "--out") -> None:
    """Refuse an output folder that cannot be written, before any work is done; create nothing.

    ``path`` may not exist yet (it is created when the results are written), but its nearest
    existing ancestor must be a writable folder; an existing ``path`` must be a writable folder.

    Raises
    ------
    ValueError
        ``--out: <path>: is a file, not a folder`` / ``... not writable (...)``.
    """
    import tempfile
    from pathlib import Path

    p = Path(path).expanduser()
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        what = "is a file, not a folder" if probe == p else f"cannot be created: {probe} is a file, not a folder"
        raise ValueError(f"{option}: {p}: {what}")
    try:
        with tempfile.TemporaryFile(dir=probe, prefix=".gridminer-write-test-"):
            pass
    except OSError as exc:
        why = _ERRNO_HINTS.get(exc.errno) or exc.strerror or str(exc)
        where = p if probe == p else f"{p} (in {probe})"
        raise ValueError(f"{option}: {where}: not writable ({why})") from exc


# ------------------------------------------------------------------ options of every study command
SCHEDULER = typer.Option(None, "--scheduler", help=(
    "Where tasks run: unset = local processes; 'serial'; 'local' (Dask LocalCluster); or a Dask scheduler address "
    "(tcp://host:8786) or scheduler file (.json). Default $GRIDMINER_SCHEDULER."))
WORKERS = typer.Option(None, "--workers", help="Local worker processes (default: all cores).")
CHUNK_SIZE = typer.Option(None, "--chunk-size", help="Tasks per submission (default: automatic).")
NO_PROGRESS = typer.Option(False, "--quiet", help="No progress bar.")


def parse_floats(name: str, text: str) -> list[float]:
    """Comma-separated numbers of option ``name`` (ValueError naming it otherwise)."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise ValueError(f"{name}: expected comma-separated numbers, got {text!r}") from exc
    if not vals:
        raise ValueError(f"{name}: expected at least one number")
    return vals


def study_run_kwargs(scheduler, workers, chunk_size, quiet) -> dict:
    """Keyword arguments of :func:`gridminer.studies.run_study` from the shared study options."""
    return {"scheduler": scheduler, "workers": workers, "chunk_size": chunk_size, "progress": not quiet}


def finish_study(reports, as_json: bool, payload: dict) -> None:
    """Print each study run's counts (and ``payload`` as JSON with ``--json``); exit 1 when a task
    failed or is missing."""
    failed = [f for r in reports for f in r.failures]
    missing = sum(r.missing for r in reports)
    payload = {**payload, "runs": [r.to_dict() for r in reports]}
    if as_json:
        print_json(payload)
    for r in reports:
        console.print(f"{r.study}: {r.tasks} tasks, {r.already_done} already done, {r.computed} computed, "
                      f"{r.failed} failed, {r.retried} retried, {r.missing} missing "
                      f"({r.executor}, {r.workers} worker(s), {r.seconds:.1f} s)", highlight=False)
    if failed or missing:
        console.print(f"[yellow]{missing} task(s) not done; run the same command again to retry them[/]")
        raise typer.Exit(code=1)
