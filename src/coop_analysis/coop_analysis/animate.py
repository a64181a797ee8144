"""An animation of any bag: the arms, the disc, the desired path and the estimated bases,
drawn from the bag alone with matplotlib, with a time overlay. No rclpy.

The arms are computed from the recorded joint states and the layout the bag carries (the true bases from the
sim's status; link lengths, disc radius and grasp angles are the layout defaults, coop_common.defaults, since
bags do not carry them), so bags from before this existed animate too. A base yaw is not in
the bag: such an arm is drawn unrotated.

GIF is written with Pillow (a matplotlib dependency); MP4 needs ffmpeg (Debian: `apt install ffmpeg`); a .png is
one frame: the last one of [--from, --to].
"""
from __future__ import annotations

import math
import os
import shutil

import numpy as np

from coop_common import defaults as D
from coop_plant_sim.frames import arm_transforms, compose


def arm_points(base, q, lengths=D.LINK_LENGTHS) -> np.ndarray:
    """Base, elbow, wrist and gripper of a planar 3R arm (4 x 2), from its joint angles: the frame tree of
    coop_plant_sim.frames (the one /tf carries), composed up to each joint (the frame names are not used)."""
    chain = arm_transforms(1, base, 0.0, q, lengths)
    return np.array([compose(chain[:i])[:2] for i in (1, 3, 4, 5)])


def frames(run, fps: float = 25.0, speed: float = 1.0, t_from: float | None = None, t_to: float | None = None):
    """Indices into run.t of the frames: one every speed / fps s of sim time within [t_from, t_to]."""
    if not len(run.t):
        raise ValueError("the bag has no steps to animate")
    lo = run.t[0] if t_from is None else t_from
    hi = run.t[-1] if t_to is None else t_to
    if not (speed > 0 and fps > 0) or hi < lo:
        raise ValueError(f"need speed > 0, fps > 0 and --from <= --to, got {speed}, {fps}, [{lo}, {hi}]")
    want = np.arange(lo, hi + 1e-9, speed / fps)
    return np.unique(np.clip(np.searchsorted(run.t, want - 1e-9), 0, len(run.t) - 1))


def animate(run, out: str, fps: float = 25.0, speed: float = 1.0, t_from=None, t_to=None, title: str = "") -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    if out.endswith(".mp4"):
        if shutil.which("ffmpeg") is None:
            raise ValueError("MP4 needs ffmpeg (Debian/Ubuntu: apt install ffmpeg); or write a .gif (Pillow)")
        writer = animation.FFMpegWriter(fps=fps)
    elif out.endswith(".gif"):
        writer = animation.PillowWriter(fps=fps)
    elif out.endswith(".png"):
        writer = None
    else:
        raise ValueError(f"--out {out}: expected a .gif, .mp4 or .png (one frame) file name")
    idx = frames(run, fps, speed, t_from, t_to)
    fig, _, draw = scene(run, title)
    os.makedirs(os.path.dirname(os.path.abspath(out)) or ".", exist_ok=True)
    if writer is None:                                # one frame: the last of the selection
        draw(idx[-1])
        fig.savefig(out, dpi=100)
    else:
        animation.FuncAnimation(fig, draw, frames=idx, blit=False).save(out, writer=writer)
    plt.close(fig)
    return out


def scene(run, title: str = ""):
    """The figure, its axes and `draw(k)`, which puts the arms, the disc, its trail and the estimated bases at row k
    of the run (the time overlay too)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import LEGEND_PT
    arms = [a for a in run.arms if a in run.q and len(run.q[a]) and a in run.true_base]
    qk = {a: dict(zip(run.q_steps[a].tolist(), run.q[a])) for a in arms}     # by step: gaps stay gaps
    step0 = int(round(run.t[0] / run.period))
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.set_aspect("equal")
    reach = [arm_points(run.true_base[a], q) for a in arms for q in run.q[a][::25]]     # every joint of the run
    allpts = np.vstack([run.pose[:, :2], run.xd[:, :2], *[np.asarray(run.true_base[a])[None] for a in arms], *reach])
    pad = 0.1 + D.OBJECT_RADIUS
    ax.set_xlim(allpts[:, 0].min() - pad, allpts[:, 0].max() + pad)
    ax.set_ylim(allpts[:, 1].min() - pad, allpts[:, 1].max() + pad)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m), gravity along -y")
    ax.plot(run.xd[:, 0], run.xd[:, 1], "--", color="0.6", lw=1, label="desired path")
    lines = {a: ax.plot([], [], "o-", lw=3, ms=4, label=f"arm {a}")[0] for a in arms}
    est = {a: ax.plot([], [], "x", ms=9, mew=2, color=lines[a].get_color(), label=f"arm {a}: estimated base")[0]
           for a in arms if a in run.base}
    disc = plt.Circle((0, 0), D.OBJECT_RADIUS, fill=False, lw=2, color="k")
    ax.add_patch(disc)
    mark, = ax.plot([], [], "-", color="k", lw=1)
    trail, = ax.plot([], [], "-", color="tab:red", lw=1, label="true disc centre")
    txt = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", family="monospace")
    fig.subplots_adjust(bottom=0.27, top=0.93)             # the legend below the plane: it never covers an arm
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=LEGEND_PT)
    ax.set_title(title or f"{run.law}{'/' + run.variant if run.variant else ''}: the arms carrying the disc")

    def draw(k):
        for a in arms:
            q = qk[a].get(step0 + int(k))
            if q is not None:
                pts = arm_points(run.true_base[a], q)
                lines[a].set_data(pts[:, 0], pts[:, 1])
            if a in est and int(k) < len(run.base[a]):
                est[a].set_data([run.base[a][int(k)][0]], [run.base[a][int(k)][1]])
        x, y, r = run.pose[k]
        disc.center = (x, y)
        mark.set_data([x, x + D.OBJECT_RADIUS * math.cos(r)], [y, y + D.OBJECT_RADIUS * math.sin(r)])
        trail.set_data(run.pose[:k + 1, 0], run.pose[:k + 1, 1])
        err = 1e3 * np.hypot(*(run.pose[k, :2] - run.xd[k, :2]))
        txt.set_text(f"t = {run.t[k]:6.2f} s   |x - x_d| = {err:5.2f} mm")
        return [*lines.values(), *est.values(), disc, mark, trail, txt]

    return fig, ax, draw
