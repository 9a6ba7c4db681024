"""Sections of ``report.html`` beyond the paper's figures: findings as sentences, the storm
disclosure, sensitivity and uncertainty (HTML fragments from ``results.json`` content only).

Each function takes the results dict and returns an HTML string ("" when its inputs are
absent). Numbers are formatted here; nothing is computed beyond presentation.
"""

from __future__ import annotations

import html

__all__ = ["FIGURE_NUMBERS", "dispatch_section", "figure_title", "finding_sentences", "frequency_section", "sensitivity_section",
           "since_section", "storm_section"]

#: The paper's figure numbers, in the order of its figure environments (arXiv 2303.09081):
#: Fig. 1 ercot_AS, 2 freq_reg, 3 capacity_deployed, 4 reg_prices, 5 profit_margin_example,
#: 6 max_reward, 7 choices_BTC_scenarios, 8 profit_per_BTC_and_energy,
#: 9 profit_per_BTC_and_electricity_price, 10 frequency_simulation.
FIGURE_NUMBERS = {"ercot_AS": 1, "freq_reg": 2, "capacity_deployed": 3, "reg_prices": 4, "profit_margin_example": 5,
                  "max_reward": 6, "choices_BTC_scenarios": 7, "profit_per_BTC_and_energy": 8,
                  "profit_per_BTC_and_electricity_price": 9, "frequency_simulation": 10}
_NEW = {"strategy_comparison": "A", "cumulative_profit": "B", "storm_sweep": "C", "sensitivity": "D",
        "dispatch": "E", "frequency_heatmap": "F", "since_paper": "G"}


def figure_title(name: str) -> str:
    """``"Fig. 3"`` for a paper figure, ``"New figure A"`` for one the paper does not have."""
    if name in FIGURE_NUMBERS:
        return f"Fig. {FIGURE_NUMBERS[name]}"
    return f"New figure {_NEW.get(name, name)}"


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _usd(v, nd=0, unit="") -> str:
    if v is None:
        return "n/a"
    if abs(v) >= 1e6:
        return f"${v / 1e6:,.2f}M{unit}"
    return f"${v:,.{nd}f}{unit}"


def _pct(v, nd=0) -> str:
    return "n/a" if v is None else f"{100 * v:.{nd}f} %"


def _table(head: list[str], rows: list[list[str]], text_cols: tuple[int, ...] = (0,)) -> str:
    """An HTML table from header cells and rows of cells (both already HTML); every column not in
    ``text_cols`` is right-aligned as a number."""
    th = "".join(f"<th>{h}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" if j in text_cols else f'<td class="num">{c}</td>'
                                    for j, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _by_year(label: str, values: dict, years: list, fmt) -> list[str]:
    """One table row: a label, then ``fmt(values[y])`` for each year ("–" where a year is absent)."""
    return [label] + [fmt(values[y]) if y in values else "–" for y in years]


def finding_sentences(r: dict) -> list[tuple[str, str, str]]:
    """``(paper claim, verdict word, sentence with the numbers)`` per finding of ``results["findings"]``."""
    f = r.get("findings") or {}
    out = []
    x = f.get("fewer_profitable_hours_higher_mean_after_split")
    if x:
        (k0, s0), (k1, s1) = list(x["share_positive"].items())[:2]
        m = x["mean_positive_usd_per_mw"]
        out.append((x["paper"], "reproduced" if x["holds"] else "not reproduced",
                    (f"R* &gt; 0 in {_pct(s0)} of the hours {_e(k0)} and {_pct(s1)} {_e(k1)}; the mean of the profitable "
                     f"hours rises from {_usd(m[k0], 2)}/MW to {_usd(m[k1], 2)}/MW.")))
    x = f.get("mean_potential_profit_after_split_usd_per_mw")
    if x:
        got = x["mean_positive_usd_per_mw"]
        near = x.get("nearest_after_split")
        nd = (x.get("definitions") or {}).get(near, {})
        out.append((x["paper"], "reproduced" if x["holds"] else "not reproduced",
                    "The mean of the profitable hours is " + " and ".join(f"{_usd(v, 0)}/MW ({_e(k)})" for k, v in got.items()
                                                                           if v is not None)
                    + (f"; the nearest reading, {_e(near)}, gives {_usd(nd.get('mean_positive_usd_per_mw'), 2)}/MW "
                       f"({_pct(nd.get('deviation_from_paper'), 0)} from $165)" if near else "")
                    + (f". {_e(x['deployment_note'])}." if x.get("deployment_note") else ".")))
    x = f.get("more_neither_as_btc_rises")
    if x:
        out.append((x["paper"], "reproduced" if x["holds"] else "not reproduced",
                    "Share of month-hours with neither product: "
                    + ", ".join(f"{_pct(v)} ({_e(k)})" for k, v in x["share_neither"].items()) + "."))
    x = f.get("regup_vs_regdn_separated_by_hour")
    if x:
        rd = x.get("readings") or {}
        parts = [f"{_e(v['deployment'])}, {_e(v['electricity'])}: best separator <b>{_e(v['best_key'])}</b> (excess over "
                 f"the permutation null: hour {v['excess_over_null']['hour']:+.3f}, month {v['excess_over_null']['month']:+.3f}, "
                 f"year-month {v['excess_over_null']['year_month']:+.3f})" for v in rd.values()]
        word = "depends on the assumption" if x["holds"] is None else ("reproduced" if x["holds"] else "not reproduced")
        out.append((x["paper"], word, (("; ".join(parts) + ".") if parts else _e(x.get("verdict", "")))))
    x = f.get("regup_at_highest_btc_only_under_stress")
    if x and "events" in x:
        ev, hs = x["events"], x.get("hub_spikes") or {}
        out.append((x["paper"], "reproduced" if x["holds"] else "not reproduced",
                    f"At {_e(x['scenario'])} Reg-Up is chosen in {x['regup_cells']} month-hour cells ({_pct(x['share_regup'], 1)}). "
                    f"{_pct(ev['share_regup_cells'])} of them lie in the {len(ev['months'])} months with a documented ERCOT EEA "
                    f"or conservation event ({_pct(ev['share_of_months'])} of all months: {_e(', '.join(ev['months']))})"
                    + (f"; {_pct(hs['share_regup_cells'])} lie in the {len(hs['months'])} months whose DAM hub price reached "
                       f"$1,000/MWh ({_pct(hs['share_of_months'])} of all months)" if hs else "") + "."))
    x = f.get("annual_profit_10mw_usd")
    if x:
        out.append((x["paper"], x.get("verdict") or ("reproduced" if x["holds"] else "not reproduced"),
                    f"A 10 MW facility makes {_usd(x['value'])}/yr ({_pct(x.get('deviation_from_paper'), 1)} from $6M); without "
                    f"Winter Storm Uri {_usd(x.get('value_without_storm'))}/yr; by year "
                    + ", ".join(f"{y}: {_usd(v)}" for y, v in (x.get("value_by_year") or {}).items())
                    + f". Per 10 MW of average <em>cleared</em> capacity it would be {_usd(x.get('value_cleared_capacity_10mw'))}"
                    f"/yr, but that is the profit of a {x.get('facility_mw_for_10mw_cleared') or 0:.0f} MW facility "
                    f"(only {_pct(x.get('share_hours_cleared'))} of hours are cleared)."))
    return out


def _row(label, d, money) -> list[str]:
    def ci(c):
        return "n/a" if not c else money(c[0]) + " – " + money(c[1])

    years = " · ".join(f"{y}: {money(v)}" for y, v in (d.get("by_year") or {}).items())
    return [_e(label), money(d["mean"]), ci(d.get("ci95")), money(d["mean_without_storm"]),
            ci(d.get("ci95_without_storm")), _pct(d["storm_share_of_total"]), _pct(d["top_1pct_hours_share"]),
            _pct(d["top_1pct_days_share"]), f"<small>{years}</small>"]


def storm_section(r: dict, labels: dict | None = None) -> str:
    """Every headline with and without Winter Storm Uri, year by year, top-1 % shares, bootstrap CIs."""
    s = r.get("storm")
    if not s:
        return ""
    labels = labels or {}
    pp, ten = s["potential_profit_usd_per_mw_h"], s["annual_profit_10mw_usd"]
    rows = [_row("Potential profit R* [$/MW per hour]", pp, lambda v: _usd(v, 2)),
            _row("10 MW facility, month-hour rule (in-sample) [$/yr]", ten, _usd)]
    rows += [_row(f"{labels.get(k, k)} [$/MW-yr]", d, _usd) for k, d in s["strategies_usd_per_mw_yr"].items()]
    sw = s["sweeps"]
    b = sw["btc_usd"]
    i20 = min(range(len(b)), key=lambda i: abs(b[i] - 20000))
    i100 = min(range(len(b)), key=lambda i: abs(b[i] - 100000))
    boot = pp["bootstrap"]
    return (
        "<h2 id=\"storm\">How much rests on Winter Storm Uri</h2>"
        f"<p>Storm window: Central-time operating days {_e(s['window'][0])} to 2021-02-19 ({pp['storm_hours']} hours; source: "
        f"{_e(s['source'])}).</p>"
        f"<p>The six storm days carry <b>{_pct(ten['storm_share_of_total'])}</b> of the 10 MW facility's profit and "
        f"{_pct(pp['storm_share_of_total'])} of the potential profit R*. Without them a 10 MW facility makes "
        f"<b>{_usd(ten['mean_without_storm'])}/yr</b> instead of {_usd(ten['mean'])}/yr (the rule re-decided without the "
        f"storm: {_usd(sw.get('annual_profit_10mw_usd_without_storm'))}/yr). The top 1 % of hours earn "
        f"{_pct(ten['top_1pct_hours_share'])} and the top 1 % of days {_pct(ten['top_1pct_days_share'])} of it. "
        f"At $20k/BTC the sweep's average is {_usd(sw['avg_profit_usd_per_mw_h'][i20], 2)}/MW per hour with the storm and "
        f"{_usd(sw['avg_profit_usd_per_mw_h_without_storm'][i20], 2)} without; at $100k/BTC "
        f"{_usd(sw['avg_profit_usd_per_mw_h'][i100], 2)} and {_usd(sw['avg_profit_usd_per_mw_h_without_storm'][i100], 2)}.</p>"
        + _table(["headline", "mean", "95 % CI", "without Uri", "95 % CI without", "Uri share of total",
                  "top 1 % hours", "top 1 % days", "by year"], rows, text_cols=(0, 8)) +
        f"<p class=\"note\">Same hourly decisions, storm hours left out of the mean (except the re-decided sweep). Confidence "
        f"intervals: {_e(boot['method'])}, {boot['replicates']} replicates, seed {boot['seed']} (config "
        "<code>bootstrap_seed</code>). A share of the total above 100 % means the rest of the span lost money.</p>")


def sensitivity_section(r: dict) -> str:
    """The headlines under each assumption (table; the figure is drawn separately)."""
    s = r.get("sensitivity")
    if not s:
        return ""
    rows = [[_e(v["deployment"]), _e(v["electricity"]), _e(v["energy"]), _usd(v["annual_profit_10mw_usd"]),
             _usd(v["annual_profit_10mw_usd_without_storm"]), _usd(v["mean_positive_r_from_split_usd_per_mw"]),
             _e((v.get("separation") or {}).get("best_key") or "–")] for v in s.values()]
    return _table(["deployment", "electricity", "energy per BTC", "10 MW [$/yr]", "10 MW without Uri",
                   "mean R*&gt;0 from 2021-02 [$/MW]", "best Reg-Up/Down separator"], rows, text_cols=(0, 1, 2, 6))


def dispatch_section(r: dict) -> str:
    """Equitable vs sparse on the stated trace (table; the figure is drawn separately)."""
    d = r.get("dispatch")
    if not d:
        return ""
    eq, sp = d["equitable"], d["sparse"]
    rows = [("mean shortfall [MW]", "shortfall_mean_mw", 2), ("max shortfall [MW]", "shortfall_max_mw", 1),
            ("tracking error [MWh]", "tracking_error_mwh", 1), ("movement, wear [MW summed over steps]", "movement_mw", 0),
            ("share of facility-steps moved", "share_of_steps_moved", None), ("facilities moved per step", "facilities_moved_mean", 2),
            ("fairness (Jain index of energy per MW)", "fairness_jain", 3), ("ε_up from dispatch", "deployment_rate_up", 3),
            ("ε_dn from dispatch", "deployment_rate_dn", 3)]

    def cell(v, nd):
        if v is None:
            return "n/a"
        return _pct(v) if nd is None else f"{v:,.{nd}f}"

    body = [[_e(lab), cell(eq.get(k), nd), cell(sp.get(k), nd)] for lab, k, nd in rows]
    fleet = ", ".join(f"{_e(f['name'])} ({f['c_up_mw']:g}/{f['c_dn_mw']:g} MW, {f['ramp_up_mw_per_s']:g} MW/s)" for f in d["fleet"])
    tr = d["trace"]
    return (f"<p>Trace: {_e(tr['label'])} ({tr['hours']:.0f} h, {tr['steps']:,} steps of 4 s). Fleet (stated, an illustration): "
            f"{fleet}. Sparse dispatch moves {_pct(sp['share_of_steps_moved'])} of facility-steps against "
            f"{_pct(eq['share_of_steps_moved'])} for equitable (less wear) at a mean shortfall of {sp['shortfall_mean_mw']:.1f} MW "
            f"vs {eq['shortfall_mean_mw']:.1f} MW. The deployment rates this trace implies (ε_up {eq['deployment_rate_up']:.2f}, "
            f"ε_dn {eq['deployment_rate_dn']:.2f}) are far from Table I's −0.16/+0.25 because the synthetic trace is not "
            "ERCOT's: they show the method, not the market.</p>"
            + _table(["metric", "equitable", "sparse"], body))


def frequency_section(r: dict) -> str:
    """The three scenarios, the ERCOT-sized case and the ramp estimate (tables and sentences)."""
    fr = r.get("frequency")
    if not fr:
        return ""

    def rec(v):
        return "not in the run" if v is None else f"{v:.1f} s"

    big = fr["metrics_ercot_sized"]
    rows = [[_e(k), f"{m['nadir_hz']:.3f}", rec(m["recovery_s_0036"]), rec(m["recovery_s_001"]),
             rec((big.get(k) or {}).get("recovery_s_001")),
             f"{(big.get(k) or {}).get('regulation_total_mw', float('nan')):,.0f}"] for k, m in fr["metrics"].items()]
    holds = sum(bool(x["ranking_001"]) for x in fr["sweep"])
    holds_e = sum(bool(x["ranking_001"]) for x in fr["sweep_ercot_sized"])
    adv = sum(bool(x["miners_advantage_001"]) for x in fr["sweep"])
    adv_e = sum(bool(x["miners_advantage_001"]) for x in fr["sweep_ercot_sized"])
    ramp = r.get("ramp") or {}
    demo = ramp.get("synthetic_demo") or {}
    est = (demo.get("estimate") or {}).get("ramp_up_mw_per_s")
    meas = ramp.get("measured")
    return (f"<p>Loss of {fr['metrics']['existing']['loss_mw']:,.1f} MW at t = 5 s on the SFR model. The ranking miners &lt; "
            f"ten-times-faster &lt; existing (±0.01 Hz, by ≥ 1 s) holds in {holds} of {len(fr['sweep'])} (β, loss) cells of the "
            f"paper's set-up and in {holds_e} of {len(fr['sweep_ercot_sized'])} ERCOT-sized cells (existing regulation capped at "
            f"{fr['ercot_procured_mw']['up']:,.0f} MW up, ERCOT's 2022 mean procured Reg-Up). The miners recover at least 1 s "
            f"before ten-times-faster regulation in {adv} and {adv_e} cells respectively: the advantage needs a loss the 500 MW "
            "of miners can cover and a moderate AGC gain.</p>"
            + _table(["scenario", "nadir [Hz]", "recovery ±0.036 Hz", "recovery ±0.01 Hz",
                      "ERCOT-sized: recovery ±0.01 Hz (600 s)", "ERCOT-sized: regulation deployed [MW]"], rows) +
            "<p>Regulation ramp (paper: 1.50 MW/s up, 1.15 MW/s down from ERCOT's 4-s data): "
            + (f"measured from the imported series: up {meas['ramp_up_mw_per_s']}, down {meas['ramp_dn_mw_per_s']} MW/s. "
               if meas else "<b>missing for the public data</b> (no 4-s deployment or frequency is public). ")
            + (f"On a SYNTHETIC closed-loop series with a true Reg-Up ramp of {demo['true_ramp_up_mw_per_s']:.2f} MW/s the "
               f"estimator returns {est:.2f} MW/s." if est is not None else "")
            + "</p>")


def since_section(r: dict) -> str:
    """The market since the paper: prices by year, the 10 MW figure per year, the verdict."""
    sp = r.get("since_paper")
    if not sp:
        return ""
    pr = sp["mean_price_usd_per_mw"]
    years = sorted({y for v in pr.values() for y in v})
    rows = [_by_year(f"{_e(p)} mean price [$/MW]", v, years, lambda x: _usd(x, 2)) for p, v in pr.items()]
    for key, lab in (("fixed_150_mwh_per_btc", "10 MW, 150 MWh/BTC"), ("machine", f"10 MW, {sp['machine_model']['name']}")):
        if key in sp:
            rows.append(_by_year(f"{_e(lab)} [$/yr]", sp[key]["annual_profit_10mw_usd_by_year"], years, _usd))
            rows.append(_by_year(f"{_e(lab)}: out-of-sample rule [$/MW-yr]",
                                 sp[key]["oos_annual_profit_usd_per_mw_by_year"], years, _usd))
    hv = sp["regup_mean_2024_before_after_halving"]
    return (f"<p>Span {_e(sp['span'][0])} to {_e(sp['span'][1])}; {_e(sp['electricity'])}; deployment {_e(sp['deployment'])}. "
            f"In 2024 Reg-Up averaged {_usd(hv['before'], 2)}/MW before the halving ({_e(sp['halving'])}) and "
            f"{_usd(hv['after'], 2)}/MW after it. The rows above use the paper's two products; the table below "
            "adds every product a Load Resource can sell.</p>"
            + _table([""] + [_e(y) for y in years], rows) + _site_engine_table(sp.get("site_engine")) +
            f"<p><b>Verdict.</b> {_e(sp['verdict'])}</p>")


def _site_engine_table(se: dict | None) -> str:
    """The site engine's reading of the same years: participation P&L per product and strategy [$]."""
    if not se:
        return ""
    rule = se["per_year"]["month_hour_out_of_sample"]
    years = sorted(rule)
    rows = [[f"{_e(p)}: out-of-sample rule [$]"] + [_usd(rule[y][p + "_usd"]) for y in years] for p in se["products"]]
    for s, lab in (("month_hour_out_of_sample", "all products: out-of-sample rule"),
                   ("perfect_foresight", "all products: perfect-foresight bound")):
        v = se["per_year"][s]
        rows.append([f"<b>{_e(lab)}</b> [$]"] + [_usd(v[y]["participation_usd"]) for y in years])
    ann = se.get("annualised_participation_usd_by_year", {})
    rows.append(["all products: out-of-sample rule, annualised [$/yr]"] + [_usd(ann.get(y)) for y in years])
    mine = se["per_year"]["mine_only"]
    rows.append(["mining only (no offers), net [$]"] + [_usd(mine[y]["total_usd"]) for y in years])
    td = se["top_days"]
    share = td["top_1pct_share"]
    last = se["span"]["used"][1]
    return (f"<p><b>Every product, through the site engine</b> ({_e(se['site'])}; operating days "
            f"{_e(se['span']['used'][0])} to {_e(last)}, Central time; sums over the hours of data, so a partial last "
            "year is a part-year sum, except the annualised row). "
            "Participation P&amp;L is the ancillary income net of the mining it displaced. "
            + (f"The top {td['top_1pct_days']} days (1 %) carry {share:.0%} of the rule's participation P&amp;L; "
               f"the best day, {_e(td['best_day'])}, {td['best_day_share']:.0%}. " if share == share else "")
            + " ".join(_e(n) for n in se["span"]["notes"]) + "</p>"
            + _table([""] + [_e(y) for y in years], rows) +
            "<p class=\"note\">Assumptions: " + "; ".join(_e(a) for a in se["assumptions"]) + ".</p>")
