"""Names that moved keep working from their old homes, with a DeprecationWarning naming the new one."""

from __future__ import annotations

import importlib

import numpy as np
import pytest


@pytest.mark.parametrize("old_module, name, new_module", [
    ("gridminer.data", "block_subsidy_hourly", "gridminer.mining"),
    ("gridminer.data.grid", "read_sfr_parameters", "gridminer.dynamics.case"),
    ("gridminer.dispatch", "DispatchConfig", "gridminer.cli._dispatch_config"),
    ("gridminer.dispatch", "SyntheticFrequencyConfig", "gridminer.cli._dispatch_config"),
])
def test_moved_name_warns_and_is_the_new_object(old_module, name, new_module):
    old = importlib.import_module(old_module)
    with pytest.warns(DeprecationWarning, match=new_module.replace(".", r"\.")):
        obj = getattr(old, name)
    assert obj is getattr(importlib.import_module(new_module), name)


def test_simulate_is_the_old_name_of_replay():
    import gridminer.dispatch

    with pytest.warns(DeprecationWarning, match=r"gridminer\.dispatch\.replay"):
        old = gridminer.dispatch.simulate
    assert old is gridminer.dispatch.replay


def test_renamed_keyword_warns_and_refuses_both():
    from gridminer._deprecation import renamed_kwargs

    @renamed_kwargs(btc_usd="btc_price_usd")
    def f(btc_price_usd=0.0):
        return btc_price_usd

    with pytest.warns(DeprecationWarning, match="'btc_usd' is deprecated, use 'btc_price_usd'"):
        assert f(btc_usd=2.0) == 2.0
    with pytest.raises(TypeError, match="both"):
        f(btc_usd=1.0, btc_price_usd=2.0)


def test_old_quantity_names_still_work_with_a_warning():
    from gridminer.casestudy.sweeps import SweepResult, sweep
    from gridminer.casestudy.worth import Economics

    with pytest.warns(DeprecationWarning, match="'mwh_per_btc' is deprecated, use 'energy_per_btc_mwh'"):
        econ = Economics(mwh_per_btc=200.0, electricity_price_usd_per_mwh=None)
    assert econ.energy_per_btc_mwh == 200.0
    with pytest.warns(DeprecationWarning, match="'electricity_price_usd_per_mwh'"):
        assert econ.electricity_usd_per_mwh is None
    with pytest.raises(TypeError, match="both"):
        Economics(mwh_per_btc=1.0, energy_per_btc_mwh=2.0)
    res = SweepResult(*(np.array([v]) for v in (1.0, 2.0, 3.0, 4.0, 0.5, 0.25, 0.25)), 10, 1.0)
    with pytest.warns(DeprecationWarning, match="'btc_price_usd'"):
        assert res.btc_usd.tolist() == [1.0]
    with pytest.warns(DeprecationWarning), pytest.raises(TypeError, match="btc_price_usd"):
        sweep(None, None, [1.0], [150.0], [50.0], btc_usd=[1.0])  # the old name and the new, positionally


def test_unknown_names_still_raise_attribute_error():
    import gridminer.data
    import gridminer.dispatch

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        gridminer.data.nope  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        gridminer.dispatch.nope  # noqa: B018


def test_figure_functions_take_the_btc_price_usd_name():
    import matplotlib

    matplotlib.use("Agg")
    from gridminer.casestudy import figures as F

    x = np.array([20000.0, 40000.0])
    with pytest.warns(DeprecationWarning, match="'btc_usd' is deprecated, use 'btc_price_usd'"):
        fig = F.profit_per_btc(btc_usd=x, curves={"150 MWh/BTC": np.array([1.0, 3.0])}, title="t")
    assert fig.axes[0].lines[0].get_xdata().tolist() == [20.0, 40.0]  # [k$/BTC]
