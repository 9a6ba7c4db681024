"""The site's hourly offer under each strategy, and hour-by-hour settlement.

Arrays are hours × classes × products, ``(H, K, P)``, products in the order of
``cfg.products.allowed``. The hourly optimum (Σ_p c_kp ≤ C_k per class, Σ_k c_kp ≤ Q_p per
product) is :func:`gridminer.products.optimal_allocation`; without binding caps it is separable
(each class puts all of C_k on its best positive worth, the earlier product on ties).

Strategies (every one fixes c_kp[h] day-ahead, then each hour is settled on realised worths):

- ``never``: no offer; the site mines and curtails when ρ_k < 0.
- ``always``: each class offers all of C_k every hour in the allowed product with the highest
  expected worth, whatever its sign.
- ``month_hour_out_of_sample``: the paper's rule per (class, hour) with worths known at the
  offer (trailing same-hour prices, BTC/difficulty/fee share of UTC day d − 2): the hourly
  optimum of the expected worths.
- ``cvar``: per class, the product maximising mean − λ·CVaR_α(loss) of the per-MW worth over the
  trailing same-hour price sample (with ρ̂ known at the offer); since that objective is
  positively homogeneous in the offered MW, the class offers all of C_k or nothing. λ = 0 gives
  the out-of-sample rule.
- ``perfect_foresight``: the hourly optimum of the realised worths: an upper bound.
- ``mine_only``: mine every hour at full load, even when ρ_k < 0; no offer.
- ``mine_with_curtailment``: mine when ρ_k ≥ 0 on the hour's realised contract price (real time
  where the contract and the data say so), idle otherwise; no offer.

Settlement (net reward of the paper's Eq. net_rewards, per class)::

    participation[h,k,p] = c_kp[h] · w_kp[h]          (0 where c = 0, even if w is NaN)
    mining[h,k]          = C_k · max(ρ_k[h], 0)       (C_k ρ_k[h] for ``mine_only``)
    block[h]             = B · (market[h] − F)        (fixed-price block sold back, same for all)
    total[h]             = Σ participation + Σ mining + block
"""

from __future__ import annotations

import numpy as np

__all__ = ["STRATEGIES", "STRATEGY_LABELS", "allocate", "lower_tail_mean", "offer_mw", "settle"]

STRATEGIES = ("never", "always", "month_hour_out_of_sample", "cvar", "perfect_foresight", "mine_only",
              "mine_with_curtailment")
STRATEGY_LABELS = {
    "never": "Never offer (mine, curtail when ρ < 0)",
    "always": "Always offer (best expected worth)",
    "month_hour_out_of_sample": "Month-hour rule (out-of-sample)",
    "cvar": "CVaR rule (out-of-sample)",
    "perfect_foresight": "Perfect foresight (bound)",
    "mine_only": "Mine only (no curtailment)",
    "mine_with_curtailment": "Mine with price-based curtailment",
}


def binding_caps(cap_mw, capacity_mw) -> np.ndarray | None:
    """``cap_mw`` [MW] if some product's cap is below the site's MW (so it can bind), else ``None``."""
    return cap_mw if cap_mw is not None and np.any(np.asarray(cap_mw) < np.sum(capacity_mw)) else None


def allocate(worth: np.ndarray, capacity_mw: np.ndarray, cap_mw: np.ndarray | None = None, tie_order=None) -> np.ndarray:
    """The exact hourly optimum c_kp [MW], shape of ``worth`` (H, K, P) (:func:`gridminer.products.optimal_allocation`)."""
    from gridminer import products

    return products.optimal_allocation(worth, capacity_mw, binding_caps(cap_mw, capacity_mw), tie_order=tie_order).mw


def lower_tail_mean(samples: np.ndarray, alpha: float) -> np.ndarray:
    """Mean of the lowest ``ceil((1 − α) n)`` valid values along the last axis (NaN ignored; NaN if none)."""
    s = np.sort(np.where(np.isnan(samples), np.inf, samples), axis=-1)
    n = np.sum(~np.isnan(samples), axis=-1)
    m = np.maximum(np.ceil((1.0 - alpha) * n).astype(np.int64), 1)
    csum = np.cumsum(np.where(np.isinf(s), 0.0, s), axis=-1)
    idx = np.clip(m - 1, 0, s.shape[-1] - 1)
    tail = np.take_along_axis(csum, idx[..., None], -1)[..., 0] / m
    return np.where(n > 0, tail, np.nan)


def offer_mw(strategy: str, *, w_known, w_real, capacity_mw, cap_mw=None, cvar_score=None, tie_order=None) -> np.ndarray | None:
    """Day-ahead MW c_kp[h] of a strategy, (H, K, P); ``None`` for the mining-only baselines."""
    h, k, p = w_known.shape
    if strategy in ("mine_only", "mine_with_curtailment"):
        return None
    if strategy == "never":
        return np.zeros((h, k, p))
    if strategy == "month_hour_out_of_sample":
        return allocate(w_known, capacity_mw, cap_mw, tie_order)
    if strategy == "perfect_foresight":
        return allocate(w_real, capacity_mw, cap_mw, tie_order)
    if strategy == "always":
        w = np.where(np.isnan(w_known), -np.inf, w_known)
        have = np.isfinite(w).any(axis=-1)
        # no estimate yet: the first product with a price this hour (prices known to exist, not their level)
        fallback = np.argmax(~np.isnan(w_real), axis=-1)
        best = np.where(have, np.argmax(w, axis=-1), fallback)
        priced = np.take_along_axis(~np.isnan(w_real), best[..., None], -1)[..., 0]
        c = np.zeros((h, k, p))
        np.put_along_axis(c, best[..., None], np.where(priced, np.broadcast_to(capacity_mw, (h, k)), 0.0)[..., None], -1)
        return c
    if strategy == "cvar":
        if cvar_score is None:
            raise ValueError("cvar: needs the risk-adjusted scores")
        return allocate(cvar_score, capacity_mw, cap_mw, tie_order)
    raise ValueError(f"strategy: unknown {strategy!r}; expected one of {list(STRATEGIES)}")


def settle(strategy: str, c, w_real, rho_real, capacity_mw) -> tuple[np.ndarray, np.ndarray]:
    """Participation [$] (H, K, P) and mining [$] (H, K) of each hour, realised."""
    cap = np.asarray(capacity_mw, float)[None, :]
    if strategy == "mine_only":
        mining = cap * rho_real
    else:
        mining = cap * np.maximum(rho_real, 0.0)
    if c is None:
        part = np.zeros(w_real.shape)
    else:
        part = np.where(c > 0, c * np.where(np.isnan(w_real), 0.0, w_real), 0.0)
        if np.any((c > 0) & np.isnan(w_real)):
            raise ValueError("settlement: an offered product has no realised price in some hour")
    return part, mining
