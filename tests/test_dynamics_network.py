"""Network backend (ANDES) on ACTIVSg2000. Needs the optional extra ``dynamics`` and the real
data; marked ``andes`` and ``slow``.

Run: ``pip install 'gridminer[dynamics]'`` then ``python -m pytest -m andes tests/test_dynamics_network.py``
(first run also generates ANDES code under ~/.andes).

The network model has no excitation systems (see ``gridminer.dynamics.network``, "Status");
the SFR it is compared with is :func:`matching_sfr_scenario` (same case, same simplifications).
"""

from __future__ import annotations

import numpy as np
import pytest

from gridminer.data.grid import read_network_case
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


def _coi_hz_of_plain_run(sc, tf_s):
    """Uninterrupted ANDES run (``TDS.run()``, no ``callpert`` hook): (t, COI frequency)."""
    from gridminer.dynamics.network import prepare_network

    ss, info = prepare_network(sc)
    assert not info["init_failures"] and ss.TDS.initialized
    assert ss.TDS.callpert is None
    ss.TDS.config.tf = tf_s
    ss.TDS.run()
    assert not ss.TDS.busted
    ss.dae.ts.unpack()
    t = np.asarray(ss.dae.ts.t, dtype=float)
    w = np.asarray(ss.dae.ts.x)[:, np.asarray(ss.GENROU.omega.a, dtype=int)]
    hs = np.asarray(ss.GENROU.M.v) / 2.0 * np.asarray(ss.GENROU.Sn.v)
    u_end = np.asarray(ss.GENROU.u.v, dtype=float)  # the tripped machine is out after t_event
    u_start = u_end.copy()
    u_start[list(ss.GENROU.idx.v).index(info["trip"]["genrou"])] = 1.0
    u = np.where((t < sc.event.time_s)[:, None], u_start, u_end)
    return t, sc.grid.frequency_hz * (w * hs * u).sum(axis=1) / (hs * u).sum(axis=1)


def test_run_split_by_the_agc_hook_equals_the_uninterrupted_run(scenario):
    # Generator trip at 5 s with the AGC off: simulate_network stops at every step in its
    # callpert hook (writes the resources' PQ powers, samples the COI frequency); the plain
    # TDS.run() of the same prepared case has no hook. Their f(t) must be the same.
    from gridminer.dynamics.network import simulate_network

    sc = scenario("miners")  # load resources: the hook rewrites the carved-out mining loads
    sc.agc.enabled = False
    hooked = simulate_network(sc, tf_s=20.0)
    t, f = _coi_hz_of_plain_run(sc, 20.0)
    sel = (np.abs(hooked.t_s - sc.event.time_s) > 0.15) & (hooked.t_s <= t[-1])
    plain = np.interp(hooked.t_s[sel], t, f)
    assert hooked.metrics["nadir_hz"] < 59.95  # a real disturbance, not a flat run
    assert f.min() == pytest.approx(hooked.metrics["nadir_hz"], abs=2e-5)
    assert np.max(np.abs(hooked.frequency_hz[sel] - plain)) < 1e-6


def test_generation_trip_nadir_matches_sfr_from_same_case(scenario):
    from gridminer.dynamics.network import matching_sfr_scenario, simulate_network
    from gridminer.dynamics.sfr import simulate_sfr

    sc = scenario("existing")
    sc.agc.enabled = False
    net = simulate_network(sc, tf_s=30.0)
    sfr = simulate_sfr(matching_sfr_scenario(sc, *read_network_case(sc.network.raw, sc.network.dyr)))
    assert net.metrics["loss_mw"] == pytest.approx(477.299)
    # stated tolerance: 5 mHz on the nadir (measured: well under 1 mHz), 1.5 s on its time
    assert abs(net.metrics["nadir_hz"] - sfr.metrics["nadir_hz"]) < 0.005
    assert abs(net.metrics["nadir_time_s"] - sfr.metrics["nadir_time_s"]) < 1.5
    assert 59.88 < net.metrics["nadir_hz"] < 59.92


def test_closed_loop_miners_follow_the_dispatch_engine(scenario):
    from gridminer.dynamics.network import matching_sfr_scenario, simulate_network
    from gridminer.dynamics.sfr import simulate_sfr

    sc = scenario("miners")
    net = simulate_network(sc, tf_s=30.0)
    sfr = simulate_sfr(matching_sfr_scenario(sc, *read_network_case(sc.network.raw, sc.network.dyr)))
    i = int(np.searchsorted(net.t_s, 20.0))
    j = int(np.searchsorted(sfr.t_s, 20.0))
    # AGC steps at 8, 12, 16, 20 s: the miners have deployed most of the loss by 20 s, as in the SFR
    assert net.resource_mw[i, 1] == pytest.approx(sfr.resource_mw[j, 1], rel=0.05)
    assert net.resource_mw[i, 1] > 350.0
    assert np.max(np.abs(np.diff(net.resource_mw[:, 1])) / np.diff(net.t_s)) <= 50.0 + 1e-6


def test_closed_loop_recovery_matches_sfr(scenario):
    from gridminer.dynamics.network import matching_sfr_scenario, simulate_network
    from gridminer.dynamics.sfr import simulate_sfr

    sc = scenario("fast_10x")
    sc.simulation.duration_s = 90.0  # recovery needs 10 s in the band before the end
    net = simulate_network(sc)
    sfr = simulate_sfr(matching_sfr_scenario(sc, *read_network_case(sc.network.raw, sc.network.dyr)))
    # stated tolerances: 2 s on the +/-0.036 Hz recovery (measured 1.0 s), 10 mHz on f(t)
    # over the whole closed-loop run (measured 6.7 mHz, at 41 s)
    assert net.metrics["recovery_s_0036"] == pytest.approx(sfr.metrics["recovery_s_0036"], abs=2.0)
    gap = np.abs(net.frequency_hz - np.interp(net.t_s, sfr.t_s, sfr.frequency_hz))
    print("max |f_net - f_sfr| [Hz]:", gap.max(), "at", net.t_s[np.argmax(gap)])
    assert gap.max() < 0.010
    # The +/-0.01 Hz recovery is not compared: the AGC's oscillation peaks at the band edge
    # (network +10.6 mHz, SFR +9.0 mHz at 80 s), so a 1.6 mHz difference moves it from 65 s
    # (SFR) to 77 s (network) -- ill-conditioned, reported, not asserted.
    assert sfr.metrics["recovery_s_001"] < 75.0
