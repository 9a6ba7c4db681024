"""The paper's two-product case through gridminer.products on the real 2019-2022 record.

With products (REGUP, REGDN), one machine class and no product caps, the multi-product engine
must reproduce the paper engine (gridminer.participation.decide, via the case-study backtest)
exactly: the same capacities in every hour and the same profits. Paper: El Helou, Menati &
Xie, arXiv 2303.09081, Eqs. optimal_c and net_rewards; data: ../shared/data (PROVENANCE.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from gridminer import products as PR
from gridminer.casestudy.deployment import deployment_rates
from gridminer.casestudy.market import select_period
from gridminer.casestudy.strategies import backtest, realised_worth
from gridminer.casestudy.worth import Economics, expected_worth

CAP_MW = 10.0
TWO = ["REGUP", "REGDN"]


@pytest.fixture(scope="module")
def case(real_hourly_all):
    real = select_period(real_hourly_all, "2019-01-01", "2023-01-01")
    dep = deployment_rates(real)
    econ = Economics()
    bt = backtest(real, econ, dep, capacity_mw=CAP_MW,
                  strategies=["month_hour_in_sample", "month_hour_out_of_sample", "perfect_foresight"])
    return real, dep, econ, bt


def _realised(real, econ, dep):
    _, _, rho = realised_worth(real, econ, dep)
    price = real[["regup_usd_per_mw", "regdn_usd_per_mw"]].to_numpy(float)
    return price, rho[:, None, None], np.c_[dep.realised_up, dep.realised_dn][:, None, :]


def test_out_of_sample_rule_equals_participation_decide_on_2019_2022(case):
    real, dep, econ, bt = case
    assert len(real) == 35064
    est = expected_worth(real, econ, dep, "out_of_sample")
    known_up = dep.known_up if dep.known_up is not None else dep.expected_up
    known_dn = dep.known_dn if dep.known_dn is not None else dep.expected_dn
    expected = (np.c_[est.pi_up, est.pi_dn], est.rho[:, None, None], np.c_[known_up, known_dn][:, None, :])
    a = PR.optimal_allocation_from_prices(*expected, CAP_MW, products=TWO)
    s = "month_hour_out_of_sample"
    assert np.array_equal(a.mw[:, 0, 0, 0], bt.c_up[s].to_numpy())
    assert np.array_equal(a.mw[:, 0, 0, 1], bt.c_dn[s].to_numpy())
    assert not a.capped.any()
    # both products are chosen in some hours, and neither in others
    assert (a.mw[:, 0, 0, 0] > 0).sum() > 1000 and (a.mw[:, 0, 0, 1] > 0).sum() > 1000
    assert (a.mw[:, 0, 0].sum(-1) == 0).sum() > 1000
    # settled on realised prices, per year, as the case-study backtest
    year = real["year"].to_numpy() - 2019
    st = PR.decide_and_settle(expected, _realised(real, econ, dep), CAP_MW, group=year, products=TWO)
    want = bt.profit[s].groupby(year).sum().to_numpy()
    np.testing.assert_allclose(st.participation_usd.sum(axis=(1, 2, 3)), want, rtol=1e-9, atol=1e-6)
    assert np.isfinite(want).all() and want.std() > 0


def test_in_sample_and_perfect_foresight_through_the_worth_form(case):
    real, dep, econ, bt = case
    year = real["year"].to_numpy() - 2019
    realised = _realised(real, econ, dep)
    est = expected_worth(real, econ, dep, "in_sample")
    for s, (wu, wd) in {"month_hour_in_sample": (est.w_up, est.w_dn),
                        "perfect_foresight": realised_worth(real, econ, dep)[:2]}.items():
        w = np.stack([wu, wd], axis=-1)[:, None, None, :]
        a = PR.optimal_allocation(w, [CAP_MW])
        assert np.array_equal(a.mw[:, 0, 0, 0], bt.c_up[s].to_numpy()), s
        assert np.array_equal(a.mw[:, 0, 0, 1], bt.c_dn[s].to_numpy()), s
        st = PR.decide_and_settle(w, realised, CAP_MW, group=year, products=TWO)
        want = bt.profit[s].groupby(year).sum().to_numpy()
        np.testing.assert_allclose(st.participation_usd.sum(axis=(1, 2, 3)), want, rtol=1e-9, atol=1e-6)
    # perfect foresight bounds the out-of-sample rule every year
    pf = bt.profit["perfect_foresight"].groupby(year).sum()
    assert (pf >= bt.profit["month_hour_out_of_sample"].groupby(year).sum()).all()
