"""The paper's Texas case study: expected worths, strategies, sweeps, figures and the report.

Modules (pure computation unless noted):

- :mod:`~gridminer.casestudy.market` -- the hourly table (prices, BTC, difficulty, DAM,
  procured/deployed) from the long tables of :func:`gridminer.data.load`;
- :mod:`~gridminer.casestudy.deployment` -- deployment-rate assumptions (measured, the
  paper's 2022 flat rates, or the dispatch engine), always named;
- :mod:`~gridminer.casestudy.worth` -- E[π], E[ε], E[w] per (year, month, hour), in-sample
  and out-of-sample, and the Eq. optimal_c choice grid;
- :mod:`~gridminer.casestudy.strategies` -- hour-by-hour backtests on realised prices;
- :mod:`~gridminer.casestudy.sweeps` -- BTC × MWh/BTC × electricity sweeps (compiled kernel);
- :mod:`~gridminer.casestudy.paper` -- the numbers behind each table and figure;
- :mod:`~gridminer.casestudy.demo` -- the seeded SYNTHETIC market of ``--demo``;
- :mod:`~gridminer.casestudy.figures`, :mod:`~gridminer.casestudy.outputs`,
  :mod:`~gridminer.casestudy.report` -- output;
- :mod:`~gridminer.casestudy.reproduce` -- the pipeline behind ``gridminer reproduce``.
"""

from gridminer.casestudy.deployment import DeploymentRates, deployment_rates
from gridminer.casestudy.market import assemble_hourly, select_period
from gridminer.casestudy.strategies import STRATEGIES, BacktestResult, backtest
from gridminer.casestudy.sweeps import SweepResult, sweep
from gridminer.casestudy.worth import (
    Economics,
    WorthEstimate,
    choice_grid,
    expected_worth,
)

__all__ = [
    "STRATEGIES",
    "BacktestResult",
    "DeploymentRates",
    "Economics",
    "SweepResult",
    "WorthEstimate",
    "assemble_hourly",
    "backtest",
    "choice_grid",
    "deployment_rates",
    "expected_worth",
    "select_period",
    "sweep",
]
