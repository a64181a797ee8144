"""Paper-style figures (Figs. 2-6 of Xu et al. 2018) from Runs, with matplotlib, SI units."""
from __future__ import annotations

import os

import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _label(run, name):
    return f"{name} ({run.law}{'/' + run.variant if run.variant else ''})"


def _save(fig, out, file_name):
    """Grid on every axis, tight layout, write the PNG, free the figure; returns the path."""
    for a in fig.axes:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    path = os.path.join(out, file_name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def errors_figure(runs, names):
    """Fig. 2/5: (a) dX, (b) dY, (c) dR, (d) internal force."""
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for run, name in zip(runs, names):
        err = run.pose - run.xd
        ax[0].plot(run.t, err[:, 0] * 1e3, label=_label(run, name))
        ax[1].plot(run.t, err[:, 1] * 1e3)
        ax[2].plot(run.t, err[:, 2] * 1e3)
        ax[3].plot(run.t, run.internal)
    for a, lab in zip(ax, ("(a) ΔX (mm)", "(b) ΔY (mm)", "(c) ΔR (mrad)", "(d) internal force |f_int| (N)")):
        a.set_ylabel(lab)
    ax[3].set_xlabel("time (s)")
    ax[0].legend(fontsize=8)
    return fig


def fig_errors(runs, names, out):
    return _save(errors_figure(runs, names), out, "fig2_5_errors.png")


def joints_figure(runs, names):
    """Fig. 3/4: (a) joint angles, (b) joint velocities, per arm."""
    arms = sorted({a for run in runs for a in run.q}) or [1, 2]      # one column per arm (N arms)
    fig, ax = plt.subplots(2, len(arms), figsize=(5.5 * len(arms), 7), sharex=True, squeeze=False)
    for run, name in zip(runs, names):
        for col, arm in enumerate(arms):
            if arm not in run.q or not len(run.q[arm]):
                continue
            t = run.t[:len(run.q[arm])]
            for j in range(3):
                ax[0, col].plot(t, run.q[arm][:, j], label=f"{_label(run, name)} q{j + 1}")
                ax[1, col].plot(t, run.qd[arm][:, j])
    for col, arm in enumerate(arms):
        ax[0, col].set_title(f"arm {arm}")
        ax[0, col].set_ylabel("(a) joint angle (rad)")
        ax[1, col].set_ylabel("(b) joint velocity (rad/s)")
        ax[1, col].set_xlabel("time (s)")
    ax[0, 0].legend(fontsize=6)
    return fig


def fig_joints(runs, names, out):
    return _save(joints_figure(runs, names), out, "fig3_4_joints.png")


def base_figure(runs, names):
    """Fig. 6: relative translational base estimate B_j - B_i of the layout's first two arms against the truth."""
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    i, j = 1, 2
    for run, name in zip(runs, names):
        pair = run.first_pair()
        if pair is None:
            continue
        i, j = pair
        n = min(len(run.base[i]), len(run.base[j]))
        rel = run.base[j][:n] - run.base[i][:n]
        ax[0].plot(run.t[:n], rel[:, 0], label=_label(run, name))
        ax[1].plot(run.t[:n], rel[:, 1])
        if i in run.true_base and j in run.true_base:
            truth = run.true_base[j] - run.true_base[i]
            ax[0].axhline(truth[0], color="k", ls="--", lw=0.8)
            ax[1].axhline(truth[1], color="k", ls="--", lw=0.8)
    ax[0].set_ylabel(f"B{j}x - B{i}x (m)")
    ax[1].set_ylabel(f"B{j}y - B{i}y (m)")
    ax[1].set_xlabel("time (s)")
    ax[0].legend(fontsize=8)
    return fig


def fig_base(runs, names, out):
    return _save(base_figure(runs, names), out, "fig6_base.png")


def pairs_figure(runs, names):
    """N arms: the relative base error max(|B_j - B_i - (true_j - true_i)|) of every pair against time (log)."""
    fig, ax = plt.subplots(1, 1, figsize=(8, 4.5))
    for run, name in zip(runs, names):
        arms = sorted(a for a in run.base if len(run.base[a]) and a in run.true_base)
        for x, i in enumerate(arms):
            for j in arms[x + 1:]:
                n = min(len(run.base[i]), len(run.base[j]))
                dev = np.max(np.abs(run.base[j][:n] - run.base[i][:n] - (run.true_base[j] - run.true_base[i])), axis=1)
                edge = (i, j) in run.edges
                ax.semilogy(run.t[:n], np.maximum(dev, 1e-9) * 1e3, ls="-" if edge else ":",
                            label=f"{_label(run, name)} {i}-{j}{' (edge)' if edge else ''}")
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_ylabel("relative base error (mm)")
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=6, ncol=2)
    return fig


def fig_pairs(runs, names, out):
    return _save(pairs_figure(runs, names), out, "fig_pairs_base.png")


def all_figures(runs, names, out):
    os.makedirs(out, exist_ok=True)
    figs = [fig_errors(runs, names, out), fig_joints(runs, names, out), fig_base(runs, names, out)]
    if any(len(run.base) > 2 for run in runs):
        figs.append(fig_pairs(runs, names, out))
    return figs
