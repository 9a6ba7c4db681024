"""``gridminer mining``: economics of mining (placeholder until mining.py lands)."""
import typer

app = typer.Typer(help="Mining economics: energy per BTC, machine catalogue.", no_args_is_help=True)
