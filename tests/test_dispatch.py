"""Real-time dispatch (paper section "Real-Time Dispatch", Eqs. dispatch, x_bounds,
pseudo_optimization, Propositions 1-3): hand-checked cases, properties, reference LP."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gridminer.dispatch import (
    DispatchController,
    Fleet,
    allocate,
    allocate_equitable,
    allocate_sparse,
    default_beta_mw_per_hz,
    jain_index,
    replay,
    required_change_mw,
    step_bounds,
    synthetic_frequency,
)
from gridminer.reference import dispatch_step_lp

# GRIDMINER_HYPOTHESIS_EXAMPLES=5000 for a longer search than the default 150
SETTINGS = settings(max_examples=int(os.environ.get("GRIDMINER_HYPOTHESIS_EXAMPLES", "150")), deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------- hand cases


def test_required_change_sign_and_deadband():
    # Delta > 0 when frequency is high (Reg-Down, consume more)
    f = np.array([60.05, 59.98, 60.0, 59.9])
    np.testing.assert_allclose(required_change_mw(f, 100.0), [5.0, -2.0, 0.0, -10.0], atol=1e-9)
    # ERCOT-style window 60 -/+ 0.036 Hz
    d = required_change_mw(f, 100.0, 60 - 0.036, 60 + 0.036)
    np.testing.assert_allclose(d, [1.4, 0.0, 0.0, -6.4], atol=1e-9)


def test_step_bounds_hand():
    x_lo, x_hi = step_bounds([2.0, -5.0, 0.0], [5.0, 5.0, 0.0], [3.0, 5.0, 4.0], [-4.0, -4.0, -4.0], [4.0, 4.0, 1.0])
    np.testing.assert_array_equal(x_lo, [-4.0, 0.0, 0.0])  # -c_up - d = -7 -> ramp -4; at -c_up -> 0
    np.testing.assert_array_equal(x_hi, [1.0, 4.0, 1.0])  # c_dn - d = 1; ramp 4; ramp 1
    assert not np.signbit(x_lo[1:]).any()


def test_equitable_hand():
    np.testing.assert_allclose(allocate_equitable(2.0, [-1.0, -1.0], [1.0, 3.0]), [0.5, 1.5])
    np.testing.assert_allclose(allocate_equitable(-1.0, [-1.0, -3.0], [1.0, 3.0]), [-0.25, -0.75])
    # saturated both ways: all at the bound
    np.testing.assert_array_equal(allocate_equitable(10.0, [-1.0, -3.0], [1.0, 3.0]), [1.0, 3.0])
    np.testing.assert_array_equal(allocate_equitable(-10.0, [-1.0, -3.0], [1.0, 3.0]), [-1.0, -3.0])
    np.testing.assert_array_equal(allocate_equitable(0.0, [-1.0, -3.0], [1.0, 3.0]), [0.0, 0.0])
    # no headroom in the needed direction
    np.testing.assert_array_equal(allocate_equitable(1.0, [-1.0, -3.0], [0.0, 0.0]), [0.0, 0.0])


def test_sparse_hand_with_ties():
    lo = np.array([-3.0, -3.0, -1.0, 0.0])
    hi = np.array([2.0, 5.0, 5.0, 1.0])
    # order by x_hi desc: 1 (5), 2 (5, tie -> lower index first), 0 (2), 3 (1)
    np.testing.assert_array_equal(allocate_sparse(7.0, lo, hi), [0.0, 5.0, 2.0, 0.0])
    np.testing.assert_array_equal(allocate_sparse(4.0, lo, hi), [0.0, 4.0, 0.0, 0.0])
    np.testing.assert_array_equal(allocate_sparse(11.0, lo, hi), [1.0, 5.0, 5.0, 0.0])
    np.testing.assert_array_equal(allocate_sparse(10.0, lo, hi), [0.0, 5.0, 5.0, 0.0])
    np.testing.assert_array_equal(allocate_sparse(13.0, lo, hi), [2.0, 5.0, 5.0, 1.0])
    np.testing.assert_array_equal(allocate_sparse(99.0, lo, hi), hi)
    # Reg-Up: most negative first, tie 0 vs 1 -> 0 first
    np.testing.assert_array_equal(allocate_sparse(-3.0, lo, hi), [-3.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(allocate_sparse(-4.0, lo, hi), [-3.0, -1.0, 0.0, 0.0])
    np.testing.assert_array_equal(allocate_sparse(-6.5, lo, hi), [-3.0, -3.0, -0.5, 0.0])
    np.testing.assert_array_equal(allocate_sparse(-9.0, lo, hi), lo)
    # all equal: deterministic, lowest indices first
    np.testing.assert_array_equal(allocate_sparse(2.5, -np.ones(4), np.ones(4)), [1.0, 1.0, 0.5, 0.0])


def test_allocate_broadcasts_over_leading_axes():
    rng = np.random.default_rng(1)
    hi = rng.uniform(0, 5, (3, 4, 6))
    lo = -rng.uniform(0, 5, (3, 4, 6))
    delta = rng.uniform(-20, 20, (3, 4))
    for rule in ("equitable", "sparse"):
        x = allocate(delta, lo, hi, rule)
        assert x.shape == (3, 4, 6)
        for a in range(3):
            for b in range(4):
                np.testing.assert_array_equal(x[a, b], allocate(delta[a, b], lo[a, b], hi[a, b], rule))
    # shared bounds (m,) with many deltas
    x = allocate_sparse(delta, lo[0, 0], hi[0, 0])
    assert x.shape == (3, 4, 6)


def test_controller_integrates_until_capacity():
    fleet = Fleet(["a"], [10.0], [6.0], [0.5], [0.5])  # 2 MW per 4-s step both ways
    c = DispatchController(fleet, "equitable", beta_mw_per_hz=100.0)
    ds = []
    for _ in range(5):
        x = c.step(60.1)  # asks +10 MW per step, ramp allows 2
        ds.append(c.d_mw[0])
        assert x[0] <= 2.0
    np.testing.assert_allclose(ds, [2.0, 4.0, 6.0, 6.0, 6.0])  # stops at c_dn = 6
    c.step(59.99)  # asks -1 MW
    np.testing.assert_allclose(c.d_mw, [5.0])
    c.reset()
    np.testing.assert_array_equal(c.d_mw, [0.0])


def test_deployment_rates_hand():
    # one facility, fast ramp: d jumps to +c_dn at step 1 and stays -> eps_dn = 1 exactly
    fleet = Fleet(["a", "b"], [10.0, 0.0], [10.0, 5.0], [100.0, 1.0], [100.0, 100.0])
    f = np.full((2, 900), 60.05)
    f[1] = 59.95  # second hour: low frequency -> Reg-Up only from "a" (b has c_up = 0)
    r = replay(f, fleet, "equitable", beta_mw_per_hz=1e4)
    met = r.metrics()
    a, b = met["facilities"]["a"], met["facilities"]["b"]
    assert a["energy_dn_mwh"] == pytest.approx(10.0)
    assert a["energy_up_mwh"] == pytest.approx(-10.0)
    assert a["deployment_rate_dn"] == pytest.approx(0.5)  # 10 MWh / (10 MW * 2 h)
    assert a["deployment_rate_up"] == pytest.approx(-0.5)
    assert b["deployment_rate_up"] == 0.0 and b["deployment_rate_dn"] == pytest.approx(0.5)
    up, dn = r.deployment_rates()
    np.testing.assert_allclose(dn, [[1.0, 1.0], [0.0, 0.0]])
    np.testing.assert_allclose(up, [[0.0, 0.0], [-1.0, 0.0]])
    # everything saturated after the first step of each hour
    assert met["share_saturated"] > 0.99
    assert met["time_saturated_h"] == pytest.approx(2.0, abs=2 * 4 / 3600)
    assert met["facilities_moved_max"] == 2
    # wear: a moves +10 once, then -10 once (episode 2 starts at 0): 20 MW; b 5 MW
    assert a["movement_mw"] == pytest.approx(20.0) and b["movement_mw"] == pytest.approx(5.0)


def test_tracking_error_mwh_is_the_dispatch_shortfall_energy():
    """tracking_error_mwh is the energy by which the held dispatch misses the
    integral-droop request (capped at capacity), not sum |Delta - sum(x)| * 4 s."""
    # 10 MW Reg-Down, ramp 0.5 MW/s = 2 MW per step; Delta = +5 MW per step for 10 steps
    fleet = Fleet(["a"], [10.0], [10.0], [0.5], [0.5])
    f = np.full(10, 60.05)
    r = replay(f, fleet, "equitable", beta_mw_per_hz=100.0)
    # request R = 5, 10, 10, ... (capped at 10 MW); held d = 2, 4, 6, 8, 10, 10, ...
    np.testing.assert_allclose(r.shortfall_mw, [3, 6, 4, 2, 0, 0, 0, 0, 0, 0])
    met = r.metrics()
    assert met["tracking_error_mwh"] == pytest.approx(15 * 4 / 3600)  # 15 MW-steps
    assert met["shortfall_max_mw"] == pytest.approx(6.0)
    # the old definition gave sum |5 - x| = 5 steps * 3 MW + 5 steps * 5 MW = 40 MW-steps
    assert r.tracking_error_mw.sum() == pytest.approx(40.0)
    # capacity alone binding (fast ramp): no shortfall, although Delta is unmet every step
    fast = Fleet(["a"], [10.0], [10.0], [100.0], [100.0])
    r = replay(f, fast, "equitable", beta_mw_per_hz=100.0)
    assert r.metrics()["tracking_error_mwh"] == 0.0
    assert r.metrics()["share_saturated"] == pytest.approx(0.8)  # steps 3-10 at capacity
    # many facilities tracking a noisy request: rounding in sum(d) is not reported as shortfall
    rng = np.random.default_rng(4)
    big = Fleet([f"f{i}" for i in range(37)], rng.uniform(1, 9, 37), rng.uniform(1, 9, 37), 50.0, 50.0)
    r = replay(synthetic_frequency(900, seed=4), big, "equitable", beta_mw_per_hz=50.0)
    assert r.metrics()["share_saturated"] == 0.0 and r.metrics()["tracking_error_mwh"] == 0.0


def test_fairness_per_direction_is_not_diluted_by_unused_capacity():
    """equal Reg-Up deployment is fair even though Reg-Down stayed unused."""
    # both facilities deliver Reg-Up equally (equitable, same headroom); "b" also has Reg-Down
    fleet = Fleet(["a", "b"], [10.0, 10.0], [0.0, 30.0], [100.0, 100.0], [100.0, 100.0])
    r = replay(np.full(900, 59.95), fleet, "equitable", beta_mw_per_hz=1e4)
    met = r.metrics()
    assert met["fairness_jain_up"] == pytest.approx(1.0)
    assert met["fairness_jain_dn"] is None  # nothing deployed down: undefined -> JSON null
    # pooled index: a 10/10 = 1 per capacity-hour, b 10/40 = 0.25 -> 1.25^2 / (2 * 1.0625)
    assert met["fairness_jain"] == pytest.approx(1.25 ** 2 / (2 * 1.0625))


def test_one_way_facility_is_flagged_and_logged(caplog):
    """a Reg-Up-only facility with ramp_dn = 0 can never come back from Reg-Up."""
    import logging

    fleet = Fleet(["up_only", "both"], [20.0, 10.0], [0.0, 10.0], [1.0, 1.0], [0.0, 1.0])
    f = np.r_[np.full(450, 59.9), np.full(450, 60.1)]  # low for half an hour, then high
    with caplog.at_level(logging.WARNING, logger="gridminer.dispatch"):
        r = replay(f, fleet, "equitable", beta_mw_per_hz=1000.0)
    assert "1 facility(ies) ('up_only') have Reg-Up capacity but ramp_dn_mw_per_s = 0" in caplog.text
    # consistent with Eq. x_bounds: stuck at -20 MW for the whole second half hour
    np.testing.assert_array_equal(r.d_mw[450:, 0], -20.0)
    assert r.d_mw[-1, 1] == 10.0
    met = r.metrics()
    assert met["facilities_cannot_return"] == ["up_only"]
    assert met["facilities"]["up_only"]["cannot_return_from_up"] is True
    assert met["facilities"]["both"]["cannot_return_from_up"] is False
    assert met["facilities"]["both"]["cannot_return_from_dn"] is False
    # the controller (closed-loop hook) warns too; Reg-Down side, and a facility with no
    # capacity in the stuck direction is not flagged
    caplog.clear()
    dn_only = Fleet(["dn", "idle_up"], [0.0, 0.0], [5.0, 5.0], [0.0, 2.0], [1.0, 0.0])
    with caplog.at_level(logging.WARNING, logger="gridminer.dispatch"):
        DispatchController(dn_only, beta_mw_per_hz=10.0)
    assert "('dn') have Reg-Down capacity but ramp_up_mw_per_s = 0" in caplog.text
    assert [a.tolist() for a in dn_only.one_way()] == [[False, False], [True, False]]
    # hourly capacities: counted if the facility has the capacity in any hour
    assert fleet.one_way(c_up_mw=[[0.0, 1.0], [0.0, 1.0]])[0].tolist() == [False, False]


def test_jain_index():
    assert jain_index([1, 1, 1]) == pytest.approx(1.0)
    assert jain_index([1, 0]) == pytest.approx(0.5)
    assert jain_index([3, 1]) == pytest.approx(16 / 20)
    assert np.isnan(jain_index([0, 0]))  # nothing deployed: undefined, not "perfectly fair"
    assert np.isnan(jain_index([]))


def test_default_beta():
    fleet = Fleet(["a", "b"], [40.0, 60.0], [10.0, 20.0], [1.0, 1.0], [1.0, 1.0])
    # max(100, 30) MW over 0.1 Hz x 5 steps
    assert default_beta_mw_per_hz(fleet) == pytest.approx(200.0)


def test_synthetic_frequency_statistics_and_seed():
    f = synthetic_frequency(200_000, sigma_hz=0.015, tau_s=120.0, seed=3)
    assert f.shape == (200_000,)
    assert abs(f.mean() - 60.0) < 0.002
    assert f.std() == pytest.approx(0.015, rel=0.05)
    dev = f - f.mean()
    lag = 30  # 120 s at 4 s: autocorrelation exp(-1)
    rho = np.dot(dev[:-lag], dev[lag:]) / np.dot(dev, dev)
    assert rho == pytest.approx(np.exp(-1.0), abs=0.05)
    np.testing.assert_array_equal(f[:100], synthetic_frequency(100, seed=3))
    assert not np.array_equal(f[:100], synthetic_frequency(100, seed=4))


def test_simulate_one_dimensional_and_batch_agree():
    fleet = _fleet(np.random.default_rng(5), 7)
    f = synthetic_frequency(3 * 900, seed=1).reshape(3, 900)
    rb = replay(f, fleet, "sparse")
    for e in range(3):
        r1 = replay(f[e], fleet, "sparse")
        np.testing.assert_array_equal(r1.x_mw, rb.x_mw[e])
        np.testing.assert_array_equal(r1.d_mw, rb.d_mw[e])
    # metrics only (no paths) give the same numbers
    rn = replay(f, fleet, "sparse", keep_paths=False)
    assert rn.x_mw is None and rn.metrics() == rb.metrics()


@pytest.mark.parametrize("rule", ["equitable", "sparse"])
def test_controller_is_the_batch_path(rule):
    """The closed-loop hook gives bit-identical results to the batch engine."""
    fleet = _fleet(np.random.default_rng(2), 9)
    f = synthetic_frequency(2 * 900, seed=2, sigma_hz=0.03).reshape(2, 900)
    r = replay(f, fleet, rule, beta_mw_per_hz=300.0)
    c = DispatchController(fleet, rule, beta_mw_per_hz=300.0)
    for e in range(2):
        c.reset()
        for t in range(900):
            x = c.step(f[e, t])
            assert np.array_equal(x, r.x_mw[e, t])
            assert np.array_equal(c.d_mw, r.d_mw[e, t])


def test_required_change_one_formula_for_batch_and_controller():
    """one implementation of Eq. dispatch; the batch Delta, the controller's Delta and
    the formula written out in numpy agree bit for bit, inside and outside the deadband."""
    f = synthetic_frequency(3000, seed=5, sigma_hz=0.05)
    f[:3] = [60.0, 60.036, 59.964]  # on the window edges
    fleet = Fleet(["a"], [10.0], [10.0], [1.0], [1.0])
    for lo, hi in [(60.0, 60.0), (59.964, 60.036)]:
        ref = 250.0 * (np.maximum(0.0, f - hi) + np.minimum(0.0, f - lo))
        batch = required_change_mw(f, 250.0, lo, hi)
        assert np.array_equal(batch, ref) and np.array_equal(replay(f, fleet, beta_mw_per_hz=250.0, f_lo_hz=lo,
                                                                      f_hi_hz=hi).delta_mw, ref)
        c = DispatchController(fleet, beta_mw_per_hz=250.0, f_lo_hz=lo, f_hi_hz=hi)
        for t in range(0, 3000, 7):
            c.step(f[t])
            assert c.delta_mw == ref[t]
    assert required_change_mw(f.reshape(30, 100), 250.0).shape == (30, 100)
    assert required_change_mw(60.05, 100.0) == pytest.approx(5.0)


# ----------------------------------------------------------------------------- bad input


def test_bad_inputs():
    with pytest.raises(ValueError, match="c_up_mw"):
        Fleet(["a"], [-1.0], [1.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="duplicate"):
        Fleet(["a", "a"], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="expected 2 values"):
        Fleet(["a", "b"], [1.0, 1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="x_lo_mw"):
        allocate_equitable(1.0, [0.5, -1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="x_hi_mw"):
        allocate_sparse(1.0, [-1.0, -1.0], [1.0, -0.1])
    with pytest.raises(ValueError, match="delta_mw"):
        allocate_sparse([1.0, 2.0, 3.0], [[-1.0, -1.0]] * 2, [[1.0, 1.0]] * 2)
    with pytest.raises(ValueError, match="method"):
        allocate(1.0, [-1.0], [1.0], "greedy")
    with pytest.raises(ValueError, match="f_lo_hz"):
        required_change_mw(60.0, 1.0, 60.1, 60.0)
    with pytest.raises(ValueError, match="frequency_hz.*NaN"):
        required_change_mw([60.0, np.nan], 1.0)
    with pytest.raises(ValueError, match="beta"):
        required_change_mw(60.0, -1.0)
    with pytest.raises(ValueError, match="d_mw"):
        step_bounds([5.0], [1.0], [1.0], [-1.0], [1.0])
    fleet = Fleet(["a"], [1.0], [1.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="d0_mw.*'a'"):
        DispatchController(fleet, d0_mw=[2.0])
    with pytest.raises(ValueError, match=r"\(T,\) or \(episodes, T\)"):
        replay(np.full((2, 2, 2), 60.0), fleet)
    with pytest.raises(ValueError, match="n_steps"):
        synthetic_frequency(0)


# ----------------------------------------------------------------------------- properties


def _fleet(rng, m):
    c_up = rng.uniform(0, 50, m) * (rng.uniform(size=m) > 0.2)
    c_dn = rng.uniform(0, 50, m) * (rng.uniform(size=m) > 0.2)
    return Fleet([f"f{i}" for i in range(m)], c_up, c_dn, rng.uniform(0, 3, m), rng.uniform(0, 3, m))


@st.composite
def step_case(draw):
    m = draw(st.integers(1, 12))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    fleet = _fleet(rng, m)
    if draw(st.booleans()):  # many ties: quantised headroom
        fleet = Fleet(fleet.name, np.round(fleet.c_up_mw / 10) * 10, np.round(fleet.c_dn_mw / 10) * 10,
                      np.round(fleet.ramp_up_mw_per_s), np.round(fleet.ramp_dn_mw_per_s))
    u = rng.uniform(-1, 1, m)
    d = np.where(u < 0, u * fleet.c_up_mw, u * fleet.c_dn_mw)
    r_lo, r_hi = fleet.ramp_bounds()
    x_lo, x_hi = step_bounds(d, fleet.c_up_mw, fleet.c_dn_mw, r_lo, r_hi)
    kind = draw(st.sampled_from(["random", "zero", "at_hi", "at_lo", "partial"]))
    if kind == "random":
        delta = draw(st.floats(-400, 400, allow_nan=False, allow_subnormal=False))
    elif kind == "zero":
        delta = 0.0
    elif kind == "at_hi":
        delta = float(x_hi.sum())
    elif kind == "at_lo":
        delta = float(x_lo.sum())
    else:  # exactly the sum of some facilities' headroom (boundary of the sparse selection)
        k = draw(st.integers(1, m))
        delta = float(np.sort(x_hi)[::-1][:k].sum())
    return fleet, d, x_lo, x_hi, delta


def _check_common(x, d, x_lo, x_hi, delta, fleet):
    assert np.all(x >= x_lo) and np.all(x <= x_hi)
    nd = d + x
    slack = 1e-9 * np.maximum(1.0, np.maximum(fleet.c_up_mw, fleet.c_dn_mw))
    assert np.all(nd <= fleet.c_dn_mw + slack) and np.all(nd >= -fleet.c_up_mw - slack)
    assert not ((x > 0).any() and (x < 0).any()), "Proposition 1 violated"
    scale = max(1.0, abs(delta))
    s_lo, s_hi = x_lo.sum(), x_hi.sum()
    edge = 1e-12 * max(scale, abs(s_lo), abs(s_hi))  # sums in another order differ by rounding
    if s_lo - edge <= delta <= s_hi + edge:  # sufficient resources: exact tracking
        assert abs(x.sum() - delta) <= 1e-9 * scale
    if delta > s_hi + edge:  # insufficient: everyone at the bound
        np.testing.assert_array_equal(x, x_hi)
    elif delta < s_lo - edge:
        np.testing.assert_array_equal(x, x_lo)


def _sparse_naive(delta, x_lo, x_hi):
    """Prop. 3 exactly as written, with a stable sort (ties: lower index first)."""
    x = np.zeros_like(x_hi)
    if delta == 0:
        return x
    a = x_hi if delta > 0 else -x_lo
    need = abs(delta)
    if need >= a.sum():
        return (x_hi if delta > 0 else x_lo).copy()
    order = np.argsort(-a, kind="stable")
    acc = 0.0
    for i in order:
        if acc + a[i] >= need:
            x[i] = need - acc
            break
        x[i] = a[i]
        acc += a[i]
    return x if delta > 0 else -x


@SETTINGS
@given(step_case())
def test_property_rules_against_reference(case):
    fleet, d, x_lo, x_hi, delta = case
    xe = allocate_equitable(delta, x_lo, x_hi)
    xs = allocate_sparse(delta, x_lo, x_hi)
    _check_common(xe, d, x_lo, x_hi, delta, fleet)
    _check_common(xs, d, x_lo, x_hi, delta, fleet)
    _, err_lp = dispatch_step_lp(delta, x_lo, x_hi)
    tol = 1e-7 * max(1.0, abs(delta))
    assert abs(abs(delta - xe.sum()) - err_lp) <= tol
    assert abs(abs(delta - xs.sum()) - err_lp) <= tol
    assert np.count_nonzero(xs) <= np.count_nonzero(xe)
    # sparse = the paper's algorithm with the documented tie rule
    np.testing.assert_allclose(xs, _sparse_naive(delta, x_lo, x_hi), rtol=0, atol=1e-9 * max(1.0, abs(delta)))
    # equitable: one common share of the headroom in the needed direction
    side = x_hi if delta > 0 else x_lo
    ok = side != 0
    if delta != 0 and ok.any():
        ratio = xe[ok] / side[ok]
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)


@SETTINGS
@given(st.integers(1, 15), st.integers(0, 2**32 - 1), st.sampled_from(["equitable", "sparse"]))
def test_property_sequences(m, seed, rule):
    """Over random Delta sequences: capacities respected, Prop. 1, exact tracking when possible."""
    rng = np.random.default_rng(seed)
    fleet = _fleet(rng, m)
    assume(fleet.total_c_up_mw + fleet.total_c_dn_mw > 0)
    c = DispatchController(fleet, rule, beta_mw_per_hz=1.0)
    r_lo, r_hi = fleet.ramp_bounds()
    deltas = rng.normal(0, 20, 60) + rng.choice([0.0, 100.0, -100.0], 60, p=[0.8, 0.1, 0.1])
    for delta in deltas:
        d = c.d_mw.copy()
        x_lo, x_hi = step_bounds(d, fleet.c_up_mw, fleet.c_dn_mw, r_lo, r_hi)
        x = c.step_delta(delta)
        _check_common(x, d, x_lo, x_hi, delta, fleet)
        assert np.all(c.d_mw <= fleet.c_dn_mw) and np.all(c.d_mw >= -fleet.c_up_mw)
        np.testing.assert_array_equal(x, allocate(delta, x_lo, x_hi, rule))


def test_series_input_splits_clock_hours_and_chunks_agree(monkeypatch):
    import pandas as pd

    import gridminer.dispatch as dsp

    fleet = _fleet(np.random.default_rng(8), 5)
    idx = pd.date_range("2024-07-01 00:30", periods=450 + 900 + 100, freq="4s", tz="UTC")
    f = pd.Series(synthetic_frequency(idx.size, seed=9, sigma_hz=0.03), index=idx)
    r = replay(f, fleet, "sparse")
    np.testing.assert_array_equal(r.episode_steps, [450, 900, 100])
    v = f.to_numpy()
    for a, b, e in [(0, 450, 0), (450, 1350, 1), (1350, 1450, 2)]:
        part = replay(v[a:b], fleet, "sparse", beta_mw_per_hz=r.beta_mw_per_hz)
        np.testing.assert_array_equal(part.d_mw, r.d_mw[a:b])
        np.testing.assert_allclose(part.energy_dn_mwh[0], r.energy_dn_mwh[e], rtol=1e-12)
    # deployment rates divide by each episode's own length
    _up, dn = r.deployment_rates()
    np.testing.assert_allclose(dn[2], r.energy_dn_mwh[2] / np.where(fleet.c_dn_mw > 0, fleet.c_dn_mw, 1)
                               / (100 * 4 / 3600) * (fleet.c_dn_mw > 0))
    # chunked execution with progress reports gives identical results
    monkeypatch.setattr(dsp.engine, "_CHUNK", 5 * 400)
    calls = []
    rc = replay(f, fleet, "sparse", progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (1450, 1450) and len(calls) >= 2
    np.testing.assert_array_equal(rc.d_mw, r.d_mw)
    assert rc.metrics() == r.metrics()


def test_sparse_order_cache_large_fleet_matches_paper_algorithm():
    """m = 300 exercises both cache paths (few changed facilities: merge; episode start: full
    sort); every step equals Prop. 3 computed from scratch with a stable sort."""
    rng = np.random.default_rng(11)
    m = 300
    fleet = Fleet([f"f{i}" for i in range(m)], np.round(rng.uniform(0, 20, m)), np.round(rng.uniform(0, 20, m)),
                  np.round(rng.uniform(0, 2, m), 1), np.round(rng.uniform(0, 2, m), 1))
    f = synthetic_frequency(2 * 300, seed=12, sigma_hz=0.03).reshape(2, 300)
    r = replay(f, fleet, "sparse", beta_mw_per_hz=2000.0)
    r_lo, r_hi = fleet.ramp_bounds()
    for e in range(2):
        d = np.zeros(m)
        for t in range(300):
            x_lo, x_hi = step_bounds(d, fleet.c_up_mw, fleet.c_dn_mw, r_lo, r_hi)
            np.testing.assert_array_equal(r.x_mw[e, t], _sparse_naive(r.delta_mw[e, t], x_lo, x_hi))
            d = r.d_mw[e, t]


@pytest.mark.parametrize("rule", ["equitable", "sparse"])
def test_accumulated_metrics_equal_recomputation_from_paths(rule):
    """Every metric the kernel accumulates equals a plain numpy recomputation from x and d."""
    fleet = _fleet(np.random.default_rng(21), 6)
    f = synthetic_frequency(3 * 900, seed=22, sigma_hz=0.03).reshape(3, 900)
    r = replay(f, fleet, rule, beta_mw_per_hz=150.0)
    dt_h = 4.0 / 3600.0
    x, d = r.x_mw, r.d_mw
    np.testing.assert_allclose(r.energy_dn_mwh, np.maximum(d, 0).sum(axis=1) * dt_h, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.energy_up_mwh, np.minimum(d, 0).sum(axis=1) * dt_h, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.movement_mw, np.abs(x).sum(axis=(0, 1)), rtol=1e-12)
    np.testing.assert_array_equal(r.moved_steps, (x != 0).sum(axis=(0, 1)))
    np.testing.assert_array_equal(r.n_moved, (x != 0).sum(axis=2))
    np.testing.assert_allclose(r.sum_x_mw, x.sum(axis=2), rtol=1e-12, atol=1e-9)
    at_cap = ((d > 0) & (d >= fleet.c_dn_mw)) | ((d < 0) & (d <= -fleet.c_up_mw))
    np.testing.assert_array_equal(r.at_capacity_steps, at_cap.sum(axis=(0, 1)))
    # dispatch integrates the changes, reset to 0 at each hour
    np.testing.assert_allclose(d, np.cumsum(x, axis=1), atol=1e-9)
    met = r.metrics()
    err = np.abs(r.delta_mw - x.sum(axis=2))
    assert met["tracking_error_mean_mw"] == pytest.approx(err.mean(), rel=1e-9, abs=1e-12)
    # requested fleet dispatch: integrate Delta, capped at the fleet capacity, from 0 each hour
    req = np.zeros_like(r.delta_mw)
    for e in range(3):
        acc = 0.0
        for t in range(900):
            acc = min(fleet.total_c_dn_mw, max(-fleet.total_c_up_mw, acc + r.delta_mw[e, t]))
            req[e, t] = acc
    np.testing.assert_allclose(r.shortfall_mw, req - d.sum(axis=2), atol=1e-9)
    assert met["tracking_error_mwh"] == pytest.approx(np.abs(req - d.sum(axis=2)).sum() * dt_h, rel=1e-9, abs=1e-9)
    jain = lambda y: y.sum() ** 2 / (y.size * (y * y).sum())
    y = (np.abs(r.energy_up_mwh.sum(0)) + r.energy_dn_mwh.sum(0)) / (fleet.c_up_mw + fleet.c_dn_mw)
    y = y[(fleet.c_up_mw + fleet.c_dn_mw) > 0]
    assert met["fairness_jain"] == pytest.approx(jain(y))
    up = np.abs(r.energy_up_mwh.sum(0))[fleet.c_up_mw > 0] / (fleet.c_up_mw[fleet.c_up_mw > 0] * 3.0)
    dn = r.energy_dn_mwh.sum(0)[fleet.c_dn_mw > 0] / (fleet.c_dn_mw[fleet.c_dn_mw > 0] * 3.0)
    assert met["fairness_jain_up"] == pytest.approx(jain(up))
    assert met["fairness_jain_dn"] == pytest.approx(jain(dn))
    assert met["deployment_rate_dn"] == pytest.approx(r.energy_dn_mwh.sum() / (fleet.total_c_dn_mw * 3.0))


def test_hourly_capacities_equal_separate_runs():
    rng = np.random.default_rng(31)
    base = _fleet(rng, 5)
    cu = rng.uniform(0, 30, (3, 5)).round(1)
    cd = rng.uniform(0, 30, (3, 5)).round(1)
    cu[1, 2] = 0.0  # facility 2 offers no Reg-Up in hour 1
    f = synthetic_frequency(3 * 900, seed=32, sigma_hz=0.03).reshape(3, 900)
    r = replay(f, base, "sparse", 120.0, c_up_mw=cu, c_dn_mw=cd)
    up, dn = r.deployment_rates()
    e_up_tot = e_dn_tot = 0.0
    for e in range(3):
        fe = Fleet(base.name, cu[e], cd[e], base.ramp_up_mw_per_s, base.ramp_dn_mw_per_s)
        re = replay(f[e], fe, "sparse", 120.0)
        np.testing.assert_array_equal(re.d_mw, r.d_mw[e])
        u, d_ = re.deployment_rates()
        np.testing.assert_allclose(up[e], u[0], rtol=1e-12)
        np.testing.assert_allclose(dn[e], d_[0], rtol=1e-12)
        e_up_tot += re.energy_up_mwh.sum()
        e_dn_tot += re.energy_dn_mwh.sum()
    assert up[1, 2] == 0.0 and np.all(r.d_mw[1, :, 2] >= 0)
    met = r.metrics()
    # fleet rate: energy over capacity-hours summed over the hours
    assert met["deployment_rate_up"] == pytest.approx(e_up_tot / cu.sum())
    assert met["deployment_rate_dn"] == pytest.approx(e_dn_tot / cd.sum())
    with pytest.raises(ValueError, match=r"c_up_mw: expected shape \(3, 5\)"):
        replay(f, base, c_up_mw=np.ones((2, 5)))
    with pytest.raises(ValueError, match="episode 1"):
        replay(f, base, c_up_mw=cu, c_dn_mw=cd, d0_mw=np.where(np.arange(5) == 2, -0.5, 0.0))


def test_docstring_examples():
    import doctest
    import importlib
    import pkgutil

    import gridminer.dispatch as dsp

    attempted = failed = 0
    for mod in pkgutil.iter_modules(dsp.__path__, "gridminer.dispatch."):
        r = doctest.testmod(importlib.import_module(mod.name),
                            optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        attempted, failed = attempted + r.attempted, failed + r.failed
    assert attempted >= 6 and failed == 0
