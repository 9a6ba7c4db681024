"""Figures of the report's dispatch and frequency sections (from already computed results).

Same style and stamping as :mod:`gridminer.casestudy.figures`; no computation beyond plotting.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gridminer.casestudy.figures import COLORS, _figure, _stamp, _styled, _t

__all__ = ["dispatch_comparison", "freq_reg", "frequency_heatmap", "since_paper"]


@_styled
def dispatch_comparison(result: dict, *, synthetic: bool = False):
    """New figure: energy delivered per MW of capacity by each facility, equitable vs sparse."""
    fig, ax = _figure(7.0, 3.4)
    names = [f["name"] for f in result["fleet"]]
    x = np.arange(len(names))
    for k, (method, color) in enumerate((("equitable", COLORS["regup"]), ("sparse", COLORS["regdn"]))):
        per = result[method]["per_facility"]
        up = [abs(per[n]["deployment_rate_up"]) for n in names]
        dn = [per[n]["deployment_rate_dn"] for n in names]
        ax.bar(x + (k - 0.5) * 0.38, up, 0.36, color=color, label=f"{method}: Reg-Up |ε_up|")
        ax.bar(x + (k - 0.5) * 0.38, [-v for v in dn], 0.36, color=color, alpha=0.45, label=f"{method}: Reg-Down ε_dn (down)")
    ax.set_xticks(x)
    ax.set_xticklabels([n.replace("_", " ") for n in names], fontsize=7)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_ylabel("deployment rate (energy / capacity·hours)")
    eq, sp = result["equitable"], result["sparse"]
    ax.set_title(_t(f"Equitable vs sparse dispatch: shortfall {eq['shortfall_mean_mw']:.1f} vs {sp['shortfall_mean_mw']:.1f} MW, "
                    f"steps moved {eq['share_of_steps_moved']:.0%} vs {sp['share_of_steps_moved']:.0%}"))
    ax.legend(ncols=2, fontsize=6.5)
    tr = result["trace"]
    _stamp(fig, f"{'SYNTHETIC FREQUENCY. ' if tr['synthetic'] else ''}{tr['label']}, {tr['hours']:.0f} h of 4-s steps; fleet of "
                f"{len(names)} stated facilities (illustration); gridminer.dispatch.simulate, beta {eq['beta_mw_per_hz']:,.0f} MW/Hz.",
           synthetic)
    return fig


@_styled
def frequency_heatmap(sweep_paper: list, sweep_ercot: list):
    """New figure: where the miners' advantage holds over β × loss (paper set-up vs ERCOT-sized).

    Cell value: seconds the miners recover (±0.01 Hz) before ten-times-faster regulation;
    hatched/grey where the ranking miners < 10x < existing does not hold.
    """
    fig, axes = _figure(7.0, 3.4, 1, 2, sharey=True)
    for ax, rows, title in ((axes[0], sweep_paper, "paper set-up (1,000 MW existing, 120 s)"),
                            (axes[1], sweep_ercot, "ERCOT-sized (359/348 MW existing, 600 s)")):
        df = pd.DataFrame(rows)
        betas = sorted(df["beta_mw_per_hz"].unique())
        losses = sorted(df["loss_mw"].unique())
        z = np.full((len(betas), len(losses)), np.nan)
        hold = np.zeros_like(z, bool)
        for _, r in df.iterrows():
            i, j = betas.index(r["beta_mw_per_hz"]), losses.index(r["loss_mw"])
            g = r["miners_gain_s_001"]
            z[i, j] = np.nan if g is None else min(float(g), 120.0)
            hold[i, j] = bool(r["miners_advantage_001"])
            only = bool(r["miners_only_recover_001"])
            z[i, j] = 120.0 if only else z[i, j]
        show = np.where(hold, z, np.nan)
        ax.imshow(show, origin="lower", cmap="viridis", aspect="auto", vmin=0, vmax=120)
        for i in range(len(betas)):
            for j in range(len(losses)):
                lab = ("only miners" if z[i, j] >= 120.0 else f"{z[i, j]:.0f} s") if hold[i, j] else "no"
                ax.text(j, i, lab,
                        ha="center", va="center", fontsize=7, color="w" if hold[i, j] else "#b22222")
        ax.set_xticks(range(len(losses)))
        ax.set_xticklabels([f"{v:,.0f}" for v in losses])
        ax.set_yticks(range(len(betas)))
        ax.set_yticklabels([f"{v:,.0f}" for v in betas])
        ax.set_xlabel("generation loss [MW]")
        ax.set_title(title, fontsize=8)
        ax.grid(False)
    axes[0].set_ylabel("AGC gain β [MW/Hz per step]")
    fig.suptitle("Where 500 MW of miners recover (±0.01 Hz) before ten-times-faster regulation: seconds gained", fontsize=9)
    _stamp(fig, "SFR model (gridminer.dynamics), scenarios existing / fast_10x / miners of the paper's Section IV.B; cell = "
                "seconds the miners recover before 10x regulation ('only miners': 10x never recovers in the run; 'no': the "
                "miners are not at least 1 s earlier or do not recover).", False, top=0.93)
    return fig


@_styled
def freq_reg(series: dict, demo: dict, *, synthetic: bool = True):
    """Fig. freq_reg (paper Fig. 2): frequency and deployed regulation over time, with the ramp estimate."""
    fig, ax = _figure(7.0, 3.4)
    t = np.asarray(series["t_s"])
    ax.plot(t, series["frequency_hz"], color="#222222", lw=1.0, label="frequency")
    ax.set_ylabel("frequency [Hz]")
    ax.set_xlabel("time [s]")
    ax2 = ax.twinx()
    ax2.plot(t, series["deployed_mw"], color=COLORS["regup"], lw=1.2, label="regulation deployed")
    ax2.set_ylabel("regulation deployed [MW]", color=COLORS["regup"])
    ax2.grid(False)
    est = demo["estimate"]["ramp_up_mw_per_s"]
    ax.set_title(_t(f"SYNTHETIC closed-loop series: estimated Reg-Up ramp {est:.2f} MW/s (true "
                    f"{demo['true_ramp_up_mw_per_s']:.2f}; paper, ERCOT 2022: 1.50 up / 1.15 down)"
                    if est is not None else "SYNTHETIC closed-loop series: no ramp run found"))
    _stamp(fig, demo["note"] + ". Method: " + demo["estimate"]["method"] + ".", synthetic)
    return fig


@_styled
def since_paper(sp: dict, *, synthetic: bool = False):
    """New figure: mean Reg-Up / Reg-Down / ECRS prices per year and the 10 MW figure per year since 2019."""
    fig, (a1, a2) = _figure(7.0, 5.0, 2, 1)
    pr = sp["mean_price_usd_per_mw"]
    years = sorted({int(y) for v in pr.values() for y in v})
    x = np.arange(len(years))
    for k, (prod, color) in enumerate((("REGUP", COLORS["regup"]), ("REGDN", COLORS["regdn"]), ("ECRS", "#2e8b57"))):
        v = [pr.get(prod, {}).get(str(y), np.nan) for y in years]
        a1.bar(x + (k - 1) * 0.27, v, 0.26, color=color, label=prod)
    a1.set_yscale("log")
    a1.set_xticks(x)
    a1.set_xticklabels([str(y) for y in years])
    a1.axvline(years.index(2023) - 0.5 if 2023 in years else 0, color="k", lw=0.8, ls=":")
    a1.set_ylabel(_t("mean price [$/MW per hour]"))
    a1.set_title("ERCOT regulation prices by year (the paper's data ends in 2022)")
    a1.legend(ncols=3, fontsize=7)
    for key, ls, lab in (("fixed_150_mwh_per_btc", "-o", "150 MWh/BTC (paper)"),
                         ("machine", "-s", f"{sp['machine_model']['name']} {sp['machine_model']['efficiency_j_per_th']:g} J/TH + difficulty")):
        if key in sp:
            v = sp[key]["annual_profit_10mw_usd_by_year"]
            a2.plot([int(y) for y in v], np.asarray(list(v.values())) / 1e6, ls, ms=3, label=_t(lab))
    se = sp.get("site_engine")
    if se:
        v = se["annualised_participation_usd_by_year"]
        a2.plot([int(y) for y in v], [v[y] / 1e6 for y in v], "-^", ms=3, color="#2e8b57",
                label=_t("every product, site engine, out-of-sample: AS income net of displaced mining"))
    a2.axhline(6.0, color="k", lw=0.7, ls=":")
    yrs = sorted({int(y) for k in ("fixed_150_mwh_per_btc", "machine") if k in sp for y in sp[k]["annual_profit_10mw_usd_by_year"]})
    a2.set_xticks(yrs)
    a2.set_xticklabels([f"{y}\n(halving Apr 20)" if y == 2024 else str(y) for y in yrs])
    a2.set_ylabel(_t("10 MW facility [$M/yr]"))
    a2.set_xlabel("year (last year annualised)")
    a2.set_title("The paper's month-hour rule (in-sample) year by year since 2023")
    a2.legend(fontsize=7)
    _stamp(fig, f"{'SYNTHETIC DATA. ' if synthetic else ''}Span {sp['span'][0]} to {sp['span'][1]}; {sp['electricity']}; "
                f"deployment {sp['deployment']}; historical BTC."
                + (" Every-product line: the site engine (Reg-Up/Down, RRS, ECRS from 2023-06-10, Non-Spin), flat deployment "
                   "rates, no fees." if se else " ECRS participation not evaluated (price shown only)."), synthetic)
    return fig
