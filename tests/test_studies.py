"""The study runner: keys, resume, failures, serial = local processes = Dask cluster, lost workers.

The Dask tests use one in-process ``distributed.LocalCluster(n_workers=2, processes=True)``
for the module; the task functions of this file are pickled by value so the worker
processes need not import the test module.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gridminer.studies import (
    StudyStore,
    Task,
    canonical_json,
    run_study,
    task_key,
    task_seed,
)
from gridminer.studies.runner import DaskMissingError

REPO = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------------------ task functions
def seeded(params, ctx):
    """A seeded task: its numbers depend only on its parameters (and the context)."""
    rng = np.random.default_rng(task_seed(params, "seeded"))
    x = rng.standard_normal(int(params["n"]))
    return {"mean": float(x.mean()), "max": float(x.max()), "offset": ctx, "pid": os.getpid()}


def kill_once(params, ctx):
    """SIGKILLs its own process the first time task 3 runs (a marker file remembers)."""
    marker = Path(ctx) / "killed"
    if params["i"] == 3 and not marker.exists():
        marker.write_text("x")
        os.kill(os.getpid(), signal.SIGKILL)
    with open(Path(ctx) / "ran.log", "a") as fh:
        fh.write(f"{params['i']}\n")
    return {"y": params["i"] * 10}


def fails_on_five(params, ctx):
    if params["i"] == 5:
        raise RuntimeError("bad input for five")
    return [{"y": params["i"]}, {"y": -params["i"]}]


def _frame(out, study, keys=None):
    s = StudyStore(out)
    s.open(study)
    return s.read(keys).drop(columns=["pid"], errors="ignore").sort_values("task_key").reset_index(drop=True)


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed", reason="dask[distributed] (extra 'parallel') not installed")
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    import logging

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=logging.CRITICAL)
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


# ------------------------------------------------------------------------------------- keys
def test_task_key_is_canonical_and_stable():
    a = task_key("s", {"b": 1.0, "a": [1, 2], "c": np.float64(-0.0)})
    b = task_key("s", {"c": 0.0, "a": (1, 2), "b": np.int64(1)})  # order, tuple, numpy types, -0.0
    assert a == b
    assert canonical_json({"b": 1.5, "a": [1, 2.0], "c": -0.0}) == '{"a":[1,2],"b":1.5,"c":0}'
    # the hash of the canonical text: a changed canonicalisation would orphan every stored study
    import hashlib

    assert task_key("s", {"x": 1}) == hashlib.sha256(b's\n{"x":1}').hexdigest()[:24]
    assert task_key("s", {"x": 1}) != task_key("t", {"x": 1})
    with pytest.raises(ValueError, match="params.x: nan is not a finite number"):
        task_key("s", {"x": float("nan")})
    with pytest.raises(ValueError, match="params.p: PosixPath is not a JSON value"):
        task_key("s", {"p": Path(".")})
    assert task_seed({"n": 3}, "seeded") == task_seed(task_key("seeded", {"n": 3}))


# ------------------------------------------------------------------------- resume / failures
def test_failed_task_is_reported_with_params_and_the_study_goes_on(tmp_path):
    tasks = [Task(fails_on_five, {"i": i}) for i in range(8)]
    r = run_study(tasks, tmp_path, study="f", scheduler="serial", progress=False)
    assert (r.computed, r.failed, r.missing, r.exit_code) == (7, 1, 1, 1)
    assert r.failures[0]["params"] == {"i": 5}
    assert r.failures[0]["error"].startswith("RuntimeError: bad input for five (test_studies.py:")
    df = _frame(tmp_path, "f")
    assert len(df) == 14 and sorted(df["i"].unique()) == [0, 1, 2, 3, 4, 6, 7]
    # the rerun tries the failed task again (and only it)
    r2 = run_study(tasks, tmp_path, study="f", scheduler="serial", progress=False)
    assert (r2.already_done, r2.computed, r2.failed) == (7, 0, 1)
    assert len(_frame(tmp_path, "f")) == 14


def test_second_run_of_a_finished_study_computes_nothing(tmp_path):
    tasks = [Task(seeded, {"n": n}) for n in range(1, 13)]
    r1 = run_study(tasks, tmp_path, study="seeded", context=0.5, workers=2, progress=False)
    assert (r1.computed, r1.missing, r1.executor) == (12, 0, "processes")
    before = sorted(p.name for p in (tmp_path / "parts").iterdir())
    lines = (tmp_path / "manifest.jsonl").read_text().count("\n")
    r2 = run_study(tasks, tmp_path, study="seeded", context=0.5, workers=2, progress=False)
    assert (r2.already_done, r2.computed, r2.chunks, r2.exit_code) == (12, 0, 0, 0)
    assert sorted(p.name for p in (tmp_path / "parts").iterdir()) == before
    assert (tmp_path / "manifest.jsonl").read_text().count("\n") == lines
    # a larger grid computes only the new tasks; no row is duplicated
    r3 = run_study(tasks + [Task(seeded, {"n": 40})], tmp_path, study="seeded", context=0.5, workers=2, progress=False)
    assert (r3.already_done, r3.computed) == (12, 1)
    df = _frame(tmp_path, "seeded")
    assert len(df) == 13 and df["task_key"].is_unique


def test_interrupted_study_resumes(tmp_path):
    tasks = [Task(seeded, {"n": n}) for n in range(1, 21)]
    r = run_study(tasks, tmp_path, study="seeded", context=0.0, scheduler="serial", chunk_size=1, progress=False,
                  max_tasks=7)
    assert (r.computed, r.missing, r.exit_code) == (7, 13, 1)
    # a crash between a part and its manifest line leaves an orphan part: ignored, then removed
    orphan = tmp_path / "parts" / "deadbeef.parquet"
    pd.DataFrame({"task_key": [r.keys[10]], "mean": [99.0]}).to_parquet(orphan)
    with open(tmp_path / "manifest.jsonl", "a") as fh:
        fh.write('{"key": "torn')  # a torn last line
    r2 = run_study(tasks, tmp_path, study="seeded", context=0.0, workers=2, progress=False)
    assert (r2.already_done, r2.computed, r2.missing) == (7, 13, 0)
    assert not orphan.exists()
    resumed = _frame(tmp_path, "seeded")
    clean = tmp_path / "clean"
    run_study(tasks, clean, study="seeded", context=0.0, scheduler="serial", progress=False)
    pd.testing.assert_frame_equal(resumed, _frame(clean, "seeded"))


def test_killed_study_process_resumes(tmp_path):
    """The whole study process is killed (SIGKILL) mid-run; the same command finishes it."""
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_studies import seeded
        from gridminer.studies import Task, run_study
        def slow(p, c):
            time.sleep(0.15)
            return seeded(p, c)
        run_study([Task(slow, {{"n": n}}) for n in range(1, 41)], {str(tmp_path)!r}, study="seeded",
                  context=0.0, scheduler="serial", chunk_size=1, progress=False)
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    manifest = tmp_path / "manifest.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and (not manifest.exists() or manifest.read_text().count("\n") < 5):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_before = manifest.read_text().count("\n")
    assert 5 <= n_before < 40
    # same study: functions are keyed by parameters, so the resumed run may use another function object
    tasks = [Task(seeded, {"n": n}) for n in range(1, 41)]
    r = run_study(tasks, tmp_path, study="seeded", context=0.0, scheduler="serial", progress=False)
    assert r.already_done == n_before and r.computed == 40 - n_before and r.missing == 0
    df = _frame(tmp_path, "seeded")
    assert len(df) == 40 and df["task_key"].is_unique


def test_directory_of_another_study_is_refused(tmp_path):
    run_study([Task(seeded, {"n": 1})], tmp_path, study="seeded", context=0.0, scheduler="serial", progress=False)
    from gridminer.studies import StudyDirectoryError

    with pytest.raises(StudyDirectoryError, match="holds study 'seeded', not 'other'"):
        run_study([Task(seeded, {"n": 1})], tmp_path, study="other", context=0.0, scheduler="serial", progress=False)


def test_worker_process_killed_in_the_local_pool(tmp_path):
    tasks = [Task(kill_once, {"i": i}) for i in range(12)]
    r = run_study(tasks, tmp_path / "s", study="k", context=str(tmp_path), workers=2, chunk_size=2, progress=False)
    assert (r.computed, r.failed, r.missing) == (12, 0, 0)
    assert r.retried >= 2  # the chunk of the killed worker (and any other lost with the pool)
    df = _frame(tmp_path / "s", "k")
    assert sorted(df["i"]) == list(range(12)) and sorted(df["y"]) == [10 * i for i in range(12)]


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_local_pool_results_equal_serial_for_each_start_method(tmp_path, monkeypatch, method):
    monkeypatch.setenv("GRIDMINER_MP_START", method)
    tasks = [Task(seeded, {"n": n}) for n in range(1, 13)]
    run_study(tasks, tmp_path / "serial", study="seeded", context=0.5, scheduler="serial", progress=False)
    r = run_study(tasks, tmp_path / "procs", study="seeded", context=0.5, workers=2, chunk_size=2, progress=False)
    assert (r.executor, r.computed, r.missing) == ("processes", 12, 0)
    pd.testing.assert_frame_equal(_frame(tmp_path / "serial", "seeded"), _frame(tmp_path / "procs", "seeded"))


def test_bad_start_method_or_workers_are_refused_before_the_directory_exists(tmp_path, monkeypatch):
    tasks = [Task(seeded, {"n": 1})]
    monkeypatch.setenv("GRIDMINER_MP_START", "threads")
    with pytest.raises(ValueError, match="GRIDMINER_MP_START: expected fork, spawn or forkserver"):
        run_study(tasks, tmp_path / "a", study="seeded", context=0.0, progress=False)
    monkeypatch.delenv("GRIDMINER_MP_START")
    with pytest.raises(ValueError, match="--workers: expected a positive number, got 0"):
        run_study(tasks, tmp_path / "a", study="seeded", context=0.0, workers=0, progress=False)
    assert not (tmp_path / "a").exists()


def test_start_method_forks_only_when_safe(monkeypatch):
    import threading

    from gridminer.studies.executors import start_method

    monkeypatch.setenv("GRIDMINER_MP_START", "threads")
    with pytest.raises(ValueError, match="GRIDMINER_MP_START: expected fork, spawn or forkserver, got 'threads'"):
        start_method()
    monkeypatch.setenv("GRIDMINER_MP_START", "spawn")
    assert start_method() == "spawn"
    monkeypatch.delenv("GRIDMINER_MP_START")
    if threading.active_count() == 1 and sys.platform.startswith("linux"):
        import numba

        try:
            numba.threading_layer()
            parallel_ran = True
        except ValueError:
            parallel_ran = False
        assert start_method() == ("spawn" if parallel_ran else "fork")
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:  # another thread is running: its locks would stay locked in a forked child
        assert start_method() == "spawn"
    finally:
        stop.set()
        t.join()


# ------------------------------------------------------------------------------------- Dask
def test_dask_cluster_gives_the_serial_results(tmp_path, dask_client):
    tasks = [Task(seeded, {"n": n}) for n in range(1, 31)]
    run_study(tasks, tmp_path / "serial", study="seeded", context=1.5, scheduler="serial", progress=False)
    r = run_study(tasks, tmp_path / "dask", study="seeded", context=1.5, client=dask_client, chunk_size=4,
                  progress=False)
    assert (r.executor, r.computed, r.missing) == ("dask", 30, 0)
    run_study(tasks, tmp_path / "procs", study="seeded", context=1.5, workers=2, chunk_size=3, progress=False)
    a, b, c = (_frame(tmp_path / d, "seeded") for d in ("serial", "dask", "procs"))
    pd.testing.assert_frame_equal(a, b)
    pd.testing.assert_frame_equal(a, c)
    # both worker processes took part
    s = StudyStore(tmp_path / "dask")
    s.open("seeded")
    assert s.read()["pid"].nunique() == 2


def test_dask_worker_killed_mid_study_every_task_exactly_once(tmp_path, dask_client):
    tasks = [Task(kill_once, {"i": i}) for i in range(10)]
    r = run_study(tasks, tmp_path / "s", study="k", context=str(tmp_path), client=dask_client, chunk_size=2,
                  progress=False)
    assert (tmp_path / "killed").exists()
    assert (r.computed, r.failed, r.missing, r.exit_code) == (10, 0, 0, 0)
    assert r.retried >= 2
    df = _frame(tmp_path / "s", "k")
    assert sorted(df["i"]) == list(range(10)) and df["task_key"].is_unique
    # the rerun computes nothing
    r2 = run_study(tasks, tmp_path / "s", study="k", context=str(tmp_path), client=dask_client, progress=False)
    assert (r2.already_done, r2.computed) == (10, 0)


def test_dask_named_but_missing_is_one_line(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_dask(name, *a, **k):
        if name == "distributed" or name.startswith("distributed."):
            raise ImportError("No module named 'distributed'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(DaskMissingError, match=r"pip install 'gridminer\[parallel\]'"):
        run_study([Task(seeded, {"n": 1})], tmp_path, study="s", scheduler="tcp://127.0.0.1:1", progress=False)
    monkeypatch.setenv("GRIDMINER_SCHEDULER", "local")
    with pytest.raises(DaskMissingError):
        run_study([Task(seeded, {"n": 1})], tmp_path, study="s", progress=False)
    assert not (tmp_path / "manifest.jsonl").exists()


def test_cli_bad_input_exits_2_and_names_the_option(tmp_path):
    from typer.testing import CliRunner

    from gridminer.cli import app

    res = CliRunner().invoke(app, ["simulate", "montecarlo", "--out", str(tmp_path), "--traces", "0"])
    assert res.exit_code == 2 and "--traces: expected a positive integer" in res.output
    res = CliRunner().invoke(app, ["simulate", "contingencies", "--out", str(tmp_path), "--beta", "x",
                                   "--raw", str(tmp_path / "a.raw")])
    assert res.exit_code == 2 and "--raw/--dyr: give both files or neither" in res.output


def test_manifest_lines_are_json_with_params(tmp_path):
    run_study([Task(seeded, {"n": 2})], tmp_path, study="seeded", context=0.0, scheduler="serial", progress=False)
    e = json.loads((tmp_path / "manifest.jsonl").read_text().splitlines()[0])
    assert e["status"] == "done" and e["params"] == {"n": 2} and e["key"] == task_key("seeded", {"n": 2})
    head = json.loads((tmp_path / "study.json").read_text())
    assert head["study"] == "seeded" and "gridminer_version" in head


def test_unpicklable_task_function_is_a_clear_error(tmp_path):
    tasks = [Task(lambda p, c: {"a": 1}, {"i": i}) for i in range(4)]
    with pytest.raises(ValueError, match="task functions and the context must be picklable"):
        run_study(tasks, tmp_path, study="pk", workers=2, progress=False)
    # in-process it runs
    assert run_study(tasks, tmp_path, study="pk", scheduler="serial", progress=False).computed == 4
