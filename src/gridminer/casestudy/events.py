"""Documented ERCOT grid-stress events (re-exported from :mod:`gridminer.events`, where they live so
that the site engine can state them too)."""

from gridminer.events import STRESS_EVENTS as STRESS_EVENTS
from gridminer.events import URI_SOURCE as URI_SOURCE
from gridminer.events import URI_WINDOW as URI_WINDOW
from gridminer.events import in_window as in_window
from gridminer.events import stress_days as stress_days

__all__ = ["STRESS_EVENTS", "URI_SOURCE", "URI_WINDOW", "in_window", "stress_days"]
