"""Step 2 of :func:`gridminer.products._kernels.solve_one`, on the min-cost-flow form of one
hour-scenario (see that module's docstring for the method and why it is exact): the
warm-started solver :func:`_warm` with its optimality-and-uniqueness check :func:`_certified`,
and the reference :func:`_ssp`, successive shortest augmenting paths from zero flow.

Costs are lexicographic pairs (−w, tie key), the tie key of class k on product p being
(r_k + 1)(p + 1) with r_k the class's place in the tie order.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _better(nd, nd2, d, d2, tol):
    """Lexicographic (worth, tie key) improvement. Worth differences below ``tol`` are
    rounding: they must not count (else a zero-cost cycle p -> k -> p looks negative and the
    predecessor graph loops); tie keys are whole numbers."""
    return nd < d - tol or (nd <= d + tol and nd2 < d2 - 0.5)


@njit(cache=True, nogil=True)
def _regret_step(w, cap_p, c, load, rank, hp1, hp2, ps, r1, r2, lst, alt):
    """Bring product ``ps``, over its cap, back to it: its classes move, least regret first,
    to their best alternative (largest (w, −tie key) + hp, "not offered" (0, 0)), and ``ps``
    is priced at the last regret Λ (``hp[ps] −= Λ``). A class then holds only options of the
    largest (w, −tie key) + hp, so every reduced cost stays ≥ 0 (the moves may push another
    product over its cap). The moves stop before one into a full product (``ps`` keeps the
    rest of its excess, and False is returned). ``r1``, ``r2`` (K,) float and ``lst``,
    ``alt`` (K,) int: scratch."""
    n_k, n_p = w.shape
    m = 0
    for k in range(n_k):
        if c[k, ps] > 0:
            a, a1, a2 = -1, 0.0, 0.0
            for p in range(n_p):
                if p != ps and cap_p[p] > 0 and w[k, p] > 0:
                    v1, v2 = w[k, p] + hp1[p], hp2[p] - (rank[k] + 1) * (p + 1)
                    if v1 > a1 or (v1 == a1 and v2 > a2):
                        a, a1, a2 = p, v1, v2
            alt[k] = a
            r1[k] = w[k, ps] + hp1[ps] - a1
            r2[k] = hp2[ps] - (rank[k] + 1) * (ps + 1) - a2
            j = m
            while j > 0 and (r1[lst[j - 1]] > r1[k] or (r1[lst[j - 1]] == r1[k] and r2[lst[j - 1]] > r2[k])):
                lst[j] = lst[j - 1]
                j -= 1
            lst[j] = k
            m += 1
    e = load[ps] - cap_p[ps]
    lam1, lam2 = 0.0, 0.0
    for i in range(m):
        k = lst[i]
        a = alt[k]
        if a >= 0 and not load[a] < cap_p[a]:  # into a full product: the rest is left to Dijkstra
            if i > 0:
                hp1[ps] -= lam1
                hp2[ps] -= lam2
                load[ps] = cap_p[ps] + e
            return False
        mv = c[k, ps] if c[k, ps] < e else e
        c[k, ps] = c[k, ps] - mv if c[k, ps] > mv else 0.0
        if a >= 0:
            c[k, a] += mv
            load[a] += mv
        lam1, lam2 = r1[k], r2[k]
        if not e > mv:
            break
        e -= mv
    hp1[ps] -= lam1
    hp2[ps] -= lam2
    load[ps] = cap_p[ps]
    return True


@njit(cache=True, nogil=True, inline="always")
def _lift(h1, h2, d1, d2, done, dt1, dt2):
    """h += d for the nodes Dijkstra finished, h += d(t) for the others."""
    for v in range(h1.shape[0]):
        if done[v] == 1:
            h1[v] += d1[v]
            h2[v] += d2[v]
        else:
            h1[v] += dt1
            h2[v] += dt2


@njit(cache=True, nogil=True)
def _warm(w, cap_k, cap_p, order, c, fbuf, ibuf, tol):
    """Step 2 from the separable allocation in ``c`` (its loads in ``fbuf[:P]``): the over-cap
    excess is sent to "not offered" or to spare capacity along shortest paths (Dijkstra with
    potentials, costs (−w, tie key)); True if the result passes the optimality check."""
    n_k, n_p = w.shape
    load, ex, hp1, hp2 = fbuf[:n_p], fbuf[n_p:2 * n_p], fbuf[2 * n_p:3 * n_p], fbuf[3 * n_p:4 * n_p]
    dp1, dp2 = fbuf[4 * n_p:5 * n_p], fbuf[5 * n_p:6 * n_p]
    o = 6 * n_p
    hk1, hk2, dk1, dk2 = fbuf[o:o + n_k], fbuf[o + n_k:o + 2 * n_k], fbuf[o + 2 * n_k:o + 3 * n_k], fbuf[o + 3 * n_k:]
    predk, rank, donek = ibuf[:n_k], ibuf[n_k:2 * n_k], ibuf[2 * n_k:3 * n_k]
    predp, donep = ibuf[3 * n_k:3 * n_k + n_p], ibuf[3 * n_k + n_p:]
    inf = np.inf
    for kk in range(n_k):
        rank[order[kk]] = kk
    for p in range(n_p):
        hp1[p] = 0.0
        hp2[p] = 0.0
    for _r in range(2 * n_p + 2):  # regret steps while some product is over its cap
        ps = -1
        for p in range(n_p):
            if ps < 0 and load[p] > cap_p[p]:
                ps = p
        if ps < 0:
            break
        if not _regret_step(w, cap_p, c, load, rank, hp1, hp2, ps, dk1, dk2, predk, donek):
            break
    for p in range(n_p):
        ex[p] = load[p] - cap_p[p] if load[p] > cap_p[p] else 0.0
    for k in range(n_k):  # class potentials: the best (w, −tie key) − λ_p, or "not offered" (0, 0)
        hk1[k] = 0.0
        hk2[k] = 0.0
        for p in range(n_p):
            if cap_p[p] > 0 and w[k, p] > 0:
                v1, v2 = w[k, p] + hp1[p], hp2[p] - (rank[k] + 1) * (p + 1)
                if v1 > hk1[k] or (v1 == hk1[k] and v2 > hk2[k]):
                    hk1[k], hk2[k] = v1, v2
    ht1, ht2 = 0.0, 0.0
    for _ in range(4 * (n_k + 1) * (n_p + 1) + 16):
        more = False
        for p in range(n_p):
            donep[p] = 0
            predp[p] = -1
            dp2[p] = 0.0
            dp1[p] = 0.0 if ex[p] > 0 else inf
            more |= ex[p] > 0
        if not more:
            return _certified(w, cap_k, cap_p, c, load, rank, hk1, hk2, hp1, hp2, ht1, ht2, tol, ibuf)
        for k in range(n_k):
            donek[k] = 0
            predk[k] = -1
            dk1[k] = inf
            dk2[k] = 0.0
        dt1, dt2, predt = inf, 0.0, -1  # predt: product p, or n_p + k for class k ("not offered")
        for _step in range(n_p):  # products in order of distance; a class right after the first
            b1, b2, sel = inf, 0.0, -1  # of its products (the arc p -> k of its flow costs 0)
            for p in range(n_p):
                if donep[p] == 0 and dp1[p] < inf and _better(dp1[p], dp2[p], b1, b2, tol):
                    b1, b2, sel = dp1[p], dp2[p], p
            if sel < 0 or (dt1 < inf and not _better(b1, b2, dt1, dt2, tol)):
                break
            q = sel
            donep[q] = 1
            if cap_p[q] > load[q]:
                n1, n2 = b1 + (hp1[q] - ht1), b2 + (hp2[q] - ht2)
                if _better(n1, n2, dt1, dt2, tol):
                    dt1, dt2, predt = n1, n2, q
            for k in range(n_k):
                if c[k, q] > 0 and donek[k] == 0:
                    donek[k] = 1
                    predk[k] = q
                    e1 = dk1[k] = b1 + (w[k, q] + hp1[q] - hk1[k])
                    e2 = dk2[k] = b2 + (hp2[q] - hk2[k] - (rank[k] + 1) * (q + 1))
                    for p in range(n_p):
                        if donep[p] == 0 and cap_p[p] > 0 and w[k, p] > 0:
                            n1 = e1 + (hk1[k] - w[k, p] - hp1[p])
                            n2 = e2 + (hk2[k] - hp2[p] + (rank[k] + 1) * (p + 1))
                            if cap_p[p] == inf:  # uncapped: never full, hp[p] = h(t); k -> p -> t
                                n1, n2 = n1 + (hp1[p] - ht1), n2 + (hp2[p] - ht2)
                                if _better(n1, n2, dt1, dt2, tol):
                                    dt1, dt2, predt, predp[p] = n1, n2, p, k
                            elif _better(n1, n2, dp1[p], dp2[p], tol):
                                dp1[p], dp2[p], predp[p] = n1, n2, k
                    n1, n2 = e1 + (hk1[k] - ht1), e2 + (hk2[k] - ht2)
                    if _better(n1, n2, dt1, dt2, tol):
                        dt1, dt2, predt = n1, n2, n_p + k
        if predt < 0:
            return False
        # potentials: d, capped at d(t) (AMO Lemma 9.11 keeps every reduced cost ≥ 0)
        _lift(hp1, hp2, dp1, dp2, donep, dt1, dt2)
        _lift(hk1, hk2, dk1, dk2, donek, dt1, dt2)
        ht1 += dt1
        ht2 += dt2
        # bottleneck, traced back from t
        delta = cap_p[predt] - load[predt] if predt < n_p else inf
        v = predt
        for _s in range(2 * (n_k + n_p) + 2):
            if v < n_p:
                k = predp[v]
                if k < 0:
                    delta = min(delta, ex[v])
                    break
                v = n_p + k
            else:
                p = predk[v - n_p]
                delta = min(delta, c[v - n_p, p])
                v = p
        else:
            return False
        if not delta > 0:
            return False
        if predt < n_p:
            load[predt] += delta
        v = predt
        while True:
            if v < n_p:
                k = predp[v]
                if k < 0:
                    if ex[v] > delta:
                        ex[v] -= delta
                        load[v] -= delta
                    else:
                        ex[v] = 0.0
                        load[v] = cap_p[v]
                    break
                c[k, v] += delta
                v = n_p + k
            else:
                k = v - n_p
                p = predk[k]
                c[k, p] = c[k, p] - delta if c[k, p] > delta else 0.0
                v = p
    return False


@njit(cache=True, nogil=True, inline="always")
def _root(parent, v):
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v


@njit(cache=True, nogil=True)
def _certified(w, cap_k, cap_p, c, load, rank, hk1, hk2, hp1, hp2, ht1, ht2, tol, ibuf):
    """Whether the flow, with potentials h on costs (−w, tie key), is optimal and the only
    optimum: every residual arc has a lexicographically non-negative reduced cost (AMO Thm.
    9.3), and the arcs of zero reduced cost close no cycle (another optimum would differ by
    such a cycle). Nodes: classes 0..K−1, products K.., "not offered"/sink t = K + P; arcs
    usable both ways (0 < flow < capacity) are merged by union–find, the one-way ones must
    then form an acyclic graph on the merged nodes (Kahn's algorithm)."""
    n_k, n_p = w.shape
    nv = n_k + n_p + 1
    t = nv - 1
    o = 3 * n_k + 2 * n_p
    parent, indeg, stack = ibuf[o:o + nv], ibuf[o + nv:o + 2 * nv + 1], ibuf[o + 2 * nv + 1:o + 3 * nv + 1]
    o += 3 * nv + 1
    start = ibuf[o:o + nv + 1]
    o += nv + 1
    asrc, adst, adj = ibuf[o:o + nv * nv], ibuf[o + nv * nv:o + 2 * nv * nv], ibuf[o + 2 * nv * nv:]
    for v in range(nv):
        parent[v] = v
    m = 0
    for k in range(n_k):
        used = 0.0
        for p in range(n_p):
            if cap_p[p] > 0 and w[k, p] > 0:
                r1 = hk1[k] - w[k, p] - hp1[p]
                r2 = hk2[k] - hp2[p] + (rank[k] + 1) * (p + 1)
                if _better(r1, r2, 0.0, 0.0, tol):  # k -> p
                    return False
                if c[k, p] > 0:
                    if _better(-r1, -r2, 0.0, 0.0, tol):  # p -> k
                        return False
                    a, b = _root(parent, k), _root(parent, n_k + p)
                    if a == b:
                        return False
                    parent[a] = b
                elif abs(r1) <= tol and abs(r2) < 0.5:
                    asrc[m], adst[m] = k, n_k + p
                    m += 1
            used += c[k, p]
        if used > cap_k[k] * (1.0 + 1e-12) + 1e-12:  # feasible (a safeguard: the moves keep it)
            return False
        r1, r2 = hk1[k] - ht1, hk2[k] - ht2
        if _better(r1, r2, 0.0, 0.0, tol):  # k -> not offered
            return False
        if cap_k[k] > used:
            if _better(-r1, -r2, 0.0, 0.0, tol):  # not offered -> k
                return False
            a, b = _root(parent, k), _root(parent, t)
            if a == b:
                return False
            parent[a] = b
        elif abs(r1) <= tol and abs(r2) < 0.5:
            asrc[m], adst[m] = k, t
            m += 1
    for p in range(n_p):
        col = 0.0
        for k in range(n_k):
            col += c[k, p]
        if col > cap_p[p] * (1.0 + 1e-12) + 1e-12:
            return False
        if not cap_p[p] > 0:
            continue
        r1, r2 = hp1[p] - ht1, hp2[p] - ht2
        fwd, back = cap_p[p] > load[p], load[p] > 0
        if (fwd and _better(r1, r2, 0.0, 0.0, tol)) or (back and _better(-r1, -r2, 0.0, 0.0, tol)):
            return False
        if abs(r1) <= tol and abs(r2) < 0.5:
            if fwd and back:
                a, b = _root(parent, n_k + p), _root(parent, t)
                if a == b:
                    return False
                parent[a] = b
            elif fwd or back:
                asrc[m], adst[m] = (n_k + p, t) if fwd else (t, n_k + p)
                m += 1
    if m == 0:
        return True
    for v in range(nv + 1):
        indeg[v] = 0
        start[v] = 0
    for i in range(m):
        a, b = _root(parent, asrc[i]), _root(parent, adst[i])
        if a == b:
            return False
        asrc[i], adst[i] = a, b
        indeg[b] += 1
        start[a + 1] += 1
    for v in range(nv):  # arcs by source (CSR), then Kahn's algorithm
        start[v + 1] += start[v]
        stack[v] = start[v]
    for i in range(m):
        adj[stack[asrc[i]]] = adst[i]
        stack[asrc[i]] += 1
    top, n_roots = 0, 0
    for v in range(nv):
        if parent[v] == v:
            n_roots += 1
            if indeg[v] == 0:
                stack[top] = v
                top += 1
    while top > 0:
        top -= 1
        u = stack[top]
        n_roots -= 1
        for i in range(start[u], start[u + 1]):
            indeg[adj[i]] -= 1
            if indeg[adj[i]] == 0:
                stack[top] = adj[i]
                top += 1
    return n_roots == 0


@njit(cache=True, nogil=True)
def _ssp(w, cap_k, cap_p, order, c, fbuf, ibuf, tol):
    """Step 2 by successive shortest augmenting paths from zero flow (Bellman–Ford, costs
    (−w, tie key)); writes ``c``, False if it did not converge."""
    n_k, n_p = w.shape
    supply, dk, d2k = fbuf[:n_k], fbuf[n_k:2 * n_k], fbuf[2 * n_k:3 * n_k]
    o = 3 * n_k
    resid, dp, d2p = fbuf[o:o + n_p], fbuf[o + n_p:o + 2 * n_p], fbuf[o + 2 * n_p:o + 3 * n_p]
    predk, predp = ibuf[:n_k], ibuf[n_k:n_k + n_p]
    # successive shortest augmenting paths from zero flow, costs (−w, tie key)
    inf = np.inf
    for k in range(n_k):
        supply[k] = cap_k[k]
        for p in range(n_p):
            c[k, p] = 0.0
    for p in range(n_p):
        resid[p] = cap_p[p]
    max_iter = 4 * (n_k + 1) * (n_p + 1) + 16
    for _ in range(max_iter):
        for k in range(n_k):
            dk[k] = 0.0 if supply[k] > 0 else inf
            d2k[k] = 0.0
            predk[k] = -1
        for p in range(n_p):
            dp[p] = inf
            d2p[p] = 0.0
            predp[p] = -1
        for _r in range(n_k + n_p + 2):
            changed = False
            for kk in range(n_k):
                k = order[kk]
                if dk[k] < inf:
                    for p in range(n_p):
                        if cap_p[p] > 0 and w[k, p] > 0:
                            nd, nd2 = dk[k] - w[k, p], d2k[k] + (kk + 1) * (p + 1)
                            if _better(nd, nd2, dp[p], d2p[p], tol):
                                dp[p], d2p[p] = nd, nd2
                                predp[p] = k
                                changed = True
            for p in range(n_p):
                if dp[p] < inf:
                    for kk in range(n_k):
                        k = order[kk]
                        if c[k, p] > 0:
                            nd, nd2 = dp[p] + w[k, p], d2p[p] - (kk + 1) * (p + 1)
                            if _better(nd, nd2, dk[k], d2k[k], tol):
                                dk[k], d2k[k] = nd, nd2
                                predk[k] = p
                                changed = True
            if not changed:
                break
        # augment while the best path is lexicographically negative: a positive gain, or an
        # equal objective with a smaller tie key (rerouting among equally good allocations)
        end = -1
        bd, bd2 = 0.0, 0.0
        for p in range(n_p):
            if resid[p] > 0 and dp[p] < inf and _better(dp[p], d2p[p], bd, bd2, tol):
                bd, bd2 = dp[p], d2p[p]
                end = p
        if end < 0:
            break
        # bottleneck along the path (traced from its end)
        delta = resid[end]
        p = end
        steps = 0
        while True:
            k = predp[p]
            q = predk[k]
            if q == -1:
                if supply[k] < delta:
                    delta = supply[k]
                break
            if c[k, q] < delta:
                delta = c[k, q]
            p = q
            steps += 1
            if steps > n_k + n_p:
                return False
        if not delta > 0:
            return False
        p = end
        if resid[p] < inf:
            resid[p] = resid[p] - delta if resid[p] > delta else 0.0
        while True:
            k = predp[p]
            c[k, p] += delta
            q = predk[k]
            if q == -1:
                supply[k] = supply[k] - delta if supply[k] > delta else 0.0
                break
            c[k, q] = c[k, q] - delta if c[k, q] > delta else 0.0
            p = q
    else:
        return False
    return True
