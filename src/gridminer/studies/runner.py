"""One way to run many independent tasks: in-process, on local processes, or on a Dask cluster.

A study is a list of :class:`Task` -- a function and a parameter dict -- run by
:func:`run_study`. ``fn(params, context) -> DataFrame | dict | list[dict]``; ``context`` is one
read-only object shared by every task of the study (e.g. the parsed network case), sent to
each worker once, not with every task.

Where tasks run
---------------
``scheduler`` (``--scheduler`` on the CLI, else the environment variable
``GRIDMINER_SCHEDULER``), or a :class:`distributed.Client` passed as ``client``:

* not given (default): local processes, ``workers`` of them (default: the CPUs this process
  may use); one worker runs in-process. The default is :class:`concurrent.futures.
  ProcessPoolExecutor`, not a ``distributed.LocalCluster``: on this 2-core machine a
  LocalCluster took 3-17 s to start (scheduler, nanny and worker processes, TCP) against
  about a second for a process pool, which is most of a small study's run time (how local workers
  start: :mod:`gridminer.studies.executors`); it needs no
  optional dependency, opens no port, and gives the same results (tests check it). A worker
  process that dies (killed, out of memory) breaks the pool; the runner starts a new one and
  resubmits what had not finished (counted as *retried*).
* ``"serial"``: in this process, one task after the other (debugging, profiling).
* ``"local"``: a ``distributed.LocalCluster`` of ``workers`` processes (dashboard, worker
  restart by the nanny) -- the same code path as a real cluster.
* any other value: the address of a running Dask scheduler (``tcp://host:8786``) or a
  scheduler file (``*.json``, as written by ``dask scheduler --scheduler-file`` or
  dask-jobqueue).

Dask is the optional extra ``gridminer[parallel]``; naming a Dask scheduler without it is a
one-line :class:`DaskMissingError`.

Results, resume, seeds
----------------------
Results go to a study directory (:class:`gridminer.studies.store.StudyStore`) **as they
complete**: one Parquet part per task -- or per chunk, when small tasks are batched -- and a
manifest line per task keyed by :func:`task_key`, a stable hash of the study name and the
task's canonical parameters (JSON, sorted keys). Running the same study again computes only
the tasks without a ``done`` entry: an interrupted study, or one that lost a worker, resumes;
a finished one computes nothing; rows are never duplicated. Tasks that need randomness derive
their seed from their parameters (:func:`task_seed`, :class:`numpy.random.SeedSequence`), so
results are identical serial, on local processes and on a cluster, whatever the chunking.

Scheduling overhead
-------------------
Tasks are batched into chunks (``chunk_size``; default: enough chunks for 16 per worker, at
most 500 tasks each); one chunk is one submission and one Parquet part, so the per-task
overhead stays well under 5 ms for no-op tasks (``benchmarks/bench_studies.py``).

Failures
--------
A task that raises is recorded (``status = "failed"``, the error and its parameters in the
manifest and in :attr:`StudyReport.failures`, printed on stderr) and the study goes on; it is
tried again on the next run. :attr:`StudyReport.exit_code` is 0 only when every task is done.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from gridminer.studies.store import StudyDirectoryError, StudyStore

__all__ = [
    "DASK_MISSING",
    "SCHEDULER_ENV",
    "DaskMissingError",
    "StudyReport",
    "Task",
    "canonical_json",
    "default_workers",
    "one_thread_per_worker",
    "resolve_scheduler",
    "run_study",
    "task_key",
    "task_seed",
]

SCHEDULER_ENV = "GRIDMINER_SCHEDULER"
DASK_MISSING = ("dask is not installed: a Dask scheduler (--scheduler / GRIDMINER_SCHEDULER) needs the "
                "optional extra: pip install 'gridminer[parallel]'")
_MAX_CHUNK = 500
_CHUNKS_PER_WORKER = 16


class DaskMissingError(ValueError):
    """A Dask scheduler was asked for and ``dask.distributed`` is not importable."""


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(params, context)``; ``params`` must be JSON-serialisable."""

    fn: Callable
    params: dict


def _plain(obj, where="params"):
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise ValueError(f"{where}: keys must be strings, got {k!r}")
            out[k] = _plain(v, f"{where}.{k}")
        return out
    if isinstance(obj, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if not math.isfinite(v):
            raise ValueError(f"{where}: {v} is not a finite number (task parameters must be)")
        if v.is_integer() and abs(v) < 2.0**53:
            return int(v)  # 2000.0 (Python) and 2000 (CLI text): equal values, one key; -0.0 -> 0
        return v
    if obj is None or isinstance(obj, str):
        return obj
    raise ValueError(f"{where}: {type(obj).__name__} is not a JSON value (task parameters must be)")


def canonical_json(params: dict) -> str:
    """The canonical text of a parameter dict: JSON, sorted keys, no spaces, finite numbers,
    integral floats written as integers (``2000.0`` and ``2000`` are one value)."""
    if not isinstance(params, dict):
        raise ValueError(f"params: expected a dict, got {type(params).__name__}")
    return json.dumps(_plain(params), sort_keys=True, separators=(",", ":"), allow_nan=False)


def task_key(study: str, params: dict) -> str:
    """Stable key of a task: the first 24 hex digits of SHA-256 of ``study`` and
    :func:`canonical_json` of ``params`` (the same on every machine and Python version)."""
    return hashlib.sha256(f"{study}\n{canonical_json(params)}".encode()).hexdigest()[:24]


def task_seed(key_or_params, study: str = "") -> int:
    """A 32-bit seed derived from a task key (or from ``params``, with ``study``) through
    :class:`numpy.random.SeedSequence`: the same wherever and in whatever order tasks run."""
    key = key_or_params if isinstance(key_or_params, str) else task_key(study, key_or_params)
    return int(np.random.SeedSequence(int(key, 16)).generate_state(1, dtype=np.uint32)[0])


@dataclass
class StudyReport:
    """What :func:`run_study` did.

    ``tasks``: tasks in the study; ``already_done``: found done in the directory;
    ``computed``: done in this run; ``failed``: raised in this run (``failures``: their
    ``params`` and ``error``); ``retried``: tasks resubmitted after a worker was lost;
    ``missing``: not done after this run (failed or never started).
    """

    study: str
    out: Path
    executor: str
    workers: int
    tasks: int
    already_done: int = 0
    computed: int = 0
    failed: int = 0
    retried: int = 0
    missing: int = 0
    chunks: int = 0
    seconds: float = 0.0
    failures: list = field(default_factory=list)
    keys: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return self.missing == 0

    @property
    def exit_code(self) -> int:
        """0 when every task is done, else 1."""
        return 0 if self.complete else 1

    def to_dict(self) -> dict:
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in self.__dict__.items() if k != "keys"}

    def read(self) -> pd.DataFrame:
        """The rows of this study's tasks that are done (every run's, not only this one's)."""
        store = StudyStore(self.out)
        store.open(self.study)
        return store.read(self.keys)


# ----------------------------------------------------------------------------------------
# worker side
# ----------------------------------------------------------------------------------------

_CONTEXT = None


def _set_context(context):  # process-pool initializer
    global _CONTEXT
    _CONTEXT = context


def one_thread_per_worker() -> None:
    """In a worker process (local pool or Dask), limit numba's parallel kernels to one thread:
    one process per core already uses every core, and more threads would oversubscribe them.
    Does nothing in the study's own process (a serial run keeps numba's threads)."""
    import multiprocessing

    if multiprocessing.parent_process() is None:
        return
    try:
        import numba

        numba.set_num_threads(1)
    except Exception:  # pragma: no cover - numba is a dependency
        pass


def _rows(result, key: str, params: dict):
    """A task's result as a list of row dicts or a DataFrame, with ``task_key`` and the
    scalar parameters the result does not already hold."""
    extra = {k: v for k, v in params.items() if v is None or isinstance(v, (str, int, float, bool))}
    if isinstance(result, pd.DataFrame):
        df = result.reset_index(drop=True).copy()
        for k, v in extra.items():
            if k not in df.columns:
                df[k] = v
        df.insert(0, "task_key", key)
        return df
    if isinstance(result, dict):
        result = [result]
    if not isinstance(result, (list, tuple)) or not all(isinstance(r, dict) for r in result):
        raise TypeError(f"task returned {type(result).__name__}; expected a DataFrame, dict or list of dicts")
    return [{"task_key": key, **{k: v for k, v in extra.items() if k not in r}, **r} for r in result]


def _run_chunk(fn, items, context=None, use_global=False):
    """Run ``[(key, params), ...]`` with ``fn``; never raises for a task's exception.

    Returns ``(meta, frame)``: ``meta`` one ``(key, status, rows or error, seconds)`` per task,
    ``frame`` the rows of the chunk's done tasks (one DataFrame built per chunk, not per task:
    building a one-row DataFrame costs about a millisecond).
    """
    ctx = _CONTEXT if use_global else context
    meta, rows, frames = [], [], []
    for key, params in items:
        t0 = time.perf_counter()
        try:
            r = _rows(fn(params, ctx), key, params)
            if isinstance(r, pd.DataFrame):
                frames.append(r)
            else:
                rows.extend(r)
            meta.append((key, "done", len(r), time.perf_counter() - t0))
        except Exception as exc:  # noqa: BLE001 - a task's failure is data, reported with its params
            tb = traceback.extract_tb(exc.__traceback__)
            where = f" ({Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
            meta.append((key, "failed", f"{type(exc).__name__}: {exc}{where}", time.perf_counter() - t0))
    if rows:
        frames.insert(0, pd.DataFrame(rows))
    frame = None if not frames else frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)
    return meta, frame


# ----------------------------------------------------------------------------------------
# executors
# ----------------------------------------------------------------------------------------

def default_workers() -> int:
    """CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def resolve_scheduler(scheduler: str | None = None) -> str | None:
    """``scheduler`` or ``$GRIDMINER_SCHEDULER`` (empty = unset)."""
    s = scheduler if scheduler else os.environ.get(SCHEDULER_ENV, "")
    return s.strip() or None


def _dask():
    try:
        import distributed
    except ImportError as exc:
        raise DaskMissingError(DASK_MISSING) from exc
    return distributed


# ----------------------------------------------------------------------------------------
# the study loop
# ----------------------------------------------------------------------------------------

class _Sink:
    """Client side: writes each finished chunk (part, then manifest lines), counts, reports."""

    def __init__(self, store, study, params_of, report, progress):
        self.store, self.study, self.params_of = store, study, params_of
        self.report, self.progress = report, progress

    def accept(self, result, attempts=1):
        meta, frame = result
        entries = []
        done = [m for m in meta if m[1] == "done"]
        if done:
            part = hashlib.sha256("\n".join(m[0] for m in done).encode()).hexdigest()[:24] + ".parquet"
            self.store.write_part(part, frame if frame is not None else pd.DataFrame(columns=["task_key"]))
            for key, _, n, secs in done:
                entries.append({"key": key, "status": "done", "part": part, "rows": int(n),
                                "seconds": round(secs, 6), "attempts": attempts, "params": self.params_of[key]})
        for key, status, err, secs in meta:
            if status == "failed":
                params = self.params_of[key]
                entries.append({"key": key, "status": "failed", "error": err, "seconds": round(secs, 6),
                                "attempts": attempts, "params": params})
                self.report.failures.append({"key": key, "params": params, "error": err})
                self.progress.note(f"[red]task failed[/] {canonical_json(params)}: {err}")
        self.store.append(entries)
        self.report.computed += len(done)
        self.report.failed += len(meta) - len(done)
        self.progress.advance(len(meta))

    def lost(self, chunk, reason):
        entries = []
        for key, _ in chunk:
            params = self.params_of[key]
            entries.append({"key": key, "status": "failed", "error": reason, "params": params})
            self.report.failures.append({"key": key, "params": params, "error": reason})
        self.progress.note(f"[red]{len(chunk)} task(s) lost[/]: {reason}")
        self.store.append(entries)
        self.report.failed += len(chunk)
        self.progress.advance(len(chunk))


class _Progress:
    def __init__(self, enabled, study, total, report):
        self.report = report
        self.enabled = enabled
        self._p = None
        if enabled:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            self._p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                               TimeElapsedColumn(), console=Console(stderr=True), transient=False,
                               auto_refresh=False)  # no refresh thread: local workers may then be forked
            self._p.start()
            self._t = self._p.add_task(self._text(study), total=total)
        self.study = study

    def _text(self, study=None):
        r = self.report
        return (f"{study or self.study}: done {r.already_done + r.computed} · failed {r.failed} · "
                f"retried {r.retried}")

    def advance(self, n):
        if self._p is not None:
            self._p.update(self._t, advance=n, description=self._text())
            self._p.refresh()

    def note(self, text):
        if self._p is not None:
            self._p.console.print(text, highlight=False)

    def stop(self):
        if self._p is not None:
            self._p.update(self._t, description=self._text())
            self._p.stop()


def _chunks(todo, tasks_by_key, size):
    """Consecutive runs of tasks with the same function, at most ``size`` each."""
    out, cur, cur_fn = [], [], None
    for key in todo:
        t = tasks_by_key[key]
        if cur and (t.fn is not cur_fn or len(cur) >= size):
            out.append((cur_fn, cur))
            cur = []
        cur_fn = t.fn
        cur.append((key, t.params))
    if cur:
        out.append((cur_fn, cur))
    return out


def run_study(tasks, out, *, study: str, config: dict | None = None, context=None,
              scheduler: str | None = None, client=None, workers: int | None = None,
              chunk_size: int | None = None, retries: int = 3, progress: bool = True,
              max_tasks: int | None = None, warmup: Callable | None = None) -> StudyReport:
    """Run the tasks not yet done in the study directory ``out``; see the module docstring.

    Parameters
    ----------
    tasks : sequence of Task
        The whole study (tasks already done in ``out`` are skipped). Duplicate parameter
        sets are one task.
    out : path
        Study directory (created).
    study : str
        Study name; part of every key, and checked against the directory's header.
    config : dict, optional
        Resolved configuration saved in ``study.json``.
    context : object, optional
        Passed to every task function (sent to each worker once).
    scheduler : str, optional
        ``None`` (local processes), ``"serial"``, ``"local"`` (Dask LocalCluster), or a Dask
        scheduler address / scheduler file; default ``$GRIDMINER_SCHEDULER``.
    client : distributed.Client, optional
        Use this Dask client (overrides ``scheduler``).
    workers : int, optional
        Local processes (default: CPUs available); 1 = in this process.
    chunk_size : int, optional
        Tasks per submission and part (default: ``ceil(n / (16 workers))``, at most 500).
    retries : int
        Resubmissions of a chunk whose worker was lost, before its tasks count as failed.
    progress : bool
        Show a rich progress bar on stderr.
    max_tasks : int, optional
        Compute at most this many of the missing tasks, then stop (the rest stays missing).
    warmup : callable, optional
        ``warmup(context)``, called once in this process before local workers start when
        there is work to do: e.g. one tiny run that compiles the numba kernels, so forked
        workers inherit them and spawned ones load them from numba's disk cache instead of
        each compiling them (minutes on a loaded machine).

    Returns
    -------
    StudyReport

    Raises
    ------
    ValueError
        Parameters that are not JSON values; ``out`` holds another study or is used by a
        concurrent run (:class:`~gridminer.studies.store.StudyDirectoryError`); a Dask
        scheduler named but dask missing (:class:`DaskMissingError`) or unreachable.
    """
    from filelock import FileLock, Timeout

    t0 = time.perf_counter()
    tasks_by_key, order = {}, []
    for t in tasks:
        if not isinstance(t, Task):
            raise ValueError(f"tasks: expected Task objects, got {type(t).__name__}")
        k = task_key(study, t.params)
        if k not in tasks_by_key:
            tasks_by_key[k] = t
            order.append(k)
    params_of = {k: _plain(tasks_by_key[k].params) for k in order}
    sched = "dask" if client is not None else resolve_scheduler(scheduler)
    n_workers = int(workers) if workers is not None else default_workers()
    if n_workers < 1:
        raise ValueError(f"--workers: expected a positive number, got {workers}")
    if sched not in (None, "serial", "dask"):
        _dask()  # the one-line message before any directory is touched
    if sched is None:
        from gridminer.studies.executors import start_method

        start_method()  # a bad GRIDMINER_MP_START is refused before the directory is touched
    out = Path(out)
    store = StudyStore(out)
    out.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(out / ".lock"), timeout=0)
    try:
        lock.acquire()
    except Timeout as exc:
        raise StudyDirectoryError(f"{out}: another run of this study is using the directory") from exc
    try:
        store.open(study, config)
        store.remove_orphans()
        done = store.done_keys()
        todo = [k for k in order if k not in done]
        if max_tasks is not None:
            todo = todo[:max(0, int(max_tasks))]
        executor = ("serial" if sched == "serial" or (sched is None and (n_workers == 1 or len(todo) <= 1))
                    else "processes" if sched is None else "dask")
        report = StudyReport(study=study, out=out, executor=executor, workers=1 if executor == "serial" else n_workers,
                             tasks=len(order), already_done=sum(k in done for k in order), keys=order)
        if todo:
            size = int(chunk_size) if chunk_size else max(1, min(_MAX_CHUNK, math.ceil(
                len(todo) / (_CHUNKS_PER_WORKER * report.workers))))
            chunks = _chunks(todo, tasks_by_key, size)
            report.chunks = len(chunks)
            if warmup is not None and executor != "serial":
                warmup(context)
            bar = _Progress(progress, study, len(order), report)
            bar.advance(report.already_done)
            sink = _Sink(store, study, params_of, report, bar)
            try:
                if executor == "serial":
                    for fn, items in chunks:
                        sink.accept(_run_chunk(fn, items, context))
                elif executor == "processes":
                    from gridminer.studies.executors import run_processes

                    run_processes(chunks, context, n_workers, retries, sink)
                else:
                    from gridminer.studies.executors import run_dask

                    run_dask(chunks, context, client, sched, n_workers, retries, sink)
            finally:
                bar.stop()
        final = store.done_keys()
        report.missing = sum(k not in final for k in order)
        report.seconds = time.perf_counter() - t0
        return report
    finally:
        lock.release()
