"""Numba kernels of :mod:`gridminer.products`: the exact hourly multi-product optimum.

One hour-scenario is the transportation LP

    maximise Σ_k Σ_p w[k, p] c[k, p]
    s.t.     Σ_p c[k, p] ≤ C[k]   (each machine class k)
             Σ_k c[k, p] ≤ Q[p]   (each product p; +inf: no site-level cap; 0: unavailable)
             c ≥ 0

solved exactly by :func:`solve_one`:

1. **Separable bound.** Σ_k C[k] max(0, max_p w[k, p]) bounds the objective from above (drop
   the product caps). Give each class all of C[k] on its best positive-worth product (the
   earlier product on exact ties); if no product cap is exceeded this attains the bound and
   is optimal. O(K·P).
2. **Otherwise, from the separable allocation** (:func:`~gridminer.products._flow._warm`), on
   the min-cost-flow form (source → class k [cap C[k]] → product p [cost −w, only arcs with
   w > 0] → sink t [cap Q[p]], plus k → t, "not offered", cost 0), with lexicographic costs
   (−w, tie key). The separable allocation is a pseudoflow (excess at the over-cap products)
   whose potentials h(k) = the class's best (w, −tie key), h(p) = h(t) = 0 make every reduced
   cost ≥ 0. Two moves keep that: *regret steps*
   (:func:`~gridminer.products._flow._regret_step`: an over-cap product sheds its least-regret
   classes to their best alternatives and is priced at the last regret) and *shortest
   augmenting paths* from the excess to t (Dijkstra on the reduced costs, then h += min(d,
   d(t))). This is successive shortest paths from a pseudoflow (Ahuja, Magnanti & Orlin,
   *Network Flows*, 1993, §9.7, Lemma 9.11); it ends with a flow (no excess) and potentials
   that :func:`~gridminer.products._flow._certified` checks: every residual arc has a reduced
   cost ≥ 0 (so the flow is optimal, AMO Thm. 9.3), and the arcs of zero reduced cost close no
   cycle (so no other allocation has the same worth and tie key: two optima differ by a
   circulation of zero cost in the residual graph, whose cycles use only such arcs). Uncapped
   products are never full and keep h(p) = h(t): a path that reaches one ends there.
3. **Fallback, successive shortest augmenting paths from zero flow**
   (:func:`~gridminer.products._flow._ssp`), when the check fails (an exact double tie of worth
   and tie key, or rounding at the tolerance): find the path of largest gain in the residual
   graph (Bellman–Ford on the K + P nodes; a path alternates "class k takes product p" and
   "class k' gives up product p"), push as much as its bottleneck allows, repeat while the gain
   is positive. Each flow is the cheapest one of its value (the SSP invariant, AMO Thm. 9.12),
   and the cost of the cheapest flow is convex in the value, so stopping at the first path that
   is not lexicographically negative (see the tie key below) gives the optimum over all values.
   Where step 2 certifies, the optimum is unique, so both give the same allocation (up to
   rounding); :func:`solve_ssp` is the solver with this step only (the reference). Arcs with
   w ≤ 0 are left out: some optimum never uses them (zeroing such a c keeps feasibility and
   does not lower the objective), so the answer is unchanged and "zero worth ⇒ not offered" is
   the rule.

Ties (several optimal allocations) are broken deterministically: the result is the optimal
allocation that minimises the tie key Σ c[k, p] (r_k + 1)(p + 1), r_k the class's place in the
tie order (:mod:`gridminer.products` passes the merit order, least profitable class first).
So a class alone takes the earlier product (the paper's Reg-Up-over-Reg-Down rule when REGUP
precedes REGDN), and a capped product whose worth several classes share, with nothing else to
offer, goes to the least profitable of them first. The separable step applies the same key
(within a class, the earlier product). NaN worths are never offered.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from gridminer.products._flow import _ssp, _warm

#: Status codes of :func:`solve_one`.
STATUS_SEPARABLE, STATUS_AUGMENTED, STATUS_FAILED = 0, 1, -1


@njit(cache=True, nogil=True)
def worth(pi, rho, eps, up):
    """w = π + ρ(ε + 1{ρ<0}) for an up product, π + ρ(ε − 1{ρ≥0}) for a down product [$/MW]
    (the same floating-point operations as :func:`gridminer.participation.worth_up`/``worth_dn``)."""
    if up:
        return pi + rho * (eps + (1.0 if rho < 0 else 0.0))
    return pi + rho * (eps - (1.0 if rho >= 0 else 0.0))


@njit(cache=True, nogil=True)
def fill_worths(w, price, rho, eps, up):
    """``w[k, p] = worth(price[p], rho[k], eps[p], up[p])`` for one hour-scenario."""
    for k in range(w.shape[0]):
        r = rho[k]
        for p in range(w.shape[1]):
            w[k, p] = worth(price[p], r, eps[p], up[p])


@njit(cache=True, nogil=True, inline="always")
def signed_rates(eps, h, s, up, e_pos, e_neg):
    """Per product, the factor of ρ in the worth of hour-scenario (h, s) when ρ ≥ 0 (``e_pos``)
    and when ρ < 0 (``e_neg``): ε + 0 / ε + 1 (up), ε − 1 / ε − 0 (down), so that ``π + ρ e``
    repeats the operations of :func:`worth` exactly. ``eps`` (H, S, P) is indexed in place
    (a view per hour-scenario would cost a reference count shared by the threads)."""
    for p in range(eps.shape[2]):
        if up[p]:
            e_pos[p] = eps[h, s, p] + 0.0
            e_neg[p] = eps[h, s, p] + 1.0
        else:
            e_pos[p] = eps[h, s, p] - 1.0
            e_neg[p] = eps[h, s, p] - 0.0


@njit(cache=True, nogil=True, inline="always")
def separable(price, rho, e_pos, e_neg, cap_k, cap_p, h, s, best, load):
    """The separable optimum of hour-scenario (h, s) from prices, O(K·P), without building
    the worth matrix (arrays indexed in place: no views on the hot path).

    Writes each class's best positive-worth product into ``best`` (K,) (−1: none; the
    earlier product on ties) and returns (objective [$], whether a product cap is exceeded);
    ``load`` (≥ 2P) is scratch.
    """
    n_k, n_p = rho.shape[2], price.shape[2]
    pm = load[n_p:2 * n_p]  # the hour's prices, NaN where the product is unavailable (cap 0)
    for p in range(n_p):
        load[p] = 0.0
        pm[p] = price[h, s, p] if cap_p[h, s, p] > 0 else np.nan
    obj = 0.0
    for k in range(n_k):
        r = rho[h, s, k]
        e = e_pos if r >= 0 else e_neg
        b = -1
        bw = 0.0
        for p in range(n_p):  # branch-free: selects, no jumps (NaN > x is False: NaN never wins)
            wkp = pm[p] + r * e[p]
            gt = wkp > bw
            bw = wkp if gt else bw
            b = p if gt else b
        best[k] = b
        ck = cap_k[h, s, k]
        if b >= 0 and ck > 0:
            load[b] += ck
            obj += bw * ck
    over = False
    for p in range(n_p):
        if load[p] > cap_p[h, s, p]:
            over = True
    return obj, over


@njit(cache=True, nogil=True)
def merit_order(rho, order):
    """Stable ascending argsort of ``rho`` (K,) into ``order`` (least profitable class first;
    NaN last). Insertion sort: K is a handful."""
    n = rho.shape[0]
    for i in range(n):
        order[i] = i
    for i in range(1, n):
        j = i
        while j > 0:
            a, b = rho[order[j - 1]], rho[order[j]]
            if (a > b) or (a != a and b == b):
                order[j - 1], order[j] = order[j], order[j - 1]
                j -= 1
            else:
                break


@njit(cache=True, nogil=True)
def scratch(n_k, n_p):
    """Work arrays of :func:`solve_one` for K classes and P products (one per thread)."""
    nv = n_k + n_p + 1
    return np.empty(4 * n_k + 6 * n_p), np.empty(3 * n_k + 2 * n_p + 4 * nv + 2 + 3 * nv * nv, np.int64)


@njit(cache=True, nogil=True)
def hour_work(n_k, n_p):
    """Per-thread buffers of the batch kernels: worths (K, P), allocation (K, P), class order
    (K,), each class's best product (K,), signed deployment rates (+, −) (P,) and the
    :func:`scratch` arrays."""
    fbuf, ibuf = scratch(n_k, n_p)
    return (np.empty((n_k, n_p)), np.empty((n_k, n_p)), np.empty(n_k, np.int64), np.empty(n_k, np.int64),
            np.empty(n_p), np.empty(n_p), fbuf, ibuf)


@njit(cache=True, nogil=True, inline="always")
def _separable_c(w, cap_k, cap_p, c, load):
    """Step 1 on a worth matrix: ``c`` (K, P) and ``load`` (P,) of each class all-in on its best
    product; returns (objective, whether a cap is exceeded, the largest positive worth)."""
    n_k, n_p = w.shape
    obj = 0.0
    for p in range(n_p):
        load[p] = 0.0
    wmax = 0.0
    for k in range(n_k):
        best = -1
        bw = 0.0
        for p in range(n_p):
            c[k, p] = 0.0
            if cap_p[p] > 0 and w[k, p] > bw:  # NaN > x is False: NaN never wins
                bw = w[k, p]
                best = p
        if bw > wmax:
            wmax = bw
        if best >= 0 and cap_k[k] > 0:
            c[k, best] = cap_k[k]
            load[best] += cap_k[k]
            obj += bw * cap_k[k]
    over = False
    for p in range(n_p):
        if load[p] > cap_p[p]:
            over = True
    return obj, over, wmax


@njit(cache=True, nogil=True, inline="always")
def _objective(w, c):
    obj = 0.0
    for k in range(w.shape[0]):
        for p in range(w.shape[1]):
            if c[k, p] > 0:
                obj += w[k, p] * c[k, p]
    return obj


@njit(cache=True, nogil=True)
def solve_one(w, cap_k, cap_p, order, rho, sort_by_rho, c, fbuf, ibuf):
    """Exact optimum of one hour-scenario; writes ``c`` (K, P) and returns (objective, status).

    ``w`` (K, P) worths [$/MW] (NaN allowed), ``cap_k`` (K,) class capacities [MW] ≥ 0,
    ``cap_p`` (P,) product caps [MW] ≥ 0 (inf allowed), ``order`` (K,) the class tie order, or,
    when ``sort_by_rho``, scratch that receives the merit order of ``rho`` (K,) (computed only
    if a cap binds). ``fbuf``, ``ibuf``: work arrays from :func:`scratch`.

    Among optimal allocations the result also minimises Σ c_kp (r_k + 1)(p + 1), r_k the
    class's place in the tie order: on equal worth the earlier class takes the earlier product
    (a class alone: the earlier product). Step 2 is :func:`~gridminer.products._flow._warm`;
    should it not certify its result, :func:`~gridminer.products._flow._ssp` answers instead.
    """
    obj, over, wmax = _separable_c(w, cap_k, cap_p, c, fbuf)
    if not over:
        return obj, STATUS_SEPARABLE
    if sort_by_rho:
        merit_order(rho, order)
    tol = 1e-12 * (1.0 + wmax)
    if _warm(w, cap_k, cap_p, order, c, fbuf, ibuf, tol):
        return _objective(w, c), STATUS_AUGMENTED
    if _ssp(w, cap_k, cap_p, order, c, fbuf, ibuf, tol):
        return _objective(w, c), STATUS_AUGMENTED
    return obj, STATUS_FAILED


@njit(cache=True, nogil=True)
def solve_ssp(w, cap_k, cap_p, order, rho, sort_by_rho, c, fbuf, ibuf):
    """:func:`solve_one` with step 2 always by :func:`~gridminer.products._flow._ssp`, from zero
    flow (the reference for :func:`~gridminer.products._flow._warm`)."""
    obj, over, wmax = _separable_c(w, cap_k, cap_p, c, fbuf)
    if not over:
        return obj, STATUS_SEPARABLE
    if sort_by_rho:
        merit_order(rho, order)
    if _ssp(w, cap_k, cap_p, order, c, fbuf, ibuf, 1e-12 * (1.0 + wmax)):
        return _objective(w, c), STATUS_AUGMENTED
    return obj, STATUS_FAILED


@njit(cache=True, nogil=True, parallel=True)
def solve_worth_batch(w, cap_k, cap_p, order, out_c, out_obj, out_status):
    """:func:`solve_one` over N hour-scenarios: ``w`` (N, K, P), ``cap_k`` (N, K), ``cap_p``
    (N, P), ``order`` (N, K); writes ``out_c`` (N, K, P), ``out_obj`` (N,), ``out_status`` (N,)."""
    n, n_k, n_p = w.shape
    for i in prange(n):
        fbuf, ibuf = scratch(n_k, n_p)
        obj, st = solve_one(w[i], cap_k[i], cap_p[i], order[i], fbuf, False, out_c[i], fbuf, ibuf)
        out_obj[i] = obj
        out_status[i] = st


@njit(cache=True, nogil=True, parallel=True)
def solve_price_batch(price, rho, eps, up, cap_k, cap_p, keep_c, out_c, out_obj, out_status, chunk):
    """Worths from prices on the fly, then the exact optimum, over hours × scenarios.

    ``price``, ``eps``, ``cap_p`` (H, S, P) (broadcast views with zero strides are fine);
    ``rho``, ``cap_k`` (H, S, K); ``up`` (P,) bool. The separable case costs O(K·P) and
    builds nothing; only when a cap is exceeded are the worths built and :func:`solve_one`
    run. Ties among classes follow the merit order of ρ (least profitable first).
    ``out_obj``/``out_status`` (H, S); ``out_c`` (H, S, K, P) when ``keep_c`` else any
    (1, 1, K, P) array (overwritten, for scratch). ``chunk`` hours make one parallel task (the
    work buffers are allocated once per task).
    """
    n_h, n_s, n_p = price.shape
    n_k = rho.shape[2]
    for c0 in prange((n_h + chunk - 1) // chunk):
        w, cc, order, best, e_pos, e_neg, fbuf, ibuf = hour_work(n_k, n_p)
        for h in range(c0 * chunk, min(n_h, (c0 + 1) * chunk)):
            for s in range(n_s):
                signed_rates(eps, h, s, up, e_pos, e_neg)
                obj, over = separable(price, rho, e_pos, e_neg, cap_k, cap_p, h, s, best, fbuf)
                st = STATUS_SEPARABLE
                if over:
                    fill_worths(w, price[h, s], rho[h, s], eps[h, s], up)
                    obj, st = solve_one(w, cap_k[h, s], cap_p[h, s], order, rho[h, s], True, cc, fbuf, ibuf)
                out_obj[h, s] = obj
                out_status[h, s] = st
                if keep_c:
                    for k in range(n_k):
                        for p in range(n_p):
                            out_c[h, s, k, p] = cc[k, p] if over else (cap_k[h, s, k] if p == best[k] else 0.0)


@njit(cache=True, nogil=True, parallel=True)
def decide_settle_batch(price_hat, rho_hat, eps_hat, w_hat, use_w, price, rho, eps, up, cap_k, cap_p, group,
                        out_part, out_mining, out_mwh, out_capped, out_status):
    """Decide each hour-scenario on expected inputs, settle it on realised ones, sum by group.

    Inputs as :func:`solve_price_batch` (``*_hat``: expected, known at the offer; the others:
    realised), or, when ``use_w``, expected worths ``w_hat`` (H, S, K, P) directly (classes
    tie in index order); ``group`` (H,) int in [0, G). Accumulates, per group and scenario,
    ``out_part`` (G, S, K, P) the participation P&L Σ_h c_kp w_real_kp [$], ``out_mining``
    (G, S, K) the baseline Σ_h C_k max(ρ_real_k, 0) [$], ``out_mwh`` (G, S, K, P) the awards
    [MW·h], ``out_capped`` (G, S) the hours where a product cap bound; ``out_status`` (S,)
    the worst solver status. Scenarios run in parallel (each owns its column: no races).
    """
    n_h, n_s, n_p = price.shape
    n_k = rho.shape[2]
    for s in prange(n_s):
        w, cc, order, best, e_pos, e_neg, fbuf, ibuf = hour_work(n_k, n_p)
        for k in range(n_k):
            order[k] = k
        r_pos, r_neg = np.empty(n_p), np.empty(n_p)
        worst = STATUS_SEPARABLE
        for h in range(n_h):
            g = group[h]
            st = STATUS_SEPARABLE
            if use_w:
                st = solve_one(w_hat[h, s], cap_k[h, s], cap_p[h, s], order, fbuf, False, cc, fbuf, ibuf)[1]
                over = True  # the allocation is in cc
            else:
                signed_rates(eps_hat, h, s, up, e_pos, e_neg)
                over = separable(price_hat, rho_hat, e_pos, e_neg, cap_k, cap_p, h, s, best, fbuf)[1]
                if over:
                    fill_worths(w, price_hat[h, s], rho_hat[h, s], eps_hat[h, s], up)
                    st = solve_one(w, cap_k[h, s], cap_p[h, s], order, rho_hat[h, s], True, cc, fbuf, ibuf)[1]
            if st < worst:
                worst = st
            if st == STATUS_AUGMENTED:
                out_capped[g, s] += 1
            signed_rates(eps, h, s, up, r_pos, r_neg)
            pr = price[h, s]
            for k in range(n_k):
                r = rho[h, s, k]
                ck = cap_k[h, s, k]
                out_mining[g, s, k] += ck * (r if r > 0 else (0.0 if r == r else r))
                e = r_pos if r >= 0 else r_neg
                if over:
                    for p in range(n_p):
                        ckp = cc[k, p]
                        if ckp > 0:
                            out_part[g, s, k, p] += ckp * (pr[p] + r * e[p])
                            out_mwh[g, s, k, p] += ckp
                else:
                    b = best[k]
                    if b >= 0 and ck > 0:
                        out_part[g, s, k, b] += ck * (pr[b] + r * e[b])
                        out_mwh[g, s, k, b] += ck
        out_status[s] = worst
