"""Time series of any arm, planar or in 3-D: joint angles and velocities, and torques
against their limits, every planner overlaid in its own line style.

They read only the trajectories and the problem's limits, never the arm's geometry, which
is why the same two figures serve every robot type.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from hatopt.outputs.plots.style import planner_colors, planner_styles, plt, save_png, title

LIMIT_COLOR = "#d62728"
JOINT_COLORS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d"]


def _joint_color(i: int) -> str:
    return JOINT_COLORS[i % len(JOINT_COLORS)]


def _samples(trajectory, target: int = 600):
    """Dense samples (times, dict) of a trajectory: at least ``target`` points, knots included."""
    intervals = max(len(trajectory.knots) - 1, 1)
    per = max(4, math.ceil(target / intervals))
    t = trajectory.dense_times(per)
    return t, trajectory.sample(t)


# ---------------------------------------------------------------------------- joints


def _limit_lines(ax, values, label_fmt):
    """Dashed horizontal limit lines; a value shared by several joints is drawn once, in grey."""
    groups: dict[float, list[int]] = {}
    for i, v in enumerate(values):
        groups.setdefault(round(float(v), 9), []).append(i)
    for v, joints in groups.items():
        color = _joint_color(joints[0]) if len(joints) == 1 else "#444444"
        ax.axhline(v, color=color, ls="--", lw=1.1, alpha=0.9, zorder=1)
        names = ", ".join(f"q{j + 1}" for j in joints) if len(joints) < len(values) else "all joints"
        ax.annotate(label_fmt.format(names=names, v=v), xy=(1.0, v), xycoords=("axes fraction", "data"),
                    xytext=(3, 0), textcoords="offset points", fontsize=7, color=color, va="center", ha="left")


OVERLAID_JOINTS = 3  # above this many joints, one row of panels per joint (overlaid labels collide)


def plot_joints(problem, model, path: Path, trajectories: dict) -> Path:
    """Joint angles (deg) and velocities (rad/s) against time; limits dashed. Up to
    ``OVERLAID_JOINTS`` joints share two panels; more get one row (angle, velocity) each."""
    if problem.robot.n_joints > OVERLAID_JOINTS:
        return _plot_joints_per_joint(problem, model, path, trajectories)
    names = list(trajectories)
    styles = planner_styles(names)
    n = problem.robot.n_joints
    fig, (ax_q, ax_v) = plt.subplots(2, 1, figsize=(9.5, 7.0), sharex=True)
    t_end = 0.0
    for name in names:
        t, s = _samples(trajectories[name])
        t_end = max(t_end, float(t[-1]))
        for i in range(n):
            ax_q.plot(t, np.degrees(s["q"][:, i]), ls=styles[name], color=_joint_color(i), lw=1.8)
            ax_v.plot(t, s["v"][:, i], ls=styles[name], color=_joint_color(i), lw=1.8)
    _limit_lines(ax_q, np.degrees(model.lowerPositionLimit), "{names} min {v:g}°")
    _limit_lines(ax_q, np.degrees(model.upperPositionLimit), "{names} max {v:g}°")
    _limit_lines(ax_v, np.asarray(model.velocityLimit, float), "{names} +{v:g} rad/s")
    _limit_lines(ax_v, -np.asarray(model.velocityLimit, float), "{names} {v:g} rad/s")
    ax_v.axhline(0, color="black", lw=0.5, alpha=0.5)

    handles = [Line2D([], [], color=_joint_color(i), lw=2.5, label=f"joint {i + 1}") for i in range(n)]
    handles += [Line2D([], [], color="black", ls=styles[name], lw=1.8, label=name) for name in names]
    handles += [Line2D([], [], color="#444444", ls="--", lw=1.1, label="limit")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9, frameon=False)
    ax_q.set_ylabel("joint angle q (deg)")
    ax_v.set_ylabel(r"joint velocity $\dot q$ (rad/s)")
    ax_v.set_xlabel("time t (s)")
    ax_q.set_title("joint angles")
    ax_v.set_title("joint velocities")
    for ax in (ax_q, ax_v):
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlim(0, t_end)
    fig.suptitle(f"{title(problem)}: joint angles and velocities ({' vs '.join(names)})")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return save_png(fig, path)


def _plot_joints_per_joint(problem, model, path: Path, trajectories: dict) -> Path:
    """One row per joint: its angle (deg) and velocity (rad/s), each planner in its colour and
    line style, the joint's limits dashed red and written in the panel's title."""
    names = list(trajectories)
    colors, styles = planner_colors(names), planner_styles(names)
    n = problem.robot.n_joints
    lower, upper = np.degrees(model.lowerPositionLimit), np.degrees(model.upperPositionLimit)
    vmax = np.asarray(model.velocityLimit, float)
    fig, axes = plt.subplots(n, 2, figsize=(11.0, 1.75 * n + 1.3), sharex=True, squeeze=False)
    samples = {name: _samples(trajectories[name]) for name in names}
    t_end = max(float(t[-1]) for t, _ in samples.values())
    for i in range(n):
        ax_q, ax_v = axes[i]
        for name in names:
            t, s = samples[name]
            ax_q.plot(t, np.degrees(s["q"][:, i]), color=colors[name], ls=styles[name], lw=1.6)
            ax_v.plot(t, s["v"][:, i], color=colors[name], ls=styles[name], lw=1.6)
        for ax, (lo, hi) in ((ax_q, (lower[i], upper[i])), (ax_v, (-vmax[i], vmax[i]))):
            for bound in (lo, hi):
                ax.axhline(bound, color=LIMIT_COLOR, ls="--", lw=1.0, zorder=1)
            span = hi - lo
            ax.set_ylim(lo - 0.08 * span, hi + 0.08 * span)
            ax.grid(True, lw=0.4, alpha=0.5)
            ax.set_xlim(0, t_end)
        ax_v.axhline(0, color="black", lw=0.5, alpha=0.5)
        ax_q.set_title(f"joint {i + 1}: q in [{lower[i]:g}°, {upper[i]:g}°]", fontsize=9, loc="left")
        ax_v.set_title(f"joint {i + 1}: |q̇| ≤ {vmax[i]:g} rad/s", fontsize=9, loc="left")
        ax_q.set_ylabel(f"q{i + 1} (deg)")
        ax_v.set_ylabel(f"q̇{i + 1} (rad/s)")
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    handles = [Line2D([], [], color=colors[name], ls=styles[name], lw=1.8, label=name) for name in names]
    handles.append(Line2D([], [], color=LIMIT_COLOR, ls="--", lw=1.0, label="joint limit"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9, frameon=False)
    fig.suptitle(f"{title(problem)}: joint angles and velocities ({' vs '.join(names)})")
    fig.tight_layout(rect=(0, 0.5 / fig.get_figheight(), 1, 1))
    return save_png(fig, path)


# --------------------------------------------------------------------------- torques


def plot_torques(problem, model, path: Path, trajectories: dict) -> Path:
    """Torque per joint against time for each planner; ± limits red dashed, excess shaded."""
    names = list(trajectories)
    colors = planner_colors(names)
    styles = planner_styles(names)
    n = problem.robot.n_joints
    limits = np.asarray(model.effortLimit, float)
    rel_tol = problem.verify.limit_rel_tol
    fig, axes = plt.subplots(n, 1, figsize=(9.5, 2.3 * n + 1.2), sharex=True, squeeze=False)
    axes = axes[:, 0]
    exceeded: set[str] = set()
    samples = {name: _samples(trajectories[name]) for name in names}
    t_end = max(float(t[-1]) for t, _ in samples.values())
    for i, ax in enumerate(axes):
        lim = float(limits[i])
        peaks = []
        for name in names:
            t, s = samples[name]
            tau = s["tau"][:, i]
            ax.plot(t, tau, color=colors[name], ls=styles[name], lw=1.8)
            over = np.abs(tau) > lim * (1 + rel_tol)
            if over.any():
                exceeded.add(name)
                ax.fill_between(t, lim, tau, where=tau > lim, color=colors[name], alpha=0.35, interpolate=True,
                                zorder=2)
                ax.fill_between(t, -lim, tau, where=tau < -lim, color=colors[name], alpha=0.35, interpolate=True,
                                zorder=2)
                ax.plot(t, np.where(over, tau, np.nan), color=LIMIT_COLOR, lw=2.4, zorder=4, solid_capstyle="butt")
            peak = float(np.max(np.abs(tau)))
            peaks.append(f"{name} {peak:.2f} N·m ({100 * peak / lim:.0f} %)")
        for sign in (1, -1):
            ax.axhline(sign * lim, color=LIMIT_COLOR, ls="--", lw=1.2, zorder=1)
        ax.axhline(0, color="black", lw=0.5, alpha=0.5)
        ax.set_ylabel(f"τ{i + 1} (N·m)")
        ax.set_title(f"joint {i + 1}: limit ±{lim:g} N·m; peak |τ|: " + ", ".join(peaks), fontsize=9, loc="left")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlim(0, t_end)
        top = max(lim * 1.15, max(np.max(np.abs(s["tau"][:, i])) for _, s in samples.values()) * 1.08)
        ax.set_ylim(-top, top)
    axes[-1].set_xlabel("time t (s)")
    handles = [Line2D([], [], color=colors[name], ls=styles[name], lw=1.8, label=name) for name in names]
    handles.append(Line2D([], [], color=LIMIT_COLOR, ls="--", lw=1.2, label="± torque limit"))
    for name in names:
        if name in exceeded:
            handles.append(Patch(facecolor=matplotlib.colors.to_rgba(colors[name], 0.35), edgecolor=LIMIT_COLOR,
                                 lw=1.5, label=f"{name} exceeds the limit"))
    if not exceeded:
        handles.append(Patch(facecolor="none", edgecolor="none", label="no planner exceeds a limit"))
    axes[0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, borderaxespad=0)
    fig.suptitle(f"{title(problem)}: joint torques")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))  # keep the title clear of joint 1's
    return save_png(fig, path)
