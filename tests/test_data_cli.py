"""`gridminer data import/status/fetch` end to end (typer CliRunner)."""

import json

from typer.testing import CliRunner

from gridminer.cli import app

runner = CliRunner()


def test_import_then_status_json(tmp_path, shared_data):
    store = tmp_path / "s"
    f = shared_data / "ercot/as_prices/DAMASMCPC_2022.csv"
    r = runner.invoke(app, ["data", "import", str(f), "--store", str(store)])
    assert r.exit_code == 0, r.output
    assert "ercot_as_prices" in r.output and "35,040" in r.output and "2022-01-01 06:00" in r.output
    r = runner.invoke(app, ["data", "import", str(f), "--store", str(store)])
    assert r.exit_code == 0 and "already in the store" in r.output
    r = runner.invoke(app, ["data", "status", "--json", "--store", str(store)])
    assert r.exit_code == 0
    st = json.loads(r.stdout)
    s = st["series"]["ercot_as_prices"]
    assert s["rows"] == 35_040 and s["missing_intervals"] == 0 and s["first"] == "2022-01-01T06:00:00+00:00"
    assert s["sources"][0]["source"] == str(f)
    r = runner.invoke(app, ["data", "status", "--store", str(store)])
    assert r.exit_code == 0 and "REGUP" in r.output and "not in the store" in r.output


def test_import_bad_file_exit_2_names_file_and_row(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("Delivery Date,Hour Ending,Repeated Hour Flag,REGDN,REGUP ,RRS,NSPIN\n01/01/2022,01:00,N,1,2,3,abc\n")
    r = runner.invoke(app, ["data", "import", str(bad), "--store", str(tmp_path / "s")])
    assert r.exit_code == 2
    assert "bad.csv, line 2: field 'NSPIN'" in " ".join(r.output.split())


def test_fetch_offline_exit_2_with_hint(tmp_path):
    r = runner.invoke(app, ["data", "fetch", "--series", "btc_difficulty", "--start", "2023-01-01", "--end", "2023-02-01",
                            "--store", str(tmp_path / "s"), "--blockchain-url", "http://nonexistent.invalid"])
    assert r.exit_code == 2
    assert "gridminer data import" in " ".join(r.output.split())


def test_status_of_empty_store_says_how_to_fill_it(tmp_path):
    r = runner.invoke(app, ["data", "status", "--store", str(tmp_path / "nothing")])
    assert r.exit_code == 0 and "is empty" in r.output and "gridminer data import" in " ".join(r.output.split())
    assert not (tmp_path / "nothing").exists()  # looking does not create a store


def test_status_lists_gaps(tmp_path, shared_data):
    lines = (shared_data / "bitcoin/btc_difficulty_daily_2020_2025.csv").read_text().splitlines(keepends=True)
    p = tmp_path / "d.csv"
    p.write_text("".join(lines[:100] + lines[103:]))  # drops 2020-07-19, -20, -21
    store = tmp_path / "s"
    assert runner.invoke(app, ["data", "import", str(p), "--store", str(store)]).exit_code == 0
    r = runner.invoke(app, ["data", "status", "--store", str(store)])
    out = " ".join(r.output.split())
    assert r.exit_code == 0 and "gap btc_difficulty: 2020-07-19 00:00 .. 2020-07-22 00:00 (3 missing, not filled)" in out


def test_results_on_stdout_errors_on_stderr(tmp_path, shared_data):
    store = tmp_path / "s"
    f = shared_data / "ercot/as_prices/DAMASMCPC_2025.csv"
    r = runner.invoke(app, ["data", "import", str(f), "--store", str(store)])
    assert r.exit_code == 0 and "12,235" in r.stdout and "12,235" not in r.stderr
    r = runner.invoke(app, ["data", "status", "--store", str(store)])  # `gridminer data status | less` works
    assert r.exit_code == 0 and "ercot_as_prices" in r.stdout and "REGUP" in r.stdout
    assert "ercot_as_prices" not in r.stderr
    bad = tmp_path / "bad.csv"
    bad.write_text("Delivery Date,Hour Ending,Repeated Hour Flag,REGDN,REGUP ,RRS,NSPIN\n01/01/2022,01:00,N,1,2,3,abc\n")
    r = runner.invoke(app, ["data", "import", str(bad), "--store", str(store)])
    assert r.exit_code == 2 and "bad.csv" in r.stderr and "bad.csv" not in r.stdout
