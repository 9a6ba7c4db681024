"""Figures of the frequency-dynamics runs (matplotlib, Agg-safe)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_frequency", "plot_sweep"]

_STYLE = {"existing": ("tab:red", "(a) existing regulation, 1.5 MW/s"),
          "fast_10x": ("tab:orange", "(b) ten times faster, 15 MW/s"),
          "miners": ("tab:blue", "(c) + 500 MW mining facilities, 50 MW/s")}


def plot_frequency(results: dict, path: str | Path | None = None, *, title: str | None = None):
    """Paper-style figure (Fig. frequency_simulation): f(t) of every scenario, with the
    +/-0.036 Hz and +/-0.01 Hz bands, and below it the regulation deployed per resource.

    Parameters
    ----------
    results : dict of str -> SimulationResult
    path : str or pathlib.Path, optional
        Where to save (PNG/PDF/SVG by suffix, written atomically); the figure is returned either way.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True,
                                  gridspec_kw={"height_ratios": [2, 1]})
    f0 = 60.0
    for name, r in results.items():
        color, label = _STYLE.get(name, (None, name))
        f0 = r.scenario.grid.frequency_hz
        m = r.metrics
        rec = m["recovery_s_001"]
        label = f"{label} (±0.01 Hz: {'not in run' if rec is None else f'{rec:.0f} s'})"
        ax.plot(r.t_s, r.frequency_hz, color=color, lw=1.4, label=label)
        for i, n in enumerate(r.resource_names):
            ax2.plot(r.t_s, r.resource_mw[:, i], color=color, lw=1.2,
                     ls="-" if i == len(r.resource_names) - 1 else "--", label=f"{name}: {n}")
    for band, ls in ((0.036, ":"), (0.01, "-.")):
        for s in (-1, 1):
            ax.axhline(f0 + s * band, color="grey", lw=0.7, ls=ls)
    ax.set_ylabel("frequency [Hz]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    first = next(iter(results.values()))
    ev = first.scenario.event
    ax.set_title(title or f"Loss of {ev.loss_mw:,.0f} MW at t = {ev.time_s:g} s "
                          f"({first.backend.upper()} model, β = {first.scenario.agc.beta_mw_per_hz:,.0f} MW/Hz)",
                 fontsize=9)
    ax2.set_ylabel("regulation deployed [MW]")
    ax2.set_xlabel("time [s]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=6, loc="center right", ncol=2)
    fig.tight_layout()
    if path is not None:
        from gridminer.data.outputs import save_figure

        save_figure(fig, path, dpi=150)
    return fig


def plot_sweep(table, path: str | Path | None = None, band: str = "001"):
    """Heat map of ``miners_gain_s_<band>`` over beta x loss from :func:`.sweep.ranking_table`:
    seconds by which the miners beat ten-times-faster regulation; hatched cells: ranking
    (c) < (b) < (a) does not hold."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    piv = table.pivot(index="beta_mw_per_hz", columns="loss_mw", values=f"miners_gain_s_{band}")
    ok = table.pivot(index="beta_mw_per_hz", columns="loss_mw", values=f"ranking_{band}")
    vals = piv.to_numpy(dtype=float)
    shown = np.where(np.isinf(vals), np.nan, vals)
    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    im = ax.imshow(shown, origin="lower", aspect="auto", cmap="RdBu")
    lim = np.nanmax(np.abs(shown)) if np.isfinite(shown).any() else 1.0
    im.set_clim(-lim, lim)
    for i in range(vals.shape[0]):
        for j in range(vals.shape[1]):
            v = vals[i, j]
            txt = "only (c)" if np.isinf(v) else ("(c) never" if np.isnan(v) else f"{v:.0f}")
            ax.text(j, i, txt + ("" if ok.iat[i, j] else "\n✗"), ha="center", va="center", fontsize=6)
    ax.set_xticks(range(piv.shape[1]), [f"{c:g}" for c in piv.columns], fontsize=7)
    ax.set_yticks(range(piv.shape[0]), [f"{c:g}" for c in piv.index], fontsize=7)
    ax.set_xlabel("loss of generation [MW]")
    ax.set_ylabel("AGC gain β [MW/Hz per 4-s step]")
    band_txt = "±0.036 Hz" if band == "0036" else "±0.01 Hz"
    ax.set_title(f"Recovery to {band_txt}: (b) minus (c) [s]; ✗ = ranking (c)<(b)<(a) fails", fontsize=9)
    fig.colorbar(im, ax=ax, label="seconds gained by the miners")
    fig.tight_layout()
    if path is not None:
        from gridminer.data.outputs import save_figure

        save_figure(fig, path, dpi=150)
    return fig
