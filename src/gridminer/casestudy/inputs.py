"""Inputs of the case study: its settings (:class:`ReproduceConfig`), the one place that reads
data (:func:`load_inputs`), the joined hourly tables and their deployment rates.

:func:`load_inputs` imports ``--data DIR`` into the store first
(:func:`gridminer.data.import_paths`), then reads each series with :func:`gridminer.data.load`.
When the store lacks the AS prices it tries the data layer's fetch, and stops with
:class:`MissingDataError` (naming ``--data DIR`` and ``--demo``) when that is impossible.
``demo=True`` uses :func:`gridminer.casestudy.demo.synthetic_market` instead.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import Field, field_validator, model_validator

from gridminer.config import Config

__all__ = ["MissingDataError", "ReproduceConfig", "data_span", "deployment_for", "hourly_tables", "load_inputs"]

_SERIES = ("ercot_as_prices", "ercot_dam_spp", "btc_price", "btc_difficulty", "ercot_as_procured", "ercot_as_plan",
           "ercot_regulation_deployed")



class MissingDataError(ValueError):
    """The store lacks data the case study needs and it could not be fetched."""


class ReproduceConfig(Config):
    """Settings of ``gridminer reproduce`` (saved resolved as ``OUT/config.toml``).

    Defaults are the paper's case-study assumptions: Jan 2019 – Dec 2022, fixed
    150 MWh/BTC, electricity 5 ¢/kWh, historical BTC, scenarios $20k and $100k, sweeps
    $20k–$100k, Table I year 2022, Table II at difficulty 39.35e12 and 6.25 BTC/block.
    """

    data_dir: str | None = Field(None, description="folder imported into the store before running")
    store: str | None = Field(None, description="store folder (default: $GRIDMINER_STORE or the user cache)")
    demo: bool = Field(False, description="run on the seeded SYNTHETIC market instead of the store")
    fetch: bool = Field(True, description="download missing series with the data layer's fetch")
    seed: int = 2023
    start: str = Field("2019-01-01", description="analysis span start (local operating day, inclusive)")
    end: str = Field("2023-01-01", description="analysis span end (exclusive)")
    split: str = Field("2021-02-01", description="before/after split of Fig. max_reward")
    table1_year: int = 2022
    capacity_mw: float = Field(10.0, gt=0, description="facility capacity for the backtest [MW]")
    btc_price_usd: float | None = Field(None, description="fixed BTC price; unset = historical")
    mwh_per_btc: float = Field(150.0, gt=0)
    efficiency_j_per_th: float | None = Field(None, gt=0, description="machine efficiency [J/TH]: energy per BTC from it, "
                                              "the hourly difficulty and the subsidy by date; unset = the fixed mwh_per_btc")
    electricity_usd_per_mwh: float = Field(50.0, description="flat electricity price [$/MWh] (5 ¢/kWh)")
    electricity_source: str = Field("flat", description="'flat' or 'dam' (hourly DAM price at settlement_point)")
    settlement_point: str = "HB_HUBAVG"
    deployment: str = Field("auto", description="auto | measured | paper_2022_flat | flat | dispatch")
    frequency_trace: str | None = Field(None, description="deployment='dispatch': measured frequency file "
                                        "(timestamp, frequency_hz); unset = seeded SYNTHETIC trace")
    dispatch_hours: int = Field(24, ge=1, description="deployment='dispatch' without a trace: hours of synthetic frequency")
    dispatch_ramp_share_per_s: float = Field(0.2, gt=0, description="facility ramp [share of capacity per s] in the dispatch run")
    eps_up: float = Field(-0.16, le=0, ge=-1)
    eps_dn: float = Field(0.25, ge=0, le=1)
    scenario_btc_usd: list[float] = [20000.0, 100000.0]
    sweep_btc_usd: list[float] = [float(x) for x in range(20000, 100001, 5000)]
    sweep_mwh_per_btc: list[float] = [100.0, 150.0, 200.0, 250.0]
    sweep_electricity_usd_per_mwh: list[float] = [30.0, 50.0, 70.0, 100.0]
    price_thresholds_usd_per_mw: list[float] = [5.0, 10.0, 25.0, 50.0, 100.0, 250.0, 500.0, 1000.0, 5000.0]
    machines: dict[str, float] = {"Antminer S19 XP": 21.5, "Antminer S19j Pro": 29.5}
    table2_difficulty: float = 39.35e12
    table2_subsidy_btc: float = 6.25
    example_start: str = "2022-06-28"
    example_end: str = "2022-07-03"
    oos_method: str = Field("trailing_days", description="out-of-sample rule: trailing_days | same_month_previous_year")
    window_days: int = Field(28, ge=1)
    min_days: int = Field(7, ge=1)
    cvar_alpha: float = Field(0.9, gt=0, lt=1)
    risk_aversion: float = Field(0.5, ge=0)
    cvar_step: float = Field(0.1, gt=0, le=1)
    bootstrap_seed: int = Field(2023, description="seed of the block bootstrap (by operating day) of every headline mean")
    bootstrap_replicates: int = Field(2000, ge=100, description="bootstrap replicates")
    engines: bool = Field(True, description="compute the dispatch (paper II.C) and frequency (IV.B) sections")
    regulation_trace: str | None = Field(None, description="measured 4-s regulation series (timestamp, frequency_hz, "
                                         "deployed_mw) for the ramp estimate of Fig. freq_reg; unset = missing")

    @field_validator("electricity_source")
    @classmethod
    def _elec(cls, v):
        if v not in ("flat", "dam"):
            raise ValueError("must be 'flat' or 'dam'")
        return v

    @field_validator("oos_method")
    @classmethod
    def _oos(cls, v):
        if v not in ("trailing_days", "same_month_previous_year"):
            raise ValueError("must be 'trailing_days' or 'same_month_previous_year'")
        return v

    @field_validator("start", "end", "split", "example_start", "example_end")
    @classmethod
    def _operating_day(cls, v, info):
        """Spans are whole ERCOT operating days (Central time): a bare ISO date, parsed as
        everywhere else in gridminer (:func:`gridminer.data.timestamps.market_time_utc`)."""
        import datetime

        from gridminer.data.timestamps import market_time_utc

        try:
            day = datetime.date.fromisoformat(str(v).strip())
        except ValueError:
            raise ValueError(f"expected an operating day YYYY-MM-DD (Central time), got {v!r}") from None
        market_time_utc(day.isoformat(), info.field_name)
        return day.isoformat()

    @model_validator(mode="after")
    def _span_order(self):
        if self.end <= self.start:
            raise ValueError(f"end: the analysis span {self.start}..{self.end} is empty (end is exclusive)")
        if self.example_end <= self.example_start:
            raise ValueError(f"example_end: the example span {self.example_start}..{self.example_end} is empty")
        return self

    @field_validator("deployment")
    @classmethod
    def _dep(cls, v):
        if v not in ("auto", "measured", "paper_2022_flat", "flat", "dispatch"):
            raise ValueError("must be one of auto, measured, paper_2022_flat, flat, dispatch")
        return v


def load_inputs(cfg: ReproduceConfig, *, console=None, progress: bool = False) -> tuple[dict, dict]:
    """Read every series the case study uses (the single data-access point of the pipeline).

    Returns
    -------
    frames : dict
        Series name -> DataFrame in :func:`gridminer.data.load` shape (absent series omitted).
    info : dict
        ``synthetic`` (bool), ``store`` (path or None), ``imported`` (files), ``absent``
        (series not in the store), ``fetched`` (series downloaded).

    Raises
    ------
    MissingDataError
        No AS prices in the store and they could not be fetched.
    """
    if cfg.demo:
        from gridminer.casestudy.demo import synthetic_market

        return synthetic_market(cfg.seed, cfg.start, cfg.end), {"synthetic": True, "store": None, "imported": [],
                                                                "absent": [], "fetched": []}
    from gridminer import data

    info = {"synthetic": False, "store": None, "imported": [], "absent": [], "fetched": []}
    if cfg.data_dir is not None:
        if not Path(cfg.data_dir).exists():
            raise FileNotFoundError(f"--data {cfg.data_dir}: no such folder")
        rep = data.import_paths([cfg.data_dir], store=cfg.store, progress=progress, console=console)
        info["imported"] = [r.get("source") for r in getattr(rep, "imported", [])]
    info["store"] = str(data.store_path(cfg.store)) if hasattr(data, "store_path") else cfg.store
    frames = {}
    for series in _SERIES:
        try:
            frames[series] = data.load(series, store=cfg.store)
        except LookupError:
            info["absent"].append(series)
    need = [x for x in ("ercot_as_prices", "btc_price", "btc_difficulty") if x not in frames]
    offline = os.environ.get("GRIDMINER_OFFLINE", "") not in ("", "0")
    can_fetch = cfg.fetch and not offline and hasattr(data, "fetch")
    if need and can_fetch:
        info["fetch_errors"] = {}
        for series in need:
            if console is not None:
                console.print(f"store lacks {series}: fetching {cfg.start}..{cfg.end} from the publisher", highlight=False)
            try:
                data.fetch(series, cfg.start, cfg.end, store=cfg.store)  # no nested live display inside the stage bars
                frames[series] = data.load(series, store=cfg.store)
                info["fetched"].append(series)
                info["absent"].remove(series)
            except Exception as exc:
                info["fetch_errors"][series] = str(exc)
                if series == "ercot_as_prices":
                    raise MissingDataError(_no_data_message(cfg, f"fetching it failed: {exc}")) from exc
    elif "ercot_as_prices" in need:
        why = "fetching is disabled (--no-fetch or GRIDMINER_OFFLINE)" if (not cfg.fetch or offline) else "no fetcher"
        raise MissingDataError(_no_data_message(cfg, why))
    return frames, info


def deployment_for(cfg: ReproduceConfig, hourly_all: pd.DataFrame):
    """Deployment rates (:class:`~gridminer.casestudy.deployment.DeploymentRates`) for the whole
    table under ``cfg.deployment`` (``dispatch``: run the dispatch engine on the configured or a
    seeded SYNTHETIC frequency trace)."""
    from gridminer.casestudy.deployment import deployment_rates

    if cfg.deployment != "dispatch":
        return deployment_rates(hourly_all, cfg.deployment, eps_up=cfg.eps_up, eps_dn=cfg.eps_dn)
    from gridminer import dispatch

    if cfg.frequency_trace is not None:
        from gridminer.data.traces import read_frequency_trace

        freq, synthetic = read_frequency_trace(cfg.frequency_trace), False
    else:
        freq, synthetic = dispatch.synthetic_frequency(cfg.dispatch_hours * 900, seed=cfg.seed), True
    c = cfg.capacity_mw
    fleet = dispatch.Fleet(name=["facility"], c_up_mw=[c], c_dn_mw=[c], ramp_up_mw_per_s=[c * cfg.dispatch_ramp_share_per_s],
                           ramp_dn_mw_per_s=[c * cfg.dispatch_ramp_share_per_s])
    rates = deployment_rates(hourly_all, "dispatch", frequency_hz=freq, fleet=fleet, synthetic=synthetic)
    if synthetic:
        from dataclasses import replace

        rates = replace(rates, description=rates.description.replace(
            "on a frequency trace", f"on a SYNTHETIC {cfg.dispatch_hours}-h frequency trace (seed {cfg.seed})"))
    return rates


def _no_data_message(cfg: ReproduceConfig, why: str) -> str:
    return (
        f"the store{' at ' + cfg.store if cfg.store else ''} has no ERCOT ancillary-service prices "
        f"(series ercot_as_prices) and {why}. Import the public data with "
        f"`gridminer reproduce --data DIR` (e.g. --data ../shared/data), or try the tool on a "
        f"synthetic market with `gridminer reproduce --demo`."
    )


def hourly_tables(cfg: ReproduceConfig, frames: dict):
    """The joined hourly table of all the data, its deployment rates, and both for the analysis
    span ``[cfg.start, cfg.end)`` (operating days).

    Returns
    -------
    hourly_all, dep_all, hourly, dep
    """
    from gridminer.casestudy.market import assemble_hourly

    procured = frames.get("ercot_as_procured", frames.get("ercot_as_plan"))
    hourly_all = assemble_hourly(
        frames["ercot_as_prices"], btc_price=frames.get("btc_price"), btc_difficulty=frames.get("btc_difficulty"),
        dam_spp=frames.get("ercot_dam_spp"), as_procured=procured,
        regulation_deployed=frames.get("ercot_regulation_deployed"), settlement_point=cfg.settlement_point,
    )
    dep_all = deployment_for(cfg, hourly_all)
    day = hourly_all["local_date"]
    mask = np.asarray((day >= pd.Timestamp(cfg.start)) & (day < pd.Timestamp(cfg.end)))
    return hourly_all, dep_all, hourly_all.loc[mask], dep_all.subset(mask)


def data_span(frames: dict, hourly: pd.DataFrame) -> dict:
    """First/last time and rows of every input series (per product for AS tables) and of the
    hourly table's main columns; series absent from the store are listed as not available."""
    from gridminer.casestudy.market import span_of

    out = {}
    for series, df in frames.items():
        if not len(df):
            continue
        tcol = "interval_start_utc" if "interval_start_utc" in df else "date"
        t = pd.to_datetime(df[tcol], utc=True)
        entry = {"first": t.min().isoformat(), "last": t.max().isoformat(), "rows": len(df)}
        if "product" in df:
            entry["products"] = {
                str(p): {"first": g.min().isoformat(), "last": g.max().isoformat(), "rows": int(g.size)}
                for p, g in t.groupby(df["product"].astype(str).to_numpy())
            }
        out[series] = entry
    out["hourly_table"] = {c: span_of(hourly, c) for c in ("regup_usd_per_mw", "regdn_usd_per_mw", "dam_usd_per_mwh",
                                                           "btc_price_usd", "difficulty", "procured_regup_mw",
                                                           "deployed_regup_mw")}
    for missing in _SERIES:
        if missing not in out:
            out[missing] = {"available": False, "rows": 0}
    return out
