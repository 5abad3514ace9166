"""A sweep's answers as figures (from the table's rows, so a resumed sweep draws everything).

* one axis: each planner's effort against the axis (filled where its plan passed every
  check, a cross where it did not) above a strip of the outcomes;
* two axes or more: maps over the first two axes, baseline and optimum side by side, the
  outcome of each variant on top and the effort below (with more than two axes, a grid's maps
  show the share of feasible variants and the median effort over the other axes).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm, Normalize
from matplotlib.patches import Patch

from hatopt.outputs.files import atomic_path
from hatopt.outputs.plots import plt

PLANNERS = (("baseline", "baseline (IK + quintic)", "#ff7f0e"), ("collocation", "optimum (collocation)", "#1f77b4"))
OUTCOMES = (  # code, label, colour
    (0, "feasible", "#2ca02c"),
    (1, "infeasible (a check failed)", "#d62728"),
    (2, "impossible (precheck)", "#555555"),
    (3, "invalid variant", "#c7c7c7"),
    (4, "solver error / not solved", "#9467bd"),
)
OUTCOME_CMAP = ListedColormap([c for _, _, c in OUTCOMES])
OUTCOME_NORM = BoundaryNorm(np.arange(-0.5, len(OUTCOMES)), len(OUTCOMES))


def plot_sweep(sweep, table: list[dict], out: Path) -> list[Path]:
    """Draw the sweep's figures into ``out``; return their paths."""
    out = Path(out)
    axes = [axis.path for axis in sweep.axes]
    if len(axes) == 1:
        return [_save(_lines(sweep, table, axes[0]), out / f"sweep_{_slug(axes[0])}.png")]
    return [_save(_maps(sweep, table, axes[0], axes[1], axes[2:]), out / "sweep_maps.png")]


def outcome(entry: dict, planner: str) -> int:
    status = entry["status"]
    if status == "ok":
        return 0 if entry.get(f"{planner}_feasible") else 1
    return {"impossible": 2, "invalid": 3}.get(status, 4)


def _slug(path: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", path).strip("_")


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _label(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return value if isinstance(value, str) else json.dumps(value)


def _positions(values: list) -> tuple[np.ndarray, list | None]:
    """x positions of an axis's values: the numbers themselves, or 0, 1, ... for words and lists."""
    if _numeric(values):
        return np.asarray(values, float), None
    order = list(dict.fromkeys(values))
    return np.array([order.index(v) for v in values], float), order


def _save(fig, path: Path) -> Path:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def _legend_patches(codes) -> list:
    return [Patch(color=colour, label=label) for code, label, colour in OUTCOMES if code in codes]


def _effort_norm(values: np.ndarray):
    finite = values[np.isfinite(values) & (values > 0)]
    if finite.size == 0:
        return Normalize(0, 1)
    low, high = finite.min(), finite.max()
    return LogNorm(low, high) if high > 4 * low else Normalize(low, high)  # the optimum's range shows too


# ------------------------------------------------------------------------------------- one axis


def _lines(sweep, table: list[dict], axis: str):
    x, categories = _positions([entry[axis] for entry in table])
    order = np.argsort(x, kind="stable")
    fig, (top, strip) = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True, gridspec_kw={"height_ratios": [3, 1.1]})
    efforts_all = []
    for planner, label, colour in PLANNERS:
        effort = np.array([entry.get(f"{planner}_effort", np.nan) if entry["status"] == "ok" else np.nan
                           for entry in table], float)[order]
        feasible = np.array([outcome(entry, planner) == 0 for entry in table])[order]
        xs = x[order]
        efforts_all.append(effort)
        top.plot(xs, effort, "-", color=colour, lw=1.4, alpha=0.8, label=label)
        top.scatter(xs[feasible], effort[feasible], color=colour, s=28, zorder=3)
        bad = ~feasible & np.isfinite(effort)
        top.scatter(xs[bad], effort[bad], marker="x", color=colour, s=40, zorder=3, linewidths=1.5)
    top.scatter([], [], color="k", s=28, label="plan passed every check")
    top.scatter([], [], marker="x", color="k", s=40, label="plan failed a check")
    finite = np.concatenate(efforts_all)
    finite = finite[np.isfinite(finite) & (finite > 0)]
    if finite.size and finite.max() > 30 * finite.min():
        top.set_yscale("log")
    top.set_ylabel("effort ∫Στ² dt (N²·m²·s)")
    top.grid(alpha=0.3)
    top.legend(fontsize=8, loc="best")
    top.set_title(f"{sweep.name}: effort and feasibility against {axis}")
    codes = set()
    for row, (planner, label, _) in enumerate(PLANNERS):
        c = np.array([outcome(entry, planner) for entry in table])
        codes |= set(c.tolist())
        strip.scatter(x, np.full(len(x), row), c=c, cmap=OUTCOME_CMAP, norm=OUTCOME_NORM, marker="s", s=60,
                      edgecolors="none")
    strip.set_yticks([0, 1], [label for _, label, _ in PLANNERS], fontsize=8)
    strip.set_ylim(-0.6, 1.6)
    strip.set_xlabel(axis)
    strip.grid(alpha=0.3, axis="x")
    strip.legend(handles=_legend_patches(codes), fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.55),
                 ncol=min(len(codes), 5), frameon=False)
    if categories is not None:
        strip.set_xticks(range(len(categories)), [_label(c) for c in categories], rotation=30, fontsize=8)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------------- two axes and more


def _maps(sweep, table: list[dict], ax_x: str, ax_y: str, others: list[str]):
    grid = sweep.design == "grid"
    fig, panels = plt.subplots(2, 3, figsize=(11.5, 8.8), gridspec_kw={"width_ratios": [1, 1, 0.045]})
    efforts = np.array([[entry.get(f"{p}_effort", np.nan) if entry["status"] == "ok" else np.nan
                         for p, _, _ in PLANNERS] for entry in table], float)
    norm = _effort_norm(efforts.ravel())
    effort_cmap = plt.get_cmap("viridis").copy()
    effort_cmap.set_bad("#eeeeee")  # no plan: impossible, invalid, error
    codes = set()
    xs_all, ys_all = [entry[ax_x] for entry in table], [entry[ax_y] for entry in table]
    if grid:
        xv, yv = list(dict.fromkeys(xs_all)), list(dict.fromkeys(ys_all))
        xv, yv = (sorted(xv) if _numeric(xv) else xv), (sorted(yv) if _numeric(yv) else yv)
        ix = np.array([xv.index(v) for v in xs_all])
        iy = np.array([yv.index(v) for v in ys_all])
        annotate = len(xv) <= 12 and len(yv) <= 12
    share_map = grid and bool(others)
    effort_image = share_image = None
    for col, (planner, label, _) in enumerate(PLANNERS):
        top, bottom = panels[0, col], panels[1, col]
        code = np.array([outcome(entry, planner) for entry in table])
        effort = efforts[:, col]
        if grid:
            values = np.full((len(yv), len(xv)), np.nan)
            if share_map:  # over the other axes: the share of feasible plans, the median effort
                share = np.full((len(yv), len(xv)), np.nan)
                for j in range(len(yv)):
                    for i in range(len(xv)):
                        cell = (ix == i) & (iy == j)
                        share[j, i] = np.mean(code[cell] == 0)
                        ok = effort[cell & (code <= 1)]
                        values[j, i] = np.median(ok) if ok.size else np.nan
                share_image = top.pcolormesh(share, cmap="RdYlGn", vmin=0, vmax=1, edgecolors="white", linewidth=0.5)
            else:
                cells = np.full((len(yv), len(xv)), 4.0)
                cells[iy, ix] = code
                values[iy, ix] = effort
                codes |= set(code.tolist())
                top.pcolormesh(cells, cmap=OUTCOME_CMAP, norm=OUTCOME_NORM, edgecolors="white", linewidth=0.5)
                bad_j, bad_i = np.nonzero(cells == 1)
                if not annotate:
                    bottom.scatter(bad_i + 0.5, bad_j + 0.5, marker="x", color="#d62728", s=30, linewidths=1.3,
                                   zorder=3)
            effort_image = bottom.pcolormesh(np.ma.masked_invalid(values), cmap=effort_cmap, norm=norm,
                                             edgecolors="white", linewidth=0.5)
            if annotate:
                for j, i in zip(*np.nonzero(np.isfinite(values))):
                    shade = norm(values[j, i])
                    failed = not share_map and cells[j, i] == 1
                    bottom.text(i + 0.5, j + 0.5, f"{values[j, i]:.3g}" + ("\n✗" if failed else ""), ha="center",
                                va="center", fontsize=7.5, color="black" if shade > 0.55 else "white")
            for panel in (top, bottom):
                panel.set_xticks(np.arange(len(xv)) + 0.5, [_label(v) for v in xv], rotation=45 if len(xv) > 6 else 0,
                                 fontsize=8)
                panel.set_yticks(np.arange(len(yv)) + 0.5, [_label(v) for v in yv], fontsize=8)
        else:
            px, _ = _positions(xs_all)
            py, _ = _positions(ys_all)
            codes |= set(code.tolist())
            top.scatter(px, py, c=code, cmap=OUTCOME_CMAP, norm=OUTCOME_NORM, s=36, edgecolors="none")
            ok = np.isfinite(effort)
            effort_image = bottom.scatter(px[ok], py[ok], c=effort[ok], cmap=effort_cmap, norm=norm, s=36)
            bad = code == 1
            bottom.scatter(px[bad], py[bad], marker="x", color="#d62728", s=30, linewidths=1.3, zorder=3)
            for panel in (top, bottom):
                panel.grid(alpha=0.3)
            bottom.sharex(top)
            bottom.sharey(top)
        top.set_title(f"{label}: {'share of feasible plans' if share_map else 'outcome'}", fontsize=10)
        bottom.set_title(f"{label}: {'median ' if share_map else ''}effort", fontsize=10)
        bottom.set_xlabel(ax_x)
        if col == 1:
            top.sharey(panels[0, 0])
            bottom.sharey(panels[1, 0])
            for panel in (top, bottom):
                panel.tick_params(labelleft=False)
    for row in range(2):
        panels[row, 0].set_ylabel(ax_y)
    if share_image is not None:
        fig.colorbar(share_image, cax=panels[0, 2], label=f"feasible share over {', '.join(others)}")
    else:
        panels[0, 2].axis("off")
    bar = fig.colorbar(effort_image, cax=panels[1, 2], label="effort ∫Στ² dt (N²·m²·s)")
    if isinstance(norm, LogNorm):  # a few plain numbers, not 6×10¹
        bar.ax.minorticks_off()
        bar.set_ticks(np.geomspace(norm.vmin, norm.vmax, 6), labels=[f"{v:.3g}" for v in
                                                                     np.geomspace(norm.vmin, norm.vmax, 6)])
    if not share_map:
        handles = _legend_patches(codes)
        if codes & {2, 3, 4}:
            handles.append(Patch(color="#eeeeee", label="no plan, so no effort"))
        if 1 in codes:
            handles.append(plt.Line2D([], [], marker="x" if not (grid and annotate) else "$✗$", color="#d62728"
                                      if not (grid and annotate) else "k", ls="", label="effort of a plan that failed a check"))
        fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8.5, frameon=False)
    fig.suptitle(f"{sweep.name}: {ax_y} against {ax_x}, baseline and optimum" +
                 (f" (over {', '.join(others)})" if others else ""), fontsize=12)
    fig.subplots_adjust(left=0.1, right=0.9, top=0.91, bottom=0.15 if not share_map else 0.08, hspace=0.32,
                        wspace=0.1)
    return fig
