"""Figures of the case study (matplotlib, Agg backend), one function per paper figure.

Every function takes already computed numbers (no data access, no computation beyond
plotting), returns a :class:`matplotlib.figure.Figure`, and stamps the figure with its
assumptions (``note``) and, for the demo market, a "SYNTHETIC DATA" watermark.
:func:`save` writes PNG and SVG. Colours are the same in every figure:
Reg-Up :data:`COLORS` ``["regup"]``, Reg-Down ``["regdn"]``, neither ``["neither"]``.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.dates as mdates
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from gridminer._deprecation import renamed_kwargs
from gridminer.data.outputs import save_figure

__all__ = [
    "COLORS",
    "STYLE",
    "capacity_deployed",
    "choices_btc_scenarios",
    "cumulative_profit",
    "max_reward",
    "missing_figure",
    "profit_margin_example",
    "profit_per_btc",
    "reg_prices",
    "save",
    "sensitivity_bars",
    "storm_sweep",
    "strategy_comparison",
]

COLORS = {"regup": "#1f5fa8", "regdn": "#e07b24", "neither": "#d9d9d9", "nodata": "#ffffff", "loss": "#b22222", "btc": "#444444"}
STYLE = {
    "font.size": 8.5,
    "axes.titlesize": 9.5,
    "axes.labelsize": 8.5,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "svg.fonttype": "none",
    "svg.hashsalt": "gridminer",
}
_PALETTE = ["#1f5fa8", "#e07b24", "#2e8b57", "#8e44ad", "#b22222", "#7f7f7f"]


def _strategy_colors() -> dict[str, str]:
    from gridminer.casestudy.strategies import STRATEGIES

    return {s: _PALETTE[i % len(_PALETTE)] for i, s in enumerate(STRATEGIES)}


#: One colour per strategy in every figure, from the order of
#: :data:`gridminer.casestudy.strategies.STRATEGIES` (the same mapping for bars and lines).
STRATEGY_COLORS = _strategy_colors()
#: Point size of the assumption note under each figure (readable at the page's width).
NOTE_FONTSIZE = 8.0


def _styled(fn):
    """Run a figure function inside the publication style (so every text object gets it)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with plt.rc_context(STYLE):
            return fn(*args, **kwargs)

    return wrapper


def _t(text: str) -> str:
    """Escape "$" so dollar amounts are not read as mathtext."""
    return str(text).replace("$", r"\$")


def _naive_local(index: pd.DatetimeIndex) -> pd.DatetimeIndex:
    return index.tz_localize(None) if getattr(index, "tz", None) is not None else index


def _stamp(fig, note: str, synthetic: bool, top: float = 1.0) -> None:
    """Lay the figure out above its assumption note, and add the SYNTHETIC watermark."""
    width_chars = int(fig.get_figwidth() * 72 / (NOTE_FONTSIZE * 0.6))
    lines = textwrap.wrap(note, width_chars) if note else []
    bottom = (len(lines) * NOTE_FONTSIZE * 1.25 + 6) / (72.0 * fig.get_figheight()) if lines else 0.0
    fig.tight_layout(rect=(0, bottom, 1, top))
    if lines:
        fig.text(0.01, 0.005, _t("\n".join(lines)), fontsize=NOTE_FONTSIZE, color="#444444", va="bottom", ha="left")
    if synthetic:
        fig.text(0.5, 0.5, "SYNTHETIC DATA", fontsize=34, color="#cc0000", alpha=0.18, ha="center", va="center",
                 rotation=20, weight="bold", zorder=100)
        fig.text(0.99, 0.995, "SYNTHETIC DATA", fontsize=8, color="#cc0000", ha="right", va="top", weight="bold")


def _figure(width=7.0, height=3.6, nrows=1, ncols=1, **kw):
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(nrows, ncols, figsize=(width, height), **kw)
    return fig, ax


def save(fig, outdir: str | Path, name: str) -> dict[str, str]:
    """Write ``name.png`` and ``name.svg`` into ``outdir`` and close the figure.

    Returns
    -------
    dict
        ``{"png": path, "svg": path}`` (strings).
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = {}
    with plt.rc_context(STYLE):
        for ext in ("png", "svg"):
            p = outdir / f"{name}.{ext}"
            save_figure(fig, p, metadata={"Date": None} if ext == "svg" else None)
            paths[ext] = str(p)
    plt.close(fig)
    return paths


@_styled
def missing_figure(title: str, message: str, *, note: str = "", synthetic: bool = False):
    """A placeholder figure that states which series/span is missing."""
    fig, ax = _figure(7.0, 2.2)
    ax.axis("off")
    ax.set_title(_t(title))
    ax.text(0.5, 0.5, _t("\n".join(textwrap.wrap(message, 90))), ha="center", va="center", fontsize=9, color="#b22222",
            transform=ax.transAxes)
    _stamp(fig, note, synthetic)
    return fig


@_styled
def capacity_deployed(by_hour: pd.DataFrame, *, measured: bool, note: str = "", synthetic: bool = False):
    """Fig. capacity_deployed: hourly average procured capacity and deployed power (Reg-Up negative).

    Parameters
    ----------
    by_hour : DataFrame
        Index local hour 0..23; columns ``procured_regup_mw``, ``deployed_regup_mw``,
        ``procured_regdn_mw``, ``deployed_regdn_mw`` (measured) or ``rate_up``, ``rate_dn``
        (the assumed deployment rates, when nothing is measured).
    measured : bool
        Which of the two layouts ``by_hour`` has.
    """
    fig, ax = _figure(7.0, 3.4)
    h = by_hour.index.to_numpy()
    if measured:
        ax.bar(h, -by_hour["procured_regup_mw"], color=COLORS["regup"], alpha=0.35, label="Reg-Up procured")
        ax.bar(h, -by_hour["deployed_regup_mw"], color=COLORS["regup"], label="Reg-Up deployed")
        ax.bar(h, by_hour["procured_regdn_mw"], color=COLORS["regdn"], alpha=0.35, label="Reg-Down procured")
        ax.bar(h, by_hour["deployed_regdn_mw"], color=COLORS["regdn"], label="Reg-Down deployed")
        ax.set_ylabel("MW (Reg-Up negative)")
        ax.set_title("Hourly average procured capacity and deployed regulation")
    else:
        ax.bar(h, -100 * by_hour["rate_up"].abs(), color=COLORS["regup"], label="Reg-Up deployment rate (assumed)")
        ax.bar(h, 100 * by_hour["rate_dn"], color=COLORS["regdn"], label="Reg-Down deployment rate (assumed)")
        ax.set_ylabel("% of capacity (Reg-Up negative)")
        ax.set_title("Deployment rate by hour of day: ASSUMED (no procured/deployed data in the store)")
    ax.axhline(0, color="k", lw=0.6)
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.35 * (hi - lo))  # room for the legend
    ax.set_xlabel("Hour of day h (Central time, hour beginning)")
    ax.set_xticks(range(0, 24, 2))
    ax.legend(ncols=2, loc="best")
    _stamp(fig, note, synthetic)
    return fig


@_styled
def reg_prices(prices: pd.DataFrame, exceedance: pd.DataFrame, *, note: str = "", synthetic: bool = False):
    """Fig. reg_prices: timeline of Reg-Up/Down prices (top), P(price > x) (bottom).

    Parameters
    ----------
    prices : DataFrame
        Index local time; columns ``regup_usd_per_mw``, ``regdn_usd_per_mw``.
    exceedance : DataFrame
        Index thresholds [$/MW]; columns ``REGUP``, ``REGDN`` (shares in [0, 1]).
    """
    fig, (a1, a2) = _figure(7.0, 5.6, 2, 1, gridspec_kw={"height_ratios": [1.2, 1]})
    day = _naive_local(prices.index).floor("D")
    daily = prices.groupby(day)[["regup_usd_per_mw", "regdn_usd_per_mw"]].agg(["max", "mean"])
    for col, key, label in (("regup_usd_per_mw", "regup", "Reg-Up"), ("regdn_usd_per_mw", "regdn", "Reg-Down")):
        a1.plot(daily.index, daily[(col, "max")].clip(lower=0.01), lw=0.5, color=COLORS[key], alpha=0.55,
                label=f"{label}, daily maximum")
        a1.plot(daily.index, daily[(col, "mean")].clip(lower=0.01), lw=0.8, color=COLORS[key], label=f"{label}, daily mean")
    a1.set_yscale("log")
    a1.set_ylabel(_t("Price for capacity [$/MW]"))
    a1.set_title("Historical DAM clearing prices for Reg-Up / Reg-Down (hourly prices, daily max and mean)")
    a1.legend(loc="upper left", ncols=2)
    x = exceedance.index.to_numpy(float)
    a2.plot(x, 100 * exceedance["REGUP"], "-o", ms=3, color=COLORS["regup"], label="Reg-Up")
    a2.plot(x, 100 * exceedance["REGDN"], "-s", ms=3, color=COLORS["regdn"], label="Reg-Down")
    if 100.0 in exceedance.index:
        v = 100 * exceedance.loc[100.0, "REGUP"]
        a2.annotate(_t(f"Reg-Up > $100/MW: {v:.2f} % of hours"), (100, v), xytext=(150, v * 3 + 1), fontsize=7.5,
                    arrowprops={"arrowstyle": "->", "lw": 0.6})
    a2.set_xscale("log")
    a2.set_yscale("log")
    a2.set_xlabel(_t("Threshold x [$/MW]"))
    a2.set_ylabel("P(price > x) [% of hours]")
    a2.legend()
    _stamp(fig, note, synthetic)
    return fig


@_styled
def profit_margin_example(example: pd.DataFrame, *, note: str = "", synthetic: bool = False):
    """Fig. profit_margin_example: Reg-Up price vs expected loss of mining profit, hour by hour.

    Parameters
    ----------
    example : DataFrame
        Index local time; columns ``regup_usd_per_mw`` and ``expected_loss_usd_per_mw``
        (the non-price term of Eq. w_up with the sign flipped).
    """
    fig, ax = _figure(7.0, 3.2)
    t = _naive_local(example.index)
    p = example["regup_usd_per_mw"].to_numpy()
    loss = example["expected_loss_usd_per_mw"].to_numpy()
    ax.step(t, p, where="post", color=COLORS["regup"], lw=1.1, label="Reg-Up price for capacity")
    ax.step(t, loss, where="post", color=COLORS["loss"], lw=1.1, ls="--", label="Expected loss of mining profit")
    ax.fill_between(t, loss, p, where=p > loss, step="post", color=COLORS["regup"], alpha=0.2, label="Profitable to offer Reg-Up")
    ax.set_ylabel(_t("$/MW per hour"))
    if len(example):
        days = pd.DatetimeIndex(example.index).normalize().unique()
        ax.set_title(f"Potential profit from Reg-Up even at low prices: {days[0]:%b} {days[0].day} – {days[-1]:%b} "
                     f"{days[-1].day}, {days[-1].year} ({len(days)} days)")
    else:
        ax.set_title("Potential profit from Reg-Up even at low prices")
    ax.set_xlabel("Central time")
    ax.xaxis.set_major_formatter(mdates.DateFormatter("%b %d"))
    ax.legend(loc="upper left")
    _stamp(fig, note, synthetic)
    return fig


@_styled
def max_reward(groups: dict[str, np.ndarray], *, note: str = "", synthetic: bool = False):
    """Fig. max_reward: distribution of the positive potential profit R*/C per hour, log-scale x.

    Parameters
    ----------
    groups : dict
        Label -> array of potential profit per MW for every hour of the group [$/MW]
        (zeros included; only positive values are histogrammed, the share is in the label).
    """
    fig, ax = _figure(7.0, 3.4)
    pos = [np.asarray(v)[np.asarray(v) > 0] for v in groups.values()]
    allpos = np.concatenate(pos) if pos and sum(p.size for p in pos) else np.array([1.0])
    bins = np.logspace(np.log10(max(allpos.min(), 1e-2)), np.log10(allpos.max() * 1.01), 60)
    for i, (label, v) in enumerate(groups.items()):
        v = np.asarray(v)
        p = v[v > 0]
        if p.size == 0:
            continue
        ax.hist(p, bins=bins, histtype="stepfilled", alpha=0.45, color=_PALETTE[i % len(_PALETTE)],
                label=_t(f"{label}: {p.size / v.size:.1%} of hours > 0, mean ${p.mean():,.0f}/MW, median ${np.median(p):,.1f}/MW"))
    ax.set_xscale("log")
    ax.set_xlabel(_t("Potential profit R*/C [$/MW per hour] (log scale)"))
    ax.set_ylabel("Hours")
    ax.set_title("Potential profit under the proposed strategy (Eq. max_reward)")
    ax.legend(loc="upper right")
    _stamp(fig, note, synthetic)
    return fig


@_styled
def choices_btc_scenarios(grids: dict[str, pd.DataFrame], btc_monthly: pd.Series | None = None, *, note: str = "",
                          synthetic: bool = False):
    """Fig. choices_BTC_scenarios: month × hour grid of the optimal choice per BTC scenario.

    Parameters
    ----------
    grids : dict
        Scenario label -> DataFrame (index months ``Period[M]``, columns hours 0..23) of
        choice codes 0 neither, 1 Reg-Up, 2 Reg-Down, −1 no data.
    btc_monthly : Series, optional
        Mean BTC price per month [$/BTC] (index ``Period[M]``), drawn above the grids.
    """
    n = len(grids) + (btc_monthly is not None)
    fig, axes = _figure(7.0, 1.9 * n + 0.6, n, 1, sharex=True)
    axes = np.atleast_1d(axes)
    cmap = ListedColormap([COLORS["nodata"], COLORS["neither"], COLORS["regup"], COLORS["regdn"]])
    k = 0
    months = None
    if btc_monthly is not None:
        ax = axes[0]
        ax.plot(np.arange(len(btc_monthly)), btc_monthly.to_numpy() / 1000, color=COLORS["btc"], lw=1.2)
        ax.set_ylabel(_t("BTC [k$]"))
        ax.set_title("Average Bitcoin price per month")
        k = 1
    for label, grid in grids.items():
        ax = axes[k]
        months = grid.index
        z = grid.to_numpy().T + 1  # -1..2 -> 0..3
        ax.imshow(z, aspect="auto", origin="lower", cmap=cmap, vmin=0, vmax=3, interpolation="nearest",
                  extent=(-0.5, len(months) - 0.5, -0.5, 23.5))
        shares = {c: float((grid.to_numpy() == c).mean()) for c in (0, 1, 2)}
        ax.set_title(_t(f"{label}: Reg-Up {shares[1]:.0%}, Reg-Down {shares[2]:.0%}, neither {shares[0]:.0%} of month-hours"))
        ax.set_ylabel("Hour of day")
        ax.set_yticks([0, 6, 12, 18, 23])
        ax.grid(False)
        k += 1
    if months is not None:
        ticks = [i for i, m in enumerate(months) if m.month in (1, 7)]
        axes[-1].set_xticks(ticks)
        axes[-1].set_xticklabels([str(months[i]) for i in ticks], rotation=0)
    handles = [Patch(color=COLORS["regup"], label="Reg-Up"), Patch(color=COLORS["regdn"], label="Reg-Down"),
               Patch(color=COLORS["neither"], label="Neither")]
    fig.legend(handles=handles, loc="upper right", ncols=3, bbox_to_anchor=(0.99, 1.0))
    _stamp(fig, note, synthetic, top=0.97)
    return fig


@_styled
@renamed_kwargs(btc_usd="btc_price_usd")
def profit_per_btc(btc_price_usd: np.ndarray, curves: dict[str, np.ndarray], *, title: str, note: str = "",
                   synthetic: bool = False):
    """Figs. profit_per_BTC_and_energy / _and_electricity_price: average profit vs BTC price.

    Parameters
    ----------
    btc_price_usd : array
        BTC prices [$/BTC] (``btc_usd``: deprecated name).
    curves : dict
        Scenario label -> average profit per MW per hour at each BTC price [$/MW-h].
    """
    fig, ax = _figure(7.0, 3.4)
    for i, (label, y) in enumerate(curves.items()):
        ax.plot(np.asarray(btc_price_usd) / 1000, y, "-o", ms=2.5, color=_PALETTE[i % len(_PALETTE)], label=_t(label))
    ax.set_xlabel(_t("Bitcoin price [k$/BTC]"))
    ax.set_ylabel(_t("Average profit [$/MW per hour]"))
    ax.set_title(_t(title))
    sec = ax.secondary_yaxis("right", functions=(lambda v: v * 8760 * 10 / 1e6, lambda v: v * 1e6 / 8760 / 10))
    sec.set_ylabel(_t("$M/yr for 10 MW"))
    ax.legend()
    _stamp(fig, note, synthetic)
    return fig


@_styled
def strategy_comparison(per_year: pd.DataFrame, labels: dict[str, str], *, note: str = "", synthetic: bool = False):
    """New figure: annual profit per MW of each strategy (relative to never participating).

    Parameters
    ----------
    per_year : DataFrame
        Index years, columns strategies [$/MW-yr].
    labels : dict
        Strategy -> display label.
    """
    fig, ax = _figure(7.0, 3.6)
    years = per_year.index.to_numpy()
    cols = list(per_year.columns)
    width = 0.8 / max(len(cols), 1)
    for i, s in enumerate(cols):
        ax.bar(np.arange(len(years)) + (i - (len(cols) - 1) / 2) * width, per_year[s].to_numpy() / 1000, width,
               color=STRATEGY_COLORS.get(s, _PALETTE[i % len(_PALETTE)]), label=labels.get(s, s))
    ax.set_xticks(np.arange(len(years)))
    ax.set_xticklabels([str(y) for y in years])
    ax.set_yscale("symlog", linthresh=10)
    ax.set_ylabel(_t("Profit vs. no participation [k$/MW-yr] (symlog)"))
    ax.set_title("Backtest of participation strategies on realised prices")
    ax.axhline(0, color="k", lw=0.6)
    ax.legend(ncols=2, fontsize=7)
    _stamp(fig, note, synthetic)
    return fig


@_styled
def cumulative_profit(cum: pd.DataFrame, labels: dict[str, str], *, note: str = "", synthetic: bool = False):
    """New figure: cumulative profit per MW of each strategy [$/MW]."""
    fig, ax = _figure(7.0, 3.4)
    day = _naive_local(cum.index).floor("D")
    cum = cum.groupby(day).last()  # end-of-day values: the curve is drawn daily
    for i, s in enumerate(cum.columns):
        ax.plot(cum.index, cum[s].to_numpy() / 1000, lw=1.1, color=STRATEGY_COLORS.get(s, _PALETTE[i % len(_PALETTE)]),
                label=labels.get(s, s))
    ax.set_ylabel(_t("Cumulative profit [k$/MW]"))
    ax.set_title("Cumulative profit relative to no participation")
    ax.legend(fontsize=7)
    _stamp(fig, note, synthetic)
    return fig


@_styled
@renamed_kwargs(btc_usd="btc_price_usd")
def storm_sweep(btc_price_usd, with_storm, without_storm, by_year: dict, *, note: str = "", synthetic: bool = False):
    """New figure: average profit vs BTC price with and without Winter Storm Uri, and year by year.

    Parameters
    ----------
    btc_price_usd : array
        BTC prices [$/BTC].
    with_storm, without_storm : array
        Average profit of the in-sample month-hour rule [$/MW per hour] per BTC price.
    by_year : dict
        Year -> the same curve for that year alone.
    """
    fig, ax = _figure(7.0, 3.6)
    x = np.asarray(btc_price_usd) / 1000
    ax.plot(x, with_storm, "-o", ms=2.5, color="#222222", lw=1.6, label="whole span")
    ax.plot(x, without_storm, "--o", ms=2.5, color="#b22222", lw=1.6, label="without Uri (2021-02-14..19)")
    for i, (y, v) in enumerate(by_year.items()):
        ax.plot(x, v, "-", lw=0.9, alpha=0.8, color=_PALETTE[(i + 2) % len(_PALETTE)], label=f"{y} alone")
    ax.set_yscale("symlog", linthresh=1)
    ax.set_xlabel(_t("Bitcoin price [k$/BTC]"))
    ax.set_ylabel(_t("Average profit [$/MW per hour] (symlog)"))
    ax.set_title("How much of the sweep is Winter Storm Uri: with, without, and year by year")
    ax.legend(ncols=2, fontsize=7)
    _stamp(fig, note, synthetic)
    return fig


@_styled
def sensitivity_bars(labels, with_storm, without_storm, *, base_label: str | None = None, note: str = "",
                     synthetic: bool = False):
    """New figure: the 10 MW annual profit under each assumption, with and without the storm [$M/yr].

    Parameters
    ----------
    labels : list of str
        One per reading.
    with_storm, without_storm : array
        Annual profit of a 10 MW facility [$/yr].
    base_label : str, optional
        The paper's reading (highlighted).
    """
    n = len(labels)
    fig, ax = _figure(7.0, 0.28 * n + 1.6)
    y = np.arange(n)[::-1]
    ax.barh(y + 0.2, np.asarray(with_storm) / 1e6, 0.4, color=COLORS["regup"], label="whole span")
    ax.barh(y - 0.2, np.asarray(without_storm) / 1e6, 0.4, color=COLORS["regdn"], label="without Uri")
    ax.set_yticks(y)
    ax.set_yticklabels([_t(("▶ " if lab == base_label else "") + lab) for lab in labels], fontsize=7)
    ax.axvline(6.0, color="k", lw=0.7, ls=":")
    ax.text(6.0, y.max() + 0.6, _t(" paper: $6M"), fontsize=7, va="bottom")
    ax.set_xlabel(_t("Annual profit of a 10 MW facility [$M/yr]"))
    ax.set_title("Sensitivity of the 10 MW figure to the assumptions")
    ax.legend(loc="lower right", fontsize=7)
    _stamp(fig, note, synthetic)
    return fig
