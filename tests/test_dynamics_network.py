"""Network backend (ANDES) on ACTIVSg2000. Needs the optional extra ``dynamics`` and the real
data; marked ``andes`` and ``slow``.

Run: ``pip install 'gridminer[dynamics]'`` then ``python -m pytest -m andes tests/test_dynamics_network.py``
(first run also generates ANDES code under ~/.andes).

Status: the backend is incomplete (see ``gridminer.dynamics.network``, "Status"): machines at
bus 7400 slip poles after the trip, so the comparison with the SFR is an expected failure.
"""

from __future__ import annotations

import numpy as np
import pytest

from gridminer.dynamics.network import andes_available
from gridminer.dynamics.scenario import load_scenario

pytestmark = [
    pytest.mark.andes,
    pytest.mark.slow,
    pytest.mark.skipif(not andes_available(), reason="ANDES not installed (pip install 'gridminer[dynamics]')"),
]


@pytest.fixture()
def scenario(shared_data):
    def make(name="existing", **changes):
        sc = load_scenario(name)
        d = shared_data / "grid" / "ACTIVSg2000"
        sc.network.raw = str(d / "ACTIVSg2000.RAW")
        sc.network.dyr = str(d / "ACTIVSg2000_dynamics.dyr")
        return sc

    return make


def test_power_flow_converges_and_filter_is_reported(scenario):
    from gridminer.dynamics.network import prepare_network

    sc = scenario("miners")
    ss, info = prepare_network(sc)
    assert ss.PFlow.converged
    assert ss.TDS.initialized and info["init_failures"] == []
    rep = info["filter"]
    # every dropped model is counted, with a reason (never silent)
    assert rep["GGOV1"]["count"] == 367 and "TGOV1NDB" in rep["GGOV1"]["reason"]
    assert rep["IEEEST"]["count"] == 434 and rep["ESST4B"]["count"] == 278
    assert all(v["reason"] for v in rep.values())
    assert ss.GENROU.n == 435  # 410 GENROU + 25 GENSAL
    assert info["governors_added"] == 112 == ss.TGOV1NDB.n  # the responsive units of .case
    assert info["trip"]["p_mw"] == pytest.approx(477.299)
    # mining loads carved out of the case's load: total constant-power load unchanged
    assert float(np.sum(ss.PQ.p0.v)) * 100.0 == pytest.approx(67109.2, abs=0.1)


def test_unknown_bus_is_rejected_before_loading(scenario):
    from gridminer.dynamics.network import prepare_network

    sc = scenario("miners")
    sc.resources[1].buses = [99999]
    with pytest.raises(ValueError, match=r"resources\[1\].buses: bus 99999"):
        prepare_network(sc)


def test_agc_hook_does_not_perturb_an_undisturbed_run(scenario):
    from gridminer.dynamics.network import simulate_network

    # before the event the AGC sees 60 Hz: the hooked run equals the run without AGC
    a = scenario("existing")
    a.agc.enabled = False
    b = scenario("existing")
    ra = simulate_network(a, tf_s=4.0)
    rb = simulate_network(b, tf_s=4.0)
    assert np.allclose(ra.t_s, rb.t_s)
    assert np.max(np.abs(ra.frequency_hz - rb.frequency_hz)) < 1e-9
    assert np.max(np.abs(ra.frequency_hz - 60.0)) < 1e-5


@pytest.mark.xfail(strict=True, reason="incomplete backend: machines at bus 7400 slip poles after the trip "
                                       "(no working excitation system for ACTIVSg2000 in ANDES 1.10)")
def test_generation_trip_nadir_matches_sfr_from_same_case(scenario):
    from gridminer.dynamics.network import matching_sfr_scenario, simulate_network
    from gridminer.dynamics.sfr import simulate_sfr

    sc = scenario("existing")
    sc.agc.enabled = False
    net = simulate_network(sc, tf_s=30.0)
    sfr = simulate_sfr(matching_sfr_scenario(sc))
    assert abs(net.metrics["nadir_hz"] - sfr.metrics["nadir_hz"]) < 0.01
