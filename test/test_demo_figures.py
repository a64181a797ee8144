"""`make demo`'s runner with --figures (README quick start): the figures it prints are the paper's figures of the
run's own bag (what each figure draws is checked in src/coop_analysis/test/test_plots.py), and the GIF animates it."""
import os
import re
import subprocess
import sys


def test_graph_figures_writes_the_paper_figures_and_a_short_gif(tmp_path):
    p = subprocess.run([sys.executable, "-m", "coop_bringup.graph", "--duration", "1.0", "--figures", "--name", "demo",
                        "--bag-root", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    figs = re.findall(r"^figure: (.+)$", p.stdout, re.M)
    gif = re.findall(r"^animation: (.+)$", p.stdout, re.M)
    assert [os.path.basename(f) for f in figs] == ["fig2_5_errors.png", "fig3_4_joints.png", "fig6_base.png"]
    import numpy as np
    from PIL import Image
    from coop_analysis.metrics import load_bag
    from coop_analysis.plots import all_figures
    again = all_figures([load_bag(str(tmp_path / "demo"))], ["demo"], str(tmp_path / "again"))
    for printed, redrawn in zip(figs, again):      # the same pixels as the figures drawn from the bag here
        with Image.open(printed) as a, Image.open(redrawn) as b:
            assert a.size == b.size and np.array_equal(np.asarray(a), np.asarray(b)), printed
    with Image.open(gif[0]) as im:                  # the 1 s run at 2x speed, 12.5 frames/s: a frame per 0.16 s
        assert 7 <= im.n_frames <= 8
        im.seek(0)
        first = np.asarray(im.convert("RGB"), float)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"), float)
    assert np.abs(first - last).max() > 100        # the arms and the disc moved between the first and last frame
