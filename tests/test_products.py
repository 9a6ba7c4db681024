"""Multi-product participation (gridminer.products): catalogue, deliverability, worths and the
exact hourly optimum against the same LP in HiGHS (gridminer.reference.products_lp).

Paper: El Helou, Menati & Xie, arXiv 2303.09081, Section "Mining Facilities Profit Formulation"
(Eqs. w_up, w_dn, net_rewards, convex, optimal_c); Table I for the 2022 deployment rates.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gridminer import participation as PA
from gridminer import products as PR
from gridminer.products import _kernels as KN
from gridminer.reference import products_lp, solve_lp

# ---------------------------------------------------------------- catalogue


def test_catalogue_codes_directions_and_paper_defaults():
    cat = PR.catalogue()
    assert tuple(cat.index) == ("REGUP", "REGDN", "RRS", "ECRS", "NSPIN")
    assert cat["direction"].to_dict() == {"REGUP": "up", "REGDN": "down", "RRS": "up", "ECRS": "up", "NSPIN": "up"}
    # paper Table I (2022 averages): ε_up = −16 %, ε_dn = +25 %
    assert cat.loc["REGUP", "default_deployment"] == -0.16 and cat.loc["REGDN", "default_deployment"] == 0.25
    for code in ("RRS", "ECRS", "NSPIN"):
        assert "ASSUMPTION" in cat.loc[code, "deployment_source"]
        assert -0.01 <= cat.loc[code, "default_deployment"] < 0
    assert cat.loc["ECRS", "launch_utc"] == "2023-06-10T05:00:00Z"
    assert "NPRR 863" in cat.loc["ECRS", "source"]
    assert cat.loc["NSPIN", "full_response_s"] == 1800 and cat.loc["ECRS", "full_response_s"] == 600
    assert PR.directions(["REGDN", "RRS"]).tolist() == [False, True]


def test_unknown_and_repeated_products_are_refused():
    with pytest.raises(ValueError, match="expected one of REGUP, REGDN, RRS, ECRS, NSPIN, got 'FFR'"):
        PR.get_product("FFR")
    with pytest.raises(ValueError, match="at most once"):
        PR.catalogue(["RRS", "rrs"])


def test_deliverability_rules():
    # 20 MW, 1 MW/s, 0.2 s delay, AGC and relay: everything (Reg ramp-limit 299.8 MW > C)
    d = PR.deliverability(20.0, 1.0, 0.2, agc_4s=True, frequency_relay=True)
    assert {c: v.deliverable_mw for c, v in d.items()} == {"REGUP": 20.0, "REGDN": 20.0, "RRS": 20.0, "ECRS": 20.0,
                                                           "NSPIN": 20.0}
    assert all(v.reason is None for v in d.values())
    # slow site, 0.01 MW/s after 60 s: ECRS (600 s) 5.4 MW, NSPIN (1800 s) 17.4 MW, Reg 2.4 MW, RRS refused
    d = PR.deliverability(20.0, 0.01, 60.0, agc_4s=True, frequency_relay=False)
    assert d["ECRS"].deliverable_mw == pytest.approx(5.4) and d["NSPIN"].deliverable_mw == pytest.approx(17.4)
    assert d["REGUP"].deliverable_mw == pytest.approx(2.4)
    assert d["RRS"].deliverable_mw == 0 and "0.5 s" in d["RRS"].reason and "60 s" in d["RRS"].reason
    # no AGC: Reg refused with the reason; relay-only site gives its whole block to RRS
    d = PR.deliverability(10.0, 5.0, 0.2, agc_4s=False, frequency_relay=True)
    assert d["REGUP"].deliverable_mw == 0 and "4-s AGC" in d["REGUP"].reason
    assert d["RRS"].deliverable_mw == 10.0
    d = PR.deliverability(10.0, 5.0, 0.2, agc_4s=False, frequency_relay=False, products=["RRS"])
    assert "under-frequency relay" in d["RRS"].reason
    # 40-minute start: NSPIN refused too
    d = PR.deliverability(10.0, 5.0, 2400.0, agc_4s=True, frequency_relay=True, products=["NSPIN"])
    assert "1800 s" in d["NSPIN"].reason
    with pytest.raises(ValueError, match="ramp_mw_per_s"):
        PR.deliverability(10.0, 0.0, 1.0, agc_4s=True, frequency_relay=True)


def test_availability_ecrs_launch_and_nspin_for_non_controllable():
    t = pd.to_datetime(["2022-05-27T04:00Z", "2022-05-27T05:00Z", "2023-06-10T04:00Z", "2023-06-10T05:00Z"])
    a = PR.availability(t)
    assert a[:, 3].tolist() == [False, False, False, True]  # ECRS from HE01 2023-06-10 = 05:00Z
    assert a[:, [0, 1, 2, 4]].all()
    b = PR.availability(t, ["NSPIN"], controllable=False)
    assert b[:, 0].tolist() == [False, True, True, True]
    with pytest.raises(ValueError, match="time-zone aware"):
        PR.availability(pd.to_datetime(["2023-06-10 05:00"]))


def test_deployment_rates_flat_profile_and_array():
    # 2023-03-12 is the spring-forward day: 07:00Z is 01:00 CST, 08:00Z is 03:00 CDT
    t = pd.to_datetime(["2023-03-12T06:00Z", "2023-03-12T07:00Z", "2023-03-12T08:00Z"])
    prof = -np.arange(24) / 100.0
    e = PR.deployment_rates(t, ["REGUP", "REGDN", "ECRS"], {"REGUP": prof, "ECRS": [-0.1, -0.2, -0.3]})
    assert e[:, 0].tolist() == [0.0, -0.01, -0.03]  # Central hours 0, 1, 3
    assert e[:, 1].tolist() == [0.25] * 3
    assert e[:, 2].tolist() == [-0.1, -0.2, -0.3]
    with pytest.raises(ValueError, match=r"rates\[REGDN\]: must be >= 0"):
        PR.deployment_rates(t, ["REGDN"], {"REGDN": -0.1})
    with pytest.raises(ValueError, match="24 hour-of-day values or 3 hourly values"):
        PR.deployment_rates(t, ["REGUP"], {"REGUP": [-0.1, -0.2]})
    with pytest.raises(ValueError, match="not among"):
        PR.deployment_rates(t, ["REGUP"], {"RRS": -0.1})


# ---------------------------------------------------------------- worths


def test_worths_follow_the_paper_per_direction():
    pi = np.array([10.0, 5.0, 8.0])
    eps = np.array([-0.16, 0.25, -0.01])
    w = PR.worths(pi, [100.0, -20.0], eps, ["REGUP", "REGDN", "RRS"])
    # ρ = 100 ≥ 0: up 10 + 100(−0.16) = −6; down 5 + 100(0.25 − 1) = −70; RRS 8 − 1 = 7
    # ρ = −20 < 0: up 10 − 20(0.84) = −6.8; down 5 − 20(0.25) = 0; RRS 8 − 20(0.99) = −11.8
    np.testing.assert_allclose(w, [[-6.0, -70.0, 7.0], [-6.8, 0.0, -11.8]], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="deployment"):
        PR.worths(pi, [1.0], [0.1, 0.25, -0.01], ["REGUP", "REGDN", "RRS"])


# ---------------------------------------------------------------- optimum vs HiGHS


@st.composite
def _problems(draw):
    """K ≤ 6 classes × P ≤ 5 products; worths continuous or small integers (many exact ties),
    some NaN; capacities and caps continuous, whole (ties of bottlenecks), 0 or inf."""
    k, p = draw(st.integers(1, 6)), draw(st.integers(1, 5))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    ties, nan, whole = draw(st.booleans()), draw(st.booleans()), draw(st.booleans())
    w = rng.integers(-3, 4, (k, p)).astype(float) if ties else rng.normal(0, 20, (k, p))
    if nan:
        w[rng.random((k, p)) < 0.2] = np.nan
    cap_k = rng.integers(0, 6, k).astype(float) if whole else rng.uniform(0, 30, k)
    cap_p = rng.integers(0, 7, p).astype(float) if whole else rng.uniform(0, 40, p)
    cap_p[rng.random(p) < draw(st.sampled_from([0.0, 0.3, 0.7, 1.0]))] = np.inf
    return w, cap_k, cap_p


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_problems())
def test_optimum_equals_highs(prob):
    w, cap_k, cap_p = prob
    a = PR.optimal_allocation(w, cap_k, cap_p)
    _, obj = products_lp(w, cap_k, cap_p)
    assert abs(float(a.reward_usd) - obj) <= 1e-9 * max(1.0, abs(obj))
    c = a.mw
    assert (c >= 0).all()
    assert (c.sum(axis=1) <= cap_k * (1 + 1e-12) + 1e-12).all()
    assert (c.sum(axis=0) <= cap_p * (1 + 1e-12) + 1e-12).all()
    assert (c[~(w > 0)] == 0).all()  # NaN or non-positive worth: never offered
    # the reported reward is the allocation's objective
    assert float(a.reward_usd) == pytest.approx(float(np.where(c > 0, w * c, 0).sum()), rel=1e-12, abs=1e-12)
    # ties (whole-number worths: exact ties are common): among optimal allocations, the one
    # minimising Σ c_kp (k + 1)(p + 1) (second-stage LP; worth gaps ≥ 1 dwarf its 1e-9 slack)
    if np.all(np.isnan(w) | (w == np.round(w))):
        key = np.outer(np.arange(1, w.shape[0] + 1), np.arange(1, w.shape[1] + 1)).astype(float)
        assert float((c * key).sum()) <= _tie_key_optimum(w, cap_k, cap_p, obj, key) + 1e-6 * (1 + c.sum())


def _tie_key_optimum(w, cap_k, cap_p, obj, key):
    """min Σ c·key over the allocations within 1e-9 of the optimum objective (HiGHS)."""
    n_k, n_p = w.shape
    ok = (w > 0).reshape(-1)  # non-positive or NaN worths are never offered
    a = np.zeros((n_k + n_p + 1, n_k * n_p))
    for k in range(n_k):
        a[k, k * n_p:(k + 1) * n_p] = 1.0
        a[n_k:n_k + n_p, k * n_p:(k + 1) * n_p] += np.eye(n_p)
    a[-1] = np.where(ok, w.reshape(-1), 0.0)
    lo = np.r_[np.full(n_k + n_p, -np.inf), obj - 1e-9 * max(1.0, abs(obj))]
    hi = np.r_[cap_k, cap_p, np.inf]
    _, val = solve_lp(key.reshape(-1), np.zeros(n_k * n_p), np.where(ok, np.inf, 0.0), a, lo, hi)
    return val


@st.composite
def _binding_problems(draw):
    """Hour-scenarios whose separable allocation exceeds a cap: worths given (continuous or
    small integers) or from prices (whole or continuous) and ρ of either sign in the merit
    order; NaN worths, zero-capacity classes, zero, binding and missing caps."""
    k, p = draw(st.integers(1, 8)), draw(st.integers(1, 5))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    whole = draw(st.booleans())
    rho = None
    if draw(st.booleans()):
        codes = ["REGUP", "REGDN", "RRS", "ECRS", "NSPIN"][:p]
        price = rng.integers(0, 6, p).astype(float) if whole else rng.lognormal(1.5, 1.0, p)
        rho = rng.integers(-4, 5, k).astype(float) * draw(st.sampled_from([1.0, 2.5])) if whole else rng.normal(20, 40, k)
        eps = np.where(PR.directions(codes), -1, 1) * rng.choice([0.0, 0.25, 0.5], p)
        w = PR.worths(price, rho, eps, codes)
    else:
        w = rng.integers(-3, 4, (k, p)).astype(float) if whole else rng.normal(0, 20, (k, p))
    if draw(st.booleans()):
        w[rng.random((k, p)) < 0.2] = np.nan
    cap_k = rng.integers(0, 6, k).astype(float) if whole else rng.uniform(0, 30, k) * (rng.random(k) > 0.15)
    cap_p = rng.integers(0, 7, p).astype(float) if whole else rng.uniform(0, 40, p)
    cap_p[rng.random(p) < draw(st.sampled_from([0.0, 0.3, 0.7]))] = np.inf
    best = np.where(np.nan_to_num(w, nan=-1.0) > 0, np.nan_to_num(w, nan=-1.0), 0.0).argmax(axis=1)
    load = np.bincount(best, weights=cap_k * (np.nan_to_num(w, nan=-1.0).max(axis=1) > 0), minlength=p)
    j = int(load.argmax())
    if not np.isfinite(cap_p[j]) or cap_p[j] >= load[j]:
        cap_p[j] = np.floor(load[j] * draw(st.sampled_from([0.0, 0.3, 0.5, 0.8]))) if whole else load[j] * rng.uniform(0, 1)
    return w, cap_k, cap_p, rho


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(_binding_problems())
def test_warm_started_solver_equals_augmenting_paths_from_zero(prob):
    """solve_one (separable start, regret steps, Dijkstra) and solve_ssp (Bellman–Ford from zero
    flow) return the same allocation, whenever a cap binds, ties included."""
    w, cap_k, cap_p, rho = prob
    n_k, n_p = w.shape
    sort = rho is not None
    order = np.arange(n_k) if rho is None else np.empty(n_k, np.int64)
    rho = np.zeros(n_k) if rho is None else rho
    out = []
    for solve in (KN.solve_one, KN.solve_ssp):
        fbuf, ibuf = KN.scratch(n_k, n_p)
        c = np.full((n_k, n_p), np.nan)
        obj, status = solve(w, cap_k, cap_p, order.copy(), rho, sort, c, fbuf, ibuf)
        out.append((c, obj, status))
    (c, obj, status), (c_ref, obj_ref, status_ref) = out
    assume(status_ref == KN.STATUS_AUGMENTED)
    assert status == status_ref
    assert np.abs(c - c_ref).max() <= 1e-12 * (1.0 + np.abs(c_ref).max())
    assert abs(obj - obj_ref) <= 1e-12 * (1.0 + abs(obj_ref))


def test_warm_start_hands_a_tie_it_cannot_settle_to_augmenting_paths():
    # worth and tie key both tie between two optima: the uniqueness check fails, solve_ssp answers
    w = np.array([[3.0, 1.0, 3.0], [1.0, 1.0, -3.0], [-1.0, 2.0, 2.0]])
    cap_k, cap_p, order = np.array([5.0, 1.0, 2.0]), np.array([4.0, 2.0, 4.0]), np.array([2, 0, 1])
    fbuf, ibuf = KN.scratch(3, 3)
    c = np.empty((3, 3))
    KN._separable_c(w, cap_k, cap_p, c, fbuf)
    assert not KN._warm(w, cap_k, cap_p, order, c, fbuf, ibuf, 1e-11)
    c_ref = np.empty((3, 3))
    assert KN.solve_ssp(w, cap_k, cap_p, order, fbuf, False, c_ref, fbuf, ibuf)[1] == KN.STATUS_AUGMENTED
    assert KN.solve_one(w, cap_k, cap_p, order, fbuf, False, c, fbuf, ibuf)[1] == KN.STATUS_AUGMENTED
    np.testing.assert_array_equal(c, c_ref)
    np.testing.assert_array_equal(c_ref, [[4.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 1.0, 1.0]])


def test_binding_cap_needs_rerouting_that_greedy_misses():
    # class 0 is best on both products; class 1 only on product 0. Greedy by worth puts class 0
    # on product 0 (12) and leaves class 1 with product 1's cap used up: 12·10 + 0 = 120. The
    # optimum moves class 0 to product 1 and gives product 0 to class 1: 11·10 + 9·10 = 200.
    w = np.array([[12.0, 11.0], [9.0, -1.0]])
    a = PR.optimal_allocation(w, [10.0, 10.0], [10.0, 10.0])
    assert a.capped and float(a.reward_usd) == 200.0
    np.testing.assert_array_equal(a.mw, [[0.0, 10.0], [10.0, 0.0]])
    assert products_lp(w, [10.0, 10.0], [10.0, 10.0])[1] == 200.0


def test_no_binding_cap_is_separable_and_unavailable_products_get_nothing():
    w = np.array([[5.0, 7.0, 1.0], [4.0, 2.0, 9.0]])
    a = PR.optimal_allocation(w, [3.0, 2.0], [np.inf, 3.0, 0.0])
    assert not a.capped
    np.testing.assert_array_equal(a.mw, [[0.0, 3.0, 0.0], [2.0, 0.0, 0.0]])
    assert float(a.reward_usd) == 3 * 7 + 2 * 4


def test_ties_reg_up_first_and_least_profitable_class_first():
    # one class, equal worths: the earlier product (REGUP) wins, as participation.decide
    a = PR.optimal_allocation([[3.0, 3.0]], [1.0])
    np.testing.assert_array_equal(a.mw, [[1.0, 0.0]])
    # ε = 0 and ρ ≥ 0: every class has the same worth π; a 5 MW cap goes to the least profitable class
    rho = np.array([80.0, 20.0, 50.0])
    b = PR.optimal_allocation_from_prices(np.array([[10.0]]), rho[None, None, :], [0.0], [4.0, 4.0, 4.0], [5.0],
                                          products=["RRS"])
    np.testing.assert_array_equal(b.mw[0, 0, :, 0], [0.0, 4.0, 1.0])
    assert b.capped[0, 0] and b.reward_usd[0, 0] == 50.0


def test_from_prices_equals_worths_then_allocation():
    rng = np.random.default_rng(3)
    h, s, k = 50, 7, 4
    price = rng.lognormal(2, 1, (h, 1, 5))
    price[::9, 0, 3] = np.nan
    rho = rng.uniform(-40, 120, (1, s, k)) + np.linspace(0, 30, k)
    eps = np.array([-0.16, 0.25, -0.001, -0.005, -0.005])
    cap_p = np.where(rng.random((h, 1, 5)) < 0.3, 3.0, np.inf)
    a = PR.optimal_allocation_from_prices(price, rho, eps, [2.0, 3.0, 1.0, 4.0], cap_p)
    w = PR.worths(price, rho, eps)
    b = PR.optimal_allocation(w, [2.0, 3.0, 1.0, 4.0], np.broadcast_to(cap_p, (h, s, 5)))
    np.testing.assert_allclose(a.reward_usd, b.reward_usd, rtol=1e-12)
    assert a.capped.any() and not a.capped.all()
    r = PR.optimal_allocation_from_prices(price, rho, eps, [2.0, 3.0, 1.0, 4.0], cap_p, keep_mw=False)
    assert r.mw is None and np.array_equal(r.reward_usd, a.reward_usd)


def test_net_reward_adds_the_mining_baseline():
    w = np.array([[2.0, -1.0]])
    c = np.array([[3.0, 0.0]])
    assert PR.net_reward_usd(c, w, [5.0], [40.0]) == 2 * 3 + 5 * 40


def test_offer_curve_is_the_merit_order():
    # ρ = (30, 10, −5) $/MWh, ε_up = −0.16 for REGUP: costs 4.8, 1.6, 5 − 0.8 = 4.2
    cur = PR.offer_curve([30.0, 10.0, -5.0], [2.0, 3.0, 1.0], [-0.16, 0.25], ["REGUP", "REGDN"])
    up = cur["REGUP"]
    assert up["class"].tolist() == [1, 2, 0]
    np.testing.assert_allclose(up["cost_usd_per_mw"], [1.6, 4.2, 4.8])
    assert up["mw_cumulative"].tolist() == [3.0, 4.0, 6.0]
    # REGDN: ρ ≥ 0 idles the class (cost ρ(1 − ε)); ρ < 0 runs it only when deployed (cost −ρε = 1.25)
    np.testing.assert_allclose(cur["REGDN"]["cost_usd_per_mw"], [1.25, 7.5, 22.5])


# ---------------------------------------------------------------- the paper's two-product case


def _paper_case(pu, pdn, rho, cap):
    wu = PA.worth_up(pu, rho, -0.16)
    wd = PA.worth_dn(pdn, rho, 0.25)
    return wu, wd, PA.decide(wu, wd, cap)


def test_two_products_one_class_equals_participation_decide_bitwise():
    rng = np.random.default_rng(7)
    n = 20_000
    pu, pdn = rng.lognormal(2.0, 1.2, n), rng.lognormal(1.6, 1.0, n)
    rho = rng.uniform(-50, 250, n)
    pu[::101] = np.nan
    rho[::37] = 0.0
    pdn[::53] = pu[::53] = 10.0  # exact ties of price
    wu, wd, (choice, c_up, c_dn, reward) = _paper_case(pu, pdn, rho, 10.0)
    w = PR.worths(np.c_[pu, pdn], rho[:, None], [-0.16, 0.25], ["REGUP", "REGDN"])
    assert np.array_equal(w[:, 0, 0], wu, equal_nan=True) and np.array_equal(w[:, 0, 1], wd, equal_nan=True)
    a = PR.optimal_allocation(w, [10.0])
    assert np.array_equal(a.mw[:, 0, 0], c_up) and np.array_equal(a.mw[:, 0, 1], c_dn)
    assert np.array_equal(a.reward_usd, reward)
    assert np.array_equal(PR.best_product(w)[:, 0] + 1, choice)
    b = PR.optimal_allocation_from_prices(np.c_[pu, pdn], rho[:, None, None], [-0.16, 0.25], 10.0,
                                          products=["REGUP", "REGDN"])
    assert np.array_equal(b.mw[:, 0, 0], a.mw[:, 0]) and np.array_equal(b.reward_usd[:, 0], reward)


# ---------------------------------------------------------------- backtest kernel


def test_decide_and_settle_equals_a_naive_hourly_loop_with_highs_decisions():
    """Decisions by HiGHS one hour at a time, settlement in plain loops: independent of the kernel."""
    rng = np.random.default_rng(11)
    h, s, k, p = 40, 3, 3, 5
    up = [True, False, True, True, True]
    price_hat = rng.lognormal(2, 1, (h, p))
    price = price_hat * rng.lognormal(0, 0.5, (h, p))
    price_hat[5, 3] = np.nan  # no estimate: never offered
    rho_hat = rng.uniform(-30, 90, (h, s, k))
    rho = rho_hat + rng.normal(0, 20, (h, s, k))
    eps_hat = np.array([-0.16, 0.25, -0.001, -0.005, -0.003])  # distinct: no structural ties
    eps = np.where(up, -1, 1) * rng.uniform(0, 0.4, (h, s, p))
    cap_k = np.array([2.0, 3.0, 5.0])
    cap_p = np.array([np.inf, 4.0, 3.0, np.inf, 2.0])
    group = np.arange(h) // 15
    got = PR.decide_and_settle((price_hat, rho_hat, eps_hat), (price, rho, eps), cap_k, cap_p, group=group)
    part = np.zeros((3, s, k, p))
    mining = np.zeros((3, s, k))
    for i in range(h):
        for j in range(s):
            w_hat = np.empty((k, p))
            w_real = np.empty((k, p))
            for a in range(k):
                for b in range(p):
                    for w, pi, r, e in ((w_hat, price_hat[i, b], rho_hat[i, j, a], eps_hat[b]),
                                        (w_real, price[i, b], rho[i, j, a], eps[i, j, b])):
                        w[a, b] = pi + r * (e + (1.0 if r < 0 else 0.0)) if up[b] else pi + r * (e - (1.0 if r >= 0 else 0.0))
            c, _ = products_lp(w_hat, cap_k, cap_p)
            part[group[i], j] += c * w_real
            mining[group[i], j] += cap_k * np.maximum(rho[i, j], 0)
    np.testing.assert_allclose(got.participation_usd, part, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got.mining_usd, mining, rtol=1e-12)
    np.testing.assert_allclose(got.total_usd, mining.sum(-1) + part.sum((-2, -1)), rtol=1e-9)
    assert got.hours_capped.sum() > 0 and (got.awarded_mwh.sum(-1) <= cap_k * 15 + 1e-9).all()
    # worths given directly: the same decisions
    w_hat = PR.worths(price_hat[:, None, :], rho_hat, eps_hat)
    again = PR.decide_and_settle(w_hat, (price, rho, eps), cap_k, cap_p, group=group)
    np.testing.assert_allclose(again.participation_usd, got.participation_usd, rtol=1e-12, atol=1e-12)
