"""Figures and the self-contained HTML page of a site backtest (figures inline as base64 PNG)."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np
import pandas as pd

from gridminer.data.timestamps import MARKET_TZ
from gridminer.site.engine import STRATEGY_LABELS

__all__ = ["figure_annual", "figure_cumulative", "write_report"]


def _axes():
    """A new figure and axes of the page's size (Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(8, 4.2))


def _finish(fig, ax, results, *, bottom: float):
    """Legend, room for the footer, and the footer stating the site, span and assumptions."""
    ax.legend(fontsize=7)
    fig.subplots_adjust(bottom=bottom)
    _footer(fig, results)
    return fig


def _footer(fig, results) -> None:
    text = (f"{results['site']}; operating days {results['span']['used'][0]} .. {results['span']['used'][1]} (Central time). "
            + " | ".join(results["assumptions"][:2]))
    fig.text(0.01, 0.005, text, fontsize=5.5, wrap=True, va="bottom")


def figure_annual(per_year: pd.DataFrame, results: dict):
    """Bar chart: participation P&L per year and strategy [$] (relative to mining with curtailment)."""
    fig, ax = _axes()
    piv = per_year.pivot(index="year", columns="strategy", values="participation_usd")
    cols = [c for c in piv.columns if c not in ("never", "mine_only", "mine_with_curtailment")]
    x = np.arange(len(piv.index))
    width = 0.8 / max(len(cols), 1)
    for i, c in enumerate(cols):
        ax.bar(x + i * width, piv[c].to_numpy() / 1e3, width, label=STRATEGY_LABELS.get(c, c))
    ax.set_xticks(x + 0.4 - width / 2, [str(y) for y in piv.index])
    ax.set_ylabel("participation P&L [k$]")
    ax.set_title("Ancillary-service participation per year (over mining with curtailment)")
    return _finish(fig, ax, results, bottom=0.2)


def figure_cumulative(bt, results: dict):
    """Cumulative participation P&L of each offering strategy over the period [$]."""
    fig, ax = _axes()
    t = bt.prepared.hourly.index.tz_convert(MARKET_TZ)
    for s in bt.strategies:
        if s in ("never", "mine_only", "mine_with_curtailment"):
            continue
        ax.plot(t, np.cumsum(bt.participation[s].sum(axis=(1, 2))) / 1e3, label=STRATEGY_LABELS.get(s, s), lw=1)
    ax.set_ylabel("cumulative participation P&L [k$]")
    ax.set_xlabel("Central time")
    return _finish(fig, ax, results, bottom=0.22)


def _b64(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return base64.b64encode(buf.getvalue()).decode()


def _table(df: pd.DataFrame) -> str:
    return df.to_html(index=False, float_format=lambda v: f"{v:,.0f}", border=0, classes="t")


def write_report(out: Path, cfg, bt, results: dict) -> list[str]:
    """Write ``figures/*.png`` and ``report.html``; returns the paths written."""
    import matplotlib.pyplot as plt

    from gridminer.data import outputs

    per_year = pd.DataFrame(results["per_year"])
    figs = {"annual_participation": figure_annual(per_year, results), "cumulative_participation": figure_cumulative(bt, results)}
    written, imgs = [], {}
    for name, fig in figs.items():
        written.append(str(outputs.save_figure(fig, out / "figures" / f"{name}.png", dpi=130)))
        imgs[name] = _b64(fig)
        plt.close(fig)
    totals = per_year.pivot(index="strategy", columns="year", values="total_usd")
    totals["all years"] = totals.sum(axis=1)
    totals = totals.reset_index()
    prod_cols = [f"{p}_usd" for p in results["products"]]
    by_prod = per_year.groupby("strategy", sort=False)[prod_cols].sum().reset_index()
    top = pd.DataFrame(results["top_days"])[["strategy", "total_usd", "top_1pct_days", "top_1pct_share", "best_day",
                                             "best_day_share"]]
    e = html.escape
    body = [f"<h1>{e(results['site'])}: site backtest</h1>",
            (f"<p>Operating days {results['span']['used'][0]} .. {results['span']['used'][1]} (Central time), "
             f"{results['span']['hours']} hours.</p>"),
            "<h2>Notes</h2><ul>" + "".join(f"<li>{e(n)}</li>" for n in results["notes"]) + "</ul>",
            "<h2>Net P&amp;L per year [$]</h2>", _table(totals),
            "<h2>Participation P&amp;L per product [$]</h2>", _table(by_prod),
            "<h2>Top days' share of participation profit</h2>",
            top.to_html(index=False, border=0, classes="t", float_format=lambda v: f"{v:,.2f}"),
            *[f'<figure><img alt="{k}" src="data:image/png;base64,{v}"/></figure>' for k, v in imgs.items()],
            "<h2>Assumptions</h2><ul>" + "".join(f"<li>{e(a)}</li>" for a in results["assumptions"]) + "</ul>",
            "<h2>Data span</h2><ul>" + "".join(f"<li>{e(k)}: {v['first']} .. {v['last']} (UTC)</li>"
                                              for k, v in results["span"]["series"].items()) + "</ul>"]
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>gridminer site backtest</title><style>"
            "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
            "table.t{border-collapse:collapse;font-size:0.85em}table.t td,table.t th{padding:2px 8px;text-align:right;"
            "border-bottom:1px solid #ddd}img{max-width:100%}</style></head><body>" + "\n".join(body) + "</body></html>")
    written.append(str(outputs.write_text(out / "report.html", page)))
    return written
