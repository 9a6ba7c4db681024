"""``gridminer mining``: energy per BTC and the machine catalogue (see :mod:`gridminer.mining`)."""

from __future__ import annotations

from enum import Enum

import typer

from gridminer.cli._common import print_json, user_errors

app = typer.Typer(help="Mining economics: energy per BTC, revenue per MWh, machine catalogue.", no_args_is_help=True)


class Convention(str, Enum):
    exact = "exact"
    paper = "paper"


_DIFF = typer.Option(39.35e12, "--difficulty", help="Network difficulty D [-] (default: early 2023, paper Table II).")
_SUBSIDY = typer.Option(6.25, "--subsidy-btc", help="Block subsidy [BTC/block].")
_CONV = typer.Option(Convention.exact, "--convention", help="Hashes per block: exact D*2^32, or the paper's D/2^8 TH.")
_FEE = typer.Option(0.0, "--fee-share", help="Share of the block reward paid as fees, in [0, 1).")
_POOL = typer.Option(0.0, "--pool-fee", help="Share of the reward kept by the pool, in [0, 1).")
_JSON = typer.Option(False, "--json", help="Print JSON on stdout.")


@app.command("energy-per-btc")
def energy_per_btc(
    efficiency_j_per_th: float = typer.Option(..., "--efficiency-j-per-th", help="Machine efficiency [J/TH]."),
    difficulty: float = _DIFF,
    subsidy_btc: float = _SUBSIDY,
    convention: Convention = _CONV,
    fee_share: float = _FEE,
    pool_fee: float = _POOL,
    btc_price_usd: float = typer.Option(None, "--btc-price-usd", help="Also report revenue per MWh at this price [$/BTC]."),
    as_json: bool = _JSON,
) -> None:
    """Expected energy to earn one bitcoin [MWh/BTC]."""
    from gridminer import mining

    with user_errors():
        e = mining.energy_per_btc_mwh(
            efficiency_j_per_th, difficulty, subsidy_btc, fee_share, pool_fee, convention=convention.value
        )
        out = {
            "efficiency_j_per_th": efficiency_j_per_th,
            "difficulty": difficulty,
            "subsidy_btc": subsidy_btc,
            "fee_share": fee_share,
            "pool_fee": pool_fee,
            "convention": convention.value,
            "energy_per_btc_mwh": e,
        }
        if btc_price_usd is not None:
            out["btc_price_usd"] = btc_price_usd
            out["revenue_usd_per_mwh"] = mining.mining_revenue_usd_per_mwh(btc_price_usd, e)
            out["hashprice_usd_per_ph_day"] = mining.hashprice_usd_per_ph_day(
                btc_price_usd, difficulty, subsidy_btc, fee_share, pool_fee, convention=convention.value
            )
    if as_json:
        print_json(out)
        return
    typer.echo(f"energy per BTC: {e:,.1f} MWh/BTC  ({convention.value} convention, D={difficulty:.4g}, {subsidy_btc} BTC/block)")
    if btc_price_usd is not None:
        typer.echo(f"revenue at ${btc_price_usd:,.0f}/BTC: ${out['revenue_usd_per_mwh']:,.2f}/MWh; "
                   f"hashprice ${out['hashprice_usd_per_ph_day']:,.2f}/PH/day")


@app.command("machines")
def machines_cmd(
    btc_price_usd: float = typer.Option(22_050.0, "--btc-price-usd", help="BTC price [$/BTC] (default: the paper's example)."),
    difficulty: float = _DIFF,
    subsidy_btc: float = _SUBSIDY,
    convention: Convention = _CONV,
    electricity_cents_per_kwh: float = typer.Option(5.0, "--electricity-cents-per-kwh", help="Electricity price [¢/kWh]."),
    fee_share: float = _FEE,
    pool_fee: float = _POOL,
    as_json: bool = _JSON,
) -> None:
    """The machine catalogue with energy per BTC, revenue per MWh and rate of return ρ."""
    from rich.console import Console
    from rich.table import Table

    from gridminer import mining

    with user_errors():
        cat = mining.machines()
        e = mining.energy_per_btc_mwh(
            cat["efficiency_j_per_th"].to_numpy(), difficulty, subsidy_btc, fee_share, pool_fee, convention=convention.value
        )
        rev = mining.mining_revenue_usd_per_mwh(btc_price_usd, e)
        lam = mining.cents_per_kwh_to_usd_per_mwh(electricity_cents_per_kwh)
        rho = mining.mining_rate_of_return_usd_per_mwh(btc_price_usd, e, lam)
    rows = [
        {
            "name": name,
            "efficiency_j_per_th": float(cat.loc[name, "efficiency_j_per_th"]),
            "released": cat.loc[name, "released"],
            "energy_per_btc_mwh": float(e[i]),
            "revenue_usd_per_mwh": float(rev[i]),
            "rho_usd_per_mwh": float(rho[i]),
        }
        for i, name in enumerate(cat.index)
    ]
    meta = {
        "btc_price_usd": btc_price_usd,
        "difficulty": difficulty,
        "subsidy_btc": subsidy_btc,
        "convention": convention.value,
        "electricity_price_usd_per_mwh": lam,
    }
    if as_json:
        print_json({**meta, "machines": rows})
        return
    table = Table(title=f"Mining at ${btc_price_usd:,.0f}/BTC, D={difficulty:.4g}, {subsidy_btc} BTC/block, "
                        f"λ=${lam:.0f}/MWh ({convention.value} convention)")
    for col in ("machine", "J/TH", "released", "MWh/BTC", "revenue $/MWh", "ρ $/MWh"):
        table.add_column(col, justify="left" if col in ("machine", "released") else "right")
    for r in rows:
        table.add_row(r["name"], f"{r['efficiency_j_per_th']:.1f}", str(r["released"]), f"{r['energy_per_btc_mwh']:.1f}",
                      f"{r['revenue_usd_per_mwh']:.1f}", f"{r['rho_usd_per_mwh']:.1f}")
    Console().print(table)  # stdout; errors go to the stderr console
