"""Benchmark of the frequency-dynamics SFR backend.

    python benchmarks/bench_dynamics.py [--quick]

Rows (median of repeats, after a warm-up run that compiles the numba kernels):

* ``sfr 120 s, numba`` -- one default scenario (miners: two resources, 3 governor classes,
  dt = 10 ms, 12,000 RK4 steps, 30 AGC steps through gridminer.dispatch);
* ``sfr 120 s, python`` -- the *same* kernel run as plain Python (``_integrate.py_func``):
  the baseline, measured in the same run;
* ``sweep 7 x 7 x 3`` -- the default beta x loss sweep (147 runs).

The ratio column is baseline time / row time (higher is faster).
"""

from __future__ import annotations

import argparse
import statistics
import time


def _timeit(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, smaller sweep")
    ap.add_argument("--network", action="store_true",
                    help="also time the ANDES network backend (needs the 'dynamics' extra and the data)")
    args = ap.parse_args(argv)

    from gridminer.dynamics import sfr
    from gridminer.dynamics.scenario import default_scenarios
    from gridminer.dynamics.sweep import sweep

    scs = default_scenarios()
    sc = scs["miners"]
    sfr.simulate_sfr(sc)  # compile
    rep = 5 if args.quick else 20
    t_numba = _timeit(lambda: sfr.simulate_sfr(sc), rep)

    compiled = sfr._integrate
    try:
        # plain-Python baseline: the same kernel and derivative, uncompiled
        orig_deriv = sfr._deriv
        sfr._integrate = compiled.py_func
        sfr._integrate.__globals__["_deriv"] = orig_deriv.py_func
        t_py = _timeit(lambda: sfr.simulate_sfr(sc), 1 if args.quick else 2)
    finally:
        sfr._integrate.__globals__["_deriv"] = orig_deriv
        sfr._integrate = compiled

    betas = [500, 2000, 5000] if args.quick else [250, 500, 1000, 1500, 2000, 3000, 5000]
    losses = [300, 477.3, 1000] if args.quick else [200, 300, 477.3, 600, 800, 1000, 1350.5]
    t_sweep = _timeit(lambda: sweep(scs, betas, losses), 1 if args.quick else 3)
    n_runs = len(betas) * len(losses) * 3

    rows = [
        ("sfr 120 s, python (baseline)", t_py, 1.0),
        ("sfr 120 s, numba", t_numba, t_py / t_numba),
        (f"sweep {len(betas)} x {len(losses)} x 3 = {n_runs} runs", t_sweep, t_py * n_runs / t_sweep),
    ]
    print(f"{'case':42s} {'time [ms]':>12s} {'ratio vs python':>16s}")
    for name, t, ratio in rows:
        print(f"{name:42s} {t * 1e3:12.2f} {ratio:16.1f}")
    print(f"goal: SFR 120-s scenario < 50 ms -> {'met' if t_numba < 0.05 else 'NOT met'} "
          f"({t_numba * 1e3:.2f} ms; {t_numba / 120 * 1e3:.3f} ms per simulated second)")
    _scenario_table(scs)
    if args.network:
        _network(scs, args.quick)


def _scenario_table(scs):
    """The three default scenarios on the SFR backend: the figures docs/performance.md quotes."""
    from gridminer.dynamics.sfr import simulate_sfr

    fmt = lambda v: "never" if v is None else f"{v:.2f}"  # noqa: E731
    print(f"\n{'SFR scenario (120 s)':24s} {'loss MW':>8s} {'nadir Hz':>9s} {'t_nadir s':>9s} "
          f"{'RoCoF Hz/s':>10s} {'rec 0.036 s':>11s} {'rec 0.01 s':>10s} {'final Hz':>9s}")
    for name, sc in scs.items():
        m = simulate_sfr(sc).metrics
        print(f"{name:24s} {m['loss_mw']:8.1f} {m['nadir_hz']:9.4f} {m['nadir_time_s']:9.2f} "
              f"{m['rocof_hz_per_s']:10.4f} {fmt(m['recovery_s_0036']):>11s} {fmt(m['recovery_s_001']):>10s} "
              f"{m['final_hz']:9.4f}")


def _network(scs, quick):
    """ANDES 120-s closed-loop runs vs the matching SFR (same case and simplifications)."""
    import os
    from pathlib import Path

    from gridminer.data.grid import read_network_case
    from gridminer.dynamics.network import andes_available, matching_sfr_scenario, simulate_network
    from gridminer.dynamics.sfr import simulate_sfr

    if not andes_available():
        print("network: ANDES not installed, skipped")
        return
    root = Path(os.environ.get("GRIDMINER_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
    d = root / "grid" / "ACTIVSg2000"
    print(f"\n{'network (ANDES), 120 s closed loop':36s} {'wall s':>8s} {'s/sim s':>8s} {'nadir':>9s} "
          f"{'SFR nadir':>9s} {'Δ mHz':>7s} {'rec 0.036':>9s} {'SFR':>6s} {'rec 0.01':>9s} {'SFR':>6s}")
    fmt = lambda v: "never" if v is None else f"{v:.1f}"  # noqa: E731
    for name in (("miners",) if quick else ("existing", "fast_10x", "miners")):
        sc = scs[name].model_copy(deep=True)
        sc.network.raw, sc.network.dyr = str(d / "ACTIVSg2000.RAW"), str(d / "ACTIVSg2000_dynamics.dyr")
        net = simulate_network(sc)
        sfr = simulate_sfr(matching_sfr_scenario(sc, *read_network_case(sc.network.raw, sc.network.dyr)))
        a, b = net.metrics, sfr.metrics
        wall = net.extra["wall_s"]
        print(f"{name:36s} {wall:8.1f} {wall / sc.simulation.duration_s:8.3f} {a['nadir_hz']:9.4f} "
              f"{b['nadir_hz']:9.4f} {1e3 * (a['nadir_hz'] - b['nadir_hz']):7.2f} {fmt(a['recovery_s_0036']):>9s} "
              f"{fmt(b['recovery_s_0036']):>6s} {fmt(a['recovery_s_001']):>9s} {fmt(b['recovery_s_001']):>6s}")
    print("goal: network <= 0.3 s per simulated second; nadir difference <= 10 mHz")


if __name__ == "__main__":
    main()
