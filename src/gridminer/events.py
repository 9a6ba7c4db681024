"""Documented ERCOT grid-stress events: the storm window and the emergency / conservation dates.

Pure data with sources, so every output that leans on "stress" or "the storm" can say which
dates it used and where they come from. Dates are Central-time operating days.

Winter Storm Uri
    :data:`URI_WINDOW` = operating days 2021-02-14 .. 2021-02-19 (end exclusive 2021-02-20).
    Generation began tripping on Feb 14 (frozen wind turbines, limited gas supply); ERCOT
    declared EEA 3 at about 01:25 on Feb 15 and said on Feb 19 it would leave emergency
    conditions that morning (ERCOT news release "ERCOT will end emergency conditions today",
    2021-02-19, http://www.ercot.com/news/release?id=ee7cd076-09b9-39da-a9ba-4287028dc3eb;
    EEA 3 declaration: https://www.fox7austin.com/news/ercot-issues-emergency-alert-regarding-power-usage-amid-winter-storm).

Stress events (:data:`STRESS_EVENTS`)
    ERCOT Energy Emergency Alerts and conservation appeals/alerts, each with a public source;
    only dates that could be sourced are listed (the list is not exhaustive: ERCOT has called
    for conservation "more than four dozen times since 2008").
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["STRESS_EVENTS", "URI_SOURCE", "URI_WINDOW", "eea_days", "in_window", "stress_days"]

#: Winter Storm Uri, Central-time operating days [start, end) -- 2021-02-14 .. 2021-02-19.
URI_WINDOW = ("2021-02-14", "2021-02-20")
#: Where :data:`URI_WINDOW` comes from.
URI_SOURCE = ("ERCOT news release 2021-02-19 'ERCOT will end emergency conditions today' "
              "(http://www.ercot.com/news/release?id=ee7cd076-09b9-39da-a9ba-4287028dc3eb); EEA 3 declared "
              "2021-02-15 01:25 (https://www.fox7austin.com/news/ercot-issues-emergency-alert-regarding-power-usage-amid-winter-storm); "
              "generation outages from 2021-02-14 (https://cityofallen.org/CivicAlerts.aspx?AID=3956)")

#: (first day, last day inclusive, kind, source URL) of documented ERCOT stress events.
STRESS_EVENTS = (
    ("2019-08-13", "2019-08-13", "EEA 1", "http://herald-zeitung.com/community_alert/article_e7fb9c24-be0c-11e9-b4ae-cb023bd1903c.html"),
    ("2021-02-15", "2021-02-19", "EEA 3 (Winter Storm Uri, rotating outages)",
     "http://www.ercot.com/news/release?id=ee7cd076-09b9-39da-a9ba-4287028dc3eb"),
    ("2021-04-13", "2021-04-13", "conservation call", "https://www.tvec.net/2021/04/13/"),
    ("2021-06-14", "2021-06-18", "conservation alert (forced outages)",
     "https://www.timesrecordnews.com/story/news/2021/06/15/ercot-calls-power-outages-unusual-time-year/7703952002/"),
    ("2022-07-11", "2022-07-11", "conservation appeal",
     "https://austinenergy.com/about/news/news-releases/2022/ercot-issues-conservation-appeal-monday-during-peak-hours"),
    ("2022-07-13", "2022-07-13", "conservation appeal", "https://www.tvec.net/ercot-calls-for-energy-conservation-july-13/"),
    ("2023-09-06", "2023-09-06", "EEA 2",
     "https://www.tpr.org/environment/2023-09-06/the-texas-power-grid-is-on-the-brink-again-as-ercot-issues-emergency-alert-through-9pm-tonight"),
)


def in_window(local_date, window=URI_WINDOW) -> np.ndarray:
    """True for operating days in ``window`` = (start, end exclusive) [bool array]."""
    d = pd.to_datetime(pd.Series(local_date)).to_numpy()
    return np.asarray((d >= np.datetime64(window[0])) & (d < np.datetime64(window[1])))


def stress_days(events=STRESS_EVENTS) -> pd.DatetimeIndex:
    """Every operating day covered by ``events`` (naive dates)."""
    days = [pd.date_range(a, b, freq="D") for a, b, *_ in events]
    return pd.DatetimeIndex(np.concatenate([d.to_numpy() for d in days])).unique().sort_values()


def eea_days(events=STRESS_EVENTS) -> pd.DatetimeIndex:
    """Operating days of the listed Energy Emergency Alerts (kind starting with "EEA"), naive dates."""
    return stress_days(tuple(e for e in events if str(e[2]).startswith("EEA")))
