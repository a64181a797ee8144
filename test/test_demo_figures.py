"""`make demo`'s runner with --figures (README quick start): it prints the figure and GIF paths, and they exist."""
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
    assert len(figs) >= 3 and all(os.path.getsize(f) > 10_000 for f in figs)
    from PIL import Image
    with Image.open(gif[0]) as im:                  # the 1 s run at 2x speed, 12.5 frames/s: a frame per 0.16 s
        assert 7 <= im.n_frames <= 8
