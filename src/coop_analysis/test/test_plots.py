"""plots.py and the pure metrics: what each figure draws, checked against the data it was given (no bag, no DDS)."""
import numpy as np
import pytest

from coop_analysis import plots
from coop_analysis.metrics import Run, settle_time


def run(n=200, law="annr"):
    t = np.arange(n) * 0.004
    xd = np.stack([0.2 * np.cos(t), 0.8 + 0.2 * np.sin(t), np.zeros(n)], axis=1)
    err = np.stack([1e-3 * np.sin(3 * t), -2e-3 * np.ones(n), 5e-4 * t], axis=1)
    q = {a: np.stack([t + a, 2 * t, -t], axis=1) for a in (1, 2)}
    base = {1: np.stack([-0.39 - 0.01 * t, 0.01 * np.ones(n)], axis=1), 2: np.stack([0.39 + 0.01 * t, 0 * t], axis=1)}
    return Run(t=t, pose=xd + err, xd=xd, internal=4.0 + t, q=q, qd={a: 2 * v for a, v in q.items()}, base=base,
               true_base={1: np.array([-0.4, 0.0]), 2: np.array([0.4, 0.0])}, law=law, arms=(1, 2), edges=[(1, 2)])


def lines(ax):
    return [ln for ln in ax.get_lines()]


def test_the_error_figure_draws_each_error_in_mm_and_the_internal_force_in_n():
    r = run()
    fig = plots.errors_figure([r], ["a"])
    err = (r.pose - r.xd) * 1e3
    for panel, want in zip(fig.axes, (err[:, 0], err[:, 1], err[:, 2], r.internal)):
        (ln,) = lines(panel)
        assert np.array_equal(ln.get_xdata(), r.t) and np.allclose(ln.get_ydata(), want)
    assert [a.get_ylabel() for a in fig.axes] == ["ΔX (mm)", "ΔY (mm)", "ΔR (mrad)", "|f_int| (N)"]
    assert [a.get_title()[:3] for a in fig.axes] == ["(a)", "(b)", "(c)", "(d)"]
    assert fig.axes[0].get_legend().get_texts()[0].get_text() == "a (annr)"


def test_the_joint_figure_draws_every_joint_of_every_arm_in_its_own_column():
    r = run()
    fig = plots.joints_figure([r], ["a"])
    angles, rates = fig.axes[0::2], fig.axes[1::2]          # (2 x 2): row 0 angles, row 1 rates; column = arm
    for col, arm in enumerate((1, 2)):
        assert fig.axes[col].get_title() == f"(a) arm {arm}: joint angles"
        drawn = [ln.get_ydata() for ln in lines(fig.axes[col])]
        assert len(drawn) == 3 and all(np.allclose(d, r.q[arm][:, j]) for j, d in enumerate(drawn))
        drawn = [ln.get_ydata() for ln in lines(fig.axes[2 + col])]
        assert all(np.allclose(d, r.qd[arm][:, j]) for j, d in enumerate(drawn))
    assert len(angles) == len(rates) == 2


def test_the_base_figure_draws_the_relative_estimate_against_the_truth():
    r = run()
    fig = plots.base_figure([r], ["a"])
    rel = r.base[2] - r.base[1]
    for k, panel in enumerate(fig.axes):
        estimate, truth = lines(panel)
        assert np.allclose(estimate.get_ydata(), rel[:, k])
        assert np.allclose(truth.get_ydata(), (r.true_base[2] - r.true_base[1])[k])    # the dashed truth line


def test_the_base_figure_and_summary_take_the_layout_s_first_pair_not_arms_1_and_2():
    from coop_analysis.metrics import summarize
    r = run()
    r.base, r.true_base, r.arms = {3: r.base[1], 5: r.base[2]}, {3: r.true_base[1], 5: r.true_base[2]}, (3, 5)
    fig = plots.base_figure([r], ["a"])
    assert [ax.get_ylabel() for ax in fig.axes] == ["B5x - B3x (m)", "B5y - B3y (m)"]
    estimate, _ = lines(fig.axes[0])
    assert np.allclose(estimate.get_ydata(), (r.base[5] - r.base[3])[:, 0])
    rel = summarize(r)["base"]["relative"]
    assert rel["final"] == pytest.approx((r.base[5] - r.base[3])[-1].tolist())
    assert rel["truth"] == pytest.approx([0.8, 0.0])


def test_all_figures_writes_one_file_per_figure(tmp_path):
    paths = plots.all_figures([run()], ["a"], str(tmp_path))
    assert [p.rsplit("/", 1)[1] for p in paths] == ["fig2_5_errors.png", "fig3_4_joints.png", "fig6_base.png"]
    assert all((tmp_path / p.rsplit("/", 1)[1]).stat().st_size > 10_000 for p in paths)


def test_settle_time_edges():
    t = np.arange(5.0)
    assert settle_time(t, np.zeros(5), 1.0) == 0.0
    assert settle_time(t, np.array([2, 2, 0, 0, 0.0]), 1.0) == 2.0
    assert settle_time(t, np.array([0, 0, 0, 0, 2.0]), 1.0) is None


@pytest.mark.parametrize("n", [3, 10])
def test_the_pairs_figure_draws_every_pair_and_marks_the_graph_edges(n):
    r = run(n=50)
    r.base = {a: np.full((50, 2), 0.1 * a) for a in range(1, n + 1)}
    r.true_base = {a: np.array([0.1 * a, 0.1 * a]) + (1e-3 if a == 1 else 0.0) for a in range(1, n + 1)}
    r.edges = [(1, 2)]
    fig = plots.pairs_figure([r], ["a"])
    drawn = [ln for ln in lines(fig.axes[0]) if ln.get_linestyle() != "--"]
    assert len(drawn) == n * (n - 1) // 2
    styles = {ln.get_label().rsplit(" ", 2)[-2] if "(edge)" in ln.get_label() else ln.get_label().rsplit(" ", 1)[-1]:
              ln.get_linestyle() for ln in drawn}
    assert styles["1-2"] == "-" and styles["2-3"] == ":"
    one_two = next(ln for ln in drawn if " 1-2" in ln.get_label())
    assert np.allclose(one_two.get_ydata(), 1.0)            # |B2 - B1 - (true2 - true1)| = 1 mm


def two_runs(arms=(1, 2)):
    a, b = run(), run(law="pid")
    b.pose = b.pose + 1e-3                                  # another run: other lines, each visible
    b.q = {k: v + 0.2 for k, v in b.q.items()}
    b.qd = {k: v + 0.3 for k, v in b.qd.items()}
    b.base = {k: v + 2e-3 for k, v in b.base.items()}
    b.internal = b.internal + 1.0
    return [a, b], ["a", "b"]


@pytest.mark.parametrize("make", [plots.errors_figure, plots.joints_figure, plots.base_figure, plots.pairs_figure])
def test_every_figure_of_coop_bag_plot_reads_alone(make):
    """A title and labels on every panel, a legend naming every labelled line in >= 8 pt, and every line visible
    in its own colour, with two runs overlaid (what `coop_bag plot a b` draws)."""
    runs, names = two_runs()
    fig = make(runs, names)
    assert plots.reading_problems(fig) == [], make.__name__
    assert fig.get_suptitle() or make is plots.pairs_figure


def test_the_joint_figure_tells_joints_by_colour_and_runs_by_line_style_in_every_panel():
    runs, names = two_runs()
    fig = plots.joints_figure(runs, names)
    for a in fig.axes:
        lns = a.get_lines()
        assert [ln.get_color() for ln in lns] == ["C0", "C1", "C2"] * 2
        assert [ln.get_linestyle() for ln in lns] == ["-"] * 3 + ["--"] * 3
        assert len(a.get_legend().get_texts()) == 6


def test_the_checker_finds_what_a_figure_lacks():
    """reading_problems can fail: a bare panel, a 6 pt legend, a marker left out of the legend, a line drawn over."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1], color="C0", label="shown")
    ax.plot([0, 1], [1, 0], color="C1", label="left out")
    ax.legend(handles=ax.get_lines()[:1], fontsize=6)
    ax.plot([0, 1], [0.5, 0.5], color="C2", lw=1)
    ax.plot([0, 1], [0.5, 0.5], color="C3", lw=4)            # hides the C2 line entirely
    problems = plots.reading_problems(fig)
    plt.close(fig)
    assert problems == ["panel 0: no title", "panel 0: no x label", "panel 0: no y label",
                        "panel 0 '': not in the legend: ['left out']", "panel 0 '': legend text of 6 pt (< 8 pt)",
                        "panel 0 '': line '_child2' (colour C2) is not in the picture"], problems
