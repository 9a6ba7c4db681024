"""gridminer: frequency regulation by cryptocurrency-mining loads.

Implements and extends El Helou, Menati & Xie, "Physical and Economic Viability of
Cryptocurrency Mining for Provision of Frequency Regulation: A Real-World Texas Case Study"
(arXiv 2303.09081).

Layout (one module per concept, pvlib-style):

- :mod:`gridminer.mining` -- energy per BTC, block subsidy, hashprice, mining rate of return.
- :mod:`gridminer.participation` -- day-ahead rewards, worth factors, optimal capacities.
- :mod:`gridminer.reference` -- LP reference solutions (HiGHS) used by tests and benchmarks.
- :mod:`gridminer.dispatch` -- 4-second integral droop control and regulation allocation.
- :mod:`gridminer.data` -- every file and network read, the local DuckDB/Parquet store.
- :mod:`gridminer.casestudy` -- backtests, sweeps, figures and the paper reproduction.
- :mod:`gridminer.dynamics` -- system frequency after a generation loss.

The submodules load on first use: ``import gridminer`` is cheap, and
``gridminer.mining.energy_per_btc_mwh(...)`` works right after it.

Computation modules never read files or the network; :mod:`gridminer.data` never computes
economics.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gridminer")  # single source: [project] version in pyproject.toml
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

_SUBMODULES = ("casestudy", "clearing", "config", "data", "dispatch", "dynamics", "events", "mining", "participation", "products",
               "reference", "site", "studies")


def __getattr__(name: str):
    """Import ``gridminer.<name>`` on first access (any public subpackage or module)."""
    if name.startswith("_"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    try:
        module = importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise  # the submodule exists but one of its own imports is missing
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = module
    return module


def __dir__():
    return sorted([*globals(), *_SUBMODULES])
