"""Benchmark of the real-time dispatch engine (issue 4).

Measures facility-steps per second of :func:`gridminer.dispatch.replay` (batch of hourly
episodes, T = 900 steps of 4 s) for m in {10, 100, 1000, 10000} facilities and both rules,
against baselines measured in the same run:

* the per-step HiGHS LP (:func:`gridminer.reference.dispatch_step_lp`) on a subsample of
  steps with realistic bounds (taken from the engine's own trajectory);
* for the sparse rule, a kernel that does a stable full argsort every step (the paper's
  Prop. 3 taken literally) against gridminer's, which keeps the order between steps and
  re-inserts only the facilities whose headroom changed;
* the step-by-step :class:`~gridminer.dispatch.DispatchController` (Python call per step, the
  closed-loop hook).

Run ``python benchmarks/bench_dispatch.py`` (full: a whole year of hourly episodes for
m <= 1000, including the "one year for 1,000 facilities < 2 min" goal, about 3 min) or
``--quick`` (a few seconds per case).

Times are CPU seconds of this process (``time.process_time``; the code is single-threaded),
so that other jobs on a shared machine inflate them less than wall time; best of
``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from numba import njit

from gridminer import dispatch as dsp
from gridminer.dispatch import _kernels
from gridminer.reference import dispatch_step_lp

HOURS_PER_YEAR = 8760
T = dsp.STEPS_PER_HOUR


def make_fleet(m: int, seed: int = 0) -> dsp.Fleet:
    """Heterogeneous fleet: capacities 1-50 MW, ramps 0.05-2 MW/s, 10 % one-direction only."""
    rng = np.random.default_rng(seed)
    c_up = rng.uniform(1, 50, m) * (rng.uniform(size=m) > 0.05)
    c_dn = rng.uniform(1, 50, m) * (rng.uniform(size=m) > 0.05)
    return dsp.Fleet([f"f{i}" for i in range(m)], c_up, c_dn, rng.uniform(0.05, 2, m), rng.uniform(0.05, 2, m))


# -- baseline: sparse with a full stable argsort per step (Prop. 3 literally) ---------------


@njit(cache=True)
def _sparse_sort_1d(delta, x_lo, x_hi, x):
    m = x.shape[0]
    if delta == 0.0:
        x[:] = 0.0
        return
    sign = 1.0 if delta > 0 else -1.0
    bound = x_hi if delta > 0 else x_lo
    a = sign * bound
    need = sign * delta
    if need >= a.sum():
        x[:] = bound
        return
    order = np.argsort(-a, kind="mergesort")  # stable: ties lower index first
    x[:] = 0.0
    acc = 0.0
    for j in range(m):
        i = order[j]
        if acc + a[i] >= need:
            x[i] = sign * (need - acc)
            return
        x[i] = bound[i]
        acc += a[i]


@njit(cache=True)
def _work(m):
    """State and bound arrays of the two benchmark loops: d (zeros), x, x_lo, x_hi."""
    return np.zeros(m), np.empty(m), np.empty(m), np.empty(m)


@njit(cache=True)
def _run_sort(delta, c_up, c_dn, r_lo, r_hi):
    n_ep, n_t = delta.shape
    m = c_up.shape[0]
    d, x, x_lo, x_hi = _work(m)
    total = 0.0
    for e in range(n_ep):
        d[:] = 0.0
        for t in range(n_t):
            for i in range(m):
                x_lo[i] = min(0.0, max(r_lo[i], -c_up[i] - d[i]))
                x_hi[i] = max(0.0, min(r_hi[i], c_dn[i] - d[i]))
            _sparse_sort_1d(delta[e, t], x_lo, x_hi, x)
            for i in range(m):
                d[i] = min(max(d[i] + x[i], -c_up[i]), c_dn[i])
                total += x[i]
    return total


REPEAT = 1


@njit  # no cache=True: numba's cache does not notice changes in the gridminer kernels it calls
def _run_kept(delta, c_up, c_dn, r_lo, r_hi):
    """Same loop as :func:`_run_sort` with gridminer's sparse kernel (kept order)."""
    n_ep, n_t = delta.shape
    m = c_up.shape[0]
    d, x, x_lo, x_hi = _work(m)
    perm, key, iwork = _kernels._sparse_state(m)
    total = 0.0
    for e in range(n_ep):
        d[:] = 0.0
        for t in range(n_t):
            _kernels._bounds_1d(d, c_up, c_dn, r_lo, r_hi, x_lo, x_hi)
            _kernels._sparse_1d(delta[e, t], x_lo, x_hi, x, perm, key, iwork)
            for i in range(m):
                d[i] = min(max(d[i] + x[i], -c_up[i]), c_dn[i])
                total += x[i]
    return total


def timed(fn, repeat=None):
    best = np.inf
    out = None
    for _ in range(repeat or REPEAT):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def lp_per_step_s(fleet, freq_row, method, beta, n_sample, rng):
    """Median wall time of one HiGHS LP step, on bounds from the engine's own trajectory."""
    r = dsp.replay(freq_row, fleet, method, beta, keep_paths=True)
    r_lo, r_hi = fleet.ramp_bounds()
    steps = rng.choice(np.arange(1, freq_row.size), size=min(n_sample, freq_row.size - 1), replace=False)
    times, worst = [], 0.0
    for t in steps:
        x_lo, x_hi = dsp.step_bounds(r.d_mw[t - 1], fleet.c_up_mw, fleet.c_dn_mw, r_lo, r_hi)
        t0 = time.process_time()
        _, err = dispatch_step_lp(r.delta_mw[t], x_lo, x_hi)
        times.append(time.process_time() - t0)
        worst = max(worst, abs(abs(r.delta_mw[t] - r.x_mw[t].sum()) - err))
    return float(np.median(times)), worst


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small runs (seconds), same table")
    ap.add_argument("--sizes", type=int, nargs="*", default=[10, 100, 1000, 10000])
    ap.add_argument("--repeat", type=int, default=None, help="best of N (default 3 quick, 1 full)")
    args = ap.parse_args(argv)
    global REPEAT
    REPEAT = args.repeat or (3 if args.quick else 1)
    budget = 3e7 if args.quick else 8e9  # facility-steps per case (a year at m=1000 is 7.9e9)
    n_lp = 5 if args.quick else 30
    rng = np.random.default_rng(0)
    print(f"# bench_dispatch  python {platform.python_version()}  numpy {np.__version__}  "
          f"machine {platform.machine()}  {'quick' if args.quick else 'full'}")
    hours_needed = max(1, int(min(HOURS_PER_YEAR, budget // (min(args.sizes) * T))))
    freq = dsp.synthetic_frequency(hours_needed * T, seed=1).reshape(hours_needed, T)

    # warm-up compile (cached on disk afterwards)
    small = make_fleet(3)
    for meth in dsp.METHODS:
        dsp.replay(freq[:1, :10], small, meth)
    _run_sort(dsp.required_change_mw(freq[:1, :10], 1.0), *(np.ascontiguousarray(a) for a in (
        small.c_up_mw, small.c_dn_mw, *small.ramp_bounds())))

    rows = []
    print()
    print("| m | method | episodes (h) | facility-steps | CPU [s] | M facility-steps/s | ns / facility-step "
          "| us / step | HiGHS LP ms / step | speed-up vs LP | year projected [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for m in args.sizes:
        fleet = make_fleet(m)
        beta = dsp.default_beta_mw_per_hz(fleet)
        case_budget = budget if m <= 1000 else budget / 4
        n_ep = int(max(1, min(HOURS_PER_YEAR, hours_needed, case_budget // (m * T))))
        f = freq[:n_ep]
        for meth in dsp.METHODS:
            wall, _ = timed(lambda f=f, fleet=fleet, meth=meth, beta=beta: dsp.replay(f, fleet, meth, beta, keep_paths=False))
            fs = n_ep * T * m
            per_step_us = wall / (n_ep * T) * 1e6
            lp_s, worst = lp_per_step_s(fleet, freq[0], meth, beta, n_lp if m <= 1000 else max(3, n_lp // 5), rng)
            rows.append((m, meth, wall, fs, per_step_us, lp_s))
            print(f"| {m} | {meth} | {n_ep} | {fs:.3g} | {wall:.2f} | {fs / wall / 1e6:.1f} | {wall / fs * 1e9:.2f} "
                  f"| {per_step_us:.3g} | {lp_s * 1e3:.3g} | {lp_s / (per_step_us * 1e-6):,.0f}x "
                  f"| {per_step_us * 1e-6 * HOURS_PER_YEAR * T:.3g} |")
            assert worst < 1e-6 * max(1.0, beta), f"engine and LP disagree on |delta - sum x| by {worst}"

    print()
    print("Sparse allocation alone (bounds + rule + d update, no metrics): kept order (gridminer)")
    print("vs a stable full argsort every step, same loop, same run")
    print()
    print("| m | kept order us / step | argsort us / step | argsort / kept |")
    print("|---|---|---|---|")
    for m in args.sizes:
        fleet = make_fleet(m)
        beta = dsp.default_beta_mw_per_hz(fleet)
        n_ep = int(max(1, min(hours_needed, (budget / 20) // (m * T))))
        f = freq[:n_ep]
        delta = dsp.required_change_mw(f, beta)
        arrs = [np.ascontiguousarray(a) for a in (fleet.c_up_mw, fleet.c_dn_mw, *fleet.ramp_bounds())]
        _run_kept(delta[:1, :5], *arrs)
        w_sel, tot_kept = timed(lambda delta=delta, arrs=arrs: _run_kept(delta, *arrs))
        w_sort, tot_sort = timed(lambda delta=delta, arrs=arrs: _run_sort(delta, *arrs))
        assert abs(tot_kept - tot_sort) <= 1e-9 * max(1.0, abs(tot_sort)), "kept order and argsort disagree"
        steps = n_ep * T
        print(f"| {m} | {w_sel / steps * 1e6:.3g} | {w_sort / steps * 1e6:.3g} | {w_sort / w_sel:.2f}x |")

    print()
    print("Closed-loop hook: DispatchController.step (one Python call per 4-s step)")
    print()
    print("| m | method | us / step | batch us / step | overhead |")
    print("|---|---|---|---|---|")
    for m, meth, _wall, _fs, per_step_us, _lp in rows:
        fleet = make_fleet(m)
        c = dsp.DispatchController(fleet, meth)
        c.step(60.01)  # warm-up: loads the compiled kernel's Python entry point
        c.reset()
        n = 2000 if m <= 1000 else 300
        fr = freq[0]
        wall, _ = timed(lambda c=c, fr=fr, n=n: [c.step(v) for v in fr[:n]])
        print(f"| {m} | {meth} | {wall / n * 1e6:.3g} | {per_step_us:.3g} | {wall / n * 1e6 / per_step_us:.1f}x |")

    # linear scaling summary
    print()
    for meth in dsp.METHODS:
        ns = {m: wall / fs * 1e9 for m, mm, wall, fs, _, _ in rows if mm == meth}
        if len(ns) > 1:
            big = [v for m, v in ns.items() if m >= 100] or list(ns.values())
            print(f"{meth}: ns per facility-step across m: " + ", ".join(f"m={m}: {v:.2f}" for m, v in ns.items())
                  + f"  (max/min over m >= 100: {max(big) / min(big):.2f}; at small m the fixed cost per step dominates)")


if __name__ == "__main__":
    main()
