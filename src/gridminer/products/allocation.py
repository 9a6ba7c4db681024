"""Multi-product worths, the exact hourly optimum, the backtest settlement kernel and the
step offer curve (the mathematics is in :mod:`gridminer.products`; kernels in
:mod:`gridminer.products._kernels`)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd

from gridminer._validation import as_float_array
from gridminer.products.catalogue import _codes, directions

__all__ = [
    "worths",
    "best_product",
    "Allocation",
    "optimal_allocation",
    "optimal_allocation_from_prices",
    "net_reward_usd",
    "Settlement",
    "decide_and_settle",
    "offer_curve",
]


def worths(price_usd_per_mw, rho_usd_per_mwh, deployment, products=None) -> np.ndarray:
    """Worth of one MW of each product for each machine class, w_kp [$/MW] (see :mod:`gridminer.products`).

    Parameters
    ----------
    price_usd_per_mw : array_like (..., P)
        Capacity prices π_p [$/MW]; NaN (no price, not launched) gives NaN worths.
    rho_usd_per_mwh : array_like (..., K)
        Mining return ρ_k of each class [$/MWh].
    deployment : array_like (..., P)
        Deployment rates ε_p, ≤ 0 for up and ≥ 0 for down products.
    products : sequence of str, optional
        Product codes along the last axis of ``price``/``deployment`` (default all five).

    Returns
    -------
    ndarray (..., K, P)
    """
    up = directions(products)
    pi = as_float_array("price_usd_per_mw", price_usd_per_mw, allow_nan=True)[..., None, :]
    rho = as_float_array("rho_usd_per_mwh", rho_usd_per_mwh, allow_nan=True)[..., :, None]
    eps = _check_deployment(deployment, up)[..., None, :]
    ind = np.where(up, (rho < 0), -(rho >= 0).astype(float))
    return pi + rho * (eps + ind)


def _check_deployment(deployment, up) -> np.ndarray:
    eps = as_float_array("deployment", deployment, allow_nan=True)
    if eps.shape[-1:] != up.shape and eps.ndim:
        raise ValueError(f"deployment: last axis must have one value per product ({up.size}), got shape {eps.shape}")
    e = np.broadcast_to(eps, np.broadcast_shapes(eps.shape, up.shape))
    if np.any(np.where(up, e > 0, e < 0)) or np.any(np.abs(e) > 1):
        raise ValueError("deployment: expected ε in [−1, 0] for up products and [0, 1] for down products")
    return eps


def best_product(worth) -> np.ndarray:
    """Index of each class's best positive-worth product (earlier on ties), −1 for none: (..., K).

    With products (REGUP, REGDN) this is ``participation.optimal_choice − 1``.
    """
    w = np.asarray(worth, dtype=float)
    w = np.where(w > 0, w, -np.inf)  # NaN and w ≤ 0 never win
    idx = np.argmax(w, axis=-1)
    return np.where(np.take_along_axis(w, idx[..., None], -1)[..., 0] > -np.inf, idx, -1)


class Allocation(NamedTuple):
    """Optimal hourly offer.

    Attributes
    ----------
    mw : ndarray (..., K, P)
        MW of each product offered by each class.
    reward_usd : ndarray (...)
        Σ w_kp c_kp [$] for the hour: the profit relative to not participating (add
        Σ_k C_k max(ρ_k, 0) for the net reward).
    capped : ndarray of bool (...)
        Whether a site-level product cap bound (the augmenting-path solver ran).
    """

    mw: np.ndarray
    reward_usd: np.ndarray
    capped: np.ndarray


def _kernels():
    from gridminer.products import _kernels as K

    return K


def _caps(cap_mw, shape_p) -> np.ndarray:
    if cap_mw is None:
        return np.full(shape_p, np.inf)
    cap = np.asarray(cap_mw, dtype=float)
    if np.isnan(cap).any() or (cap < 0).any():
        raise ValueError("cap_mw: expected product caps ≥ 0 [MW] (inf for none), got NaN or a negative value")
    return cap


def _finish(obj, status, c, shape, k, p):
    if (status < 0).any():
        raise RuntimeError("gridminer.products: the augmenting-path solver did not converge "
                           f"({int((status < 0).sum())} hour-scenarios); please report this input")
    return Allocation(c.reshape(shape + (k, p)), obj.reshape(shape), (status == 1).reshape(shape))


def optimal_allocation(worth, capacity_mw, cap_mw=None, *, tie_order=None) -> Allocation:
    """Exact hourly optimum for given worths (see :mod:`gridminer.products`).

    Parameters
    ----------
    worth : array_like (..., K, P)
        Expected worths w_kp [$/MW]; NaN never wins.
    capacity_mw : array_like (..., K)
        Class capacities C_k [MW], ≥ 0.
    cap_mw : array_like (..., P), optional
        Site-level caps Q_p [MW] ≥ 0 (deliverable MW, user limits, 0 = unavailable, inf = none).
    tie_order : sequence of int (K,), optional
        Class order for ties (earlier wins); default 0..K−1. Pass the merit order (least
        profitable class first) for the paper's rule.

    Returns
    -------
    Allocation
    """
    w = as_float_array("worth", worth, allow_nan=True)
    if w.ndim < 2:
        raise ValueError(f"worth: expected shape (..., K classes, P products), got {w.shape}")
    n_k, n_p = w.shape[-2:]
    cap_k = as_float_array("capacity_mw", capacity_mw, nonnegative=True)
    cap_p = _caps(cap_mw, (n_p,))
    lead = np.broadcast_shapes(w.shape[:-2], cap_k.shape[:-1] if cap_k.ndim else (), cap_p.shape[:-1])
    w3 = np.ascontiguousarray(np.broadcast_to(w, lead + (n_k, n_p))).reshape(-1, n_k, n_p)
    ck = np.ascontiguousarray(np.broadcast_to(cap_k, lead + (n_k,))).reshape(-1, n_k)
    cp = np.ascontiguousarray(np.broadcast_to(cap_p, lead + (n_p,))).reshape(-1, n_p)
    order = np.arange(n_k) if tie_order is None else np.asarray(tie_order, dtype=np.int64)
    if sorted(order.tolist()) != list(range(n_k)):
        raise ValueError(f"tie_order: expected a permutation of 0..{n_k - 1}, got {list(order)}")
    n = w3.shape[0]
    orders = np.tile(order.astype(np.int64), (n, 1))
    c = np.empty((n, n_k, n_p))
    obj = np.empty(n)
    status = np.empty(n, np.int8)
    kern = _kernels()
    if n <= 64:  # a few problems: skip the thread pool's start-up (it dominates under load)
        fbuf, ibuf = kern.scratch(n_k, n_p)
        for i in range(n):
            obj[i], status[i] = kern.solve_one(w3[i], ck[i], cp[i], orders[i], fbuf, False, c[i], fbuf, ibuf)
    else:
        kern.solve_worth_batch(w3, ck, cp, orders, c, obj, status)
    return _finish(obj, status, c, lead, n_k, n_p)


def optimal_allocation_from_prices(price_usd_per_mw, rho_usd_per_mwh, deployment, capacity_mw, cap_mw=None, *,
                                   products=None, keep_mw: bool = True) -> Allocation:
    """Worths from prices and the exact optimum in one compiled pass, over hours × scenarios.

    Nothing of size hours × scenarios × classes × products is built unless ``keep_mw``.
    Ties among classes follow the merit order of ρ in each hour-scenario (least profitable
    class first).

    Parameters
    ----------
    price_usd_per_mw : array_like (H, S or 1, P) or (H, P)
        Capacity prices [$/MW]; NaN = no price (never offered).
    rho_usd_per_mwh : array_like broadcastable to (H, S, K)
        Mining return of each class [$/MWh].
    deployment : array_like broadcastable to (H, S, P)
        Deployment rates ε (signed per product direction).
    capacity_mw : array_like broadcastable to (H, S, K)
        Class capacities [MW], ≥ 0.
    cap_mw : array_like broadcastable to (H, S, P), optional
        Site-level product caps [MW] (availability: 0).
    products : sequence of str, optional
        Codes along the product axis (default all five).
    keep_mw : bool
        Return the allocation (H, S, K, P); otherwise ``mw`` is ``None`` (reward only).

    Returns
    -------
    Allocation
        ``reward_usd`` and ``capped`` of shape (H, S).
    """
    up = directions(products)
    (pi, rho, eps), cap_k, cap_p = _hourly_inputs(up, price_usd_per_mw, rho_usd_per_mwh, deployment, capacity_mw,
                                                  cap_mw)
    n_h, n_s, n_k = cap_k.shape
    n_p = up.size
    c = np.empty((n_h, n_s, n_k, n_p) if keep_mw else (1, 1, n_k, n_p))
    obj = np.empty((n_h, n_s))
    status = np.empty((n_h, n_s), np.int8)
    from numba import get_num_threads

    # hours per parallel task: up to 512, and at least 4 tasks per thread where there are enough hours
    chunk = max(1, min(512, n_h // (4 * get_num_threads())))
    _kernels().solve_price_batch(pi, rho, eps, up, cap_k, cap_p, keep_mw, c, obj, status, chunk)
    if (status < 0).any():
        _finish(obj, status, c, (), n_k, n_p)
    return Allocation(c if keep_mw else None, obj, status == 1)


def _as3(name, value, up, *, kind, allow_nan=True):
    """(H, S, n) float view of an hourly input: (n,), (H, n) and (H, S, n) accepted."""
    n_p = up.size
    if kind == "deployment":
        arr = _check_deployment(value, up)
    elif kind == "capacity":
        arr = as_float_array(name, value, nonnegative=True)
    else:
        arr = as_float_array(name, value, allow_nan=allow_nan)
    if kind == "price":
        if arr.ndim not in (2, 3) or arr.shape[-1] != n_p:
            raise ValueError(f"{name}: expected shape (H, S, {n_p}) or (H, {n_p}), got {arr.shape}")
        return arr[:, None, :] if arr.ndim == 2 else arr
    if arr.ndim > 3:
        raise ValueError(f"{name}: expected at most 3 axes (hours, scenarios, classes/products), got {arr.shape}")
    return arr.reshape((1,) * (3 - arr.ndim) + arr.shape)


def _hourly_inputs(up, price, rho, deployment, capacity_mw, cap_mw):
    """Broadcast the hourly inputs to (H, S, P) / (H, S, K) views (no copies)."""
    pi = _as3("price_usd_per_mw", price, up, kind="price")
    r = _as3("rho_usd_per_mwh", rho, up, kind="rho")
    eps = _as3("deployment", deployment, up, kind="deployment")
    cap_k = _as3("capacity_mw", capacity_mw, up, kind="capacity")
    cap_p = _caps(cap_mw, (up.size,))
    cap_p = cap_p.reshape((1,) * (3 - cap_p.ndim) + cap_p.shape)
    n_k = np.broadcast_shapes(r.shape[-1:], cap_k.shape[-1:])[0]
    n_h, n_s = np.broadcast_shapes(pi.shape[:2], r.shape[:2], eps.shape[:2], cap_k.shape[:2], cap_p.shape[:2])
    shp_p, shp_k = (n_h, n_s, up.size), (n_h, n_s, n_k)
    return ((np.broadcast_to(pi, shp_p), np.broadcast_to(r, shp_k), np.broadcast_to(eps, shp_p)),
            np.broadcast_to(cap_k, shp_k), np.broadcast_to(cap_p, shp_p))


def net_reward_usd(mw, worth, capacity_mw, rho_usd_per_mwh) -> np.ndarray:
    """Net reward of an allocation for the hour, Σ_kp w_kp c_kp + Σ_k C_k max(ρ_k, 0) [$].

    Use realised worths to settle a decision taken on expected ones.

    Parameters
    ----------
    mw : array_like (..., K, P)
        Awards [MW].
    worth : array_like (..., K, P)
        Worths [$/MW] (NaN where nothing is awarded is ignored).
    capacity_mw, rho_usd_per_mwh : array_like (..., K)
    """
    c = np.asarray(mw, dtype=float)
    w = np.asarray(worth, dtype=float)
    part = np.where(c > 0, w * c, 0.0).sum(axis=(-2, -1))
    cap = np.asarray(capacity_mw, dtype=float)
    rho = np.asarray(rho_usd_per_mwh, dtype=float)
    return part + (cap * np.maximum(rho, 0.0)).sum(axis=-1)


class Settlement(NamedTuple):
    """P&L of decisions taken on expected inputs and settled on realised ones, summed by group.

    Attributes
    ----------
    participation_usd : ndarray (G, S, K, P)
        Σ_h c_kp w_real_kp [$]: each class's P&L from each product, relative to mining only.
    mining_usd : ndarray (G, S, K)
        Σ_h C_k max(ρ_real_k, 0) [$]: what each class earns mining without participating.
    awarded_mwh : ndarray (G, S, K, P)
        Σ_h c_kp [MW·h]: capacity offered (and, as a price-taker, cleared).
    hours_capped : ndarray (G, S)
        Hours in which a site-level product cap bound.
    """

    participation_usd: np.ndarray
    mining_usd: np.ndarray
    awarded_mwh: np.ndarray
    hours_capped: np.ndarray

    @property
    def total_usd(self) -> np.ndarray:
        """Net P&L (G, S) [$]: mining baseline plus participation."""
        return self.mining_usd.sum(axis=-1) + self.participation_usd.sum(axis=(-2, -1))


def decide_and_settle(expected, realised, capacity_mw, cap_mw=None, *, group=None, n_groups=None,
                      products=None) -> Settlement:
    """Backtest kernel: the exact optimum on expected inputs, settled on realised ones.

    Each hour-scenario is decided as :func:`optimal_allocation_from_prices` on ``expected``
    and paid ``Σ_kp c_kp w_kp(realised) + Σ_k C_k max(ρ_k(realised), 0)``; sums by group
    (e.g. year) are kept, not the hourly allocations, so hours × scenarios × classes ×
    products is never stored. NaN realised prices where MW were awarded give NaN sums (the
    caller clips the period to its data).

    Parameters
    ----------
    expected : tuple (price_usd_per_mw, rho_usd_per_mwh, deployment), or array_like
        What the decision knows. A tuple: shapes as in :func:`optimal_allocation_from_prices`
        (prices (H, P) or (H, S, P), ρ broadcastable to (H, S, K), deployment to (H, S, P));
        classes tie in merit order of the expected ρ. An array: expected worths [$/MW]
        broadcastable to (H, S, K, P) (e.g. cell means of hourly worths); classes tie in
        index order.
    realised : tuple (price_usd_per_mw, rho_usd_per_mwh, deployment)
        What the hour pays, shapes as for a tuple ``expected``.
    capacity_mw : array_like broadcastable to (H, S, K)
        Class capacities [MW].
    cap_mw : array_like broadcastable to (H, S, P), optional
        Site-level product caps [MW] (0 = unavailable).
    group : array_like of int (H,), optional
        Group of each hour in [0, n_groups) (default: one group).
    n_groups : int, optional
        Default ``max(group) + 1``.
    products : sequence of str, optional

    Returns
    -------
    Settlement
    """
    up = directions(products)
    re, cap_k, cap_p = _hourly_inputs(up, *realised, capacity_mw, cap_mw)
    use_w = not isinstance(expected, tuple)
    if use_w:
        w_hat = as_float_array("expected", expected, allow_nan=True)
        if w_hat.ndim > 4 or w_hat.shape[-1:] != (up.size,):
            raise ValueError(f"expected: worths of shape (H, S, K, {up.size}) expected, got {w_hat.shape}")
        w_hat = w_hat.reshape((1,) * (4 - w_hat.ndim) + w_hat.shape)
        ex = [np.zeros((1, 1, up.size)), np.zeros((1, 1, cap_k.shape[2])), np.zeros((1, 1, up.size))]
        lead = w_hat.shape[:2]
    else:
        if len(expected) != 3:
            raise ValueError("expected: a tuple (price_usd_per_mw, rho_usd_per_mwh, deployment) or an array of worths")
        ex, _, _ = _hourly_inputs(up, *expected, capacity_mw, None)
        w_hat = np.zeros((1, 1, 1, up.size))
        lead = ex[0].shape[:2]
    try:
        hs = np.broadcast_shapes(cap_k.shape[:2], lead)
    except ValueError:
        raise ValueError(f"realised: (hours, scenarios) {cap_k.shape[:2]} do not match the expected inputs' "
                         f"{lead}") from None
    n_k = cap_k.shape[2]
    re = [np.broadcast_to(a, hs + a.shape[2:]) for a in re]
    cap_k, cap_p = np.broadcast_to(cap_k, hs + (n_k,)), np.broadcast_to(cap_p, hs + (up.size,))
    if use_w:
        w_hat = np.broadcast_to(w_hat, hs + (n_k, up.size))
    else:
        ex = [np.broadcast_to(a, hs + a.shape[2:]) for a in ex]
    n_h, n_s = hs
    g = np.zeros(n_h, np.int64) if group is None else np.asarray(group).astype(np.int64, copy=False)
    if g.shape != (n_h,) or (g < 0).any():
        raise ValueError(f"group: expected {n_h} non-negative group numbers, got shape {g.shape}")
    n_g = int(g.max()) + 1 if n_groups is None else int(n_groups)
    if n_h and g.max() >= n_g:
        raise ValueError(f"group: numbers must be < n_groups = {n_g}, got {int(g.max())}")
    n_p = up.size
    part = np.zeros((n_g, n_s, n_k, n_p))
    mining = np.zeros((n_g, n_s, n_k))
    mwh = np.zeros((n_g, n_s, n_k, n_p))
    capped = np.zeros((n_g, n_s), np.int64)
    status = np.zeros(n_s, np.int8)
    _kernels().decide_settle_batch(*ex, w_hat, use_w, *re, up, cap_k, cap_p, g, part, mining, mwh, capped, status)
    if (status < 0).any():
        _finish(np.zeros(0), status, np.zeros(0), (), 0, 0)
    return Settlement(part, mining, mwh, capped)


def offer_curve(rho_usd_per_mwh, capacity_mw, deployment, products=None) -> dict[str, pd.DataFrame]:
    """The site's step offer curve for each product alone: MW vs opportunity cost [$/MW].

    Offering 1 MW of product p from class k costs ``π_p − w_kp`` [$/MW] whatever the price:
    ``−ρ_k(ε_p + 1{ρ_k<0})`` for up, ``−ρ_k(ε_p − 1{ρ_k≥0})`` for down products. Sorted by
    that cost (the merit order: the least profitable class first; ties by class index), the
    classes' capacities form a step curve; the class is cleared when the price exceeds its
    step. Each curve uses the whole fleet for that product (several products share the fleet:
    use :func:`optimal_allocation` for the joint offer).

    Parameters
    ----------
    rho_usd_per_mwh, capacity_mw : array_like (K,)
        One hour's mining return [$/MWh] and capacity [MW] per class.
    deployment : array_like (P,)
        Deployment rates ε per product.
    products : sequence of str, optional

    Returns
    -------
    dict code -> DataFrame
        Columns ``class`` (index), ``mw``, ``mw_cumulative``, ``cost_usd_per_mw``, one row per
        class with positive capacity, in offer order.
    """
    codes = _codes(products)
    rho = as_float_array("rho_usd_per_mwh", rho_usd_per_mwh).reshape(-1)
    cap = np.broadcast_to(as_float_array("capacity_mw", capacity_mw, nonnegative=True), rho.shape)
    eps = np.broadcast_to(as_float_array("deployment", deployment), (len(codes),))
    w0 = worths(np.zeros(len(codes)), rho, eps, codes)  # worth at a zero price = −cost
    out = {}
    for j, code in enumerate(codes):
        cost = -w0[:, j] + 0.0
        order = np.lexsort((np.arange(rho.size), cost))
        order = order[cap[order] > 0]
        out[code] = pd.DataFrame({"class": order, "mw": cap[order], "mw_cumulative": np.cumsum(cap[order]),
                                  "cost_usd_per_mw": cost[order]})
    return out
