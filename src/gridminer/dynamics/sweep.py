"""Sweep of the AGC gain beta and the loss size: where does the miners' advantage hold?

For every (beta, loss) pair the three scenarios are run with the same beta and loss, and the
recovery times are compared. ``ranking_<band>`` is True when
``recovery(miners) < recovery(fast_10x) < recovery(existing)``, each by at least a margin
(1 s by default), counting "not
recovered within the run" as infinitely late (two runs that both never recover are a tie, so
the ranking does not hold).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gridminer._validation import as_float_array

__all__ = ["sweep", "ranking_table"]

_ORDER = ("miners", "fast_10x", "existing")


def _late(v):
    return np.inf if v is None else float(v)


def sweep(scenarios: dict, beta_mw_per_hz, loss_mw, *, simulate=None) -> pd.DataFrame:
    """Run every scenario for every ``beta`` x ``loss``.

    Parameters
    ----------
    scenarios : dict of str -> Scenario
        Must hold ``existing``, ``fast_10x`` and ``miners`` (:func:`.scenario.default_scenarios`).
    beta_mw_per_hz, loss_mw : array_like
        Values of ``agc.beta_mw_per_hz`` [MW/Hz per step] and ``event.loss_mw`` [MW].
    simulate : callable, optional
        ``simulate(scenario) -> SimulationResult`` (default :func:`.sfr.simulate_sfr`).

    Returns
    -------
    pandas.DataFrame
        One row per (beta, loss, scenario): ``beta_mw_per_hz, loss_mw, scenario, nadir_hz,
        recovery_s_0036, recovery_s_001`` (NaN = not recovered within the run), ``error``
        (message when the run failed, e.g. diverged).
    """
    from gridminer.dynamics.sfr import SimulationError, simulate_sfr

    run = simulate or simulate_sfr
    missing = [n for n in _ORDER if n not in scenarios]
    if missing:
        raise ValueError(f"scenarios: missing {missing} (need {list(_ORDER)})")
    betas = np.atleast_1d(as_float_array("beta_mw_per_hz", beta_mw_per_hz, positive=True))
    losses = np.atleast_1d(as_float_array("loss_mw", loss_mw, positive=True))
    rows = []
    for beta in betas:
        for loss in losses:
            for name in _ORDER:
                sc = scenarios[name].model_copy(deep=True)
                sc.agc.beta_mw_per_hz = float(beta)
                sc.event.loss_mw = float(loss)
                sc = type(sc).model_validate(sc.model_dump())
                row = {"beta_mw_per_hz": float(beta), "loss_mw": float(loss), "scenario": name}
                try:
                    m = run(sc).metrics
                    row.update(nadir_hz=m["nadir_hz"], recovery_s_0036=_late(m["recovery_s_0036"]),
                               recovery_s_001=_late(m["recovery_s_001"]), error="")
                except SimulationError as exc:
                    row.update(nadir_hz=np.nan, recovery_s_0036=np.inf, recovery_s_001=np.inf, error=str(exc))
                rows.append(row)
    df = pd.DataFrame(rows)
    for c in ("recovery_s_0036", "recovery_s_001"):
        df[c] = df[c].replace(np.inf, np.nan)
    return df


def _before(a: float, b: float, margin: float) -> bool:
    """``a`` recovers earlier than ``b`` by ``margin`` (never recovering = infinitely late)."""
    return bool(np.isfinite(a) and a + margin <= b)


def ranking_table(df: pd.DataFrame, margin_s: float = 1.0) -> pd.DataFrame:
    """Per (beta, loss): recovery times of the three scenarios side by side and whether the
    ranking miners < fast_10x < existing holds, for each band (``ranking_0036``,
    ``ranking_001``), and ``miners_gain_s_<band>`` = recovery(fast_10x) - recovery(miners) [s]
    (inf when only the miners recover, NaN when they do not). The ranking holds only when
    each gap is at least ``margin_s`` seconds (near-ties are not counted as an advantage)."""
    out = []
    for (beta, loss), g in df.groupby(["beta_mw_per_hz", "loss_mw"], sort=True):
        r = g.set_index("scenario")
        row = {"beta_mw_per_hz": beta, "loss_mw": loss}
        for band in ("0036", "001"):
            vals = [r.loc[n, f"recovery_s_{band}"] for n in _ORDER]
            late = [np.inf if np.isnan(v) else v for v in vals]
            for n, v in zip(_ORDER, vals):
                row[f"{n}_s_{band}"] = v
            row[f"ranking_{band}"] = bool(_before(late[0], late[1], margin_s) and _before(late[1], late[2], margin_s))
            # seconds the miners gain over ten-times-faster regulation (inf: only they recover)
            row[f"miners_gain_s_{band}"] = late[1] - late[0] if np.isfinite(late[0]) else np.nan
        out.append(row)
    return pd.DataFrame(out)
