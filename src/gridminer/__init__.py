"""gridminer: frequency regulation by cryptocurrency-mining loads.

Implements and extends El Helou, Menati & Xie, "Physical and Economic Viability of
Cryptocurrency Mining for Provision of Frequency Regulation: A Real-World Texas Case Study"
(arXiv 2303.09081).

Layout (one module per concept, pvlib-style):

- :mod:`gridminer.mining` -- energy per BTC, block subsidy, hashprice, mining rate of return.
- :mod:`gridminer.participation` -- day-ahead rewards, worth factors, optimal capacities.
- :mod:`gridminer.reference` -- LP reference solutions (HiGHS) used by tests and benchmarks.
- :mod:`gridminer.dispatch` -- 4-second integral droop control and regulation allocation.
- :mod:`gridminer.data` -- every file and network read, the local DuckDB/Parquet store.
- :mod:`gridminer.casestudy` -- backtests, sweeps, figures and the paper reproduction.
- :mod:`gridminer.dynamics` -- system frequency after a generation loss.

Computation modules never read files or the network; :mod:`gridminer.data` never computes
economics.
"""

__version__ = "0.1.0"
