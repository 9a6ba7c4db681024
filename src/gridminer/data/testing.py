"""Helpers for test suites that need a store built from the real data in ``../shared/data``."""

from __future__ import annotations

from pathlib import Path

__all__ = ["build_store"]


def build_store(shared_data_dir, store_dir) -> Path:
    """Import every market-data file under ``shared_data_dir`` into a fresh store at ``store_dir``.

    Uses :func:`gridminer.data.import_paths` (the path ``gridminer data import`` takes), so
    tests exercise the product's importer. About 10 s for all of shared/data (seven NP4-180-ER
    workbooks dominate). Use it from a session-scoped fixture::

        @pytest.fixture(scope="session")
        def real_store(shared_data, tmp_path_factory):
            return build_store(shared_data, tmp_path_factory.mktemp("real_store"))

    Returns
    -------
    pathlib.Path
        ``store_dir``, ready for ``gridminer.data.load(..., store=store_dir)``.
    """
    from gridminer.data import import_paths

    store_dir = Path(store_dir)
    import_paths([Path(shared_data_dir)], store=store_dir)
    return store_dir
