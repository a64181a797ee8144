"""coop_bag animate: an animation drawn from a bag alone."""
import math

import numpy as np
import pytest


@pytest.fixture(scope="module")
def bag_run(tmp_path_factory):
    from coop_batch.batch import Scenario, run
    from coop_batch.batch_bag import write_bag
    from coop_analysis.metrics import load_bag
    _, _, rec = run(Scenario(duration=1.0))
    bag = write_bag(rec, str(tmp_path_factory.mktemp("a") / "anim"))
    return load_bag(bag)


def test_the_arms_drawn_from_the_bag_hold_the_disc_at_its_grasp_points(bag_run):
    """Forward kinematics from the recorded joint states and the bag's true bases lands every gripper on the
    disc's rim where the layout grasps it (within the 300 kN/m grasp's compliance: < 1 mm)."""
    from coop_analysis.animate import arm_points
    from coop_common import defaults as D
    run = bag_run
    worst = 0.0
    for a in run.arms:
        for row, k in enumerate(run.q_steps[a][::10]):
            tip = arm_points(run.true_base[a], run.q[a][row * 10])[-1]
            x, y, r = run.pose[k]
            th = r + D.GRASP_ANGLE[a]
            worst = max(worst, float(np.hypot(*(tip - [x + D.OBJECT_RADIUS * math.cos(th),
                                                      y + D.OBJECT_RADIUS * math.sin(th)]))))
    assert worst < 1e-3


def test_a_gif_has_one_frame_per_interval_of_sim_time(bag_run, tmp_path):
    from PIL import Image
    from coop_analysis.animate import animate, frames
    out = animate(bag_run, str(tmp_path / "a.gif"), fps=10.0, speed=1.0, t_from=0.2, t_to=0.8)
    idx = frames(bag_run, 10.0, 1.0, 0.2, 0.8)
    assert len(idx) == 7 and np.allclose(bag_run.t[idx], np.arange(0.2, 0.81, 0.1), atol=1e-9)
    with Image.open(out) as im:
        assert im.n_frames == 7 and im.size[0] > 300
    with pytest.raises(ValueError, match="ffmpeg|gif"):
        animate(bag_run, str(tmp_path / "a.avi"))


def test_a_frame_has_the_arms_drawn_where_the_joint_states_put_them(bag_run, tmp_path):
    """The frame at row k (the .png is the last frame of the range): at the middle of every link, computed from the
    recorded joint states, the pixels have the arm's colour; a point of the plot away from everything is background."""
    from PIL import Image
    from matplotlib.colors import to_rgb
    from coop_analysis.animate import animate, arm_points, scene
    run = bag_run
    k = len(run.t) - 1
    fig, ax, draw = scene(run)
    artists = draw(k)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3] / 255.0
    h = img.shape[0]
    for a, line in zip(run.arms, artists):
        pts = arm_points(run.true_base[a], run.q[a][list(run.q_steps[a]).index(k)])
        colour = np.array(to_rgb(line.get_color()))
        for mid in (pts[:-1] + pts[1:]) / 2:
            x, y = ax.transData.transform(mid)
            patch = img[int(h - y) - 2:int(h - y) + 3, int(x) - 2:int(x) + 3].reshape(-1, 3)
            assert np.min(np.linalg.norm(patch - colour, axis=1)) < 0.15, (a, mid)
    x, y = ax.transAxes.transform((0.5, 0.02))                      # bottom middle: nothing drawn there
    assert np.allclose(img[int(h - y), int(x)], 1.0)
    out = animate(run, str(tmp_path / "f.png"), t_to=run.t[k])
    with Image.open(out) as im:
        assert im.size == (600, 500) and im.format == "PNG"


def test_the_animation_reads_alone_every_marker_in_its_legend(bag_run):
    from coop_analysis.animate import scene
    from coop_analysis.plots import reading_problems
    fig, ax, draw = scene(bag_run)
    draw(len(bag_run.t) // 2)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"arm 1: estimated base", "arm 2: estimated base", "desired path", "true disc centre"} <= set(labels)
    assert reading_problems(fig) == [] and ax.get_title().startswith(bag_run.law)
