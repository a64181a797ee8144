"""Paper-style figures (Figs. 2-6 of Xu et al. 2018) from Runs, with matplotlib, SI units."""
from __future__ import annotations

import os

import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


LEGEND_PT = 8                      # legend text size (pt): legible at 100 % zoom at the figures' 110 dpi
RUN_STYLES = ("-", "--", ":", "-.")  # overlaid runs, where colour already tells the joints apart


def _label(run, name):
    return f"{name} ({run.law}{'/' + run.variant if run.variant else ''})"


def _legends(fig):
    """A legend in every panel that draws labelled lines (each panel reads alone)."""
    for a in fig.axes:
        if any(not h.get_label().startswith("_") for h in a.get_lines()):
            a.legend(fontsize=LEGEND_PT)


def reading_problems(fig) -> list:
    """Why a figure would not read alone, [] when it does: every panel has a title and both axis labels; a panel
    with labelled artists has a legend that names every one of them in LEGEND_PT or larger; and every line with data
    shows in its panel's pixels in its own colour (drawn, not only listed)."""
    from matplotlib.colors import to_rgb
    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
    height = rgb.shape[0]
    out = []
    for i, a in enumerate(fig.axes):
        where = f"panel {i} '{a.get_title()}'"
        for what, text in (("title", a.get_title()), ("x label", a.get_xlabel()), ("y label", a.get_ylabel())):
            if not text:
                out.append(f"panel {i}: no {what}")
        artists = [h for h in (*a.get_lines(), *a.collections, *a.patches)
                   if h.get_label() and not h.get_label().startswith("_")]
        legend = a.get_legend()
        if artists and legend is None:
            out.append(f"{where}: {len(artists)} labelled artists and no legend")
        if legend is not None:
            texts = [t.get_text() for t in legend.get_texts()]
            missing = [h.get_label() for h in artists if h.get_label() not in texts]
            if missing:
                out.append(f"{where}: not in the legend: {missing}")
            small = [t.get_fontsize() for t in legend.get_texts() if t.get_fontsize() < LEGEND_PT]
            if small:
                out.append(f"{where}: legend text of {min(small):g} pt (< {LEGEND_PT} pt)")
        box = a.get_window_extent()
        x0, x1 = int(box.x0), int(box.x1)
        y0, y1 = height - int(box.y1), height - int(box.y0)
        region = rgb[max(y0, 0):y1, max(x0, 0):x1].reshape(-1, 3)
        for ln in a.get_lines():
            if not len(ln.get_xdata()) or not ln.get_visible():
                continue
            want = np.array(to_rgb(ln.get_color())) * 255
            if not np.any(np.abs(region - want).max(axis=1) <= 8):
                out.append(f"{where}: line '{ln.get_label()}' (colour {ln.get_color()}) is not in the picture")
    return out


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
        ax[1].plot(run.t, err[:, 1] * 1e3, label=_label(run, name))
        ax[2].plot(run.t, err[:, 2] * 1e3, label=_label(run, name))
        ax[3].plot(run.t, run.internal, label=_label(run, name))
    titles = ("(a) object position error in x", "(b) object position error in y", "(c) object orientation error",
              "(d) internal force on the disc")
    for a, title, lab in zip(ax, titles, ("ΔX (mm)", "ΔY (mm)", "ΔR (mrad)", "|f_int| (N)")):
        a.set_title(title)
        a.set_ylabel(lab)
        a.set_xlabel("time (s)")
    fig.suptitle("Tracking error and internal force (Figs. 2 and 5)")
    _legends(fig)
    return fig


def fig_errors(runs, names, out):
    return _save(errors_figure(runs, names), out, "fig2_5_errors.png")


def joints_figure(runs, names):
    """Fig. 3/4: (a) joint angles, (b) joint velocities, per arm."""
    arms = sorted({a for run in runs for a in run.q}) or [1, 2]      # one column per arm (N arms)
    fig, ax = plt.subplots(2, len(arms), figsize=(5.5 * len(arms), 7), sharex=True, squeeze=False)
    for r, (run, name) in enumerate(zip(runs, names)):
        style = RUN_STYLES[r % len(RUN_STYLES)]
        for col, arm in enumerate(arms):
            if arm not in run.q or not len(run.q[arm]):
                continue
            t = run.t[:len(run.q[arm])]
            for j in range(3):                      # colour: the joint; line style: the run
                ax[0, col].plot(t, run.q[arm][:, j], style, color=f"C{j}", label=f"q{j + 1}, {_label(run, name)}")
                ax[1, col].plot(t, run.qd[arm][:, j], style, color=f"C{j}",
                                label=f"q{j + 1} rate, {_label(run, name)}")
    for col, arm in enumerate(arms):
        ax[0, col].set_title(f"(a) arm {arm}: joint angles")
        ax[1, col].set_title(f"(b) arm {arm}: joint velocities")
        ax[0, col].set_ylabel("joint angle (rad)")
        ax[1, col].set_ylabel("joint velocity (rad/s)")
        ax[0, col].set_xlabel("time (s)")
        ax[1, col].set_xlabel("time (s)")
    fig.suptitle("Joint motion of every arm (Figs. 3 and 4)")
    _legends(fig)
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
        ax[1].plot(run.t[:n], rel[:, 1], label=_label(run, name))
        if i in run.true_base and j in run.true_base:
            truth = run.true_base[j] - run.true_base[i]
            ax[0].axhline(truth[0], color="k", ls="--", lw=0.8, label=f"truth, {name}")
            ax[1].axhline(truth[1], color="k", ls="--", lw=0.8, label=f"truth, {name}")
    ax[0].set_title(f"(a) relative base estimate of arms {i} and {j}, x")
    ax[1].set_title(f"(b) relative base estimate of arms {i} and {j}, y")
    ax[0].set_ylabel(f"B{j}x - B{i}x (m)")
    ax[1].set_ylabel(f"B{j}y - B{i}y (m)")
    ax[0].set_xlabel("time (s)")
    ax[1].set_xlabel("time (s)")
    fig.suptitle("Base estimate against the truth (Fig. 6)")
    _legends(fig)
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
    ax.axhline(1.0, color="k", ls="--", lw=0.8, label="1 mm")
    ax.set_title("Relative base error of every pair of arms (solid: an edge of the graph)")
    ax.set_ylabel("relative base error (mm)")
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=LEGEND_PT, ncol=2)
    return fig


def fig_pairs(runs, names, out):
    return _save(pairs_figure(runs, names), out, "fig_pairs_base.png")


def all_figures(runs, names, out):
    os.makedirs(out, exist_ok=True)
    figs = [fig_errors(runs, names, out), fig_joints(runs, names, out), fig_base(runs, names, out)]
    if any(len(run.base) > 2 for run in runs):
        figs.append(fig_pairs(runs, names, out))
    return figs
