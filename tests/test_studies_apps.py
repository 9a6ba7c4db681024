"""The studies on the runner: Monte Carlo dispatch, case-study sweep ensembles, contingency screen.

The contingency screen on the real ACTIVSg2000 case uses the ``shared_data`` fixture (skipped
without the shared data).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gridminer.studies import StudyStore, run_study


def _read(out, study, keys=None):
    s = StudyStore(out)
    s.open(study)
    return s.read(keys)


# --------------------------------------------------------------------------------- Monte Carlo
def test_montecarlo_common_random_numbers_and_serial_equals_parallel(tmp_path):
    from gridminer.studies import montecarlo as M

    fleets = {n: M.builtin_fleet(n) for n in M.BUILTIN_FLEETS}
    tasks = M.montecarlo_tasks(fleets, 3, hours=2, seed=7)
    assert len(tasks) == 3 * 2 * 2
    r1 = run_study(tasks, tmp_path / "a", study=M.STUDY, context=fleets, scheduler="serial", progress=False)
    r2 = run_study(tasks, tmp_path / "b", study=M.STUDY, context=fleets, workers=2, chunk_size=2, progress=False)
    assert r1.computed == r2.computed == 12
    a = _read(tmp_path / "a", M.STUDY).sort_values("task_key").reset_index(drop=True)
    b = _read(tmp_path / "b", M.STUDY).sort_values("task_key").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)
    # both methods see the same trace (common random numbers): the same requested |Delta|
    # energy at the fleet's gain; sparse moves fewer facilities per step than equitable
    u = a[a["fleet"] == "uniform_10"].set_index(["trace", "method"])
    for t in range(3):
        eq, sp = u.loc[(t, "equitable")], u.loc[(t, "sparse")]
        assert eq["required_energy_abs_mwh"] == sp["required_energy_abs_mwh"] > 0
        assert sp["facilities_moved_mean"] < eq["facilities_moved_mean"]
    assert u.loc[(0, "equitable"), "required_energy_abs_mwh"] != u.loc[(1, "equitable"), "required_energy_abs_mwh"]
    # different traces differ; the seed of trace i does not depend on the fleet
    assert u.loc[(0, "equitable"), "deployment_rate_dn"] != u.loc[(1, "equitable"), "deployment_rate_dn"]
    assert M.trace_seed(7, 1) == int(np.random.SeedSequence([7, 1]).generate_state(1, dtype=np.uint32)[0])
    q = M.quantile_table(a)
    row = q[(q["fleet"] == "mixed_20") & (q["method"] == "sparse") & (q["metric"] == "deployment_rate_dn")].iloc[0]
    vals = a[(a["fleet"] == "mixed_20") & (a["method"] == "sparse")]["deployment_rate_dn"]
    assert row["q50"] == pytest.approx(vals.median()) and row["traces"] == 3


# ------------------------------------------------------------------------------- sweep ensemble
def test_sweep_ensemble_blocks_reassemble_to_the_single_sweep(tmp_path):
    from gridminer.casestudy.demo import synthetic_market
    from gridminer.casestudy.deployment import deployment_rates
    from gridminer.casestudy.market import assemble_hourly
    from gridminer.casestudy.sweeps import sweep
    from gridminer.studies import ensembles as E

    m = synthetic_market(11, "2022-01-01", "2022-03-01")
    hourly = assemble_hourly(m["ercot_as_prices"], btc_price=m["btc_price"], dam_spp=m.get("ercot_dam_spp"))
    dep = deployment_rates(hourly, "flat", eps_up=-0.1, eps_dn=0.12)
    b, e, lam = [np.nan, 20000.0, 40000.0], [150.0, 300.0, 450.0], [30.0, 60.0]
    tasks = E.sweep_tasks(b, e, lam, chunk=2, data_id="demo-11")
    assert len(tasks) == 2 * 2 * 1
    r = run_study(tasks, tmp_path, study=E.SWEEP_STUDY, context=E.SweepContext(hourly, dep), workers=2,
                  chunk_size=1, progress=False)
    assert r.computed == 4 and r.missing == 0
    got = E.assemble_sweep(_read(tmp_path, E.SWEEP_STUDY), b, e, lam)
    ref = sweep(hourly, dep, b, e, lam)
    np.testing.assert_array_equal(got.avg_profit_usd_per_mw_h, ref.avg_profit_usd_per_mw_h)
    np.testing.assert_array_equal(got.share_neither, ref.share_neither)
    assert got.hours == ref.hours
    with pytest.raises(ValueError, match="1 of 1 scenarios have no result yet"):
        E.assemble_sweep(_read(tmp_path, E.SWEEP_STUDY), [1.0], [150.0], [30.0])


# ------------------------------------------------------------------------- contingency screen
@pytest.fixture(scope="module")
def activsg(shared_data):
    from gridminer.data.grid import read_network_case

    d = shared_data / "grid" / "ACTIVSg2000"
    if not (d / "ACTIVSg2000.RAW").exists():
        pytest.skip(f"ACTIVSg2000 case not in {d}")
    return read_network_case(d / "ACTIVSg2000.RAW", d / "ACTIVSg2000_dynamics.dyr")


def test_contingency_table_of_activsg2000(activsg):
    from gridminer.dynamics.case import governed_units
    from gridminer.studies.contingency import contingency_table

    case, records = activsg
    units = governed_units(case, records)
    t = contingency_table(case, units, 100.0)
    unit = t[t["kind"] == "unit"]
    assert len(unit) == 243  # in-service generators dispatching >= 100 MW in ACTIVSg2000.RAW
    assert unit["loss_mw"].iloc[0] == pytest.approx(1350.519) and unit["contingency"].iloc[0] == "7099/1"
    d = t.set_index("contingency")
    assert d.loc["ercot_design_2750", "loss_mw"] == 2750.0
    assert d.loc["two_largest_units", "loss_mw"] == pytest.approx(1350.519 + 1240.666)
    assert d.loc["ercot_design_2750", "trip"] == d.loc["two_largest_units", "trip"]
    with pytest.raises(ValueError, match="--threshold-mw: no in-service generator"):
        contingency_table(case, units, 5000.0)


def test_contingency_screen_on_activsg2000(activsg, tmp_path):
    from gridminer.dynamics.case import sfr_parameters
    from gridminer.studies import contingency as C

    case, records = activsg
    reports, res, summary = C.run_screen(case, records, tmp_path, threshold_mw=1000.0, betas=[2000.0],
                                         fleets=[0.0, 500.0, 2000.0], workers=2, progress=False)
    assert reports[0].tasks == (5 + 2) * 3 and reports[0].missing == 0
    full = sfr_parameters(case, records)
    r = res.set_index(["contingency", "fleet_mw"])
    big = r.loc[("7099/1", 0.0)]
    # the tripped unit left the SFR: its MVA base is gone from S
    mbase = float(case.generators.query("bus == 7099")["mbase_mva"].iloc[0])
    assert big["base_mva"] == pytest.approx(full.base_mva - mbase)
    # nadir of a 1,350 MW loss: well below the deadband, above the 59.3 Hz first UFLS stage
    assert 59.3 < big["nadir_hz"] < 59.9
    # 1,000 MW of existing regulation at 1.5 MW/s recovers none of these large trips in 120 s;
    # 2,000 MW of miners covering the whole loss recover every single-unit trip
    unit = res[res["kind"] == "unit"]
    assert unit[unit["fleet_mw"] == 0]["recovery_s_0036"].isna().all()
    assert (unit[unit["fleet_mw"] == 2000.0]["recovery_s_0036"] <= 120).all()
    # 500 MW cannot cover a 1,000 MW loss: the miners' advantage ends below these sizes
    assert unit[unit["fleet_mw"] == 500.0]["recovery_s_0036"].isna().all()
    assert summary["trips_screened"] == 5
    assert summary["recovered_0036_within_120s"] == {"0": 0, "500": 0, "2000": 5}
    design = r.loc[("ercot_design_2750", 0.0)]
    assert design["rocof_hz_per_s"] < big["rocof_hz_per_s"] < 0  # 2,750 MW falls faster
    # rerun: nothing to compute
    again, _, _ = C.run_screen(case, records, tmp_path, threshold_mw=1000.0, betas=[2000.0],
                               fleets=[0.0, 500.0, 2000.0], workers=2, progress=False)
    assert again[0].computed == 0 and again[0].already_done == 21
