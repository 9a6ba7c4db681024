"""``gridminer mining`` commands, through the real typer app."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from gridminer.cli import app

runner = CliRunner()


def test_energy_per_btc_json_paper_convention():
    r = runner.invoke(app, ["mining", "energy-per-btc", "--efficiency-j-per-th", "21.5", "--difficulty", "39.35e12",
                            "--subsidy-btc", "6.25", "--convention", "paper", "--btc-price-usd", "22050", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert round(out["energy_per_btc_mwh"]) == 147
    assert out["revenue_usd_per_mwh"] == pytest.approx(150.1, abs=0.1)


def test_machines_json_lists_catalogue_with_rho():
    r = runner.invoke(app, ["mining", "machines", "--convention", "exact", "--electricity-cents-per-kwh", "5", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    xp = next(m for m in out["machines"] if m["name"] == "Antminer S19 XP")
    assert xp["energy_per_btc_mwh"] == pytest.approx(161.5, abs=0.05)
    assert xp["rho_usd_per_mwh"] == pytest.approx(22_050 / xp["energy_per_btc_mwh"] - 50)


def test_bad_input_exit_code_and_message():
    r = runner.invoke(app, ["mining", "energy-per-btc", "--efficiency-j-per-th", "21.5", "--difficulty", "-3"])
    assert r.exit_code == 2
    assert "difficulty" in r.output


def test_error_text_with_brackets_is_printed_verbatim():
    # a message holding rich-markup-like text ("[/MW]") must not crash the error printer
    import typer

    from gridminer.cli._common import user_errors

    with pytest.raises(typer.Exit) as exc:
        with user_errors():
            raise ValueError("price [/MW] is odd")
    assert exc.value.exit_code == 2
