"""Market data: ERCOT and Bitcoin series from their native formats into a local store.

Python API (the CLI ``gridminer data ...`` mirrors it):

- :func:`import_paths` - files, folders or zips into the store (formats recognised by content);
- :func:`load` - one series as a tidy DataFrame, ``[start, end)``, sorted;
- :func:`status` - per series first/last interval, rows, missing intervals, sources;
  :func:`stored_span` - a series' first/last interval from the manifest alone;
- :func:`fetch` - download from the publishers and import (needs the ``fetch`` extra);
- :func:`value_as_of`, :func:`network_as_of` - the latest Bitcoin value at or before a date;
- derived series (:mod:`gridminer.data.derived`): :func:`btc_price_hourly`,
  :func:`btc_difficulty_daily`, :func:`btc_difficulty_hourly`.

Series and columns (all time stamps tz-aware UTC, ``datetime64[ns, UTC]``):

==========================  ================================================================
series                      columns
==========================  ================================================================
ercot_as_prices             interval_start_utc, interval_end_utc, product, price_usd_per_mw
ercot_as_plan               interval_start_utc, interval_end_utc, product, quantity_mw
ercot_as_procured           interval_start_utc, interval_end_utc, product, quantity_mw
ercot_regulation_deployed   interval_start_utc, interval_end_utc, product, deployed_mw
ercot_dam_spp               interval_start_utc, interval_end_utc, settlement_point, price_usd_per_mwh
ercot_rtm_spp               interval_start_utc, interval_end_utc, settlement_point, price_usd_per_mwh
btc_price                   date, price_usd
btc_difficulty              date, difficulty
btc_hashrate                date, hashrate_th_per_s
btc_miners_revenue          date, revenue_usd
btc_difficulty_retargets    retarget_utc, height, difficulty
==========================  ================================================================

Readers of single files are in :mod:`gridminer.data.ercot` and :mod:`gridminer.data.bitcoin`;
the ERCOT hour-ending / DST convention is handled once, in :mod:`gridminer.data.timestamps`.
"""

from __future__ import annotations

from gridminer._deprecation import moved_names
from gridminer.data._common import DataFormatError
from gridminer.data.asof import network_as_of, value_as_of
from gridminer.data.derived import btc_difficulty_daily, btc_difficulty_hourly, btc_price_hourly, daily_on_hours
from gridminer.data.pipeline import SERIES, fetch, import_paths, load, status, stored_span
from gridminer.data.store import ImportReport, store_path

__all__ = [
    "SERIES",
    "DataFormatError",
    "ImportReport",
    "btc_difficulty_daily",
    "btc_difficulty_hourly",
    "btc_price_hourly",
    "daily_on_hours",
    "fetch",
    "import_paths",
    "load",
    "network_as_of",
    "status",
    "stored_span",
    "store_path",
    "value_as_of",
]


# block_subsidy_hourly reads nothing: it moved to gridminer.mining (imported only when the old
# name is asked for, so gridminer.data never loads it otherwise).
__getattr__ = moved_names(__name__, {"block_subsidy_hourly": "gridminer.mining:block_subsidy_hourly"})
