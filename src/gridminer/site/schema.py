"""The site description (``site.toml``): machines, facility, power contract, mining terms, products.

Every field carries its unit in its name or description; unknown keys are an error (a typo
must not be silently ignored). Checks that need only the file happen here (negative MW,
unknown machine with the closest catalogue names, a product the site cannot deliver with
the rule that refuses it); checks that need the store (settlement point present, data for
the period) happen in :mod:`gridminer.site.inputs`.

Example::

    name = "Example site"
    pue = 1.05                          # facility power / IT power [-]

    [[machines]]
    name = "Antminer S19 XP"            # catalogue name (gridminer mining machines)
    mw = 6.0                            # IT load of the class [MW]

    [[machines]]
    efficiency_j_per_th = 29.5          # by efficiency instead of a catalogue name
    power_w = 3068                      # per unit [W] (needed with `units`)
    units = 1300

    [contract]
    kind = "flat"                       # "flat" or "index"
    flat_usd_per_mwh = 50.0

    [mining]
    pool_fee = 0.02
    fee_share = 0.03                    # or "estimated"

    [response]
    agc_4s_following = true
    frequency_relay = true
    ramp_mw_per_s = 2.0
    min_response_time_s = 1.0

    [products]
    allowed = ["REGUP", "REGDN", "RRS", "ECRS", "NSPIN"]
"""

from __future__ import annotations

import difflib
from typing import Literal

from pydantic import Field, field_validator, model_validator

from gridminer.config import Config

__all__ = [
    "PRODUCTS",
    "UP_PRODUCTS",
    "Contract",
    "MachineClass",
    "MiningTerms",
    "ProductTerms",
    "Response",
    "SiteConfig",
    "Strategy",
    "resolve_machines",
]

#: Products in the engine's order (ties go to the earlier one; Reg-Up first, as the paper).
PRODUCTS = ("REGUP", "REGDN", "RRS", "ECRS", "NSPIN")
#: Products that reduce consumption when deployed (a load resource sells them by curtailing).
UP_PRODUCTS = ("REGUP", "RRS", "ECRS", "NSPIN")

#: Default flat deployment rates [-] (signed: up products negative) and their source.
DEFAULT_DEPLOYMENT = {"REGUP": -0.16, "REGDN": 0.25, "RRS": 0.0, "ECRS": 0.0, "NSPIN": 0.0}
DEPLOYMENT_SOURCE = ("Reg-Up -0.16 and Reg-Down +0.25: paper Table I 2022 averages; RRS, ECRS and Non-Spin 0: "
                     "no public deployment record for load resources, energy deployment of these reserves is rare "
                     "(an assumption; set products.deployment to override)")


class MachineClass(Config):
    """One machine class of the fleet.

    Give ``name`` (a catalogue model, ``gridminer mining machines``) or ``efficiency_j_per_th``;
    and either ``mw`` (IT load of the class) or ``units`` (with ``power_w`` when not from the
    catalogue).
    """

    name: str | None = Field(None, description="catalogue model name (machines.toml) or a label when efficiency_j_per_th is given")
    efficiency_j_per_th: float | None = Field(None, gt=0, description="machine efficiency [J/TH]")
    power_w: float | None = Field(None, gt=0, description="power of one unit [W]")
    units: int | None = Field(None, ge=0, description="number of units [-]")
    mw: float | None = Field(None, description="IT load of the class [MW], >= 0")

    @field_validator("mw")
    @classmethod
    def _mw(cls, v):
        if v is not None and not v >= 0:
            raise ValueError(f"must be >= 0 MW (the IT load of the class), got {v}")
        return v

    @model_validator(mode="after")
    def _one_size(self):
        if self.name is None and self.efficiency_j_per_th is None:
            raise ValueError("give `name` (a catalogue model) or `efficiency_j_per_th` [J/TH]")
        if (self.mw is None) == (self.units is None):
            raise ValueError("give exactly one of `mw` [MW] or `units` [-]")
        return self


class Contract(Config):
    """The power contract.

    ``kind = "flat"``: every MWh costs ``flat_usd_per_mwh``. ``kind = "index"``: the hourly
    price at ``settlement_point`` (a hub or load zone in the store) plus ``adder_usd_per_mwh``,
    real-time where the store has it for that point, day-ahead otherwise (``index_market``).
    ``block_mw`` at ``block_usd_per_mwh``: a fixed-price block; the energy not consumed is
    sold back at the market price (real-time where the data has it, else DAM).
    """

    kind: Literal["flat", "index"] = Field("flat", description="flat price or settlement-point index")
    flat_usd_per_mwh: float | None = Field(None, description="flat energy price [$/MWh] (kind = 'flat')")
    settlement_point: str = Field("HB_HUBAVG", description="hub or load zone of the index (kind = 'index')")
    index_market: Literal["dam", "rtm_where_available"] = Field(
        "dam", description="index price: DAM, or real-time where the store has it at the point (else DAM)")
    adder_usd_per_mwh: float = Field(0.0, description="added to the index price (delivery, fees) [$/MWh]")
    block_mw: float = Field(0.0, description="fixed-price block [MW], >= 0")
    block_usd_per_mwh: float | None = Field(None, description="price of the fixed-price block [$/MWh]")

    @field_validator("block_mw")
    @classmethod
    def _block(cls, v):
        if not v >= 0:
            raise ValueError(f"must be >= 0 MW, got {v}")
        return v

    @model_validator(mode="after")
    def _complete(self):
        if self.kind == "flat" and self.flat_usd_per_mwh is None:
            raise ValueError("flat_usd_per_mwh: required when kind = 'flat' [$/MWh]")
        if self.block_mw > 0 and self.block_usd_per_mwh is None:
            raise ValueError("block_usd_per_mwh: required when block_mw > 0 [$/MWh]")
        return self


class MiningTerms(Config):
    """Pool fee and the transaction-fee share of the block reward."""

    pool_fee: float = Field(0.0, ge=0, lt=1, description="share of the reward kept by the pool [-]")
    fee_share: float | Literal["estimated"] = Field(
        0.0, description="transaction fees / total block reward [-], or 'estimated' from miners' revenue known at the offer")
    convention: Literal["exact", "paper"] = Field("exact", description="hashes-per-block convention (gridminer.mining)")
    difficulty: Literal["hourly_retarget", "daily_mean"] = Field(
        "hourly_retarget", description="difficulty of an hour: stepped at the estimated retarget, or the UTC day's mean")
    btc_price_usd: float | None = Field(None, gt=0, description="fixed BTC price [$/BTC]; unset = historical daily close")

    @field_validator("fee_share")
    @classmethod
    def _fee(cls, v):
        if isinstance(v, float) and not 0 <= v < 1:
            raise ValueError(f"must be in [0, 1) or 'estimated', got {v}")
        return v


class Response(Config):
    """What the site can physically do (decides which products it may deliver)."""

    agc_4s_following: bool = Field(False, description="follows ERCOT's 4-s AGC regulation signal")
    frequency_relay: bool = Field(False, description="under-frequency relay fitted (RRS from a load resource)")
    ramp_mw_per_s: float = Field(1.0, gt=0, description="ramp rate of the whole site [MW/s]")
    min_response_time_s: float = Field(1.0, ge=0, description="time before the site starts to respond [s]")


def _product(p) -> str:
    """A product name as the site file may spell it, upper-cased and checked against PRODUCTS."""
    q = str(p).upper()
    if q not in PRODUCTS:
        raise ValueError(f"unknown product {p!r}; expected some of {list(PRODUCTS)}")
    return q


def _by_product(v: dict, check) -> dict:
    """``{product: float}`` with each key through :func:`_product` and each value through
    ``check(product, value)``, which raises on a bad value."""
    out = {}
    for p, x in v.items():
        q = _product(p)
        check(q, x)
        out[q] = float(x)
    return out


def _check_rate(q: str, e) -> None:
    lo, hi, kind = (0, 1, "") if q == "REGDN" else (-1, 0, " of an up product")
    if not lo <= e <= hi:
        raise ValueError(f"{q}: deployment rate{kind} must be in [{lo}, {hi}], got {e}")


def _check_cap(q: str, m) -> None:
    if not m >= 0:
        raise ValueError(f"{q}: must be >= 0 MW, got {m}")


class ProductTerms(Config):
    """Which products the site offers, deployment assumptions and optional offer caps."""

    allowed: list[str] = Field(["REGUP", "REGDN"], description="products offered: REGUP REGDN RRS ECRS NSPIN")
    deployment: dict[str, float] = Field(default_factory=dict, description="flat deployment rate per product [-] (up < 0 < REGDN)")
    max_mw: dict[str, float] = Field(default_factory=dict, description="cap on the site's offer per product [MW]")

    @field_validator("allowed")
    @classmethod
    def _allowed(cls, v):
        return list(dict.fromkeys(_product(p) for p in v))

    @field_validator("deployment")
    @classmethod
    def _dep(cls, v):
        return _by_product(v, _check_rate)

    @field_validator("max_mw")
    @classmethod
    def _cap(cls, v):
        return _by_product(v, _check_cap)

    def rate(self, product: str) -> float:
        """Flat deployment rate of ``product`` [-] (the default when not set)."""
        return self.deployment.get(product, DEFAULT_DEPLOYMENT[product])


class Strategy(Config):
    """Parameters of the offer rules."""

    window_days: int = Field(28, ge=1, description="trailing window of the expected prices [operating days]")
    min_days: int = Field(7, ge=1, description="fewer past days than this: no offer [operating days]")
    cvar_alpha: float = Field(0.9, gt=0, lt=1, description="CVaR level [-]")
    risk_aversion: float = Field(0.5, ge=0, description="weight of CVaR of the loss in the CVaR rule [-]")


class SiteConfig(Config):
    """A mining site (the whole ``site.toml``)."""

    name: str = Field("site", description="label used in outputs")
    pue: float = Field(1.0, ge=1.0, description="facility power / IT power (cooling, losses) [-]")
    machines: list[MachineClass] = Field(..., min_length=1, description="machine classes of the fleet")
    contract: Contract
    mining: MiningTerms = MiningTerms()
    response: Response = Response()
    products: ProductTerms = ProductTerms()
    strategy: Strategy = Strategy()


def _close(name: str, names) -> str:
    near = difflib.get_close_matches(name, list(names), n=4, cutoff=0.4)
    return ", ".join(repr(n) for n in (near or list(names)[:6]))


def resolve_machines(cfg: SiteConfig, catalogue) -> list[dict]:
    """Each machine class as ``{label, efficiency_j_per_th, mw_it, mw_facility}``.

    Parameters
    ----------
    cfg : SiteConfig
    catalogue : DataFrame
        :func:`gridminer.mining.machines`.

    Returns
    -------
    list of dict
        ``label`` (str), ``efficiency_j_per_th`` [J/TH], ``mw_it`` [MW] (IT load) and
        ``mw`` [MW] (facility load: IT × PUE, the capacity C_k offered and billed).

    Raises
    ------
    ValueError
        ``machines[i].name``: not in the catalogue (closest names listed), or units without power.
    """
    out = []
    names = list(catalogue.index)
    for i, m in enumerate(cfg.machines):
        where = f"machines[{i}]"
        eff, power = m.efficiency_j_per_th, m.power_w
        label = m.name
        if m.name is not None and m.efficiency_j_per_th is None:
            if m.name not in catalogue.index:
                lower = {n.lower(): n for n in names}
                if m.name.lower() in lower:
                    label = lower[m.name.lower()]
                else:
                    raise ValueError(f"{where}.name: unknown machine {m.name!r}; closest catalogue names: {_close(m.name, names)} "
                                     "(or give efficiency_j_per_th)")
            row = catalogue.loc[label]
            eff = float(row["efficiency_j_per_th"])
            power = power if power is not None else float(row["power_w"])
        if label is None:
            label = f"{eff:g} J/TH"
        if m.units is not None:
            if power is None:
                raise ValueError(f"{where}.power_w: needed with `units` when the machine is given by efficiency [W per unit]")
            mw_it = m.units * power / 1e6
        else:
            mw_it = float(m.mw)
        out.append({"label": label, "efficiency_j_per_th": float(eff), "mw_it": mw_it, "mw": mw_it * cfg.pue})
    labels = [o["label"] for o in out]
    for o in out:
        if labels.count(o["label"]) > 1:
            k = sum(1 for p in out[: out.index(o) + 1] if p["label"] == o["label"])
            o["label"] = f"{o['label']} #{k}"
    return out
