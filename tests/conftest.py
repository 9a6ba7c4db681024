"""Shared fixtures.

Real data lives in ``../shared/data`` beside the repository (never copied into it). Tests that
need it take the ``shared_data`` fixture and are skipped, with the reason, when it is absent.
The location can be overridden with the ``GRIDMINER_SHARED_DATA`` environment variable.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# Property tests are judged on their examples, not on the machine's speed: a loaded CI host (or a
# numba compile inside the first example) must not turn a passing property into a failure.
settings.register_profile("gridminer", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("gridminer")

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("GRIDMINER_SHARED_DATA") or REPO.parent / "shared" / "data")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path of the shared real-data folder; skips the test when it is missing."""
    if not (SHARED_DATA / "PROVENANCE.md").exists():
        pytest.skip(f"real data not found at {SHARED_DATA} (set GRIDMINER_SHARED_DATA)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def real_store(shared_data, tmp_path_factory):
    """A store built once per test session by importing all of ``../shared/data``.

    Uses the product's own importer (``gridminer.data.import_paths``), so every real-data test
    exercises the same path a user's ``gridminer data import`` does. Read-only by convention:
    tests that modify a store build their own.
    """
    from gridminer import data

    store = tmp_path_factory.mktemp("real_store")
    data.import_paths([shared_data], store=store)
    return store


@pytest.fixture(scope="session")
def real_hourly_all(real_store):
    """The case study's joined hourly table of the whole real store (AS prices, BTC, difficulty, DAM)."""
    from gridminer.casestudy.inputs import ReproduceConfig, load_inputs
    from gridminer.casestudy.market import assemble_hourly

    frames, info = load_inputs(ReproduceConfig(store=str(real_store), fetch=False))
    assert not info["synthetic"]
    return assemble_hourly(frames["ercot_as_prices"], btc_price=frames.get("btc_price"),
                           btc_difficulty=frames.get("btc_difficulty"), dam_spp=frames.get("ercot_dam_spp"))


@pytest.fixture
def store(tmp_path, shared_data):
    """A new store holding one real file, ERCOT's DAM AS prices of 2025 (tests may change it)."""
    from gridminer import data

    s = tmp_path / "store"
    data.import_paths([shared_data / "ercot/as_prices/DAMASMCPC_2025.csv"], store=s)
    return s


def pytest_sessionfinish(session, exitstatus):
    """End any worker process a test left behind, so the run exits when the tests are done."""
    import multiprocessing

    for proc in multiprocessing.active_children():
        proc.terminate()
    for proc in multiprocessing.active_children():
        proc.join(timeout=5)
