"""Figures of the studies (matplotlib, Agg-safe; every figure states its assumptions)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_contingency_advantage", "plot_contingency_coverage", "plot_montecarlo", "plot_site_ensemble"]


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _t(text: str) -> str:
    """Text for matplotlib: a literal dollar sign, not mathtext."""
    return str(text).replace("$", r"\$")


def _save(fig, path):
    if path is not None:
        from gridminer.data.outputs import save_figure

        save_figure(fig, Path(path), dpi=130, bbox_inches="tight")
    return fig


def plot_contingency_coverage(results, path=None, *, beta: float = 2000.0, limit_s: float = 120.0):
    """Which trips the miners cover: recovery time to +/-0.036 Hz against the loss, one series
    per fleet size, at AGC gain ``beta``; trips that do not recover within ``limit_s`` sit on
    the "did not recover" line at the top."""
    plt = _plt()
    r = results[(results["backend"] == "sfr") & (results["beta_mw_per_hz"] == beta)]
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    top = limit_s * 1.12
    colors = plt.get_cmap("viridis")
    fleets = sorted(r["fleet_mw"].unique())
    for k, fleet in enumerate(fleets):
        g = r[r["fleet_mw"] == fleet]
        rec = g["recovery_s_0036"].where(g["recovery_s_0036"] <= limit_s)
        unit = (g["kind"] == "unit").to_numpy()
        c = colors(k / max(1, len(fleets) - 1)) if fleet > 0 else "tab:red"
        lab = "existing regulation only" if fleet == 0 else f"+ {fleet:g} MW miners"
        n = int(rec[unit].notna().sum())
        ax.scatter(g["loss_mw"], rec, s=14, color=c, label=f"{lab}: {n}/{int(unit.sum())} unit trips recover",
                   alpha=0.8)
        ax.scatter(g.loc[rec.isna(), "loss_mw"], np.full(int(rec.isna().sum()), top), s=10, color=c, marker="x",
                   alpha=0.6)
    ax.axhline(limit_s, color="0.4", lw=0.8, ls="--")
    ax.text(ax.get_xlim()[1], top, "did not recover in 120 s (x) ", ha="right", va="bottom", fontsize=8, color="0.3")
    design = r[r["kind"] == "design"].drop_duplicates("contingency")
    for k, d in enumerate(design.itertuples(index=False)):
        ax.annotate(f"{d.contingency} ({d.loss_mw:,.0f} MW)", (d.loss_mw, top), xytext=(0, -14 - 11 * k),
                    textcoords="offset points", ha="right", fontsize=7, color="0.3")
    ax.set_xlabel("generation lost in the trip [MW]")
    ax.set_ylabel("recovery to ±0.036 Hz after the trip [s]")
    ax.set_ylim(0, top * 1.08)
    ax.set_title(f"Generator trips, SFR model, AGC β = {beta:g} MW/Hz per step", fontsize=10)
    ax.legend(fontsize=8, loc="center right")
    fig.text(0.01, -0.02, "Existing regulation 1,000 MW at 1.5 MW/s; miners switch off in 10 s; D = 1 %/% and "
             "0.036 Hz governor deadband assumed; tripped unit removed from H and governors.", fontsize=7)
    return _save(fig, path)


def plot_contingency_advantage(coverage, path=None, *, trips: int | None = None):
    """Where the advantage ends: trips recovered to +/-0.036 Hz within 120 s against the AGC
    gain (left) and the largest loss recovered (right), one line per fleet size."""
    plt = _plt()
    cov = coverage[coverage["backend"] == "sfr"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    for fleet, g in cov.groupby("fleet_mw"):
        lab = "existing only" if fleet == 0 else f"+ {fleet:g} MW miners"
        a1.plot(g["beta_mw_per_hz"], g["recovered_0036"], marker="o", label=lab)
        a2.plot(g["beta_mw_per_hz"], g["largest_recovered_mw"], marker="o", label=lab)
    for a in (a1, a2):
        a.set_xscale("log")
        ticks = sorted(cov["beta_mw_per_hz"].unique())
        a.set_xticks(ticks, [f"{t:g}" for t in ticks])
        a.minorticks_off()
    a1.set_xlabel("AGC gain β [MW/Hz per 4-s step]")
    a2.set_xlabel("AGC gain β [MW/Hz per 4-s step]")
    n = trips if trips is not None else (int(cov["trips"].max()) if len(cov) else 0)
    a1.set_ylabel(f"trips recovered to ±0.036 Hz within 120 s (of {n})")
    a2.set_ylabel("largest loss recovered [MW]")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.grid(alpha=0.3)
    fig.suptitle("Where the miners' advantage ends (SFR screen of every unit trip)", fontsize=10)
    return _save(fig, path)


def plot_montecarlo(results, path=None):
    """Distribution over seeded synthetic traces of deployment rates, shortfall and wear, per
    fleet and method (box plots)."""
    plt = _plt()
    cols = [("deployment_rate_up", "ε_up (Reg-Up deployment rate)"),
            ("deployment_rate_dn", "ε_dn (Reg-Down deployment rate)"),
            ("shortfall_mwh_per_h", "shortfall [MWh per h]"),
            ("wear_mw_per_mw_h", "wear: movement per MW per h [MW/MW/h]")]
    groups = list(results.groupby(["fleet", "method"], sort=True))
    fig, axes = plt.subplots(1, len(cols), figsize=(4 * len(cols), 4.2))
    labels = [f"{f}\n{m}" for (f, m), _ in groups]
    for ax, (c, title) in zip(axes, cols):
        ax.boxplot([g[c].to_numpy() for _, g in groups], showfliers=False)
        ax.set_xticks(range(1, len(groups) + 1), labels, fontsize=7)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    n = results["trace"].nunique() if "trace" in results else len(results)
    fig.suptitle(f"Monte Carlo dispatch over {n} SYNTHETIC frequency traces (Ornstein-Uhlenbeck, open loop)",
                 fontsize=10)
    return _save(fig, path)


def plot_site_ensemble(rows, path=None, *, title: str = "", notes=()):
    """Distribution over scenarios of a site's P&L [k$]: total (mining + participation + block)
    and participation alone, with the mean and the 5 / 95 % quantiles marked; ``notes`` (span,
    scenario method, assumptions) are printed under the axes."""
    import textwrap

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, (c, lab) in zip(axes, (("total_usd", "total P&L"), ("participation_usd", "participation P&L (over mining)"))):
        v = rows[c].to_numpy(float) / 1e3
        v = v[np.isfinite(v)]
        ax.hist(v, bins=min(40, max(5, v.size // 5)), color="#4c72b0", alpha=0.85)
        for q, ls in ((np.quantile(v, 0.05), ":"), (v.mean(), "-"), (np.quantile(v, 0.95), ":")):
            ax.axvline(q, color="k", lw=0.9, ls=ls)
        ax.xaxis.set_major_locator(plt.MaxNLocator(5))
        ax.set_xlabel(_t(f"{lab} [k$]"))
        ax.set_ylabel("scenarios")
        ax.set_title(_t(f"{lab}: mean {v.mean():,.0f} k$, 5-95 % {np.quantile(v, 0.05):,.0f} to "
                        f"{np.quantile(v, 0.95):,.0f} k$"), fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(_t(title or f"Site backtest over {len(rows)} seeded scenarios"), fontsize=10)
    text = _t("\n".join(textwrap.fill(n, 170) for n in notes))
    if text:
        fig.text(0.01, -0.02, text, fontsize=6, va="top", ha="left")
    return _save(fig, path)
