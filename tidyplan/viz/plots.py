"""Result figures from suite records: quality vs compute budget, improvement over greedy, scaling.

Records are the runner's plain dicts (scenario, episode, planner, budget_label, t_total, plan_s,
improvement_pct, gap_pct, ...). Missing values (None, refused runs) are skipped, never drawn as
zeros; refused sweep points are drawn with their own marker and counted in the legend. Error bars
and bands are 95% confidence intervals of the mean over episodes (1.96 * s / sqrt(n)).
Each function writes ``stem.png`` and ``stem.svg`` and returns both paths.
"""

from __future__ import annotations

import math
from numbers import Real
from pathlib import Path
from typing import Optional

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.ticker import NullFormatter
from matplotlib.transforms import blended_transform_factory

from tidyplan.errors import TidyplanError
from tidyplan.viz._common import mean_ci, new_figure, ordered_unique, planner_colours, save_png_svg

_MIN_SECONDS = 1e-6  # log axes cannot show 0 s; faster runs are drawn at 1 us


def _value(r: dict, key: str) -> Optional[float]:
    v = r.get(key)
    if v is None:
        return None
    v = float(v)
    return None if math.isnan(v) else v


def _no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"no {what} to plot", ha="center", va="center", transform=ax.transAxes, color="grey")
    ax.set_xticks([])
    ax.set_yticks([])


def _grid(n: int, panel_w: float = 5.0, panel_h: float = 3.6, legend_w: float = 1.6):
    """A figure with ``n`` panels (up to 3 per row) and room for a legend on the right."""
    ncols = min(3, max(1, n))
    nrows = max(1, math.ceil(n / ncols))
    fig = new_figure(panel_w * ncols + legend_w, panel_h * nrows)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, list(axes[:max(n, 1)])


def _figure_legend(fig, axes) -> None:
    handles, labels = {}, []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    if labels:
        fig.legend([handles[lab] for lab in labels], labels, loc="outside right center", fontsize=8, frameon=False)


def _decade_xlim(ax, xs: list[float]) -> None:
    """Log x limits spanning at least a factor 12 around the data, so a power of ten is always
    labelled and matplotlib does not fall back to crowded minor-tick labels on a narrow range."""
    lo, hi = min(xs), max(xs)
    ratio = max(12.0, (hi / lo) * 1.6)
    centre = math.sqrt(lo * hi)
    ax.set_xlim(centre / math.sqrt(ratio), centre * math.sqrt(ratio))
    ax.xaxis.set_minor_formatter(NullFormatter())


# ----------------------------------------------------------------------------- budget curves
def plot_budget_curves(records: list[dict], path_stem, *, metric: str = "t_total") -> list[Path]:
    """Quality vs compute: x = mean planning seconds at each budget (log), y = mean ``t_total`` (s)
    or mean gap to the optimum / best known (%, ``metric="gap"``), one line per planner with a 95%
    CI band (clipped at 0: neither a time nor a gap is negative), one point per budget label
    (labels placed so they do not overlap), one panel per scenario. With ``t_total``, a planner's
    certified lower bound (records' ``lower_bound``, unless every run was proven optimal) is drawn
    dashed below its line: the bound closing as the plan improves."""
    return save_png_svg(budget_curves_figure(records, metric=metric), path_stem)


def budget_curves_figure(records: list[dict], *, metric: str = "t_total"):
    """The figure of ``plot_budget_curves`` (returned, not saved)."""
    if metric not in ("t_total", "gap"):
        raise TidyplanError(f"plot_budget_curves: metric must be 't_total' or 'gap', not {metric!r}")
    key = "t_total" if metric == "t_total" else "gap_pct"
    scenarios = ordered_unique(r["scenario"] for r in records)
    colours = planner_colours(r["planner"] for r in records)
    fig, axes = _grid(len(scenarios))
    labels: list = []
    for ax, scen in zip(axes, scenarios):
        rs = [r for r in records if r["scenario"] == scen]
        drawn = False
        xs_seen: list[float] = []
        for planner in ordered_unique(r["planner"] for r in rs):
            pts = []
            for label in ordered_unique(r["budget_label"] for r in rs if r["planner"] == planner):
                group = [r for r in rs if r["planner"] == planner and r["budget_label"] == label
                         and _value(r, key) is not None]
                if not group:
                    continue
                y, ci, n = mean_ci([_value(r, key) for r in group])
                secs = [_value(r, "plan_s") for r in group if _value(r, "plan_s") is not None]
                x = max(float(np.mean(secs)), _MIN_SECONDS) if secs else _MIN_SECONDS
                pts.append((x, y, ci, n, label))
            if not pts:
                continue
            drawn = True
            pts.sort()
            xs_seen += [p[0] for p in pts]
            xs, ys, cis = (np.array([p[i] for p in pts]) for i in range(3))
            c = colours[planner]
            ax.plot(xs, ys, marker="o", ms=5, color=c, lw=1.6, label=planner, zorder=3)
            lo = np.maximum(ys - cis, 0.0)  # a time or a gap is never negative
            if len(pts) > 1:
                ax.fill_between(xs, lo, ys + cis, color=c, alpha=0.18, lw=0, zorder=2)
            else:
                ax.errorbar(xs, ys, yerr=[ys - lo, cis], color=c, capsize=3, lw=1.2, zorder=3)
            if metric == "t_total":  # the certified bound at each budget: the gap closing from below
                bpts = []
                for x, _, _, _, label in pts:
                    lbs = [_value(r, "lower_bound") for r in rs if r["planner"] == planner
                           and r["budget_label"] == label and _value(r, "lower_bound") is not None]
                    if lbs and not all(r.get("optimal") for r in rs if r["planner"] == planner
                                       and r["budget_label"] == label):
                        bpts.append((x, float(np.mean(lbs))))
                if bpts:
                    ax.plot([p[0] for p in bpts], [p[1] for p in bpts], marker="v", ms=4, color=c, lw=1.1, ls="--",
                            label=f"{planner} lower bound", zorder=3)
            if len(pts) > 1:  # name each budget next to its point
                for x, y, _, _, label in pts:
                    labels.append(ax.annotate(label, (x, y), textcoords="offset points", xytext=(4, 4),
                                              fontsize=6.5, color=c))
        missing = {}
        for r in rs:
            if _value(r, key) is None:
                missing[r["planner"]] = missing.get(r["planner"], 0) + 1
        if missing:  # say which runs gave no value (refused, or no reference for a gap)
            ax.text(0.01, 0.01, "no value: " + ", ".join(f"{p} ({k} runs)" for p, k in missing.items()),
                    transform=ax.transAxes, fontsize=7, color="#b22222", ha="left", va="bottom")
        if not drawn:
            _no_data(ax, "t_total" if metric == "t_total" else "gap values")
        else:
            ax.set_xscale("log")
            _decade_xlim(ax, xs_seen)
            if metric == "gap":
                ax.axhline(0.0, color="black", lw=0.8, ls=":", label="optimum / best known")
            ax.grid(True, which="major", color="#e4e4e4", lw=0.6)
            ax.set_xlabel("mean planning time per episode (s, log scale)")
            ax.set_ylabel("mean t_total (s)" if metric == "t_total" else "mean gap to optimum / best known (%)")
        n_ep = len(ordered_unique(r["episode"] for r in rs))
        ax.set_title(f"{scen}  ({n_ep} episode{'s' if n_ep != 1 else ''})", fontsize=10)
    what = "mean t_total" if metric == "t_total" else "mean gap"
    fig.suptitle(f"Quality vs compute budget: {what} (band: 95% CI over episodes)", fontsize=11)
    _figure_legend(fig, axes)
    place_labels(fig, labels)
    return fig


#: where a point's label may go, in points from the point: upper right first
_LABEL_OFFSETS = [(4, 4), (4, -11), (-6, 6), (-6, -12), (4, 14), (4, -21), (-6, 16), (-6, -22)]


def place_labels(fig, labels: list) -> None:
    """Move each annotation to the first of ``_LABEL_OFFSETS`` where it overlaps no label placed
    before it (on its own axes); hide it where none is free, rather than print labels on top of
    each other."""
    if not labels:
        return
    fig.canvas.draw()  # fixes the layout, so the extents below are final
    renderer = fig.canvas.get_renderer()
    placed: dict = {}
    for ann in labels:
        ann.set_in_layout(False)
        taken = placed.setdefault(ann.axes, [])
        for dx, dy in _LABEL_OFFSETS:
            ann.set_position((dx, dy))
            ann.set_horizontalalignment("left" if dx >= 0 else "right")
            ann.set_verticalalignment("bottom" if dy >= 0 else "top")
            box = ann.get_window_extent(renderer)
            if not any(box.overlaps(b) for b in taken):
                taken.append(box)
                break
        else:
            ann.set_visible(False)


# ----------------------------------------------------------------------------- improvement
def plot_improvement(records: list[dict], path_stem) -> list[Path]:
    """Mean improvement over greedy (%) per scenario: grouped bars, one per planner (greedy
    excluded), 95% CI error bars. A planner run at several budgets gets one bar per budget label
    ("mcts [it=1000]") rather than a mean that mixes budgets."""
    rs = [r for r in records if r["planner"] != "greedy" and _value(r, "improvement_pct") is not None]
    scenarios = ordered_unique(r["scenario"] for r in records)
    labels_of: dict[str, list[str]] = {}
    for r in rs:
        labels_of.setdefault(r["planner"], [])
        if r["budget_label"] not in labels_of[r["planner"]]:
            labels_of[r["planner"]].append(r["budget_label"])

    def bar_key(r: dict) -> str:
        return r["planner"] if len(labels_of[r["planner"]]) == 1 else f"{r['planner']} [{r['budget_label']}]"

    bars = ordered_unique(bar_key(r) for r in rs)
    planner_of = {bar_key(r): r["planner"] for r in rs}
    colours = planner_colours(r["planner"] for r in records)
    alpha = {}  # budget variants of one planner share its colour, more opaque for later labels
    for p in ordered_unique(planner_of.values()):
        variants = [b for b in bars if planner_of[b] == p]
        for k, b in enumerate(variants):
            alpha[b] = 1.0 if len(variants) == 1 else 0.35 + 0.65 * (k + 1) / len(variants)

    fig = new_figure(min(22.0, max(6.0, 0.6 * len(scenarios) * max(1, len(bars)) + 3.0)), 4.2)
    ax = fig.add_subplot()
    if not bars:
        _no_data(ax, "improvement values")
    else:
        width = 0.8 / len(bars)
        for j, b in enumerate(bars):
            xs, ys, cis = [], [], []
            for i, scen in enumerate(scenarios):
                vals = [_value(r, "improvement_pct") for r in rs if r["scenario"] == scen and bar_key(r) == b]
                if vals:
                    m, ci, _ = mean_ci(vals)
                    xs.append(i - 0.4 + width * (j + 0.5))
                    ys.append(m)
                    cis.append(ci)
            ax.bar(xs, ys, width * 0.92, yerr=cis, color=colours[planner_of[b]], alpha=alpha[b], label=b, capsize=3,
                   error_kw=dict(lw=1.0, ecolor="black"), zorder=3)
            for x, y, ci in zip(xs, ys, cis):
                ax.annotate(f"{y:+.1f}", (x, y + (ci if y >= 0 else -ci)), textcoords="offset points",
                            xytext=(0, 2 if y >= 0 else -2), ha="center", va="bottom" if y >= 0 else "top",
                            fontsize=6.5)
        ax.axhline(0.0, color="black", lw=0.8)
        ax.set_xticks(range(len(scenarios)))
        ticks = []
        for scen in scenarios:
            n_ep = len(ordered_unique(r["episode"] for r in records if r["scenario"] == scen))
            ticks.append(f"{scen}\n(n={n_ep})")
        ax.set_xticklabels(ticks, fontsize=8, rotation=0 if len(scenarios) <= 6 else 30,
                           ha="center" if len(scenarios) <= 6 else "right")
        ax.set_ylabel("improvement over greedy (%)")
        ax.grid(True, axis="y", color="#e4e4e4", lw=0.6, zorder=0)
        ax.margins(y=0.12)
        fig.legend(loc="outside right center", fontsize=8, frameon=False)
    ax.set_title("Mean improvement of t_total over greedy (error bars: 95% CI over episodes)", fontsize=10)
    return save_png_svg(fig, path_stem)


# ----------------------------------------------------------------------------- scaling
def _number(row: dict, x: str) -> float:
    v = row.get(x)
    if not isinstance(v, Real) or isinstance(v, bool):
        raise TidyplanError(f"plot_scaling: row key {x!r} must be a number, got {v!r} in {row}")
    return float(v)


def _n_refused(row: dict) -> int:
    """Refused runs behind a row: the sweep's aggregated ``n_refused``, else 1 for a refused raw row."""
    if row.get("n_refused") is not None:
        return int(row["n_refused"])
    return 1 if row.get("refused") else 0


def _all_refused(row: dict) -> bool:
    return bool(row.get("refused")) or (_value(row, "t_total") is None and _n_refused(row) > 0)


_STYLES = [("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."), ("v", (0, (5, 1))), ("P", (0, (1, 1)))]


def plot_scaling(rows: list[dict], path_stem, *, x: str = "size", fits: Optional[dict] = None) -> list[Path]:
    """Sweep figure: planning seconds vs ``x`` and t_total vs ``x`` (log-log), one colour per
    planner. When the other sweep factor (``objects`` for x="size" and vice versa) takes several
    values at one x, each value gets its own marker and line style instead of being averaged in. Rows sharing a
    point are averaged (95% CI bars). Settings where every run was refused are red crosses along
    the top of both panels (one row of crosses per planner); refused runs are counted in the legend
    (aggregated rows may carry ``n_refused``). ``fits`` = {planner: exponent} labels the planner
    "planner ~ n^e"."""
    fits = fits or {}
    sym = "n" if x == "objects" else x
    other = {"size": "objects", "objects": "size"}.get(x)
    others = sorted({_number(r, other) for r in rows if r.get(other) is not None}) if other else []
    # split only where the other factor varies at a fixed x (a grid sweep); when it moves with x
    # (objects = size / 2, say) each x has one value of it and splitting would only break the lines
    per_x: dict[float, set] = {}
    for r in rows:
        if other and r.get(other) is not None:
            per_x.setdefault(_number(r, x), set()).add(_number(r, other))
    split = any(len(v) > 1 for v in per_x.values())
    planners = ordered_unique(r["planner"] for r in rows)
    colours = planner_colours(planners)
    fig = new_figure(11.5, 4.4)
    ax_s, ax_t = fig.subplots(1, 2)
    drawn = {ax_s: False, ax_t: False}
    repeated = False
    handles = []
    for p in planners:
        mine = [r for r in rows if r["planner"] == p]
        c = colours[p]
        for k, ov in enumerate(others if split else [None]):
            series = [r for r in mine if not _all_refused(r) and (ov is None or _number(r, other) == ov)]
            marker, ls = _STYLES[k % len(_STYLES)]
            for ax, key in ((ax_s, "plan_s"), (ax_t, "t_total")):
                pts = []
                for xv in sorted({_number(r, x) for r in series}):
                    at = [r for r in series if _number(r, x) == xv]
                    vals = [_value(r, key) for r in at if _value(r, key) is not None]
                    if vals:
                        m, ci, n = mean_ci(vals)
                        repeated |= n > 1
                        pts.append((xv, max(m, _MIN_SECONDS) if key == "plan_s" else m, ci,
                                    sum(_n_refused(r) for r in at), sum(int(r.get("runs") or 1) for r in at)))
                if not pts:
                    continue
                xs, ms, cis = (np.array([q[i] for q in pts]) for i in range(3))
                lo = np.minimum(cis, ms * 0.999)  # keep error bars above 0 on a log axis
                ax.errorbar(xs, ms, yerr=[lo, cis], color=c, marker=marker, ls=ls, ms=4.5, lw=1.6, capsize=2.5)
                drawn[ax] = True
                for xv, m, _, nref, runs in pts:  # partly refused settings: the mean is of the rest
                    if nref:
                        ax.annotate(f"{nref}/{runs} refused", (xv, m), textcoords="offset points", xytext=(4, -9),
                                    fontsize=6.5, color="#d62728")
        label = p + (f" ~ {sym}^{float(fits[p]):.2f}" if p in fits else "")
        handles.append(Line2D([], [], color=c, marker="o" if not split else None, ms=4.5, lw=1.6, label=label))
    if split:
        for k, ov in enumerate(others):
            marker, ls = _STYLES[k % len(_STYLES)]
            handles.append(Line2D([], [], color="#777777", marker=marker, ls=ls, ms=4.5, lw=1.2,
                                  label=f"{other} = {ov:g}"))
    refusers = [p for p in planners if any(_n_refused(r) for r in rows if r["planner"] == p)]
    for j, p in enumerate(refusers):
        xs = [_number(r, x) for r in rows if r["planner"] == p and _all_refused(r)]
        y = 0.96 - 0.05 * j
        for ax in (ax_s, ax_t) if xs else ():
            trans = blended_transform_factory(ax.transData, ax.transAxes)
            ax.plot(xs, [y] * len(xs), ls="", marker="x", ms=7, mew=2, color="#d62728", transform=trans,
                    clip_on=False, zorder=5)
            ax.annotate(p, (min(xs), y), xycoords=trans, textcoords="offset points", xytext=(-7, 0), ha="right",
                        va="center", fontsize=7, color="#d62728")
        n = sum(_n_refused(r) for r in rows if r["planner"] == p)
        handles.append(Line2D([], [], ls="", marker="x", ms=7, mew=2, color="#d62728",
                              label=f"{p}: refused {n} run{'s' if n != 1 else ''}"))
    xlabel = {"size": "floor size", "objects": "number of objects n"}.get(x, x)
    for ax, ylabel, title in ((ax_s, "planning time (s)", "Planning time"), (ax_t, "t_total (s)", "Plan quality")):
        ax.set_xscale("log")
        ax.set_xlabel(f"{xlabel} (log scale)")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="major", color="#e4e4e4", lw=0.6)
        if drawn[ax]:
            ax.set_yscale("log")
            ax.set_ylabel(f"{ylabel}, log scale")
        else:  # nothing positive to put on a log axis
            ax.set_ylabel(ylabel)
            ax.set_yticks([])
            ax.text(0.5, 0.5, "no results" + (" (all refused)" if refusers else ""), ha="center", va="center",
                    transform=ax.transAxes, color="grey")
        if refusers:
            ax.margins(y=0.25)  # leave the top band of the panel to the refused crosses
    if rows:
        xs_all = sorted({_number(r, x) for r in rows})
        for ax in (ax_s, ax_t):
            ax.set_xlim(*_xlim(xs_all))
            if len(xs_all) <= 12:  # label the swept values themselves, not just the decades
                ax.set_xticks(xs_all, [f"{v:g}" for v in xs_all])
                ax.xaxis.set_minor_formatter(NullFormatter())
    note = "points: means; error bars: 95% CI over repeated rows" if repeated else "points: means over seeds"
    fig.suptitle(f"Scaling with {xlabel} ({note})", fontsize=11)
    fig.legend(handles=handles, loc="outside right center", fontsize=8, frameon=False)
    return save_png_svg(fig, path_stem)


def _xlim(xs: list[float]) -> tuple[float, float]:
    """Log-axis limits with some room on both sides (and a range even for one x value)."""
    lo, hi = min(xs), max(xs)
    if lo <= 0:
        raise TidyplanError(f"plot_scaling: x values must be positive on a log axis, got {lo}")
    return lo / 1.35, hi * 1.35
