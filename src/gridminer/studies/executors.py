"""Where a study's chunks run: a local process pool, or a Dask cluster (used by :func:`gridminer.studies.runner.run_study`).

Local processes
---------------
:func:`run_processes` keeps a :class:`concurrent.futures.ProcessPoolExecutor` busy with a
window of ``4 × workers`` chunks and writes each finished chunk through the study's sink. A
worker that dies breaks the pool: the chunks it held are resubmitted to a new pool (at most
``retries`` times, counted as *retried*), the others' results are kept.

How workers start (:func:`start_method`): ``fork`` where it is safe, else ``spawn``. A forked
worker inherits the parent's imported modules, compiled numba kernels (the ``warmup`` of
:func:`~gridminer.studies.runner.run_study`) and the study context without pickling; a
spawned one imports gridminer, pandas and numba again and loads every kernel from numba's
disk cache: about 3 s of CPU per worker for the contingency screen on the 2-core development
machine, i.e. a sixth of a 2-worker screen (``benchmarks/bench_studies.py``). Forking is
unsafe after an OpenMP-threaded kernel has run in the parent (GNU OpenMP aborts the child:
"fork() called from a process already using GNU OpenMP") and while other Python threads run (a
lock one of them holds stays locked in the child), so fork is used only on Linux, when numba's
threading layer is not initialised and this is the only Python thread. Native thread pools
that libraries start on their own (Arrow's for Parquet, jemalloc's background thread, BLAS) are
not seen by that check; they reinitialise in a forked child (their fork handlers), which the
tests exercise (fork and spawn give identical results after reading the store). A study whose
context holds native state that does not survive a fork (an open DuckDB connection, a GPU
handle) should set ``GRIDMINER_MP_START=spawn`` (or ``fork`` / ``forkserver``), which
overrides the choice; a context that cannot be pickled works only with fork.

Tasks whose kernels run numba's parallel loops call
:func:`gridminer.studies.runner.one_thread_per_worker` first, so that a worker per core does
not start a thread per core as well.

Dask
----
:func:`run_dask` submits every chunk to a ``distributed`` client (the one given, a
``LocalCluster`` for ``"local"``, or a scheduler address / scheduler file), scatters the
context once, resubmits chunks whose worker was lost, and counts the scheduler's own reruns
as retried.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sys
import threading
import time
from pathlib import Path

from gridminer.studies.runner import _dask, _run_chunk, _set_context

__all__ = ["START_ENV", "run_dask", "run_processes", "start_method"]

#: Environment variable that overrides how local worker processes start.
START_ENV = "GRIDMINER_MP_START"


def start_method() -> str:
    """``$GRIDMINER_MP_START`` if set, else ``"fork"`` when safe (see the module docstring), else ``"spawn"``.

    Raises
    ------
    ValueError
        ``GRIDMINER_MP_START`` is not one of fork, spawn, forkserver.
    """
    env = os.environ.get(START_ENV, "").strip()
    if env:
        if env not in ("fork", "spawn", "forkserver"):
            raise ValueError(f"{START_ENV}: expected fork, spawn or forkserver, got {env!r}")
        return env
    if not sys.platform.startswith("linux") or threading.active_count() > 1:
        return "spawn"
    numba = sys.modules.get("numba")
    if numba is not None:
        try:
            numba.threading_layer()
            return "spawn"  # a parallel kernel has run here: its thread pool does not survive a fork
        except ValueError:
            pass
    return "fork"


def _connect(scheduler: str, workers: int):
    """(client, cluster-or-None) for ``"local"`` or an address / scheduler file."""
    distributed = _dask()
    if scheduler == "local":
        import logging

        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                           dashboard_address=":0", silence_logs=logging.ERROR)
        return distributed.Client(cluster), cluster
    if scheduler.endswith(".json"):
        if not Path(scheduler).exists():
            raise ValueError(f"--scheduler: scheduler file {scheduler} does not exist")
        return distributed.Client(scheduler_file=scheduler, timeout="30s"), None
    try:
        return distributed.Client(scheduler, timeout="30s"), None
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--scheduler: cannot connect to the Dask scheduler at {scheduler!r} ({exc})") from exc


def _suspicious(keys, dask_scheduler=None):  # runs on the scheduler
    """How often each task was on a worker that died (the scheduler then reran it)."""
    out = {}
    for k in keys:
        ts = dask_scheduler.tasks.get(k)
        out[k] = 0 if ts is None else int(ts.suspicious)
    return out


def run_processes(chunks, context, n_workers, retries, sink):
    """Run ``chunks`` on a local process pool of ``n_workers`` (see the module docstring)."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    seen = set()
    for fn, items in chunks:  # each task function (and a chunk of its parameters) must reach a worker
        if id(fn) not in seen:
            seen.add(id(fn))
            try:
                pickle.dumps((fn, items[:1]))
            except (pickle.PicklingError, AttributeError, TypeError, ImportError) as exc:
                raise ValueError(f"tasks could not be sent to the worker processes ({type(exc).__name__}: {exc}); task "
                                 "functions and the context must be picklable (functions defined at module level), or "
                                 "use --scheduler serial") from exc
    attempts = {i: 1 for i in range(len(chunks))}
    pending = list(range(len(chunks)))
    window = 4 * n_workers
    while pending:
        pool = ProcessPoolExecutor(max_workers=n_workers, initializer=_set_context, initargs=(context,),
                                   mp_context=multiprocessing.get_context(start_method()))
        broken = False
        running: dict = {}
        try:
            while pending or running:
                while pending and len(running) < window and not broken:
                    i = pending.pop(0)
                    fn, items = chunks[i]
                    running[pool.submit(_run_chunk, fn, items, None, True)] = i
                if not running:
                    break
                finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
                for fut in finished:
                    i = running.pop(fut)
                    try:
                        result = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        _requeue(i, chunks, attempts, retries, pending, sink, "a worker process died")
                        continue
                    except (pickle.PicklingError, AttributeError, TypeError, ImportError) as exc:  # not picklable
                        raise ValueError(f"tasks could not be sent to the worker processes ({type(exc).__name__}: "
                                         f"{exc}); task functions and the context must be picklable (functions "
                                         "defined at module level), or use --scheduler serial") from exc
                    sink.accept(result, attempts[i])
                if broken:  # every other running chunk of this pool is lost as well
                    for fut, i in list(running.items()):
                        try:
                            sink.accept(fut.result(), attempts[i])
                        except BrokenProcessPool:
                            _requeue(i, chunks, attempts, retries, pending, sink, "a worker process died")
                    running.clear()
                    break
        except BaseException:
            _stop_pool(pool)
            raise
        if broken:
            _stop_pool(pool)
        else:
            pool.shutdown(wait=True, cancel_futures=True)


def _stop_pool(pool) -> None:
    """Shut a pool down without waiting, and end its workers: a worker left running would keep
    the interpreter from exiting (concurrent.futures joins its threads at exit)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=5)


def _requeue(i, chunks, attempts, retries, pending, sink, reason):
    items = chunks[i][1]
    if attempts[i] > retries:
        sink.lost(items, f"{reason} ({attempts[i]} attempts)")
        return
    attempts[i] += 1
    sink.report.retried += len(items)
    sink.progress.advance(0)
    pending.append(i)


def run_dask(chunks, context, client, sched, n_workers, retries, sink):
    """Run ``chunks`` on a Dask cluster: ``client``, or one connected to ``sched`` (see the module docstring)."""
    distributed = _dask()
    own = None
    if client is None:
        client, own = _connect(sched, n_workers)
    try:
        ctx = client.scatter(context, broadcast=True, hash=False) if context is not None else None
        attempts = {i: 1 for i in range(len(chunks))}
        future_of = {}

        def submit(i):
            fn, items = chunks[i]
            f = client.submit(_run_chunk, fn, items, ctx, False, pure=False)
            future_of[f.key] = i
            return f

        ac = distributed.as_completed([submit(i) for i in range(len(chunks))])
        unchecked: list = []  # finished futures whose rerun count is not asked yet (one query a second)
        last = time.perf_counter()

        def check(force=False):
            nonlocal last
            if not unchecked or (not force and time.perf_counter() - last < 1.0):
                return
            try:  # the scheduler reran a chunk elsewhere after its worker died: count it as retried
                counts = client.run_on_scheduler(_suspicious, [f.key for f, _ in unchecked])
                for f, i in unchecked:
                    if counts.get(f.key):
                        sink.report.retried += len(chunks[i][1])
            except Exception:  # noqa: BLE001 - counting only
                pass
            for f, _ in unchecked:
                f.release()
            unchecked.clear()
            last = time.perf_counter()

        for fut in ac:
            i = future_of.pop(fut.key)
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost connection: resubmit
                name = type(exc).__name__
                items = chunks[i][1]
                if attempts[i] > retries:
                    sink.lost(items, f"{name}: {exc} ({attempts[i]} attempts)")
                else:
                    attempts[i] += 1
                    sink.report.retried += len(items)
                    ac.add(submit(i))
                continue
            sink.accept(res, attempts[i])
            unchecked.append((fut, i))
            check()
        check(force=True)
    finally:
        if own is not None:
            client.close()
            own.close()
