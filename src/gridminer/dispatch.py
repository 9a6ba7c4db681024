"""Real-time regulation dispatch: integral droop control and allocation over a fleet.

Implements the paper's section "Real-Time Dispatch" (El Helou, Menati & Xie, arXiv
2303.09081, Eqs. ``dispatch``, ``x_bounds``, ``pseudo_optimization``, Propositions 1-3).

Conventions (the paper's)
-------------------------
* Time is discrete, ``step_s = 4`` seconds; an *episode* is one market hour, ``T = 900``
  steps. Capacities are fixed within an episode (they may change from hour to hour, see
  :func:`simulate`) and the dispatch is reset to ``d0`` (zero by default) at the start of
  each episode.
* ``d_i[t]`` [MW] is the regulation dispatch of facility ``i``: **positive = Reg-Down**
  (consume more), **negative = Reg-Up** (consume less), ``-c_up_i <= d_i <= c_dn_i``.
* ``x_i[t]`` [MW] is the change of dispatch at step ``t``: ``d[t+1] = d[t] + x[t]`` (integral
  droop). Ramp limits ``r_lo_i <= x_i <= r_hi_i`` with ``r_lo_i <= 0 <= r_hi_i`` [MW/step].
* The required change ``Delta[t]`` [MW] is ``beta * (max(0, f - f_hi) + min(0, f - f_lo))``:
  ``Delta > 0`` when the frequency is high (Reg-Down needed).

Allocation rules (each a function over arrays of shape ``(..., m)``)
-------------------------------------------------------------------
* :func:`allocate_equitable` (Prop. 2): ``x = Delta * x_hi / sum(x_hi)`` for ``Delta > 0``,
  ``x = Delta * x_lo / sum(x_lo)`` for ``Delta < 0``, i.e. proportional to the headroom in the
  needed direction.
* :func:`allocate_sparse` (Prop. 3): facilities with the largest headroom in the needed
  direction are moved fully, in order, until ``Delta`` is met; the last one moved partially,
  the others not at all. **Ties** (equal headroom) are broken by the **lower facility index
  first**, so the result is deterministic.
* Both: when ``Delta`` is beyond the fleet's bound sum (insufficient resources) every facility
  goes to its bound in the needed direction (the unique optimum of Eq. pseudo_optimization);
  ``Delta = 0`` gives ``x = 0``. No two entries of ``x`` have opposite signs (Prop. 1).

The per-step kernels are compiled with numba; the batch engine (:func:`simulate`), the public
array functions and the step-by-step :class:`DispatchController` (the hook of the closed-loop
grid simulation) all call the *same* kernels, so they give bit-identical results.

Defaults
--------
* ``beta_mw_per_hz`` (``None``): :func:`default_beta_mw_per_hz` -- a 0.1 Hz deviation asks for
  the fleet's full capacity (the larger of sum(c_up), sum(c_dn)) in 5 steps (20 s), i.e.
  ``beta = max(sum c_up, sum c_dn) / (0.1 Hz * 5)``.
* Deadband: none by default (``f_lo = f_hi = 60 Hz``, the case the paper spells out after Eq.
  dispatch, where Delta is proportional to ``f - 60 Hz``); the ERCOT style window is
  ``f_lo, f_hi = 60 -/+ 0.036 Hz`` (:data:`ERCOT_DEADBAND_HZ`).
* Synthetic frequency (:func:`synthetic_frequency`): Ornstein-Uhlenbeck around 60 Hz with a
  stationary standard deviation of 0.015 Hz and a correlation time of 120 s (see there).
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numba import njit

from gridminer._validation import as_float_array, check_choice
from gridminer.config import Config

__all__ = [
    "STEP_S",
    "STEPS_PER_HOUR",
    "ERCOT_DEADBAND_HZ",
    "METHODS",
    "required_change_mw",
    "step_bounds",
    "allocate_equitable",
    "allocate_sparse",
    "allocate",
    "Fleet",
    "default_beta_mw_per_hz",
    "DispatchController",
    "DispatchResult",
    "simulate",
    "jain_index",
    "synthetic_frequency",
    "DispatchConfig",
    "SyntheticFrequencyConfig",
    "FLEET_COLUMNS",
    "validate_facility_frame",
]

STEP_S = 4.0
"""ERCOT regulation dispatch interval [s]."""
STEPS_PER_HOUR = 900
"""Steps per one-hour episode at 4 s (``T`` in the paper)."""
ERCOT_DEADBAND_HZ = 0.036
"""ERCOT-style frequency deadband half-width [Hz] (the window is ``60 -/+ 0.036 Hz``)."""
METHODS = ("equitable", "sparse")
_METHOD_CODE = {"equitable": 0, "sparse": 1}

log = logging.getLogger(__name__)

# relative tolerance used to decide "sufficient resources" / "at a bound" in metrics
_TOL = 1e-9


# ---------------------------------------------------------------------------------------
# compiled per-step kernels (shared by every code path)
# ---------------------------------------------------------------------------------------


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
    :func:`required_change_mw` (hence :func:`simulate`) and :meth:`DispatchController.step`."""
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
    m = x.shape[0]
    if delta > 0.0:
        s = _sum(x_hi)
        if delta >= s:
            for i in range(m):
                x[i] = x_hi[i]
        else:
            scale = delta / s
            for i in range(m):
                x[i] = scale * x_hi[i]
    elif delta < 0.0:
        s = _sum(x_lo)
        if delta <= s:
            for i in range(m):
                x[i] = x_lo[i]
        else:
            scale = delta / s
            for i in range(m):
                x[i] = scale * x_lo[i]
    else:
        for i in range(m):
            x[i] = 0.0


@njit(cache=True, nogil=True)
def _before(key, i, j):  # pragma: no cover - compiled
    """Sparse order: larger headroom first, ties by lower index."""
    return key[i] > key[j] or (key[i] == key[j] and i < j)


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
        for j in range(1, m):
            p = perm[j]
            q = j - 1
            while q >= 0 and _before(key, p, perm[q]):
                perm[q + 1] = perm[q]
                q -= 1
            perm[q + 1] = p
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
        i = chg[c]
        lo = 0
        hi = m
        while lo < hi:
            mid = (lo + hi) // 2
            if _before(key, perm[mid], i):
                lo = mid + 1
            else:
                hi = mid
        pos[c] = lo
    if nc > 64:
        pos[:nc] = np.sort(pos[:nc])
    else:
        for c in range(1, nc):  # insertion sort (few)
            p = pos[c]
            q = c - 1
            while q >= 0 and pos[q] > p:
                pos[q + 1] = pos[q]
                q -= 1
            pos[q + 1] = p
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
        for c in range(1, nc):
            p = chg[c]
            q = c - 1
            while q >= 0 and _before(key, p, chg[q]):
                chg[q + 1] = chg[q]
                q -= 1
            chg[q + 1] = p
    # merge: binary search of each changed one's place, block copies in between
    j = 0
    u = 0
    for c in range(nc):
        i = chg[c]
        lo = u
        hi = w
        while lo < hi:
            mid = (lo + hi) // 2
            if _before(key, keep[mid], i):
                lo = mid + 1
            else:
                hi = mid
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


# ---------------------------------------------------------------------------------------
# public array functions
# ---------------------------------------------------------------------------------------


def required_change_mw(frequency_hz, beta_mw_per_hz, f_lo_hz=60.0, f_hi_hz=60.0) -> np.ndarray:
    """Required change of net dispatch (paper Eq. ``dispatch``).

    ``Delta = beta * (max(0, f - f_hi) + min(0, f - f_lo))``; positive when the frequency is
    above the window (Reg-Down: consume more), negative below it, zero inside.

    Parameters
    ----------
    frequency_hz : array_like
        System frequency [Hz], any shape; NaN is rejected.
    beta_mw_per_hz : float
        Gain ``beta > 0`` [MW/Hz per step].
    f_lo_hz, f_hi_hz : float
        Acceptable window ``f_lo <= f_hi`` [Hz] (default 60 Hz both: no deadband).

    Returns
    -------
    numpy.ndarray
        ``Delta`` [MW per step], same shape as ``frequency_hz``.

    Examples
    --------
    >>> required_change_mw([60.05, 60.0, 59.98], 100.0)
    array([ 5.,  0., -2.])
    >>> required_change_mw([60.05, 59.98], 100.0, 60 - ERCOT_DEADBAND_HZ, 60 + ERCOT_DEADBAND_HZ).round(6)
    array([1.4, 0. ])
    """
    f = as_float_array("frequency_hz", frequency_hz, positive=True)
    beta = float(as_float_array("beta_mw_per_hz", beta_mw_per_hz, positive=True))
    f_lo, f_hi = _window(f_lo_hz, f_hi_hz)
    flat = np.ascontiguousarray(f, dtype=float).reshape(-1)
    out = np.empty_like(flat)
    _delta_rows(flat, beta, f_lo, f_hi, out)
    return out.reshape(f.shape) if f.ndim else out[0]


def _window(f_lo_hz, f_hi_hz) -> tuple[float, float]:
    f_lo = float(as_float_array("f_lo_hz", f_lo_hz, positive=True))
    f_hi = float(as_float_array("f_hi_hz", f_hi_hz, positive=True))
    if f_lo > f_hi:
        raise ValueError(f"f_lo_hz ({f_lo}) must be <= f_hi_hz ({f_hi})")
    return f_lo, f_hi


def step_bounds(d_mw, c_up_mw, c_dn_mw, r_lo_mw, r_hi_mw) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on the change of dispatch at one step (paper Eq. ``x_bounds``).

    ``x_lo = max(r_lo, -c_up - d)``, ``x_hi = min(r_hi, c_dn - d)``.

    Parameters
    ----------
    d_mw : array_like, shape (..., m)
        Current dispatch [MW], within ``[-c_up, c_dn]`` (checked, with a 1e-9 relative slack
        for rounding; entries a rounding error outside get zero headroom towards the limit).
    c_up_mw, c_dn_mw : array_like, broadcastable to ``d_mw``
        Reg-Up / Reg-Down capacities [MW], ``>= 0``.
    r_lo_mw, r_hi_mw : array_like, broadcastable to ``d_mw``
        Ramp limits per step [MW], ``r_lo <= 0 <= r_hi``.

    Returns
    -------
    x_lo_mw, x_hi_mw : numpy.ndarray
        Broadcast shape; ``x_lo <= 0 <= x_hi``.
    """
    d = as_float_array("d_mw", d_mw)
    c_up = as_float_array("c_up_mw", c_up_mw, nonnegative=True)
    c_dn = as_float_array("c_dn_mw", c_dn_mw, nonnegative=True)
    r_lo = as_float_array("r_lo_mw", r_lo_mw, nonpositive=True)
    r_hi = as_float_array("r_hi_mw", r_hi_mw, nonnegative=True)
    slack = _TOL * np.maximum(1.0, np.maximum(c_up, c_dn))
    bad = (d > c_dn + slack) | (d < -c_up - slack)
    if np.any(bad):
        idx = np.argwhere(np.broadcast_to(bad, np.broadcast_shapes(d.shape, bad.shape)))[0]
        raise ValueError(
            f"d_mw: dispatch outside the capacity box [-c_up, c_dn] at index {tuple(idx.tolist())}"
        )
    x_lo = np.minimum(0.0, np.maximum(r_lo, -c_up - d)) + 0.0  # + 0.0: no negative zeros
    x_hi = np.maximum(0.0, np.minimum(r_hi, c_dn - d)) + 0.0
    return x_lo, x_hi


def _check_alloc_inputs(delta_mw, x_lo_mw, x_hi_mw):
    delta = as_float_array("delta_mw", delta_mw)
    x_lo = as_float_array("x_lo_mw", x_lo_mw, nonpositive=True)
    x_hi = as_float_array("x_hi_mw", x_hi_mw, nonnegative=True)
    if x_lo.ndim == 0 or x_hi.ndim == 0:
        raise ValueError("x_lo_mw, x_hi_mw: expected arrays with the facilities on the last axis")
    try:
        shape = np.broadcast_shapes(delta.shape + (1,), x_lo.shape, x_hi.shape)
    except ValueError as exc:
        raise ValueError(
            f"delta_mw {delta.shape} and bounds {x_lo.shape}, {x_hi.shape}: expected delta of "
            "shape (...) and bounds of shape (..., m)"
        ) from exc
    m = shape[-1]
    lead = shape[:-1]
    delta = np.ascontiguousarray(np.broadcast_to(delta, lead)).reshape(-1)
    x_lo = np.ascontiguousarray(np.broadcast_to(x_lo, shape)).reshape(-1, m)
    x_hi = np.ascontiguousarray(np.broadcast_to(x_hi, shape)).reshape(-1, m)
    return delta, x_lo, x_hi, shape


def allocate(delta_mw, x_lo_mw, x_hi_mw, method: str = "equitable") -> np.ndarray:
    """Allocate the required change ``delta`` over facilities with rule ``method``.

    Solves the per-step problem (paper Eq. ``pseudo_optimization``)
    ``min |delta - sum(x)|  s.t.  x_lo <= x <= x_hi`` with the chosen rule.

    Parameters
    ----------
    delta_mw : array_like, shape (...)
        Required change [MW] per step (Eq. dispatch).
    x_lo_mw, x_hi_mw : array_like, shape (..., m)
        Bounds (Eq. x_bounds) with ``x_lo <= 0 <= x_hi`` [MW].
    method : {"equitable", "sparse"}

    Returns
    -------
    numpy.ndarray, shape (..., m)
        Change of dispatch ``x`` [MW].
    """
    check_choice("method", method, METHODS)
    delta, x_lo, x_hi, shape = _check_alloc_inputs(delta_mw, x_lo_mw, x_hi_mw)
    x = np.empty_like(x_lo)
    _allocate_rows(_METHOD_CODE[method], delta, x_lo, x_hi, x)
    return x.reshape(shape)


def allocate_equitable(delta_mw, x_lo_mw, x_hi_mw) -> np.ndarray:
    """Equitable dispatch (paper Proposition 2), with the saturated cases.

    ``x = delta * x_hi / sum(x_hi)`` if ``0 < delta < sum(x_hi)``, ``x = delta * x_lo /
    sum(x_lo)`` if ``sum(x_lo) < delta < 0``; ``x = x_hi`` (``x_lo``) when ``delta`` is at or
    beyond the bound sum; ``x = 0`` when ``delta = 0``.

    Parameters
    ----------
    delta_mw : array_like, shape (...)
        Required change [MW].
    x_lo_mw, x_hi_mw : array_like, shape (..., m)
        Bounds with ``x_lo <= 0 <= x_hi`` [MW].

    Returns
    -------
    numpy.ndarray, shape (..., m)
        ``x`` [MW]; ``sum(x) == delta`` (to rounding) with sufficient resources.

    Examples
    --------
    >>> allocate_equitable(2.0, [-1.0, -3.0], [1.0, 3.0])
    array([0.5, 1.5])
    >>> allocate_equitable(10.0, [-1.0, -3.0], [1.0, 3.0])  # insufficient: all at the bound
    array([1., 3.])
    """
    return allocate(delta_mw, x_lo_mw, x_hi_mw, "equitable")


def allocate_sparse(delta_mw, x_lo_mw, x_hi_mw) -> np.ndarray:
    """Sparse dispatch (paper Proposition 3), with the saturated cases.

    For ``delta > 0``: take facilities in descending order of ``x_hi`` -- **ties by lower
    index first** -- moving each fully to ``x_hi`` until the next one would overshoot; that
    one takes the remainder, the rest stay at 0. Symmetrically for ``delta < 0`` with ``x_lo``
    (most negative first). Beyond the bound sum every facility is at its bound.

    The order is kept between steps (rows here, 4-s steps in :func:`simulate` and
    :class:`DispatchController`) and only the facilities whose headroom changed are
    re-inserted, so a step costs O(m + c log m) for c changed facilities instead of a full
    sort; the result is the same whatever was cached (the order is a strict total order).

    Parameters
    ----------
    delta_mw : array_like, shape (...)
        Required change [MW].
    x_lo_mw, x_hi_mw : array_like, shape (..., m)
        Bounds with ``x_lo <= 0 <= x_hi`` [MW].

    Returns
    -------
    numpy.ndarray, shape (..., m)
        ``x`` [MW] with the fewest non-zero entries that meets ``delta``.

    Examples
    --------
    Facilities 1 and 2 tie on headroom (5 MW); the lower index goes first:

    >>> allocate_sparse(7.0, [-3.0, -3.0, -1.0, 0.0], [2.0, 5.0, 5.0, 1.0])
    array([0., 5., 2., 0.])
    >>> allocate_sparse(-4.0, [-3.0, -3.0, -1.0, 0.0], [2.0, 5.0, 5.0, 1.0])
    array([-3., -1.,  0.,  0.])
    """
    return allocate(delta_mw, x_lo_mw, x_hi_mw, "sparse")


# ---------------------------------------------------------------------------------------
# fleet
# ---------------------------------------------------------------------------------------

FLEET_COLUMNS = ("name", "c_up_mw", "c_dn_mw", "ramp_up_mw_per_s", "ramp_dn_mw_per_s")


@dataclass(frozen=True)
class Fleet:
    """Facilities cleared for regulation in an episode.

    Parameters
    ----------
    name : sequence of str, shape (m,)
        Unique facility names.
    c_up_mw, c_dn_mw : array_like, shape (m,)
        Reg-Up / Reg-Down capacity [MW], ``>= 0`` (0 = does not offer that direction).
    ramp_up_mw_per_s : array_like, shape (m,)
        How fast the facility delivers Reg-Up, i.e. lowers consumption (``x < 0``) [MW/s].
    ramp_dn_mw_per_s : array_like, shape (m,)
        How fast it delivers Reg-Down, i.e. raises consumption (``x > 0``) [MW/s].
    """

    name: np.ndarray
    c_up_mw: np.ndarray
    c_dn_mw: np.ndarray
    ramp_up_mw_per_s: np.ndarray
    ramp_dn_mw_per_s: np.ndarray

    def __post_init__(self):
        names = np.asarray(self.name, dtype=object).reshape(-1)
        m = names.size
        if m == 0:
            raise ValueError("Fleet: at least one facility is required")
        for i, n in enumerate(names):
            if not isinstance(n, str) or not n.strip():
                raise ValueError(f"Fleet.name: facility {i} has an empty or non-string name {n!r}")
        uniq, counts = np.unique(names.astype(str), return_counts=True)
        if (counts > 1).any():
            raise ValueError(f"Fleet.name: duplicate facility name {uniq[counts > 1][0]!r}")
        object.__setattr__(self, "name", names.astype(str))
        for fld in FLEET_COLUMNS[1:]:
            arr = as_float_array(f"Fleet.{fld}", getattr(self, fld), nonnegative=True)
            arr = np.ascontiguousarray(np.broadcast_to(arr, (m,)) if arr.ndim == 0 else arr, dtype=float)
            if arr.shape != (m,):
                raise ValueError(f"Fleet.{fld}: expected {m} values (one per facility), got shape {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, fld, arr)

    def __len__(self) -> int:
        return self.name.size

    @classmethod
    def from_frame(cls, df, source: str = "facility table") -> Fleet:
        """Build from a table with columns ``name, c_up_mw, c_dn_mw, ramp_up_mw_per_s,
        ramp_dn_mw_per_s`` (see :func:`gridminer.data.traces.read_facilities`).

        Errors name ``source`` and the 1-based data row.
        """
        validate_facility_frame(df, source)
        return cls(*(df[c].to_numpy() for c in FLEET_COLUMNS))

    def to_frame(self):
        """The fleet as a :class:`pandas.DataFrame` with the standard columns."""
        import pandas as pd

        return pd.DataFrame({c: getattr(self, c) for c in FLEET_COLUMNS})

    def ramp_bounds(self, step_s: float = STEP_S) -> tuple[np.ndarray, np.ndarray]:
        """Ramp limits per step [MW]: ``r_lo = -ramp_up*step <= 0 <= r_hi = ramp_dn*step``."""
        step = float(as_float_array("step_s", step_s, positive=True))
        return -self.ramp_up_mw_per_s * step, self.ramp_dn_mw_per_s * step

    def one_way(self, c_up_mw=None, c_dn_mw=None) -> tuple[np.ndarray, np.ndarray]:
        """Facilities that can move into a direction but never back, bool (m,) each.

        ``(stuck_up, stuck_dn)``: ``stuck_up`` has Reg-Up capacity and ``ramp_up > 0`` but
        ``ramp_dn = 0``, so once it lowers its consumption (``d < 0``) no step can raise it
        again and it stays there for the rest of the episode; ``stuck_dn`` symmetrically.
        Consistent with the definitions (Eq. x_bounds), but rarely what a facility table
        means. ``c_up_mw``/``c_dn_mw`` (m,) or (episodes, m) override the capacities (a
        facility counts if it has capacity in any episode).
        """
        cu = self.c_up_mw if c_up_mw is None else np.asarray(c_up_mw, dtype=float).reshape(-1, len(self)).max(axis=0)
        cd = self.c_dn_mw if c_dn_mw is None else np.asarray(c_dn_mw, dtype=float).reshape(-1, len(self)).max(axis=0)
        up, dn = self.ramp_up_mw_per_s, self.ramp_dn_mw_per_s
        return (cu > 0) & (up > 0) & (dn == 0), (cd > 0) & (dn > 0) & (up == 0)

    @property
    def total_c_up_mw(self) -> float:
        return float(self.c_up_mw.sum())

    @property
    def total_c_dn_mw(self) -> float:
        return float(self.c_dn_mw.sum())


def validate_facility_frame(df, source: str = "facility table", where=None) -> None:
    """Check a facility table (columns :data:`FLEET_COLUMNS`).

    Raises ``ValueError`` ``"<source>, <row>: <field> ..."`` where ``where(i)`` labels the
    0-based row ``i`` (default ``"row i+1"``): missing columns, empty/duplicate names,
    non-numeric, non-finite or negative capacities and ramp rates.
    """
    if where is None:
        where = lambda i: f"row {int(i) + 1}"
    missing = [c for c in FLEET_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(
            f"{source}: missing column(s) {missing}; expected columns {list(FLEET_COLUMNS)}"
        )
    if len(df) == 0:
        raise ValueError(f"{source}: no facilities (empty table)")
    names = df["name"]
    for i, n in enumerate(names.tolist()):
        if not isinstance(n, str) or not n.strip():
            raise ValueError(f"{source}, {where(i)}: field 'name' is empty or not text ({n!r})")
    dup = names.duplicated().to_numpy()
    if dup.any():
        i = int(np.flatnonzero(dup)[0])
        raise ValueError(f"{source}, {where(i)}: duplicate facility name {names.iloc[i]!r}")
    import pandas as pd

    for col in FLEET_COLUMNS[1:]:
        vals = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        raw = df[col].tolist()
        for i, (v, r) in enumerate(zip(vals, raw)):
            if not np.isfinite(v):
                raise ValueError(f"{source}, {where(i)}: field {col!r} must be a finite number, got {r!r}")
            if v < 0:
                raise ValueError(f"{source}, {where(i)}: field {col!r} must be >= 0, got {float(v)!r}")


def default_beta_mw_per_hz(fleet: Fleet, deviation_hz: float = 0.1, steps: int = 5) -> float:
    """Default droop gain [MW/Hz per step]: ``deviation_hz`` asks for the full capacity in
    ``steps`` steps, ``beta = max(sum c_up, sum c_dn) / (deviation_hz * steps)``.

    With the defaults (0.1 Hz, 5 steps = 20 s) a 100 MW fleet gets ``beta = 200 MW/Hz``.
    """
    cap = max(fleet.total_c_up_mw, fleet.total_c_dn_mw)
    if cap <= 0:
        raise ValueError("fleet: total capacity is zero in both directions; cannot derive beta")
    return cap / (float(deviation_hz) * int(steps))


# ---------------------------------------------------------------------------------------
# step-by-step controller (closed-loop hook)
# ---------------------------------------------------------------------------------------


class DispatchController:
    """Integral-droop regulation dispatcher advanced one 4-s step at a time.

    This is the hook the closed-loop grid simulation calls every step: give it the measured
    frequency, get the change of dispatch ``x`` per facility; the dispatch ``d`` after the
    step is :attr:`d_mw`. Uses the same compiled kernels as :func:`simulate`.

    Parameters
    ----------
    fleet : Fleet
    method : {"equitable", "sparse"}
    beta_mw_per_hz : float, optional
        Gain [MW/Hz per step]; default :func:`default_beta_mw_per_hz`.
    f_lo_hz, f_hi_hz : float
        Deadband window [Hz].
    step_s : float
        Step length [s] (sets the ramp limits per step).
    d0_mw : array_like, optional
        Dispatch at the start (and after :meth:`reset`) [MW], default zeros; within capacity.
    """

    def __init__(self, fleet: Fleet, method: str = "equitable", beta_mw_per_hz: float | None = None,
                 f_lo_hz: float = 60.0, f_hi_hz: float = 60.0, step_s: float = STEP_S,
                 d0_mw=None):
        if not isinstance(fleet, Fleet):
            raise ValueError(f"fleet: expected a Fleet, got {type(fleet).__name__}")
        self.fleet = fleet
        self.method = check_choice("method", method, METHODS)
        self._code = _METHOD_CODE[method]
        self.beta_mw_per_hz = float(
            default_beta_mw_per_hz(fleet) if beta_mw_per_hz is None
            else as_float_array("beta_mw_per_hz", beta_mw_per_hz, positive=True)
        )
        self.f_lo_hz, self.f_hi_hz = _window(f_lo_hz, f_hi_hz)
        self.step_s = float(as_float_array("step_s", step_s, positive=True))
        m = len(fleet)
        self._c_up = np.ascontiguousarray(fleet.c_up_mw)
        self._c_dn = np.ascontiguousarray(fleet.c_dn_mw)
        r_lo, r_hi = fleet.ramp_bounds(self.step_s)
        self._r_lo, self._r_hi = np.ascontiguousarray(r_lo), np.ascontiguousarray(r_hi)
        self.d0_mw = _check_d0(d0_mw, fleet)
        self.d_mw = self.d0_mw.copy()
        self.x_mw = np.zeros(m)
        self.delta_mw = 0.0
        self._x_lo = np.empty(m)
        self._x_hi = np.empty(m)
        self._sparse = _sparse_state(m)  # cached sparse orders: speed only, never the result
        _warn_one_way(fleet)

    def reset(self, d0_mw=None) -> None:
        """Start a new episode: ``d = d0`` (the constructor's, or the one given)."""
        if d0_mw is not None:
            self.d0_mw = _check_d0(d0_mw, self.fleet)
        self.d_mw = self.d0_mw.copy()
        self.x_mw = np.zeros(len(self.fleet))
        self.delta_mw = 0.0

    def step(self, frequency_hz: float) -> np.ndarray:
        """Advance one step at measured frequency ``frequency_hz`` [Hz]; return ``x`` [MW] (m,)."""
        f = float(as_float_array("frequency_hz", frequency_hz, positive=True))
        return self._advance(_delta(f, self.beta_mw_per_hz, self.f_lo_hz, self.f_hi_hz))

    def step_delta(self, delta_mw: float) -> np.ndarray:
        """Advance one step with a given required change ``delta_mw`` [MW]; return ``x`` [MW]."""
        return self._advance(float(as_float_array("delta_mw", delta_mw)))

    def _advance(self, delta: float) -> np.ndarray:
        x = np.empty(len(self.fleet))
        _step_1d(self._code, delta, self.d_mw, self._c_up, self._c_dn, self._r_lo, self._r_hi,
                 self._x_lo, self._x_hi, x, *self._sparse)
        self.delta_mw = delta
        self.x_mw = x
        return x

    @property
    def headroom_mw(self) -> tuple[float, float]:
        """Fleet headroom from the current dispatch [MW]: ``(sum(c_up + d), sum(c_dn - d))``."""
        return float((self._c_up + self.d_mw).sum()), float((self._c_dn - self.d_mw).sum())


def _warn_one_way(fleet: Fleet, c_up_mw=None, c_dn_mw=None) -> None:
    """Log a warning naming the facilities that can never return from a direction (once per
    fleet object and message, not at every run with the same fleet)."""
    warned = fleet.__dict__.setdefault("_one_way_warned", set())
    for stuck, where, ramp in zip(fleet.one_way(c_up_mw, c_dn_mw), ("Reg-Up", "Reg-Down"),
                                  ("ramp_dn_mw_per_s", "ramp_up_mw_per_s")):
        if stuck.any():
            names = [str(n) for n in fleet.name[stuck]]
            shown = ", ".join(repr(n) for n in names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
            msg = (f"{len(names)} facility(ies) ({shown}) have {where} capacity but {ramp} = 0: once dispatched "
                   f"into {where} they can never move back and stay there until the episode ends")
            if msg not in warned:
                warned.add(msg)
                log.warning("%s", msg)


def _check_d0(d0_mw, fleet: Fleet, check: bool = True) -> np.ndarray:
    m = len(fleet)
    if d0_mw is None:
        return np.zeros(m)
    d0 = as_float_array("d0_mw", d0_mw)
    d0 = np.array(np.broadcast_to(d0, (m,)), dtype=float)
    if not check:
        return d0
    bad = (d0 > fleet.c_dn_mw) | (d0 < -fleet.c_up_mw)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"d0_mw: facility {str(fleet.name[i])!r} starts at {d0[i]} MW, outside "
            f"[-c_up, c_dn] = [{-fleet.c_up_mw[i]}, {fleet.c_dn_mw[i]}]"
        )
    return d0


# ---------------------------------------------------------------------------------------
# batch engine and metrics
# ---------------------------------------------------------------------------------------


def jain_index(values) -> float:
    """Jain's fairness index ``(sum y)^2 / (n * sum y^2)`` in ``[1/n, 1]``.

    NaN when it is undefined: no values, or all zero (nothing was deployed, so there is no
    share to be fair or unfair about; in metrics.json this is ``null``).

    Examples
    --------
    >>> jain_index([3.0, 1.0])
    0.8
    >>> jain_index([0.0, 0.0])
    nan
    """
    y = np.asarray(values, dtype=float).reshape(-1)
    if y.size == 0:
        return float("nan")
    s2 = float(np.sum(y * y))
    if s2 == 0.0:
        return float("nan")
    return float(np.sum(y) ** 2 / (y.size * s2))


def _json_float(v: float):
    """A metric as a JSON-ready value: NaN (undefined) -> None."""
    v = float(v)
    return None if np.isnan(v) else v


@dataclass
class DispatchResult:
    """Outcome of :func:`simulate`.

    Arrays follow the frequency input: ``frequency_hz`` and ``delta_mw`` have its shape
    (``(T,)`` or ``(episodes, T)``); ``x_mw`` (change at each step) and ``d_mw`` (dispatch
    *after* each step) add a trailing facility axis, and are ``None`` when paths were not
    kept. ``sum_x_mw``, ``n_moved`` and ``shortfall_mw`` are always kept. ``energy_up_mwh``
    (<= 0) and ``energy_dn_mwh`` (>= 0) are per episode and facility, (episodes, m): the
    dispatch *after* each step held for one step, ``sum_{t=1..T} d[t] * step``; the reset
    value ``d[0] = d0`` at the episode start is not counted (it is the dispatch before the
    first step, carried over from outside the episode; with the default ``d0 = 0`` it adds
    nothing anyway). ``shortfall_mw`` (shape of ``delta_mw``) is the requested minus the
    actual fleet dispatch after each step [MW]: the request ``R`` integrates ``Delta`` like
    the dispatch does, ``R[t+1] = clip(R[t] + Delta[t], -sum(c_up), sum(c_dn))`` from
    ``R = sum(d0)`` at each episode start, so it is what the fleet would hold without ramp
    limits; ``R - sum(d) > 0`` means too little Reg-Down (or too much Reg-Up) held
    (differences within 1e-9 of the fleet capacity are rounding and set to 0).
    ``episode_steps`` (episodes,) is the length of each episode; ``index`` the time index
    of a Series input (else ``None``).
    """

    fleet: Fleet
    method: str
    beta_mw_per_hz: float
    f_lo_hz: float
    f_hi_hz: float
    step_s: float
    frequency_hz: np.ndarray
    delta_mw: np.ndarray
    sum_x_mw: np.ndarray
    n_moved: np.ndarray
    energy_up_mwh: np.ndarray
    energy_dn_mwh: np.ndarray
    movement_mw: np.ndarray
    moved_steps: np.ndarray
    at_capacity_steps: np.ndarray
    x_mw: np.ndarray | None = None
    d_mw: np.ndarray | None = None
    synthetic: bool = False
    episode_steps: np.ndarray | None = None
    index: object = None
    c_up_episode_mw: np.ndarray | None = None
    c_dn_episode_mw: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    shortfall_mw: np.ndarray | None = None

    def _capacities(self):
        """Capacities per episode (E, m) (broadcast) and episode lengths [h] (E, 1)."""
        n_ep = self.energy_up_mwh.shape[0]
        m = len(self.fleet)
        cu = self.fleet.c_up_mw[None, :] if self.c_up_episode_mw is None else self.c_up_episode_mw
        cd = self.fleet.c_dn_mw[None, :] if self.c_dn_episode_mw is None else self.c_dn_episode_mw
        ep_h = (self.episode_steps * self.step_s / 3600.0)[:, None]
        return np.broadcast_to(cu, (n_ep, m)), np.broadcast_to(cd, (n_ep, m)), ep_h

    @property
    def n_steps(self) -> int:
        return int(self.delta_mw.size)

    @property
    def hours(self) -> float:
        return self.n_steps * self.step_s / 3600.0

    @property
    def tracking_error_mw(self) -> np.ndarray:
        """``|Delta - sum(x)|`` per step [MW]: the part of the required *change* not made at
        that step (a rate, MW per step; its accumulated effect is :attr:`shortfall_mw`)."""
        return np.abs(self.delta_mw - self.sum_x_mw)

    @property
    def saturated(self) -> np.ndarray:
        """Steps where the fleet could not meet ``Delta`` (insufficient resources), bool."""
        scale = np.maximum(1.0, np.abs(self.delta_mw))
        return self.tracking_error_mw > _TOL * scale

    def deployment_rates(self) -> tuple[np.ndarray, np.ndarray]:
        """Per episode and facility ``(eps_up <= 0, eps_dn >= 0)`` = energy / (capacity x hours);
        0 where the capacity is 0. Shape (episodes, m)."""
        cu, cd, ep_hours = self._capacities()
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(cu > 0, self.energy_up_mwh / (cu * ep_hours), 0.0)
            dn = np.where(cd > 0, self.energy_dn_mwh / (cd * ep_hours), 0.0)
        return up, dn

    def metrics(self) -> dict:
        """Run totals and a ``facilities`` map (JSON-ready floats).

        Run totals:

        * ``tracking_error_mean_mw``, ``tracking_error_max_mw``: ``|Delta - sum(x)|`` per step
          [MW per step], the unmet part of each step's required change.
        * ``tracking_error_mwh``: energy of the dispatch shortfall [MWh],
          ``sum_t |R[t] - sum_i d_i[t]| * step`` with ``R`` the requested fleet dispatch (see
          :class:`DispatchResult`, ``shortfall_mw``): the MWh by which the fleet's held
          dispatch missed the integral-droop request capped at the fleet's capacity -- zero
          when only capacity limits bind, positive when ramp limits (or a facility that
          cannot move) hold it back. (Until review D3 this key was ``sum_t |Delta - sum(x)|
          * step``, which mixes per-step changes with energy.) ``shortfall_mean_mw``,
          ``shortfall_max_mw``: mean and max of ``|R - sum(d)|`` [MW].
        * ``time_saturated_h``, ``share_saturated``: steps with ``|Delta - sum(x)| > 0``.
        * ``energy_up_mwh`` (<= 0) / ``energy_dn_mwh`` (>= 0) [MWh]: dispatch after each step
          held for one step (``d[1..T]``; the episode's starting ``d0`` is not counted), and
          fleet ``deployment_rate_up`` / ``deployment_rate_dn`` = energy / (capacity x hours).
        * ``facilities_moved_mean`` / ``_max``, ``movement_mw`` (sum of ``|x|``).
        * ``fairness_jain_up`` / ``fairness_jain_dn``: Jain's index of each facility's
          deployment rate in that direction, over the facilities with capacity in it (so
          unused Reg-Down does not dilute Reg-Up fairness); ``fairness_jain``: the same of
          (|energy up| + energy down) / (up + down capacity-hours), pooled. ``None`` when
          undefined (nothing deployed in that direction, or no capacity in it).

        * ``facilities_cannot_return``: names of the facilities flagged by
          :meth:`Fleet.one_way` (capacity and ramp into a direction, zero ramp back).

        Per facility: capacities, energy up/down [MWh], ``deployment_rate_up`` (<= 0) and
        ``deployment_rate_dn`` (>= 0), hours at a capacity limit, steps moved, movement,
        ``cannot_return_from_up`` / ``cannot_return_from_dn`` (:meth:`Fleet.one_way`).
        """
        dt_h = self.step_s / 3600.0
        hours = self.hours
        err = self.tracking_error_mw
        sat = self.saturated
        short = np.full(1, np.nan) if self.shortfall_mw is None else self.shortfall_mw
        f = self.fleet
        e_up = self.energy_up_mwh.sum(axis=0)
        e_dn = self.energy_dn_mwh.sum(axis=0)
        cu, cd, ep_h = self._capacities()
        cap_h_up = (cu * ep_h).sum(axis=0)  # capacity-hours [MWh] per facility
        cap_h_dn = (cd * ep_h).sum(axis=0)
        cap = cap_h_up + cap_h_dn
        per_cap = np.where(cap > 0, (np.abs(e_up) + e_dn) / np.where(cap > 0, cap, 1.0), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            rate_up = np.where(cap_h_up > 0, e_up / cap_h_up, 0.0)
            rate_dn = np.where(cap_h_dn > 0, e_dn / cap_h_dn, 0.0)
        tot_up, tot_dn = cap_h_up.sum(), cap_h_dn.sum()
        stuck_up, stuck_dn = f.one_way(cu, cd)
        facilities = {}
        for i, name in enumerate(f.name):
            facilities[str(name)] = {
                "c_up_mw": float(cap_h_up[i] / hours),  # time average when hourly
                "c_dn_mw": float(cap_h_dn[i] / hours),
                "energy_up_mwh": float(e_up[i]),
                "energy_dn_mwh": float(e_dn[i]),
                "deployment_rate_up": float(rate_up[i]),
                "deployment_rate_dn": float(rate_dn[i]),
                "time_at_capacity_h": float(self.at_capacity_steps[i] * dt_h),
                "steps_moved": int(self.moved_steps[i]),
                "share_of_steps_moved": float(self.moved_steps[i] / self.n_steps),
                "movement_mw": float(self.movement_mw[i]),
                "cannot_return_from_up": bool(stuck_up[i]),
                "cannot_return_from_dn": bool(stuck_dn[i]),
            }
        return {
            "method": self.method,
            "synthetic_frequency": bool(self.synthetic),
            "beta_mw_per_hz": self.beta_mw_per_hz,
            "f_lo_hz": self.f_lo_hz,
            "f_hi_hz": self.f_hi_hz,
            "step_s": self.step_s,
            "episodes": int(self.episode_steps.size),
            "steps": self.n_steps,
            "hours": hours,
            "n_facilities": len(f),
            "tracking_error_mean_mw": float(err.mean()),
            "tracking_error_max_mw": float(err.max()),
            "tracking_error_mwh": _json_float(np.abs(short).sum() * dt_h),
            "shortfall_mean_mw": _json_float(np.abs(short).mean()),
            "shortfall_max_mw": _json_float(np.abs(short).max()),
            "required_energy_abs_mwh": float(np.abs(self.delta_mw).sum() * dt_h),
            "time_saturated_h": float(sat.sum() * dt_h),
            "share_saturated": float(sat.mean()),
            "energy_up_mwh": float(e_up.sum()),
            "energy_dn_mwh": float(e_dn.sum()),
            "deployment_rate_up": float(e_up.sum() / tot_up) if tot_up > 0 else 0.0,
            "deployment_rate_dn": float(e_dn.sum() / tot_dn) if tot_dn > 0 else 0.0,
            "facilities_moved_mean": float(self.n_moved.mean()),
            "facilities_moved_max": int(self.n_moved.max()),
            "movement_mw": float(self.movement_mw.sum()),
            "fairness_jain": _json_float(jain_index(per_cap[cap > 0])),
            "fairness_jain_up": _json_float(jain_index(np.abs(rate_up)[cap_h_up > 0])),
            "fairness_jain_dn": _json_float(jain_index(rate_dn[cap_h_dn > 0])),
            "facilities_cannot_return": [str(n) for n in f.name[stuck_up | stuck_dn]],
            "facilities": facilities,
        }


_KEEP_LIMIT = 25_000_000  # facility-steps above which paths are not kept by default (~200 MB/array)
_CHUNK = 20_000_000  # facility-steps per kernel call when reporting progress


def _episodes(f, episode_id):
    """Flat frequency (N,), episode ids (N,) starting at 0, and a reshape target or None."""
    import pandas as pd

    index = None
    if isinstance(f, pd.Series):
        index = f.index
        values = f.to_numpy(dtype=float)
        if episode_id is None and isinstance(index, pd.DatetimeIndex):
            hours = index.floor("h").asi8
            episode_id = np.concatenate([[0], np.cumsum(np.diff(hours) != 0)])
    else:
        values = f
    arr = as_float_array("frequency_hz", values, positive=True)
    if arr.ndim not in (1, 2) or arr.size == 0:
        raise ValueError(f"frequency_hz: expected shape (T,) or (episodes, T), got {arr.shape}")
    if arr.ndim == 2:
        if episode_id is not None:
            raise ValueError("episode_id: only for one-dimensional frequency input")
        n_ep, n_t = arr.shape
        ep = np.repeat(np.arange(n_ep, dtype=np.int64), n_t)
        return arr.reshape(-1), ep, arr.shape, index
    if episode_id is None:
        ep = np.zeros(arr.size, dtype=np.int64)
    else:
        raw = np.asarray(episode_id)
        if raw.shape != arr.shape:
            raise ValueError(f"episode_id: expected shape {arr.shape}, got {raw.shape}")
        change = np.concatenate([[False], raw[1:] != raw[:-1]])
        ep = np.cumsum(change).astype(np.int64)
        if np.unique(raw).size != ep[-1] + 1:
            raise ValueError("episode_id: each episode must be one contiguous run of steps")
    return arr, ep, None, index


def simulate(frequency_hz, fleet: Fleet, method: str = "equitable", beta_mw_per_hz: float | None = None,
             f_lo_hz: float = 60.0, f_hi_hz: float = 60.0, step_s: float = STEP_S, *,
             d0_mw=None, episode_id=None, c_up_mw=None, c_dn_mw=None, keep_paths: bool | None = None,
             synthetic: bool = False, progress=None) -> DispatchResult:
    """Run the dispatch over a frequency trace, many independent episodes at once.

    Parameters
    ----------
    frequency_hz : array_like (T,) or (episodes, T), or pandas.Series
        Frequency [Hz] at each step. A 2-D array has one episode per row (an hour when
        ``T = 900``); a 1-D array is one episode unless ``episode_id`` is given; a Series with
        a DatetimeIndex (as from :func:`gridminer.data.traces.read_frequency_trace`) is split
        into clock hours (partial first/last hours allowed). The dispatch is reset to ``d0``
        at the start of each episode.
    fleet : Fleet
    method : {"equitable", "sparse"}
    beta_mw_per_hz : float, optional
        Gain [MW/Hz per step]; default :func:`default_beta_mw_per_hz`.
    f_lo_hz, f_hi_hz : float
        Deadband window [Hz].
    step_s : float
        Step [s].
    d0_mw : array_like, optional
        Dispatch at each episode start [MW] (default 0).
    episode_id : array_like (T,), optional
        Episode label of each step of a 1-D trace (contiguous runs).
    c_up_mw, c_dn_mw : array_like (episodes, m), optional
        Cleared capacities per episode (hour) [MW], overriding the fleet's (which are then
        only the names and ramp rates); e.g. the hourly day-ahead awards. ``d0`` must lie
        within every episode's capacities.
    keep_paths : bool, optional
        Keep ``x`` and ``d`` for every step and facility (memory ``16 * steps * m`` bytes).
        Default: keep when ``steps * m <= 25e6``. Metrics never need them.
    synthetic : bool
        Mark the result (and its metrics) as computed on a synthetic trace.
    progress : callable, optional
        ``progress(steps_done, steps_total)``, called after each chunk of about 2e7
        facility-steps (chunks split at episode boundaries).

    Returns
    -------
    DispatchResult

    Notes
    -----
    Replaying a recorded (or synthetic) trace is *open loop*: the frequency does not respond
    to the dispatch, so the integral action drives ``d`` to a capacity limit whenever the
    deviation keeps one sign for long, and the saturation and deployment figures are upper
    bounds of what a closed loop would show. The closed loop (frequency responding to the
    dispatch) is :mod:`gridminer.dynamics`, which calls :class:`DispatchController`.
    """
    if not isinstance(fleet, Fleet):
        raise ValueError(f"fleet: expected a Fleet, got {type(fleet).__name__}")
    check_choice("method", method, METHODS)
    f, ep, shape2, index = _episodes(frequency_hz, episode_id)
    beta = float(default_beta_mw_per_hz(fleet) if beta_mw_per_hz is None
                 else as_float_array("beta_mw_per_hz", beta_mw_per_hz, positive=True))
    f_lo, f_hi = _window(f_lo_hz, f_hi_hz)
    step = float(as_float_array("step_s", step_s, positive=True))
    delta = required_change_mw(f, beta, f_lo, f_hi)
    n = f.size
    n_ep = int(ep[-1]) + 1
    m = len(fleet)
    if keep_paths is None:
        keep_paths = n * m <= _KEEP_LIMIT
    d0 = _check_d0(d0_mw, fleet, check=False)  # checked against each episode's capacities below
    c_up_e = _episode_capacity("c_up_mw", c_up_mw, fleet.c_up_mw, n_ep, m)
    c_dn_e = _episode_capacity("c_dn_mw", c_dn_mw, fleet.c_dn_mw, n_ep, m)
    bad = (d0 > c_dn_e) | (d0 < -c_up_e)
    if bad.any():
        e, i = np.argwhere(bad)[0]
        raise ValueError(f"d0_mw: facility {str(fleet.name[i])!r} starts at {d0[i]} MW, outside its capacities "
                         f"[{-c_up_e[e, i]}, {c_dn_e[e, i]}] in episode {e}")
    r_lo, r_hi = fleet.ramp_bounds(step)
    _warn_one_way(fleet, c_up_e, c_dn_e)
    x_out = np.zeros((n, m) if keep_paths else (1, 1))
    d_out = np.zeros((n, m) if keep_paths else (1, 1))
    sum_x = np.zeros(n)
    n_moved = np.zeros(n, dtype=np.int64)
    e_up = np.zeros((n_ep, m))
    e_dn = np.zeros((n_ep, m))
    movement = np.zeros(m)
    moved_steps = np.zeros(m, dtype=np.int64)
    cap_steps = np.zeros(m, dtype=np.int64)
    shortfall = np.zeros(n)
    args = (c_up_e, c_dn_e, np.ascontiguousarray(r_lo), np.ascontiguousarray(r_hi))
    code = _METHOD_CODE[method]
    # chunk boundaries at episode starts
    starts = np.flatnonzero(np.concatenate([[True], ep[1:] != ep[:-1]]))
    per_chunk = max(1, _CHUNK // max(m, 1))
    bounds = [0]
    for s0 in starts[1:]:
        if s0 - bounds[-1] >= per_chunk:
            bounds.append(int(s0))
    bounds.append(n)
    if progress is None:
        bounds = [0, n]
    for a, b in itertools.pairwise(bounds):
        xs = x_out[a:b] if keep_paths else x_out
        ds = d_out[a:b] if keep_paths else d_out
        _run(code, delta[a:b], ep[a:b], d0, *args, bool(keep_paths), xs, ds,
             sum_x[a:b], n_moved[a:b], e_up, e_dn, movement, moved_steps, cap_steps, shortfall[a:b])
        if progress is not None:
            progress(b, n)
    dt_h = step / 3600.0

    def shaped(arr, extra=()):
        return arr.reshape(shape2 + extra) if shape2 is not None else arr

    return DispatchResult(
        fleet=fleet, method=method, beta_mw_per_hz=beta, f_lo_hz=f_lo, f_hi_hz=f_hi, step_s=step,
        frequency_hz=shaped(f), delta_mw=shaped(delta),
        sum_x_mw=shaped(sum_x), n_moved=shaped(n_moved),
        energy_up_mwh=e_up * dt_h, energy_dn_mwh=e_dn * dt_h,
        movement_mw=movement, moved_steps=moved_steps, at_capacity_steps=cap_steps,
        x_mw=shaped(x_out, (m,)) if keep_paths else None,
        d_mw=shaped(d_out, (m,)) if keep_paths else None,
        synthetic=synthetic, episode_steps=np.bincount(ep, minlength=n_ep), index=index,
        c_up_episode_mw=c_up_e, c_dn_episode_mw=c_dn_e, shortfall_mw=shaped(shortfall),
    )


def _episode_capacity(name, value, default, n_ep, m):
    """Capacities as a C-contiguous (1, m) or (episodes, m) array."""
    if value is None:
        return np.ascontiguousarray(default, dtype=float).reshape(1, m)
    arr = as_float_array(name, value, nonnegative=True)
    if arr.shape == (m,):
        return np.ascontiguousarray(arr).reshape(1, m)
    if arr.shape != (n_ep, m):
        raise ValueError(f"{name}: expected shape ({n_ep}, {m}) (episodes, facilities) or ({m},), got {arr.shape}")
    return np.ascontiguousarray(arr)


# ---------------------------------------------------------------------------------------
# synthetic frequency
# ---------------------------------------------------------------------------------------


def synthetic_frequency(n_steps: int, step_s: float = STEP_S, sigma_hz: float = 0.015,
                        tau_s: float = 120.0, seed: int = 0, f0_hz: float = 60.0) -> np.ndarray:
    """Seeded synthetic grid frequency: a stationary Ornstein-Uhlenbeck process.

    ``f[t+1] = f0 + a (f[t] - f0) + sigma sqrt(1 - a^2) eps[t]``, ``a = exp(-step/tau)``,
    ``eps ~ N(0, 1)``, ``f[0] ~ N(f0, sigma^2)``: the exact discretisation of
    ``df = -(f - f0)/tau dt + sigma sqrt(2/tau) dW``, whose stationary standard deviation is
    ``sigma`` and autocorrelation ``exp(-lag/tau)``.

    Defaults (ERCOT-like order of magnitude, *assumed*, not fitted: no measured 1-4 s
    frequency is in the shared data, see its PROVENANCE.md item 4): ``sigma = 0.015 Hz`` so
    that about 98 % of samples stay inside ERCOT's +/-0.036 Hz deadband, and ``tau = 120 s``,
    a correlation time of a couple of minutes (slow load/renewable imbalance corrected by AGC
    on the minutes scale).

    Parameters
    ----------
    n_steps : int
        Number of samples.
    step_s : float
        Sampling step [s].
    sigma_hz : float
        Stationary standard deviation [Hz].
    tau_s : float
        Correlation time [s].
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    f0_hz : float
        Mean (nominal) frequency [Hz].

    Returns
    -------
    numpy.ndarray, shape (n_steps,)
        Frequency [Hz]. Label any output made from it as SYNTHETIC.
    """
    from scipy.signal import lfilter

    n = int(n_steps)
    if n < 1 or n != n_steps:
        raise ValueError(f"n_steps: expected a positive integer, got {n_steps!r}")
    step = float(as_float_array("step_s", step_s, positive=True))
    sigma = float(as_float_array("sigma_hz", sigma_hz, nonnegative=True))
    tau = float(as_float_array("tau_s", tau_s, positive=True))
    f0 = float(as_float_array("f0_hz", f0_hz, positive=True))
    a = np.exp(-step / tau)
    rng = np.random.default_rng(seed)
    eps = rng.standard_normal(n)
    drive = sigma * np.sqrt(1.0 - a * a) * eps
    drive[0] = sigma * eps[0]  # stationary start
    dev = lfilter([1.0], [1.0, -a], drive)
    return f0 + dev


# ---------------------------------------------------------------------------------------
# run configuration (saved beside every CLI run)
# ---------------------------------------------------------------------------------------

class SyntheticFrequencyConfig(Config):
    """Parameters of :func:`synthetic_frequency` used for a run (outputs are SYNTHETIC)."""

    hours: float
    seed: int = 0
    sigma_hz: float = 0.015
    tau_s: float = 120.0
    f0_hz: float = 60.0
    start_utc: str = "2024-01-01T00:00:00Z"


class DispatchConfig(Config):
    """Resolved configuration of one dispatch run (``gridminer dispatch``)."""

    frequency_source: Literal["measured", "SYNTHETIC"]
    frequency_file: str | None = None
    gaps: Literal["error", "interpolate", "hold"] = "error"
    synthetic: SyntheticFrequencyConfig | None = None
    facilities_file: str
    n_facilities: int
    method: Literal["equitable", "sparse"] = "equitable"
    beta_mw_per_hz: float
    beta_rule: str
    nominal_hz: float = 60.0
    deadband_hz: float = 0.0
    f_lo_hz: float
    f_hi_hz: float
    step_s: float = STEP_S
    episode: str = "clock hour (UTC); dispatch reset to 0 at each start"
