"""The AGC of the dynamics backends: the dispatch engine, built from a scenario.

The allocation is :class:`gridminer.dispatch.DispatchController` itself (not a copy): its
``step(frequency_hz)`` applies the paper's control law ``Delta = beta (max(0, f - f_hi) +
min(0, f - f_lo))`` and the equitable/sparse allocation within each resource's capacity and
ramp bounds, and keeps the commanded dispatch ``d_mw`` (``d > 0`` = consume more).
"""

from __future__ import annotations

__all__ = ["build_fleet", "build_controller"]


def build_fleet(scenario):
    """:class:`gridminer.dispatch.Fleet` of the scenario's regulation resources."""
    from gridminer.dispatch import Fleet

    res = scenario.resources
    if not res:
        raise ValueError(f"scenario {scenario.name!r}: no regulation resources")
    return Fleet(
        name=[r.name for r in res],
        c_up_mw=[r.c_up_mw for r in res],
        c_dn_mw=[r.c_dn_mw for r in res],
        ramp_up_mw_per_s=[r.ramp_up_mw_per_s for r in res],
        ramp_dn_mw_per_s=[r.ramp_dn_mw_per_s for r in res],
    )


def build_controller(scenario):
    """:class:`gridminer.dispatch.DispatchController` configured by ``scenario.agc``."""
    from gridminer.dispatch import DispatchController

    a = scenario.agc
    return DispatchController(build_fleet(scenario), method=a.method, beta_mw_per_hz=a.beta_mw_per_hz,
                              f_lo_hz=a.f_lo_hz, f_hi_hz=a.f_hi_hz, step_s=a.step_s)
