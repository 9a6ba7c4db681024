"""Compiled per-step kernels of the dispatch engine, shared by every code path.

The batch engine (:func:`gridminer.dispatch.replay`), the public array functions and the
:class:`gridminer.dispatch.DispatchController` all call these kernels, so they give
bit-identical results. Compiled with ``cache=True``: the machine code is kept beside this
file (``__pycache__``) and reused by later processes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gridminer.dispatch.constants import _TOL


@njit(cache=True, nogil=True)
def _sum(a):  # pragma: no cover - compiled
    """Sum with 8 interleaved partial sums in a fixed order: vectorisable and deterministic
    (the same bits whichever code path calls it)."""
    n = a.shape[0]
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    n8 = n - n % 8
    for i in range(0, n8, 8):
        s0 += a[i]
        s1 += a[i + 1]
        s2 += a[i + 2]
        s3 += a[i + 3]
        s4 += a[i + 4]
        s5 += a[i + 5]
        s6 += a[i + 6]
        s7 += a[i + 7]
    for i in range(n8, n):
        s0 += a[i]
    return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


@njit(cache=True, nogil=True)
def _delta(f, beta, f_lo, f_hi):  # pragma: no cover - compiled
    """Eq. dispatch for one sample: the one implementation of the required change, used by
    :func:`required_change_mw` (hence :func:`replay`) and :meth:`DispatchController.step`."""
    return beta * (max(0.0, f - f_hi) + min(0.0, f - f_lo))


@njit(cache=True, nogil=True)
def _delta_rows(f, beta, f_lo, f_hi, out):  # pragma: no cover - compiled
    """:func:`_delta` over a flat array."""
    for i in range(f.shape[0]):
        out[i] = _delta(f[i], beta, f_lo, f_hi)


@njit(cache=True, nogil=True)
def _bounds_1d(d, c_up, c_dn, r_lo, r_hi, x_lo, x_hi):  # pragma: no cover - compiled
    """Eq. x_bounds for one step, clipped so that ``x_lo <= 0 <= x_hi`` (rounding only)."""
    for i in range(d.shape[0]):
        x_lo[i] = min(0.0, max(r_lo[i], -c_up[i] - d[i]))
        x_hi[i] = max(0.0, min(r_hi[i], c_dn[i] - d[i]))


@njit(cache=True, nogil=True)
def _equitable_1d(delta, x_lo, x_hi, x):  # pragma: no cover - compiled
    """Prop. 2 for one step (bounds with ``x_lo <= 0 <= x_hi``); writes ``x``."""
    if delta > 0.0:
        _scaled(x, x_hi, delta)
    elif delta < 0.0:
        _scaled(x, x_lo, delta)
    else:
        for i in range(x.shape[0]):
            x[i] = 0.0


@njit(cache=True, nogil=True, inline="always")
def _scaled(x, bound, delta):  # pragma: no cover - compiled
    """``x = bound · min(1, delta / Σ bound)`` (one side of Prop. 2; all at the bound when short)."""
    s = _sum(bound)
    scale = 1.0 if abs(delta) >= abs(s) else delta / s
    for i in range(x.shape[0]):
        x[i] = scale * bound[i]


@njit(cache=True, nogil=True)
def _before(key, i, j):  # pragma: no cover - compiled
    """Sparse order: larger headroom first, ties by lower index."""
    return key[i] > key[j] or (key[i] == key[j] and i < j)


@njit(cache=True, nogil=True)
def _insertion_sort(idx, n, key):  # pragma: no cover - compiled
    """Sort ``idx[:n]`` in place into the sparse order of ``key`` (few or nearly sorted);
    with ``key`` of length 0 the indices themselves are sorted ascending."""
    plain = key.shape[0] == 0
    for c in range(1, n):
        p = idx[c]
        q = c - 1
        while q >= 0 and ((plain and idx[q] > p) or (not plain and _before(key, p, idx[q]))):
            idx[q + 1] = idx[q]
            q -= 1
        idx[q + 1] = p


@njit(cache=True, nogil=True)
def _place(key, order, lo, hi, i):  # pragma: no cover - compiled
    """First position in ``order[lo:hi]`` (sorted by :func:`_before`) where ``i`` goes."""
    while lo < hi:
        mid = (lo + hi) // 2
        if _before(key, order[mid], i):
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def _order(bound, sign, perm, key, iwork):  # pragma: no cover - compiled
    """Bring ``perm`` into the sparse order of the headroom ``a = sign * bound``.

    ``perm``/``key`` hold the order and the headrooms it was sorted by at the last call; only
    facilities whose headroom changed since then (in a dispatch run: the few that moved near
    a capacity limit) are located by binary search, taken out, sorted and merged back with
    block copies -- O(c log m) comparisons and O(m) copying for c changes; a full stable
    sort when most changed (episode start). The order is unique (a strict total order), so
    the result never depends on the stored state, only the cost does.
    """
    m = perm.shape[0]
    chg = iwork[0]
    keep = iwork[1]
    pos = iwork[2]
    nc = 0
    for i in range(m):  # branch-free collection of the changed facilities
        a = sign * bound[i]
        chg[nc] = i
        nc += a != key[i]
    if nc == 0:
        return
    if m <= 32:  # small fleet: insertion sort of the previous order (nearly sorted)
        for i in range(m):
            key[i] = sign * bound[i]
        _insertion_sort(perm, m, key)
        return
    first = chg[0]
    if key[first] != key[first] or 2 * nc > m:  # no order yet (NaN keys), or most changed
        neg = np.empty(m)
        for i in range(m):
            key[i] = sign * bound[i]
            neg[i] = -key[i]
        perm[:] = np.argsort(neg, kind="mergesort")  # stable: ties by lower index
        return
    # where the changed ones sit now (old keys), ascending
    for c in range(nc):
        pos[c] = _place(key, perm, 0, m, chg[c])
    if nc > 64:
        pos[:nc] = np.sort(pos[:nc])
    else:
        _insertion_sort(pos, nc, key[:0])
    # the unchanged keep their relative order
    w = 0
    start = 0
    for c in range(nc):
        p = pos[c]
        keep[w:w + p - start] = perm[start:p]
        w += p - start
        start = p + 1
    keep[w:w + m - start] = perm[start:m]
    w += m - start
    # new keys, changed ones sorted among themselves
    for c in range(nc):
        i = chg[c]
        key[i] = sign * bound[i]
    if nc > 64:  # chg is in index order, so a stable sort on -key breaks ties by index
        sub = chg[:nc].copy()
        neg = np.empty(nc)
        for c in range(nc):
            neg[c] = -key[sub[c]]
        chg[:nc] = sub[np.argsort(neg, kind="mergesort")]
    else:
        _insertion_sort(chg, nc, key)
    # merge: binary search of each changed one's place, block copies in between
    j = 0
    u = 0
    for c in range(nc):
        i = chg[c]
        lo = _place(key, keep, u, w, i)
        perm[j:j + lo - u] = keep[u:lo]
        j += lo - u
        u = lo
        perm[j] = i
        j += 1
    perm[j:j + w - u] = keep[u:w]


@njit(cache=True, nogil=True)
def _sparse_side(delta, bound, sign, x, perm, key, iwork):  # pragma: no cover - compiled
    """Prop. 3 on one side, literally: walk the facilities in the sparse order (headroom
    ``a = sign*bound`` descending, ties lower index first), moving each fully until ``need =
    sign*delta`` is met, the last one by the remainder; everyone else 0. When the walk runs
    out of headroom every facility is at its bound (insufficient resources)."""
    m = x.shape[0]
    need = sign * delta
    if need >= sign * _sum(bound):  # insufficient (or exactly sufficient): all at the bound
        for i in range(m):
            x[i] = bound[i]
        return
    _order(bound, sign, perm, key, iwork)
    for i in range(m):
        x[i] = 0.0
    acc = 0.0
    for j in range(m):
        i = perm[j]
        a = key[i]
        if a <= 0.0:
            return
        if acc + a >= need:
            r = need - acc
            x[i] = bound[i] if r >= a else sign * r  # (r > a only by rounding)
            return
        x[i] = bound[i]
        acc += a


@njit(cache=True, nogil=True)
def _sparse_1d(delta, x_lo, x_hi, x, perm, key, iwork):  # pragma: no cover - compiled
    """Prop. 3 for one step (bounds with ``x_lo <= 0 <= x_hi``).

    ``perm``/``key`` (2, m) are the cached sparse orders of the Reg-Up (row 0) and Reg-Down
    (row 1) headroom, ``iwork`` (3, m) scratch: see :func:`_order`.
    """
    if delta > 0.0:
        _sparse_side(delta, x_hi, 1.0, x, perm[1], key[1], iwork)
    elif delta < 0.0:
        _sparse_side(delta, x_lo, -1.0, x, perm[0], key[0], iwork)
    else:
        for i in range(x.shape[0]):
            x[i] = 0.0


@njit(cache=True, nogil=True)
def _sparse_state(m):  # pragma: no cover - compiled
    """Fresh sparse-order cache for ``m`` facilities (NaN keys: the first call sorts)."""
    perm = np.empty((2, m), dtype=np.int64)
    for i in range(m):
        perm[0, i] = i
        perm[1, i] = i
    key = np.full((2, m), np.nan)
    return perm, key, np.empty((3, m), dtype=np.int64)


@njit(cache=True, nogil=True)
def _allocate_rows(method, delta, x_lo, x_hi, x):  # pragma: no cover - compiled
    """Apply rule ``method`` (0 equitable, 1 sparse) row by row: delta (n,), bounds (n, m)."""
    perm, key, iwork = _sparse_state(x.shape[1])
    for r in range(x.shape[0]):
        if method == 0:
            _equitable_1d(delta[r], x_lo[r], x_hi[r], x[r])
        else:
            _sparse_1d(delta[r], x_lo[r], x_hi[r], x[r], perm, key, iwork)


@njit(cache=True, nogil=True)
def _step_1d(method, delta, d, c_up, c_dn, r_lo, r_hi, x_lo, x_hi, x, perm, key, iwork):  # pragma: no cover
    """One controller step: bounds, allocation, ``d += x`` (clamped to the capacity box)."""
    _bounds_1d(d, c_up, c_dn, r_lo, r_hi, x_lo, x_hi)
    if method == 0:
        _equitable_1d(delta, x_lo, x_hi, x)
    else:
        _sparse_1d(delta, x_lo, x_hi, x, perm, key, iwork)
    for i in range(d.shape[0]):
        d[i] = min(c_dn[i], max(-c_up[i], d[i] + x[i]))


@njit(cache=True, nogil=True)
def _run(method, delta, episode, d0, c_up_e, c_dn_e, r_lo, r_hi, keep, x_out, d_out,
         sum_x, n_moved, e_up, e_dn, movement, moved_steps, cap_steps, shortfall):  # pragma: no cover
    """Advance a flat sequence of steps; the dispatch is reset to ``d0`` where ``episode``
    (non-decreasing ids, (N,)) changes and at the first step. Capacities ``c_up_e``,
    ``c_dn_e`` are (E, m) per episode, or (1, m) for all.

    Outputs: ``sum_x`` (N,) and ``n_moved`` (N,) per step; ``e_up``/``e_dn`` (E, m) sums of
    ``min(d, 0)`` / ``max(d, 0)`` over the steps of each episode [MW-steps]; ``movement`` (m,)
    sum of ``|x|``; ``moved_steps`` (m,) steps with ``x != 0``; ``cap_steps`` (m,) steps
    ending at a capacity limit (all accumulated, so a run may be split into chunks at
    episode boundaries); ``shortfall`` (N,) the requested minus the actual fleet dispatch
    after each step, ``R - sum(d)``, with ``R = sum(d0)`` at each episode start and
    ``R <- clip(R + delta, -sum(c_up), sum(c_dn))`` [MW] (a difference within 1e-9 of the
    fleet capacity is rounding: ``R`` is set to ``sum(d)``, shortfall 0). ``x_out``/``d_out``
    (N, m) are filled only when ``keep``.
    """
    n = delta.shape[0]
    m = d0.shape[0]
    d = np.empty(m)
    x = np.empty(m)
    x_lo = np.empty(m)
    x_hi = np.empty(m)
    perm, key, iwork = _sparse_state(m)
    prev = -1
    eu = e_up[0]
    ed = e_dn[0]
    c_up = c_up_e[0]
    c_dn = c_dn_e[0]
    per_episode = c_up_e.shape[0] > 1
    req = 0.0
    cu_tot = 0.0
    cd_tot = 0.0
    for t in range(n):
        e = episode[t]
        if e != prev:
            for i in range(m):
                d[i] = d0[i]
            prev = e
            eu = e_up[e]
            ed = e_dn[e]
            if per_episode:
                c_up = c_up_e[e]
                c_dn = c_dn_e[e]
            cu_tot = _sum(c_up)
            cd_tot = _sum(c_dn)
            req = _sum(d)
        _step_1d(method, delta[t], d, c_up, c_dn, r_lo, r_hi, x_lo, x_hi, x, perm, key, iwork)
        req = min(cd_tot, max(-cu_tot, req + delta[t]))
        held = _sum(d)
        if abs(req - held) <= _TOL * max(1.0, cu_tot + cd_tot):  # rounding: on track, re-anchor
            req = held
        shortfall[t] = req - held
        k = 0
        for i in range(m):  # branch-free so that it vectorises
            xi = x[i]
            di = d[i]
            moved = xi != 0.0
            k += moved
            moved_steps[i] += moved
            movement[i] += abs(xi)
            ed[i] += max(di, 0.0)
            eu[i] += min(di, 0.0)
            cap_steps[i] += ((di > 0.0) & (di >= c_dn[i])) | ((di < 0.0) & (di <= -c_up[i]))
        sum_x[t] = _sum(x)
        n_moved[t] = k
        if keep:
            for i in range(m):
                x_out[t, i] = x[i]
                d_out[t, i] = d[i]
